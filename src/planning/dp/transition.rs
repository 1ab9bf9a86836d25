//! The transition model: which velocity changes one DP step allows.
//!
//! Over a step of `tau = n_sub t_s` from lattice node `(theta, omega)` with control `dm`, the
//! tilt acceleration `alpha = dm d_omega / tau` and the translational acceleration `a` are
//! constant. The rotation is therefore known *exactly* at every instant of the step
//! (`theta(t) = theta + omega t + alpha t^2 / 2`), and the step is allowed with acceleration `a`
//! only if, at every output sample the step covers (`t = 0, t_s, ..., tau`, both ends
//! included) and at every midpoint between two, `a` lies in the stability interval of [`acceleration_bounds`] for the direction's
//! elevation `phi` **and** for `-phi` (so that the point-mirrored deceleration is stable too),
//! and `|a| <= a_max`; the continuous tilt stays in `[0, theta_max]` over the whole step
//! (closed form at the turning point). The velocity node shift `s = (v' - v) / d_v` must then
//! satisfy `s d_v / tau` in that interval: `s in [ceil(lo tau / d_v), floor(hi tau / d_v)]`,
//! rounding *inwards*, so the velocity grid never admits an acceleration outside the interval.
//! Between these points the bounds are smooth functions of time whose deviation from the
//! chord is at most `(t_s / 2)^2 / 8 * |d2U/dt2|` (about 1e-6 m/s^2, i.e. 1e-8 m of
//! centre of pressure, six orders of magnitude inside r0).
//! The shift range does not depend on the velocity node, which is what lets the solver move
//! whole runs of velocity nodes at once.

use super::grid::Lattice;
use crate::physics::{acceleration_bounds, ObjectModel};

/// Allowed velocity-node shifts `lo..=hi` of one (cell, control) pair; empty when `lo > hi`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shift {
    /// Smallest shift.
    pub lo: i32,
    /// Largest shift.
    pub hi: i32,
}

impl Shift {
    /// The forbidden transition.
    pub const NONE: Shift = Shift { lo: 1, hi: 0 };

    /// True if no velocity change is allowed.
    pub fn is_empty(&self) -> bool {
        self.lo > self.hi
    }
}

/// The physics the transitions need.
#[derive(Debug, Clone, Copy)]
pub struct TransitionModel {
    /// The object.
    pub object: ObjectModel,
    /// Elevation of the direction, rad.
    pub elevation: f64,
    /// a_max, m/s^2.
    pub acceleration_max: f64,
    /// theta_max, rad.
    pub tilt_max: f64,
}

impl TransitionModel {
    /// The stability interval of `a` at one rotation state, intersected over `phi` and `-phi`
    /// and with `[-a_max, a_max]`.
    pub fn interval(&self, theta: f64, omega: f64, alpha: f64) -> Option<(f64, f64)> {
        let b = acceleration_bounds(&self.object, self.elevation, theta, omega, alpha)?;
        let (mut lo, mut hi) = (b.lower, b.upper);
        if self.elevation != 0.0 {
            let m = acceleration_bounds(&self.object, -self.elevation, theta, omega, alpha)?;
            lo = lo.max(m.lower);
            hi = hi.min(m.upper);
        }
        lo = lo.max(-self.acceleration_max);
        hi = hi.min(self.acceleration_max);
        (lo <= hi).then_some((lo, hi))
    }

    /// The allowed velocity-node shifts for control `dm` from node `(j, m)`.
    pub fn shift(&self, lat: &Lattice, j: usize, m: i64, dm: i64) -> Shift {
        if lat.successor(j, m, dm).is_none() {
            return Shift::NONE;
        }
        let theta = lat.theta(j);
        let omega = lat.omega(m);
        let alpha = lat.alpha(dm);
        // The continuous tilt between the ends: extreme at omega(t) = 0 if inside the step.
        if alpha != 0.0 {
            let t_turn = -omega / alpha;
            if t_turn > 0.0 && t_turn < lat.tau {
                let th = theta - omega * omega / (2.0 * alpha);
                if th < -1e-12 || th > self.tilt_max + 1e-12 {
                    return Shift::NONE;
                }
            }
        }
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        let ts = lat.sample_time;
        // Every output sample of the step and every midpoint between two.
        for i in 0..=2 * lat.n_sub {
            let t = i as f64 * ts / 2.0;
            let th = theta + omega * t + 0.5 * alpha * t * t;
            let w = omega + alpha * t;
            match self.interval(th, w, alpha) {
                Some((l, h)) => {
                    lo = lo.max(l);
                    hi = hi.min(h);
                }
                None => return Shift::NONE,
            }
        }
        if lo > hi {
            return Shift::NONE;
        }
        let k = lat.tau / lat.dv;
        let (slo, shi) = ((lo * k).ceil(), (hi * k).floor());
        let cap = lat.v_nodes as f64;
        if slo > shi || slo > cap || shi < -cap {
            return Shift::NONE;
        }
        Shift { lo: slo.max(-cap) as i32, hi: shi.min(cap) as i32 }
    }
}
