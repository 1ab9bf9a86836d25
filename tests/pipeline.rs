//! The whole request path without ROS: request -> verified plan -> joint trajectory.

use nalgebra::Vector3;
use tray_transport::config::Config;
use tray_transport::kinematics::JOINTS;
use tray_transport::pipeline::{Phase, Pipeline, TransportError, TransportRequest};
use tray_transport::planning::PlanError;

fn pipeline() -> Pipeline {
    Pipeline::new(Config::default()).unwrap()
}

fn request(object: &str, planner: &str) -> TransportRequest {
    TransportRequest { object_id: object.into(), distance: 0.4, planner: planner.into(), ..Default::default() }
}

#[test]
fn paper_task_becomes_a_joint_trajectory_that_replays_the_tray_motion() {
    let p = pipeline();
    for object in ["obj1", "obj2", "obj3"] {
        for planner in ["sampling", "scurve"] {
            let mut phases = Vec::new();
            let plan = p
                .plan_transport(&request(object, planner), None, &mut |phase, _| {
                    phases.push(phase);
                    true
                })
                .unwrap_or_else(|e| panic!("{object} {planner}: {e}"));
            assert!(phases.contains(&Phase::Kinematics));
            eprintln!("{}", plan.summary());
            if let Some(l) = &plan.limit_scale {
                assert!(l.jerk.min(l.acceleration) < 1.0 && l.jerk.min(l.acceleration) >= 0.3, "{l:?}");
                assert!(l.jerk <= 1.0 && l.acceleration <= 1.0, "{l:?}");
                assert!(plan.summary().contains("scaled"));
            }
            let jt = &plan.joint_trajectory;
            assert_eq!(jt.joint_names, (1..=7).map(|i| format!("fr3_joint{i}")).collect::<Vec<_>>());
            assert_eq!(jt.points.len(), plan.plan.trajectory.samples.len());
            let q0 = p.robot.start_configuration();
            assert!(jt.points[0].positions.iter().zip(q0).all(|(a, b)| (a - b).abs() < 1e-9));
            let start = p.robot.tray_pose(&jt.points[0].positions).translation.vector;
            let end = p.robot.tray_pose(&jt.points.last().unwrap().positions).translation.vector;
            assert!((end - start - Vector3::new(0.4, 0.0, 0.0)).norm() < 1e-6, "{object} {planner}: {:?}", end - start);
            let last = jt.points.last().unwrap();
            assert!(last.velocities.iter().chain(last.accelerations.iter()).all(|x| x.abs() < 1e-9));
            for (k, pt) in jt.points.iter().enumerate() {
                assert!((pt.time_from_start - k as f64 * 0.001).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn request_errors_name_the_field() {
    let p = pipeline();
    let field = |r: TransportRequest| match p.plan_transport(&r, None, &mut |_, _| true) {
        Err(TransportError::InvalidRequest { field, .. }) => field,
        Err(TransportError::Plan(PlanError::InvalidInput { field, .. })) => field,
        other => panic!("{other:?}"),
    };
    assert_eq!(field(request("nope", "")), "object_id");
    assert_eq!(field(request("obj2", "fastest")), "planner");
    assert_eq!(field(TransportRequest { distance: f64::NAN, ..request("obj2", "") }), "distance");
    assert_eq!(field(TransportRequest { distance: -0.1, ..request("obj2", "") }), "distance");
    assert_eq!(field(TransportRequest { start_joint_positions: vec![0.0; 6], ..request("obj2", "") }), "start_joint_positions");
    let mut q = p.robot.start_configuration().to_vec();
    q[3] = f64::INFINITY;
    assert_eq!(field(TransportRequest { start_joint_positions: q, ..request("obj2", "") }), "start_joint_positions");
    assert_eq!(field(TransportRequest { sample_time: Some(-1.0), ..request("obj2", "") }), "sample_time");
}

#[test]
fn defaults_and_cancellation() {
    let p = pipeline();
    // Empty object, planner and zero direction: obj2, sampling, +x.
    let plan = p.plan_transport(&TransportRequest { distance: 0.2, ..Default::default() }, None, &mut |_, _| true).unwrap();
    assert_eq!(plan.object_id, "obj2");
    assert_eq!(plan.problem.task.direction, Vector3::x());
    // The latest measured joints are the start when the request has none.
    let mut measured = p.robot.start_configuration();
    measured[0] += 0.1; // a base rotation keeps the tray level
    let plan = p.plan_transport(&request("obj2", ""), Some(&measured), &mut |_, _| true).unwrap();
    assert_eq!(plan.start, measured);
    assert!(plan.joint_trajectory.points[0].positions.iter().zip(measured).all(|(a, b)| (a - b).abs() < 1e-9));
    let _: [f64; JOINTS] = plan.start;
    // Returning false from the progress callback cancels.
    let r = p.plan_transport(&request("obj2", ""), None, &mut |phase, _| phase != Phase::Kinematics);
    assert!(matches!(r, Err(TransportError::Plan(PlanError::Cancelled))));
}

#[test]
fn joint_limit_fitting_slows_the_plan_only_as_much_as_needed() {
    // obj1 with the paper's limits needs slightly more than FR3's 10 rad/s^2 at one joint.
    let mut config = Config::default();
    config.kinematics.fit_joint_limits = false;
    let strict = Pipeline::new(config).unwrap();
    let err = strict.plan_transport(&request("obj1", "sampling"), None, &mut |_, _| true).unwrap_err();
    let TransportError::Kinematics(e) = &err else { panic!("{err}") };
    assert!(e.is_dynamic_joint_limit());
    let text = err.to_string();
    assert!(text.contains("fr3_joint") && text.contains("t = ") && text.contains("limit"), "{text}");
    // With fitting (the default) the same request succeeds with scaled tray limits...
    let fitted = pipeline().plan_transport(&request("obj1", "sampling"), None, &mut |_, _| true).unwrap();
    let fit = fitted.limit_scale.clone().expect("scaled");
    // obj1 breaks joint 4's acceleration limit: only the acceleration limits come down.
    assert_eq!(fit.jerk, 1.0, "{fit:?}");
    let scale = fit.acceleration;
    assert!(scale > 0.8 && scale < 1.0, "scale {scale}");
    // ...is still much faster than the level tray...
    let level = pipeline().plan_transport(&request("obj1", "scurve"), None, &mut |_, _| true).unwrap();
    assert!(fitted.plan.duration() < 0.7 * level.plan.duration());
    // ...and the scaled limits it reports fit as they are.
    let l = fitted.problem.limits;
    assert!((l.rotation_acceleration_max - 9.0 * scale).abs() < 1e-12);
    assert_eq!((l.jerk_max, l.rotation_jerk_max), (6500.0, 4500.0));
    let again = pipeline()
        .plan_transport(&TransportRequest { limits: Some(l), ..request("obj1", "sampling") }, None, &mut |_, _| true)
        .unwrap();
    assert!(again.limit_scale.is_none());
    assert_eq!(again.plan.duration(), fitted.plan.duration());
}

/// The reported factors reproduce the returned plan exactly; the descent written out plainly
/// here (plan each candidate, convert it fully, lower the factor of the first limit kind that
/// broke) ends at the same duration (the node's probes may meet a different violation of a
/// candidate first, so the factors can differ by a step while the plan is as fast); and
/// lowering jerk and acceleration separately is never slower here than one common factor (the
/// earlier method, also written out) and much faster for obj3, whose joint 6 jerk binds
/// first: 1.103 s against 1.190 s.
#[test]
fn joint_limit_fitting_ends_with_the_plain_descent_and_beats_one_common_factor() {
    use tray_transport::kinematics::{KinematicsError, LimitKind};
    use tray_transport::planning::{plan, MotionLimits, Problem};
    let p = pipeline();
    let start = p.robot.start_configuration();
    for object in ["obj1", "obj2", "obj3"] {
        let req = request(object, "sampling");
        let fitted = p.plan_transport(&req, None, &mut |_, _| true).unwrap();
        let fit = fitted.limit_scale.clone().unwrap();
        let (_, problem, kind) = p.problem(&req).unwrap();
        let unscaled = plan(kind, &problem).unwrap();
        let peak_a = unscaled.trajectory.samples.iter().fold(0.0f64, |m, s| m.max(s.a.abs()));
        let l = problem.limits;
        let scaled = |cj: f64, ca: f64| Problem {
            limits: MotionLimits {
                jerk_max: l.jerk_max * cj,
                acceleration_max: l.acceleration_max.min(peak_a * ca),
                rotation_jerk_max: l.rotation_jerk_max * cj,
                rotation_acceleration_max: l.rotation_acceleration_max * ca,
                ..l
            },
            ..problem
        };
        // The plain descent.
        let (mut ij, mut ia) = (0u32, 0u32);
        let mut error = p.robot.joint_trajectory(&start, &unscaled.trajectory).unwrap_err();
        let descent = loop {
            match &error {
                KinematicsError::JointLimit { kind: LimitKind::Jerk, .. } => ij += 1,
                KinematicsError::JointLimit { kind: LimitKind::Acceleration, .. } => ia += 1,
                _ => (ij, ia) = (ij + 1, ia + 1),
            }
            let (cj, ca) = (1.0 - ij as f64 * 0.02, 1.0 - ia as f64 * 0.02);
            assert!(cj >= 0.3 && ca >= 0.3, "{object}: the descent found nothing");
            let candidate = plan(kind, &scaled(cj, ca)).unwrap();
            match p.robot.joint_trajectory(&start, &candidate.trajectory) {
                Ok(_) => break (cj, ca, candidate.duration()),
                Err(e) => error = e,
            }
        };
        assert!((fitted.plan.duration() - descent.2).abs() <= 0.002, "{object}: {} vs {descent:?}", fitted.plan.duration());
        // The reported factors, applied to the request's problem, give the returned plan.
        let again = plan(kind, &scaled(fit.jerk, fit.acceleration)).unwrap();
        assert_eq!(again.trajectory.samples, fitted.plan.trajectory.samples, "{object}");
        assert_eq!(p.robot.joint_trajectory(&start, &again.trajectory).unwrap().points, fitted.joint_trajectory.points);
        for f in [fit.jerk, fit.acceleration] {
            assert!(((1.0 - f) / 0.02 - ((1.0 - f) / 0.02).round()).abs() < 1e-9 && f >= 0.3 && f <= 1.0, "{fit:?}");
        }
        // One common factor, scanned downwards.
        let common = (1..=35)
            .find_map(|i| {
                let c = 1.0 - i as f64 * 0.02;
                let candidate = plan(kind, &scaled(c, c)).ok()?;
                p.robot.joint_trajectory(&start, &candidate.trajectory).ok().map(|_| candidate.duration())
            })
            .unwrap();
        println!("{object}: jerk {:.2} acceleration {:.2} -> {:.3} s; one common factor -> {common:.3} s", fit.jerk, fit.acceleration, descent.2);
        assert!(descent.2 <= common + 1e-12, "{object}: {} vs {common}", descent.2);
        if object == "obj3" {
            assert!(descent.2 < common - 0.05, "obj3: {} vs {common}", descent.2);
        }
    }
}
