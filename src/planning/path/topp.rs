//! The speed law through blended corners: a TOPP-style (reachability) time parameterisation
//! of one stretch between stops, then smoothing for the jerk and rotation limits, then the
//! lean on both axes, then the 3-D verifier on every sample.
//!
//! 1. **Speed profile.** On a fixed path the tray's acceleration is `a = T s_dd + kappa N x`
//!    with `x = s_d^2`: affine in the path acceleration and the squared path speed. With the
//!    tray leaning into `a + g e_z` (quasi-statically the centre of pressure stays at R and
//!    no tangential force is needed), the object stays upright while the lean fits in the
//!    tilt cone and the rest of the acceleration fits in the centre-of-pressure disc; both are
//!    bounds on `|a|`, so per sample of the arc-length grid
//!    `s_dd^2 + kappa^2 x^2 <= A^2`, `x <= v_max^2` (and `A <= a_max`), with the acceleration
//!    budget `A` at most `g (tan theta_max + 2 r0 / h)`. A backward and a forward pass
//!    (constant `s_dd` per grid interval) give the fastest speed profile under these bounds:
//!    the corners are slow where their curvature asks for it and the straights run at `v_max`.
//! 2. **Jerk and rotation limits.** The profile's path acceleration jumps; the lean follows
//!    the acceleration (`l ~ a / g`), so its rate, acceleration and jerk follow the jerk, snap
//!    and crackle of `a`. The time law `s(t)` is smoothed with two moving averages (widths
//!    from `omega_rm` and `alpha_rm`, see [`smoothing_widths`]): averages of a monotone law
//!    stay monotone, keep its ends, and never exceed its speed and acceleration.
//! 3. **Lean.** The lean vector (both axes) answers the whole horizontal acceleration through
//!    the linearised inverted pendulum of the through-corners planner
//!    ([`super::pendulum_lean`]), with the centre of pressure held at R except where the lean
//!    is capped at the tilt limit, near the two ends (bumps that start and stop it) and where
//!    `alpha_rm` widens its kernel.
//! 4. **Verification.** Every candidate is checked by [`verify_path`]; the search over the
//!    budget `A` and the ends' gentleness is in [`plan_stretch`]. The verifier checks the limits on the
//!    **norms** of the vectors (`|dphi/dt| <= omega_rm`, `|d2phi/dt2| <= alpha_rm`,
//!    `|d3phi/dt3| <= j_rm`, `|jerk| <= j_max`): the law is built and checked against those.

use nalgebra::Vector2;

use super::geometry::Section;
use super::{add_lean, pendulum_lean, BUMP_DURATION};
use crate::error::Error;
use crate::path::{PathProblem, PathSample, PathTrajectory};
use crate::physics::GRAVITY;
use crate::verify::Violation;
use crate::verify_path::first_path_violation;

/// Arc-length step of the speed profile's grid, m (coarser on long stretches).
const DS: f64 = 1e-3;
/// Most grid intervals of the speed profile.
const GRID_MAX: usize = 20_000;
/// Share of `theta_max` the lean target may use (the rest is for the pendulum's overshoot).
const TILT_SHARE: f64 = 0.97;
/// Bisection steps on the acceleration budget after the first pass.
const BISECTIONS: usize = 2;
/// Most candidates before the first pass.
const SEARCH_STEPS: usize = 16;
/// A failure in between lowers the budget by this factor.
const BUDGET_STEP: f64 = 0.85;
/// A failure near an end stretches the ends' smoothing by this factor, up to `SCALE_MAX`.
const SCALE_STEP: f64 = 1.5;
const SCALE_MAX: f64 = 2.0;
/// Share of the centre-of-pressure disc the acceleration budget counts on.
const COP_SHARE: f64 = 1.0;
/// Positions this close to the end of a stretch are the end, m.
const END_SNAP: f64 = 1e-12;
/// Lowest acceleration budget tried, as a share of the highest.
const BUDGET_FLOOR: f64 = 0.15;

/// The arc-length grid of one stretch: node positions and curvatures.
pub(super) struct Grid {
    ds: f64,
    kappa: Vec<f64>,
}

impl Grid {
    pub(super) fn new(section: &Section) -> Grid {
        let length = section.length();
        let m = ((length / DS).ceil() as usize).clamp(8, GRID_MAX);
        let ds = length / m as f64;
        let kappa = (0..=m).map(|i| section.eval(i as f64 * ds).curvature.norm()).collect();
        Grid { ds, kappa }
    }

    /// `x = s_d^2` at the nodes: the fastest profile from rest to rest with
    /// `s_dd^2 + kappa^2 x^2 <= a^2` and `x <= v_max^2` (backward, then forward pass).
    pub(super) fn speed_squared(&self, v_max: f64, a: f64) -> Vec<f64> {
        let m = self.kappa.len();
        let mut x: Vec<f64> = self.kappa.iter().map(|k| (v_max * v_max).min(if *k > 0.0 { a / k } else { f64::INFINITY })).collect();
        x[0] = 0.0;
        x[m - 1] = 0.0;
        let room = |k: f64, x: f64| (a * a - (k * x) * (k * x)).max(0.0).sqrt();
        for i in (0..m - 1).rev() {
            let reach = x[i + 1] + 2.0 * self.ds * room(self.kappa[i + 1], x[i + 1]);
            x[i] = x[i].min(reach);
        }
        for i in 0..m - 1 {
            let reach = x[i] + 2.0 * self.ds * room(self.kappa[i], x[i]);
            x[i + 1] = x[i + 1].min(reach);
        }
        x
    }

    /// The profile as a time law sampled every `ts`: `s(k ts)`, from 0 to the length (the
    /// last sample at the length, at rest). Constant path acceleration per grid interval.
    pub(super) fn time_law(&self, x: &[f64], ts: f64) -> Vec<f64> {
        let m = x.len() - 1;
        let length = self.ds * m as f64;
        let v: Vec<f64> = x.iter().map(|x| x.max(0.0).sqrt()).collect();
        let mut out = vec![0.0];
        let (mut t0, mut i) = (0.0, 0);
        let mut k = 1usize;
        while i < m {
            let dt = 2.0 * self.ds / (v[i] + v[i + 1]);
            let t1 = t0 + dt;
            let u = (x[i + 1] - x[i]) / (2.0 * self.ds);
            while (k as f64) * ts < t1 {
                let tau = k as f64 * ts - t0;
                let s = i as f64 * self.ds + v[i] * tau + 0.5 * u * tau * tau;
                out.push(s.clamp(i as f64 * self.ds, (i + 1) as f64 * self.ds));
                k += 1;
            }
            t0 = t1;
            i += 1;
        }
        out.push(length);
        out
    }
}

/// Moving average of `x` over `2 h + 1` samples, `x` extended by its first and last values:
/// the result is `2 h` samples longer (the first `h` and the last `h` are the spread ends).
fn moving_average(x: &[f64], h: usize) -> Vec<f64> {
    if h == 0 {
        return x.to_vec();
    }
    let (first, last) = (x[0], *x.last().unwrap());
    let w = 2 * h + 1;
    let padded = std::iter::repeat(first).take(2 * h).chain(x.iter().copied()).chain(std::iter::repeat(last).take(2 * h));
    let mut prefix = Vec::with_capacity(x.len() + 4 * h + 1);
    prefix.push(0.0);
    let mut sum = 0.0;
    for p in padded {
        sum += p - first; // relative to the first value: exact zeros before the start
        prefix.push(sum);
    }
    (0..x.len() + 2 * h).map(|j| first + (prefix[j + w] - prefix[j]) / w as f64).collect()
}

/// Half-widths (samples) of the two moving averages for budget `a`: the lean follows the
/// acceleration (`l ~ a / g`), so the first average (jerk at most `2 a / tau_1`) takes
/// `2 a / (g tau_1) = omega_rm` (and `2 a / tau_1 <= j_max`), the second (snap at most
/// `2 j / tau_2`) `2 j / (g tau_2) = alpha_rm`. `scale` stretches both.
pub(super) fn smoothing_widths(problem: &PathProblem, a: f64, scale: f64) -> (usize, usize) {
    let l = &problem.limits;
    let ts = problem.sample_time;
    let tau1 = (2.0 * a / (GRAVITY * l.rotation_velocity_max)).max(2.0 * a / l.jerk_max);
    let jerk = 2.0 * a / tau1;
    let tau2 = 2.0 * jerk / (GRAVITY * l.rotation_acceleration_max);
    let half = |tau: f64| ((scale * tau / (2.0 * ts)).round() as usize).max(1);
    (half(tau1), half(tau2))
}

/// One candidate stretch for acceleration budget `a` and smoothing `scale`.
pub(super) fn stretch_samples(problem: &PathProblem, section: &Section, grid: &Grid, a: f64, scale: f64) -> Result<Vec<PathSample>, Error> {
    let ts = problem.sample_time;
    let length = section.length();
    let x = grid.speed_squared(problem.limits.velocity_max, a);
    let mut law = grid.time_law(&x, ts);
    // Two samples at rest at each end, so the smoothed law starts and ends at rest.
    law.splice(0..0, [0.0, 0.0]);
    law.extend([length, length]);
    let (h1, h2) = smoothing_widths(problem, a, scale);
    let mut smooth = moving_average(&moving_average(&law, h1), h2);
    // The averages reach the length to rounding (1e-14 m) only; exactly, so the law ends at
    // rest (the end's acceleration is a second difference: 1e-14 m would be 1e-8 m/s^2).
    for s in smooth.iter_mut() {
        if *s > length - END_SNAP {
            *s = length;
        }
    }
    // From the last sample at 0 but one to the first at the length but one.
    let first = smooth.iter().position(|s| *s > 0.0).unwrap_or(0).saturating_sub(2);
    let last = smooth.iter().rposition(|s| *s < length).map_or(smooth.len() - 1, |i| (i + 2).min(smooth.len() - 1));
    let s: Vec<f64> = smooth[first..=last].iter().map(|s| s.clamp(0.0, length)).collect();
    let n = s.len();
    if n < 8 {
        return Err(Error::Infeasible("stretch too short for the speed law".into()));
    }
    let at = |k: isize| if k < 0 { 0.0 } else if k as usize >= n { length } else { s[k as usize] };
    let mut out = Vec::with_capacity(n);
    let mut target = Vec::with_capacity(n);
    let cap = TILT_SHARE * problem.limits.tilt_max;
    for k in 0..n {
        let ki = k as isize;
        let (sm, s0, sp) = (at(ki - 1), at(ki), at(ki + 1));
        let v = (sp - sm) / (2.0 * ts);
        let acc = (sp - 2.0 * s0 + sm) / (ts * ts);
        let p = section.eval(s0);
        let accel = p.tangent * acc + p.curvature * (v * v);
        let mut l = Vector2::new(accel.x, accel.y) / (GRAVITY + accel.z);
        if l.norm() > cap {
            l *= cap / l.norm();
        }
        target.push(l);
        out.push(PathSample {
            t: k as f64 * ts,
            position: p.position,
            velocity: p.tangent * v,
            acceleration: accel,
            ..Default::default()
        });
    }
    let lean = pendulum_lean(problem, &target, BUMP_DURATION * scale)?;
    add_lean(&mut out, &lean, ts);
    if let Some(end) = out.last_mut() {
        end.position = section.eval(length).position;
    }
    Ok(out)
}

/// The fastest verified stretch by the speed law, and its top speed.
///
/// Two knobs: the acceleration budget `a` (the speed profile's bounds, and with it the
/// corner speeds) and `scale` (how gently the law and the lean start and stop: the moving
/// averages' widths and the centre-of-pressure bumps). A candidate that fails near an end
/// (within the bump and the averages' spread) is made gentler there, one that fails in between
/// gets a lower budget; after the first pass the budget is bisected against the last failure.
pub(super) fn plan_stretch(problem: &PathProblem, section: &Section) -> Result<(Vec<PathSample>, f64), Error> {
    let sub = super::stretch_problem(problem, section);
    let o = &problem.object;
    let l = &problem.limits;
    let ts = problem.sample_time;
    let a_top = l.acceleration_max.min(GRAVITY * ((TILT_SHARE * l.tilt_max).tan() + COP_SHARE * o.pressure_center_offset / o.half_height()));
    let grid = Grid::new(section);
    let mut last_violation: Option<Violation> = None;
    // Ok(samples) or Err(true) for a failure near an end, Err(false) elsewhere.
    let mut attempt = |a: f64, scale: f64| -> Result<Vec<PathSample>, bool> {
        let samples = stretch_samples(problem, section, &grid, a, scale).map_err(|_| false)?;
        let n = samples.len();
        let trajectory = PathTrajectory { sample_time: ts, samples };
        match first_path_violation(&trajectory, &sub) {
            None => Ok(trajectory.samples),
            Some(v) => {
                let (h1, h2) = smoothing_widths(problem, a, scale);
                let zone = ((BUMP_DURATION * scale / ts) as usize).max(2 * (h1 + h2));
                last_violation = Some(v.clone());
                Err(v.index < zone || v.index + zone >= n)
            }
        }
    };
    let top_speed = |s: &[PathSample]| s.iter().fold(0.0f64, |m, s| m.max(s.velocity.norm()));
    let (mut a, mut scale) = (a_top, 1.0);
    let mut failed_a = None;
    let mut found = None;
    for _ in 0..SEARCH_STEPS {
        match attempt(a, scale) {
            Ok(s) => {
                found = Some(s);
                break;
            }
            Err(true) if scale < SCALE_MAX => scale *= SCALE_STEP,
            Err(_) => {
                failed_a = Some(a);
                a *= BUDGET_STEP;
                if a < BUDGET_FLOOR * a_top {
                    break;
                }
            }
        }
    }
    let Some(mut best) = found else {
        return Err(Error::Infeasible(format!(
            "no verified speed law through the blended corners (last check: {})",
            last_violation.map_or_else(|| "the speed law".to_string(), |v| v.to_string())
        )));
    };
    if let Some(mut hi) = failed_a {
        let mut lo = a;
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (lo + hi);
            match attempt(mid, scale) {
                Ok(s) => {
                    best = s;
                    lo = mid;
                }
                Err(_) => hi = mid,
            }
        }
    }
    let v = top_speed(&best);
    Ok((best, v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::path::geometry::sections;
    use nalgebra::Vector3;

    #[test]
    fn the_speed_profile_keeps_its_bounds_and_slows_only_for_the_corner() {
        let pts = [Vector3::zeros(), Vector3::new(0.6, 0.0, 0.0), Vector3::new(0.6, 0.6, 0.0)];
        let section = &sections(&pts, 0.1)[0];
        let grid = Grid::new(section);
        let (v_max, a) = (0.6, 2.0);
        let x = grid.speed_squared(v_max, a);
        assert_eq!((x[0], *x.last().unwrap()), (0.0, 0.0));
        let peak_kappa = grid.kappa.iter().fold(0.0f64, |m, k| m.max(*k));
        assert!(peak_kappa > 5.0, "{peak_kappa}");
        for i in 0..x.len() - 1 {
            assert!(x[i] <= v_max * v_max + 1e-15 && x[i] * grid.kappa[i] <= a + 1e-12, "at {i}");
            // Constant path acceleration per interval, within the budget left by the curvature.
            let u = (x[i + 1] - x[i]) / (2.0 * grid.ds);
            let k = if u >= 0.0 { grid.kappa[i] } else { grid.kappa[i + 1] };
            let xk = if u >= 0.0 { x[i] } else { x[i + 1] };
            assert!(u * u + (k * xk).powi(2) <= a * a * (1.0 + 1e-9), "at {i}: u = {u}");
        }
        // On the straights the profile reaches v_max; in the corner it is at most sqrt(a / kappa).
        let i_mid_first = (0.25 / grid.ds) as usize;
        assert!((x[i_mid_first] - v_max * v_max).abs() < 1e-12);
        let i_corner = grid.kappa.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
        assert!(x[i_corner] <= a / peak_kappa + 1e-12 && x[i_corner] > 0.5 * a / peak_kappa);
        // The time law: from 0 to the length, monotone, no faster than v_max between samples.
        let ts = 0.001;
        let law = grid.time_law(&x, ts);
        assert_eq!((law[0], *law.last().unwrap()), (0.0, section.length()));
        for w in law.windows(2) {
            assert!(w[1] >= w[0] && (w[1] - w[0]) / ts <= v_max * (1.0 + 1e-9));
        }
    }

    #[test]
    fn moving_averages_keep_the_ends_order_and_bounds() {
        let x: Vec<f64> = (0..50).map(|i| if i < 10 { 0.0 } else if i < 30 { (i - 10) as f64 * 0.1 } else { 2.0 }).collect();
        let y = moving_average(&x, 3);
        assert_eq!(y.len(), x.len() + 6);
        assert_eq!(y[0], 0.0);
        assert!((y[y.len() - 1] - 2.0).abs() < 1e-15);
        for w in y.windows(2) {
            assert!(w[1] >= w[0] - 1e-15 && w[1] - w[0] <= 0.1 + 1e-12);
        }
        // A ramp keeps its slope where the window sees only the ramp.
        assert!((y[20 + 3] - x[20]).abs() < 1e-12);
    }
}
