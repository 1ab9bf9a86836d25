//! Path requests through the pipeline (issue #15, items 2 and 4): the request's `waypoints`
//! and `blend_radius` checked once by `Pipeline::resolve` (errors name the field and the
//! limit), the IK along the 3-D path with the tilt vector (the forward kinematics of every
//! joint sample is the planned tray pose, the joint velocities give the planned twist), and
//! the joint checks on paths the arm cannot follow.

mod support;

use nalgebra::{Isometry3, Vector3};
use tray_transport::physics::spatial::angular_motion;
use tray_transport::{
    Config, Error, MotionLimits, PathSample, PathTrajectory, Pipeline, Planned, PlannerKind, TransportRequest, SEGMENT_MIN, WAYPOINTS_MAX,
};

fn pipeline() -> Pipeline {
    Pipeline::new(Config::default()).unwrap()
}

/// R at the default start configuration.
fn start_of(p: &Pipeline) -> Vector3<f64> {
    p.robot().tray_pose(&p.robot().start_configuration()).translation.vector
}

/// Waypoints given relative to R at the start.
fn relative(p: &Pipeline, offsets: &[[f64; 3]]) -> Vec<Vector3<f64>> {
    let s = start_of(p);
    offsets.iter().map(|o| s + Vector3::new(o[0], o[1], o[2])).collect()
}

/// The L of the e2e test: 0.25 m along +x, then 0.15 m along +y.
const L_OFFSETS: [[f64; 3]; 2] = [[0.25, 0.0, 0.0], [0.25, 0.15, 0.0]];

fn field_of(e: Error) -> String {
    e.field().unwrap_or_else(|| panic!("not an invalid request: {e}")).to_string()
}

#[test]
fn resolve_checks_waypoints_and_blend_radius_naming_the_field() {
    let p = pipeline();
    let good = TransportRequest::path(relative(&p, &L_OFFSETS), 0.1).with_object_id("obj2");
    let resolved = p.resolve(&good).unwrap();
    let path = resolved.path.expect("a path request");
    assert_eq!(path.waypoints.len(), 2);
    assert_eq!(path.blend_radius, 0.1);
    assert_eq!(resolved.problem.task.distance, 0.0);
    // A line request stays a line.
    assert!(p.resolve(&TransportRequest::new(0.3)).unwrap().path.is_none());

    let check = |r: &TransportRequest| p.resolve(r).map(|_| ()).map_err(|e| (field_of(e.clone()), e.to_string()));
    let w = relative(&p, &L_OFFSETS);
    // Too many waypoints.
    let many: Vec<Vector3<f64>> = (0..=WAYPOINTS_MAX).map(|i| start_of(&p) + Vector3::new(1e-3 * (i + 1) as f64, 0.0, 0.0)).collect();
    let (field, msg) = check(&TransportRequest::path(many, 0.0)).unwrap_err();
    assert_eq!(field, "waypoints");
    assert!(msg.contains(&format!("at most {WAYPOINTS_MAX} points, got {}", WAYPOINTS_MAX + 1)), "{msg}");
    // Not finite.
    let mut bad = w.clone();
    bad[1].y = f64::NAN;
    let (field, msg) = check(&TransportRequest::path(bad, 0.0)).unwrap_err();
    assert_eq!(field, "waypoints[1]");
    assert!(msg.contains("must be a finite point"), "{msg}");
    // A segment shorter than SEGMENT_MIN.
    let mut bad = w.clone();
    bad.push(bad[1] + Vector3::new(0.5 * SEGMENT_MIN, 0.0, 0.0));
    let (field, msg) = check(&TransportRequest::path(bad, 0.0)).unwrap_err();
    assert_eq!(field, "waypoints[2]");
    assert!(msg.contains(&format!("less than the {SEGMENT_MIN} m a segment needs")), "{msg}");
    // Blend radius: finite, >= 0, and only with waypoints.
    for b in [f64::NAN, -0.01, f64::INFINITY] {
        let (field, msg) = check(&TransportRequest::path(w.clone(), b)).unwrap_err();
        assert_eq!(field, "blend_radius", "{b}");
        assert!(msg.contains("must be a finite number in [0, 100] m"), "{msg}");
    }
    let (field, msg) = check(&TransportRequest { blend_radius: 0.1, ..TransportRequest::new(0.3) }).unwrap_err();
    assert_eq!(field, "blend_radius");
    assert!(msg.contains("needs waypoints"), "{msg}");
    // distance and direction are refused with waypoints, not silently ignored.
    let (field, msg) = check(&TransportRequest { distance: 0.3, ..TransportRequest::path(w.clone(), 0.0) }).unwrap_err();
    assert_eq!(field, "distance");
    assert!(msg.contains("must be 0 with waypoints"), "{msg}");
    let (field, _) = check(&TransportRequest::path(w.clone(), 0.0).with_direction(Vector3::y_axis())).unwrap_err();
    assert_eq!(field, "direction");
    let (field, _) = check(&TransportRequest { forbid_backward_motion: true, ..TransportRequest::path(w.clone(), 0.0) }).unwrap_err();
    assert_eq!(field, "forbid_backward_motion");
    // Through corners is the sampling law: another planner only with blend_radius 0.
    let (field, msg) = check(&TransportRequest::path(w.clone(), 0.1).with_planner(PlannerKind::Dp)).unwrap_err();
    assert_eq!(field, "planner");
    assert!(msg.contains("blend_radius 0"), "{msg}");
    assert!(check(&TransportRequest::path(w.clone(), 0.0).with_planner(PlannerKind::Scurve)).is_ok());
    assert!(check(&TransportRequest::path(w.clone(), 0.1).with_planner(PlannerKind::Sampling)).is_ok());
    // The other fields are checked as for a line.
    let (field, _) = check(&TransportRequest::path(w.clone(), 0.0).with_sample_time(-1.0)).unwrap_err();
    assert_eq!(field, "sample_time");
    let (field, _) = check(&TransportRequest::path(w.clone(), 0.0).with_object_id("obj9")).unwrap_err();
    assert_eq!(field, "object_id");
    // What needs the start is checked when planning, with the same field names: a first
    // waypoint where R already is.
    let e = p.plan_path(&TransportRequest::path(vec![start_of(&p)], 0.0)).unwrap_err();
    assert_eq!(field_of(e), "waypoints[0]");
    // A line request through plan_path, and a path through plan: refused, naming waypoints.
    assert_eq!(field_of(p.plan_path(&TransportRequest::new(0.3)).unwrap_err()), "waypoints");
    assert_eq!(field_of(p.plan(&TransportRequest::path(w, 0.0)).unwrap_err()), "waypoints");
}

/// Forward kinematics of every joint sample against the planned tray pose, and the joint
/// velocities through FK (central difference along dq) against the planned twist.
fn assert_ik_follows(p: &Pipeline, plan: &tray_transport::PathTransportPlan) -> (f64, f64, f64) {
    let robot = p.robot();
    let samples = &plan.plan.trajectory.samples;
    let points = &plan.joint_trajectory.points;
    assert_eq!(samples.len(), points.len());
    let (mut worst_p, mut worst_r, mut worst_v) = (0.0f64, 0.0f64, 0.0f64);
    for (s, q) in samples.iter().zip(points) {
        assert!((s.t - q.time_from_start).abs() < 1e-12);
        let planned = robot.path_tray_pose(&plan.start_pose, s);
        let fk: Isometry3<f64> = robot.tray_pose(&q.positions);
        worst_p = worst_p.max((fk.translation.vector - planned.translation.vector).norm());
        worst_r = worst_r.max(fk.rotation.angle_to(&planned.rotation));
        // d/dt FK along dq: (FK(q + h dq) - FK(q - h dq)) / 2h.
        let h = 1e-6;
        let shifted = |sign: f64| std::array::from_fn(|j| q.positions[j] + sign * h * q.velocities[j]);
        let (plus, minus) = (robot.tray_pose(&shifted(1.0)), robot.tray_pose(&shifted(-1.0)));
        let v = (plus.translation.vector - minus.translation.vector) / (2.0 * h);
        let omega = (plus.rotation * minus.rotation.inverse()).scaled_axis() / (2.0 * h);
        let (planned_omega, _) = angular_motion(&s.tilt, &s.tilt_rate, &s.tilt_acceleration);
        worst_v = worst_v.max((v - s.velocity).norm()).max((omega - planned_omega).norm());
    }
    assert!(worst_p < 1e-6, "FK position off by {worst_p} m");
    assert!(worst_r < 1e-6, "FK orientation off by {worst_r} rad");
    assert!(worst_v < 1e-6, "joint velocities give a twist off by {worst_v} (m/s, rad/s)");
    (worst_p, worst_r, worst_v)
}

#[test]
fn ik_follows_an_l_path_through_corners_and_stopping() {
    let p = pipeline();
    for blend in [0.1, 0.0] {
        let req = TransportRequest::path(relative(&p, &L_OFFSETS), blend).with_object_id("obj2");
        let plan = match p.plan_request_with_progress(&req, None, &mut |_, _| true).unwrap() {
            Planned::Path(plan) => plan,
            Planned::Line(_) => panic!("a path request planned as a line"),
        };
        let (dp, dr, dv) = assert_ik_follows(&p, &plan);
        eprintln!(
            "L, blend {blend}: {} ({}), {:.3} s, fit {:?}, FK off by {dp:.1e} m, {dr:.1e} rad, twist {dv:.1e}",
            plan.mode(),
            plan.planner,
            plan.duration(),
            plan.fit.as_ref().map(|f| f.scale),
        );
        assert_eq!(plan.plan.blended, blend > 0.0);
        // It ends at the last waypoint, at rest and level, and passes the corner.
        let last = plan.joint_trajectory.points.last().unwrap();
        let end = p.robot().tray_pose(&last.positions);
        assert!((end.translation.vector - *plan.problem.path.waypoints.last().unwrap()).norm() < 1e-6);
        assert!(end.rotation.angle_to(&plan.start_pose.rotation) < 1e-6, "level at the end");
        assert!(last.velocities.iter().all(|v| v.abs() < 1e-9));
        // The joint trajectory keeps every joint limit the line plans keep.
        let usage = p.robot().limit_usage(&plan.joint_trajectory);
        assert!(usage.iter().all(|u| u.ratio <= 1.0), "{usage:?}");
    }
}

#[test]
fn a_straight_path_gives_the_line_plans_joint_trajectory() {
    // A line plan's tray motion written as a path (R at c0 + p d, tilt vector theta (z x d_h))
    // converts to the same joints as the line: the path's IK is the line's with the tilt vector.
    let p = pipeline();
    let d = Vector3::new(1.0, 0.5, 0.0).normalize();
    let line = p.plan(&TransportRequest::new(0.2).with_object_id("obj2").with_direction(nalgebra::Unit::new_normalize(d))).unwrap();
    let tray = &line.plan.trajectory;
    let c0 = p.robot().tray_pose(&line.start).translation.vector;
    let axis = tray.tilt_axis().into_inner().xy();
    let path = PathTrajectory {
        sample_time: tray.sample_time,
        samples: tray
            .samples
            .iter()
            .map(|s| PathSample {
                t: s.t,
                position: c0 + d * s.p,
                velocity: d * s.v,
                acceleration: d * s.a,
                tilt: axis * s.theta,
                tilt_rate: axis * s.omega,
                tilt_acceleration: axis * s.alpha,
            })
            .collect(),
    };
    let a = p.robot().joint_trajectory_unchecked(&line.start, tray).unwrap();
    let b = p.robot().path_joint_trajectory_unchecked(&line.start, &path).unwrap();
    assert_eq!(a.points.len(), b.points.len());
    let (mut dq, mut dv, mut da) = (0.0f64, 0.0f64, 0.0f64);
    for (x, y) in a.points.iter().zip(&b.points) {
        for j in 0..7 {
            dq = dq.max((x.positions[j] - y.positions[j]).abs());
            dv = dv.max((x.velocities[j] - y.velocities[j]).abs());
            da = da.max((x.accelerations[j] - y.accelerations[j]).abs());
        }
    }
    assert!(dq < 1e-9 && dv < 1e-9 && da < 1e-7, "line and straight path differ: {dq} rad, {dv} rad/s, {da} rad/s^2");
}

#[test]
fn joint_checks_fire_on_paths_the_arm_cannot_follow() {
    let p = pipeline();
    // Out of reach: 1.5 m ahead of the start.
    let e = p.plan_path(&TransportRequest::path(relative(&p, &[[0.2, 0.0, 0.0], [1.5, 0.0, 0.0]]), 0.0)).unwrap_err();
    assert!(matches!(e, Error::Kinematics(_)), "{e}");
    eprintln!("out of reach: {e}");
    // Too fast for the joints with the default tray limits: fitted by the uniform scale of the
    // tray limits (the result keeps every joint limit, and a larger scale than the fitted one
    // was tried and broke one); with the fit off, refused naming the joint and the limit.
    let req = TransportRequest::path(relative(&p, &L_OFFSETS), 0.0).with_object_id("obj2");
    let plan = p.plan_path(&req).unwrap();
    let fit = plan.fit.clone().expect("the L at the default limits breaks a joint limit: fitted");
    eprintln!("fitted: {}", plan.summary());
    assert!(fit.scale < 1.0 && fit.scale > 0.05, "{fit:?}");
    assert!(fit.unscaled.contains("fr3_joint") && fit.unscaled.contains("limit"), "{}", fit.unscaled);
    let d = MotionLimits::default();
    assert!((plan.problem.limits.velocity_max - d.velocity_max * fit.scale).abs() < 1e-12);
    assert!((plan.problem.limits.jerk_max - d.jerk_max * fit.scale.powi(3)).abs() < 1e-9);
    let usage = p.robot().limit_usage(&plan.joint_trajectory);
    assert!(usage.iter().all(|u| u.ratio <= 1.0), "{usage:?}");
    let mut config = Config::default();
    config.kinematics.fit_joint_limits = false;
    let e = Pipeline::new(config).unwrap().plan_path(&req).unwrap_err();
    let msg = e.to_string();
    eprintln!("not fitted: {msg}");
    assert!(matches!(e, Error::Infeasible(_)), "{msg}");
    assert!(msg.contains("fr3_joint") && msg.contains("limit") && msg.contains("fit_joint_limits is off"), "{msg}");
}

/// Random path requests from the default start (2-4 segments of 0.04-0.16 m in any heading,
/// up to +-3 cm of rise or fall each, blend radius 0 or 0.02-0.15 m, the three objects): each
/// plans, verified, the arm following it within every joint limit and FR3 condition, or is
/// refused for its geometry (out of reach, a singularity, a joint position limit): never for
/// a check that a slower plan would pass, never a verification failure of the returned plan.
#[test]
fn random_paths_plan_or_are_refused_for_their_geometry() {
    let p = pipeline();
    let start = start_of(&p);
    let mut rng = support::rng::Lcg(7);
    let (mut ok, mut blended, mut fitted) = (0, 0, 0);
    let mut refused = std::collections::BTreeMap::<&str, usize>::new();
    for i in 0..RANDOM_PATHS {
        let (mut at, mut heading) = (start, rng.range(-std::f64::consts::PI, std::f64::consts::PI));
        let segments = 2 + (rng.next() * 3.0) as usize;
        let waypoints: Vec<Vector3<f64>> = (0..segments)
            .map(|_| {
                heading += rng.range(-2.6, 2.6);
                at += Vector3::new(heading.cos(), heading.sin(), 0.0) * rng.range(0.04, 0.16) + Vector3::z() * rng.range(-0.03, 0.03);
                at
            })
            .collect();
        let blend = if i % 4 == 0 { 0.0 } else { rng.range(0.02, 0.15) };
        let req = TransportRequest::path(waypoints, blend).with_object_id(["obj1", "obj2", "obj3"][i % 3]);
        match p.plan_path(&req) {
            Ok(plan) => {
                ok += 1;
                blended += usize::from(plan.plan.blended);
                fitted += usize::from(plan.fit.is_some());
                let report = tray_transport::verify_path(&plan.plan.trajectory, &plan.problem);
                assert!(report.passed(), "path {i}: {:?}", report.violations);
                assert_ik_follows(&p, &plan);
                let end = p.robot().tray_pose(&plan.joint_trajectory.points.last().unwrap().positions).translation.vector;
                assert!((end - req.waypoints.last().unwrap()).norm() < 1e-6, "path {i} ends at {end:?}");
            }
            Err(Error::Kinematics(e)) => {
                let why = support::geometric_refusal(&e).unwrap_or_else(|| panic!("path {i} refused for a reason a slower plan would fix: {e} ({req:?})"));
                *refused.entry(why).or_default() += 1;
            }
            Err(other) => panic!("path {i}: {other} ({req:?})"),
        }
    }
    println!("{ok} planned ({blended} through corners, {fitted} fitted to the joint limits), refused: {refused:?}");
    assert!(ok >= RANDOM_PATHS / 3 && blended >= 5, "the draw must plan paths: {ok} planned, {blended} through corners");
}

/// Requests in [`random_paths_plan_or_are_refused_for_their_geometry`].
const RANDOM_PATHS: usize = 40;

