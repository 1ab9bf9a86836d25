//! The 3-D stability verifier for path plans, next to [`crate::verify`]: every sample of a
//! [`PathTrajectory`] re-checked with the 3-D model ([`crate::physics::spatial`]) and every
//! limit. It depends only on `physics`, `path`, `problem` and the straight-line verifier's
//! report types, never on a planner.
//!
//! On a path the limits bound the **norms** of the vectors: `|v| <= v_max`, `|a| <= a_max`,
//! `|jerk| <= j_max`, and for the tilt vector `|phi| <= theta_max`, `|dphi/dt| <= omega_rm`,
//! `|d2phi/dt2| <= alpha_rm`, `|d3phi/dt3| <= j_rm` (jerks from consecutive samples). Why the
//! norm and not each axis: the limits then do not depend on how the path is turned in the
//! base frame, `|phi| <= theta_max` is the physical cone of tray normals, and on a straight
//! line the norms are today's absolute values.

use serde::Serialize;

use crate::path::{PathProblem, PathSample, PathTrajectory};
use crate::physics::spatial::{spatial_contact_state, SpatialContact, SpatialMotion};
use crate::physics::ObjectModel;
use crate::verify::{Violation, LIMIT_TOLERANCE, POSITION_TOLERANCE};

/// What the path verifier found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathVerificationReport {
    /// Largest distance of the centre of pressure from R, m (must stay `<= r0`).
    pub max_pressure_center_distance: f64,
    /// Smallest tipping margin `r0 - |p|`, m.
    pub min_tipping_margin: f64,
    /// Largest friction use (sliding and torsion, see [`SpatialContact::friction_use`]).
    pub max_friction_use: f64,
    /// Smallest normal force per unit mass, m/s^2.
    pub min_normal_force: f64,
    /// Smallest overall margin (as [`crate::VerificationReport::min_margin`]).
    pub min_margin: f64,
    /// Largest distance of the path from each waypoint, in order, m.
    pub waypoint_misses: Vec<f64>,
    /// Every broken condition (empty = the trajectory passes).
    pub violations: Vec<Violation>,
}

impl PathVerificationReport {
    /// True when nothing is broken.
    pub fn passed(&self) -> bool {
        self.violations.is_empty()
    }
}

fn motion(s: &PathSample) -> SpatialMotion {
    SpatialMotion { acceleration: s.acceleration, tilt: s.tilt, tilt_rate: s.tilt_rate, tilt_acceleration: s.tilt_acceleration }
}

/// The contact at every sample of a path trajectory.
pub fn spatial_contact_along(trajectory: &PathTrajectory, object: &ObjectModel) -> Vec<SpatialContact> {
    trajectory.samples.iter().map(|s| spatial_contact_state(object, &motion(s))).collect()
}

/// Checks a path trajectory against the problem's object, limits and path.
pub fn verify_path(trajectory: &PathTrajectory, problem: &PathProblem) -> PathVerificationReport {
    check(trajectory, problem, false)
}

/// The first violation [`verify_path`] would report (`violations.first()`), or `None` when it
/// passes; stops at the first broken sample. For planners that try many candidates and keep
/// the first that passes (the whole report of a failing candidate is not needed).
pub(crate) fn first_path_violation(trajectory: &PathTrajectory, problem: &PathProblem) -> Option<Violation> {
    check(trajectory, problem, true).violations.into_iter().next()
}

/// The checks of [`verify_path`]; with `stop_at_first`, returns as soon as a sample breaks
/// something (the report's other fields then cover the samples checked so far only).
fn check(trajectory: &PathTrajectory, problem: &PathProblem, stop_at_first: bool) -> PathVerificationReport {
    let object = &problem.object;
    let limits = &problem.limits;
    let mut report = PathVerificationReport {
        max_pressure_center_distance: 0.0,
        min_tipping_margin: f64::INFINITY,
        max_friction_use: 0.0,
        min_normal_force: f64::INFINITY,
        min_margin: f64::INFINITY,
        waypoint_misses: Vec::new(),
        violations: Vec::new(),
    };
    let mut violations = Vec::new();
    let broken = std::cell::Cell::new(false);
    let mut push = |index: usize, t: f64, quantity: &'static str, value: f64, limit: f64| {
        broken.set(true);
        if violations.iter().filter(|x: &&Violation| x.quantity == quantity).count() < 3 {
            violations.push(Violation { index, t, quantity, value, limit });
        }
    };
    let samples = &trajectory.samples;
    let ts = trajectory.sample_time;
    if samples.len() < 2 || !(ts > 0.0) {
        push(0, 0.0, "sample_count", samples.len() as f64, 2.0);
        report.violations = violations;
        return report;
    }
    let tol = |limit: f64| limit * (1.0 + LIMIT_TOLERANCE);
    for (i, s) in samples.iter().enumerate() {
        if (s.t - i as f64 * ts).abs() > 1e-9 {
            push(i, s.t, "time_grid", s.t, i as f64 * ts);
        }
        let finite = [s.position, s.velocity, s.acceleration].iter().all(|v| v.iter().all(|x| x.is_finite()))
            && [s.tilt, s.tilt_rate, s.tilt_acceleration].iter().all(|v| v.iter().all(|x| x.is_finite()));
        if !finite {
            push(i, s.t, "finite", f64::NAN, 0.0);
            continue;
        }
        for (quantity, value, limit) in [
            ("velocity", s.velocity.norm(), limits.velocity_max),
            ("acceleration", s.acceleration.norm(), limits.acceleration_max),
            ("tilt", s.tilt.norm(), limits.tilt_max),
            ("tilt_rate", s.tilt_rate.norm(), limits.rotation_velocity_max),
            ("tilt_acceleration", s.tilt_acceleration.norm(), limits.rotation_acceleration_max),
        ] {
            if value > tol(limit) {
                push(i, s.t, quantity, value, limit);
            }
        }
        if let Some(next) = samples.get(i + 1) {
            let jerk = ((next.acceleration - s.acceleration) / ts).norm();
            let rotation_jerk = ((next.tilt_acceleration - s.tilt_acceleration) / ts).norm();
            if jerk > tol(limits.jerk_max) {
                push(i, s.t, "jerk", jerk, limits.jerk_max);
            }
            if rotation_jerk > tol(limits.rotation_jerk_max) {
                push(i, s.t, "rotation_jerk", rotation_jerk, limits.rotation_jerk_max);
            }
            // Consecutive samples integrate into each other (piecewise-linear acceleration),
            // within what a jerk-limited profile whose kinks fall between samples deviates.
            let dv = (next.velocity - (s.velocity + (s.acceleration + next.acceleration) * (0.5 * ts))).norm();
            let dp = (next.position - (s.position + s.velocity * ts + (s.acceleration * 2.0 + next.acceleration) * (ts * ts / 6.0))).norm();
            let dw = (next.tilt_rate - (s.tilt_rate + (s.tilt_acceleration + next.tilt_acceleration) * (0.5 * ts))).norm();
            let dth = (next.tilt - (s.tilt + s.tilt_rate * ts + (s.tilt_acceleration * 2.0 + next.tilt_acceleration) * (ts * ts / 6.0))).norm();
            for (quantity, value, limit) in [
                ("velocity_consistency", dv, limits.jerk_max * ts * ts),
                ("position_consistency", dp, limits.jerk_max * ts * ts * ts),
                ("tilt_rate_consistency", dw, limits.rotation_jerk_max * ts * ts),
                ("tilt_consistency", dth, limits.rotation_jerk_max * ts * ts * ts),
            ] {
                if value > limit + 1e-12 {
                    push(i, s.t, quantity, value, limit);
                }
            }
        }
        let c = spatial_contact_state(object, &motion(s));
        let tipping = c.tipping_margin(object);
        let friction = c.friction_use(object);
        report.min_tipping_margin = report.min_tipping_margin.min(tipping);
        report.max_pressure_center_distance = report.max_pressure_center_distance.max(c.pressure_center_distance());
        report.max_friction_use = report.max_friction_use.max(friction);
        report.min_normal_force = report.min_normal_force.min(c.normal_force);
        report.min_margin = report.min_margin.min(c.margin(object));
        #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must count as lift-off
        if !(c.normal_force > 0.0) {
            push(i, s.t, "normal_force", -c.normal_force, 0.0);
        } else {
            if tipping < -POSITION_TOLERANCE {
                push(i, s.t, "pressure_center_distance", c.pressure_center_distance(), object.pressure_center_offset);
            }
            if friction > 1.0 + LIMIT_TOLERANCE {
                push(i, s.t, "friction_use", friction, 1.0);
            }
        }
        if stop_at_first && broken.get() {
            break;
        }
    }
    // The path's ends and waypoints (not needed when stopping at the first broken sample).
    if !(stop_at_first && broken.get()) {
        // Start and goal: at rest, level, exactly there.
        let path = &problem.path;
        let first = samples[0];
        let last = *samples.last().unwrap();
        for (i, s, target) in [(0, first, path.start), (samples.len() - 1, last, path.goal())] {
            let off = [
                (s.position - target).norm(),
                s.velocity.norm(),
                s.acceleration.norm(),
                s.tilt.norm(),
                s.tilt_rate.norm(),
                s.tilt_acceleration.norm(),
            ]
            .iter()
            .fold(0.0f64, |m, x| m.max(*x));
            if off > POSITION_TOLERANCE {
                push(i, s.t, "end_state", off, POSITION_TOLERANCE);
            }
        }
        // Every waypoint, in order, passed within the blend radius (between samples the path is
        // the cubic of the consistency check: the bound adds the distance covered in half a sample).
        // Each waypoint is matched to the first pass of the path within the bound at or after the
        // previous waypoint's: the earliest match leaves the most path for the later waypoints, so
        // if any in-order matching exists this finds one (a path that later crosses close to an
        // earlier waypoint does not steal its match). The miss is the least distance on that pass;
        // a waypoint with no pass within the bound reports its least distance after the previous one.
        let bound = path.blend_radius + POSITION_TOLERANCE;
        let miss = |i: usize, w: &nalgebra::Vector3<f64>| {
            let s = &samples[i];
            ((s.position - w).norm() - 0.5 * s.velocity.norm() * ts).max(0.0)
        };
        let mut from = 0;
        for (k, w) in path.waypoints.iter().enumerate() {
            match (from..samples.len()).find(|&i| miss(i, w) <= bound) {
                Some(first) => {
                    let best = (first..samples.len()).map(|i| miss(i, w)).take_while(|d| *d <= bound).fold(f64::INFINITY, f64::min);
                    report.waypoint_misses.push(best);
                    from = first;
                }
                None => {
                    let (at, best) = (from..samples.len()).map(|i| (i, miss(i, w))).fold((from, f64::INFINITY), |m, x| if x.1 < m.1 { x } else { m });
                    report.waypoint_misses.push(best);
                    push(at, samples[at].t, if k + 1 == path.waypoints.len() { "goal" } else { "waypoint" }, best, path.blend_radius);
                }
            }
        }
    }
    report.violations = violations;
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::PathTask;
    use crate::planning::path::plan_stop_at_waypoints;
    use crate::{Config, MotionLimits, PlannerKind};
    use nalgebra::{Vector2, Vector3};

    /// The early-stopping check reports exactly the whole report's first violation: on a
    /// passing plan (none), and with breaks placed before, after and among each other.
    #[test]
    fn the_first_violation_is_the_whole_reports_first() {
        let problem = PathProblem {
            object: *Config::default().object("obj2").unwrap(),
            limits: MotionLimits::default(),
            path: PathTask { start: Vector3::zeros(), waypoints: vec![Vector3::new(0.2, 0.0, 0.0), Vector3::new(0.2, 0.2, 0.0)], blend_radius: 0.0 },
            sample_time: 0.001,
        };
        let good = plan_stop_at_waypoints(PlannerKind::Sampling, &problem).unwrap().trajectory;
        assert_eq!(first_path_violation(&good, &problem), None);
        let n = good.samples.len();
        // Where, and what is broken there.
        type Break = (usize, fn(&mut PathSample));
        let breaks: [Break; 4] = [
            (n / 3, |s| s.tilt_acceleration += Vector2::new(0.0, 8.0)),
            (n / 2, |s| s.velocity = Vector3::new(0.5, 0.5, 0.0)),
            (n - 1, |s| s.position.x += 0.01),
            (10, |s| s.acceleration.z = f64::NAN),
        ];
        for mask in 1..16u32 {
            let mut t = good.clone();
            for (b, (at, f)) in breaks.iter().enumerate() {
                if mask & (1 << b) != 0 {
                    f(&mut t.samples[*at]);
                }
            }
            let whole = verify_path(&t, &problem);
            assert!(!whole.passed());
            // Compared bit for bit (a NaN value is not equal to itself).
            let key = |v: Option<&Violation>| v.map(|v| (v.index, v.quantity, v.value.to_bits(), v.limit.to_bits()));
            assert_eq!(key(first_path_violation(&t, &problem).as_ref()), key(whole.violations.first()), "mask {mask:b}");
        }
        // A waypoint off the path: no sample breaks, the first violation is the waypoint's.
        let mut off = problem.clone();
        off.path.waypoints[0].y -= 0.05;
        assert_eq!(first_path_violation(&good, &off).map(|v| v.quantity), Some("waypoint"));
    }
}
