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
                assert!(l.scale < 1.0 && l.scale >= 0.3, "{l:?}");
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
    let scale = fitted.limit_scale.clone().expect("scaled").scale;
    assert!(scale > 0.8 && scale < 1.0, "scale {scale}");
    // ...is still much faster than the level tray...
    let level = pipeline().plan_transport(&request("obj1", "scurve"), None, &mut |_, _| true).unwrap();
    assert!(fitted.plan.duration() < 0.7 * level.plan.duration());
    // ...and the scaled limits it reports fit as they are.
    let l = fitted.problem.limits;
    assert!((l.rotation_acceleration_max - 9.0 * scale).abs() < 1e-12);
    let again = pipeline()
        .plan_transport(&TransportRequest { limits: Some(l), ..request("obj1", "sampling") }, None, &mut |_, _| true)
        .unwrap();
    assert!(again.limit_scale.is_none());
    assert_eq!(again.plan.duration(), fitted.plan.duration());
}

/// The fitting's probes only save time: it chooses the same scale and returns the same joint
/// trajectory as the plain downward scan (plan every scale, convert it fully) written out here.
#[test]
fn joint_limit_fitting_matches_the_plain_downward_scan() {
    use tray_transport::planning::{plan, MotionLimits, Problem};
    let p = pipeline();
    let start = p.robot.start_configuration();
    for object in ["obj1", "obj2", "obj3"] {
        let req = request(object, "sampling");
        let fitted = p.plan_transport(&req, None, &mut |_, _| true).unwrap();
        let (_, problem, kind) = p.problem(&req).unwrap();
        let unscaled = plan(kind, &problem).unwrap();
        assert!(p.robot.joint_trajectory(&start, &unscaled.trajectory).is_err(), "{object} fits unscaled");
        let peak_a = unscaled.trajectory.samples.iter().fold(0.0f64, |m, s| m.max(s.a.abs()));
        let l = problem.limits;
        let scan = (1..=35)
            .map(|i| 1.0 - i as f64 * 0.02)
            .find_map(|c| {
                let scaled = Problem {
                    limits: MotionLimits {
                        jerk_max: l.jerk_max * c,
                        acceleration_max: l.acceleration_max.min(peak_a * c),
                        rotation_jerk_max: l.rotation_jerk_max * c,
                        rotation_acceleration_max: l.rotation_acceleration_max * c,
                        ..l
                    },
                    ..problem
                };
                let plan = plan(kind, &scaled).ok()?;
                p.robot.joint_trajectory(&start, &plan.trajectory).ok().map(|jt| (c, jt))
            })
            .expect("the scan finds a scale");
        assert_eq!(fitted.limit_scale.as_ref().unwrap().scale, scan.0, "{object}");
        assert_eq!(fitted.joint_trajectory.points, scan.1.points, "{object}");
    }
}
