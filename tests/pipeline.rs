//! The whole request path without ROS: request -> verified plan -> joint trajectory.

use nalgebra::{Unit, Vector3};
use tray_transport::PlannerKind::{self, Dp, Sampling, Scurve};
use tray_transport::{Config, Error, LimitKind, Phase, Pipeline, TransportRequest, JOINTS};

mod support;
use support::rng::Lcg;

fn pipeline() -> Pipeline {
    Pipeline::new(Config::default()).unwrap()
}

fn request(object: &str, planner: PlannerKind) -> TransportRequest {
    TransportRequest::new(0.4).with_object_id(object).with_planner(planner)
}

#[test]
fn paper_task_becomes_a_joint_trajectory_that_replays_the_tray_motion() {
    let p = pipeline();
    for object in ["obj1", "obj2", "obj3"] {
        for planner in [Sampling, Scurve] {
            let mut phases = Vec::new();
            let plan = p
                .plan_with_progress(&request(object, planner), None, &mut |phase, _| {
                    phases.push(phase);
                    true
                })
                .unwrap_or_else(|e| panic!("{object} {planner}: {e}"));
            assert!(phases.contains(&Phase::Kinematics));
            eprintln!("{}", plan.summary());
            if let Some(l) = &plan.limit_scale {
                let factors = [l.jerk, l.acceleration, l.velocity, l.rotation_jerk, l.rotation_acceleration, l.rotation_velocity];
                assert!(factors.iter().all(|&f| f > 0.3 && f <= 1.0) && factors.iter().any(|&f| f < 1.0), "{l:?}");
                assert!(plan.summary().contains("scaled"));
            }
            let jt = &plan.joint_trajectory;
            assert_eq!(jt.joint_names, (1..=7).map(|i| format!("fr3_joint{i}")).collect::<Vec<_>>());
            assert_eq!(jt.points.len(), plan.plan.trajectory.samples.len());
            let q0 = p.robot().start_configuration();
            assert!(jt.points[0].positions.iter().zip(q0).all(|(a, b)| (a - b).abs() < 1e-9));
            let start = p.robot().tray_pose(&jt.points[0].positions).translation.vector;
            let end = p.robot().tray_pose(&jt.points.last().unwrap().positions).translation.vector;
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
    let field = |r: TransportRequest| match p.plan(&r) {
        Err(Error::InvalidInput(e)) => e.field,
        other => panic!("{other:?}"),
    };
    assert_eq!(field(request("nope", Sampling)), "object_id");
    assert_eq!("fastest".parse::<PlannerKind>().unwrap_err().field, "planner");
    assert_eq!(field(TransportRequest { distance: f64::NAN, ..request("obj2", Sampling) }), "distance");
    assert_eq!(field(TransportRequest { distance: -0.1, ..request("obj2", Sampling) }), "distance");
    let mut q = p.robot().start_configuration();
    q[3] = f64::INFINITY;
    assert_eq!(field(request("obj2", Sampling).with_start(q)), "start_joint_positions");
    assert_eq!(field(request("obj2", Sampling).with_sample_time(-1.0)), "sample_time");
    let vertical = Unit::new_normalize(Vector3::z());
    assert_eq!(field(request("obj2", Sampling).with_direction(vertical)), "direction");
    let mut limits = p.config().limits;
    limits.velocity_max = 0.0;
    assert_eq!(field(request("obj2", Sampling).with_limits(limits)), "limits.velocity_max");
    let mut object = *p.config().object("obj2").unwrap();
    object.radius = -1.0;
    assert_eq!(field(request("obj2", Sampling).with_object(object)), "object.radius");
}

#[test]
fn defaults_and_cancellation() {
    let p = pipeline();
    // Empty object, planner and zero direction: obj2, sampling, +x.
    let plan = p.plan(&TransportRequest::new(0.2)).unwrap();
    assert_eq!(plan.plan.planner, Sampling);
    assert_eq!(plan.object_id, "obj2");
    assert_eq!(plan.problem.task.direction, Vector3::x());
    // The latest measured joints are the start when the request has none.
    let mut measured = p.robot().start_configuration();
    measured[0] += 0.1; // a base rotation keeps the tray level
    let plan = p.plan_with_progress(&request("obj2", Sampling), Some(&measured), &mut |_, _| true).unwrap();
    assert_eq!(plan.start, measured);
    assert!(plan.joint_trajectory.points[0].positions.iter().zip(measured).all(|(a, b)| (a - b).abs() < 1e-9));
    let _: [f64; JOINTS] = plan.start;
    // Returning false from the progress callback cancels.
    let r = p.plan_with_progress(&request("obj2", Sampling), None, &mut |phase, _| phase != Phase::Kinematics);
    assert!(matches!(r, Err(Error::Cancelled)));
}

/// The kinematic limits only (`kinematics.torque_limits: ignore`).
fn kinematic_only() -> Pipeline {
    let mut config = Config::default();
    config.kinematics.torque_limits = tray_transport::dynamics::TorqueLimitPolicy::Ignore;
    Pipeline::new(config).unwrap()
}

#[test]
fn joint_limit_fitting_slows_the_plan_only_as_much_as_needed() {
    // obj1 with the paper's limits needs slightly more than FR3's 10 rad/s^2 at one joint.
    // (The kinematic limits alone here; with the torque-rate limits the jerk factors come
    // down too: torque_rate_limits_are_fitted_through_the_jerk_factors.)
    let mut config = Config::default();
    config.kinematics.fit_joint_limits = false;
    let strict = Pipeline::new(config).unwrap();
    let err = strict.plan(&request("obj1", Sampling)).unwrap_err();
    let Error::Kinematics(e) = &err else { panic!("{err}") };
    assert!(e.is_dynamic_joint_limit());
    let text = err.to_string();
    assert!(text.contains("fr3_joint") && text.contains("t = ") && text.contains("limit"), "{text}");
    // With fitting (the default) the same request succeeds with scaled tray limits...
    let fitted = kinematic_only().plan(&request("obj1", Sampling)).unwrap();
    let fit = fitted.limit_scale.clone().expect("scaled");
    // obj1 breaks joint 4's acceleration limit: only the acceleration limits come down.
    assert_eq!((fit.jerk, fit.rotation_jerk, fit.velocity, fit.rotation_velocity), (1.0, 1.0, 1.0, 1.0), "{fit:?}");
    assert!(fit.acceleration > 0.8 && fit.acceleration < 1.0, "{fit:?}");
    assert!(fit.rotation_acceleration > 0.8 && fit.rotation_acceleration < 1.0, "{fit:?}");
    // ...is still much faster than the level tray...
    let level = pipeline().plan(&request("obj1", Scurve)).unwrap();
    assert!(fitted.plan.duration() < 0.7 * level.plan.duration());
    // ...and the scaled limits it reports fit as they are: the factors times the unscaled
    // plan's peaks.
    let l = fitted.problem.limits;
    assert!((l.acceleration_max - fit.acceleration * fit.peaks.acceleration).abs() < 1e-12);
    assert!((l.rotation_acceleration_max - fit.rotation_acceleration * fit.peaks.rotation_acceleration).abs() < 1e-12);
    assert_eq!((l.jerk_max, l.rotation_jerk_max, l.velocity_max), (6500.0, 4500.0, 0.6));
    let again = kinematic_only()
        .plan(&TransportRequest { limits: Some(l), ..request("obj1", Sampling) })
        .unwrap();
    assert!(again.limit_scale.is_none());
    assert_eq!(again.plan.duration(), fitted.plan.duration());
}

/// The FR3's torque-rate limit (1000 N m/s): the kinematically fitted obj1 plan breaks it
/// (by about 1.5x on joint 4, docs/execute.md); enforced (the default), the fit lowers the
/// jerk factors for it (a torque rate is mostly inertia times jerk) and the plan keeps every
/// condition at a few milliseconds' cost. The response names the limit that bound the fit.
#[test]
fn torque_rate_limits_are_fitted_through_the_jerk_factors() {
    use tray_transport::KinematicsError;
    let kinematic = kinematic_only().plan(&request("obj1", Sampling)).unwrap();
    let p = pipeline();
    let conditions = p.joint_conditions(&kinematic.problem.object).unwrap();
    let e = conditions.check(&kinematic.joint_trajectory).unwrap_err();
    assert!(matches!(e, KinematicsError::JointLimit { kind: LimitKind::TorqueRate, .. }), "{e}");
    let fitted = p.plan(&request("obj1", Sampling)).unwrap();
    conditions.check(&fitted.joint_trajectory).unwrap();
    let fit = fitted.limit_scale.clone().unwrap();
    assert!(fit.jerk < 1.0 && fit.rotation_jerk < 1.0, "{fit:?}");
    assert!(fitted.plan.duration() <= kinematic.plan.duration() * 1.01, "{} vs {}", fitted.plan.duration(), kinematic.plan.duration());
    let closest = fit.closest.unwrap();
    assert!(closest.ratio > 0.9 && closest.ratio <= 1.0, "{closest:?}");
    let summary = fitted.fit_summary().unwrap();
    assert!(summary.contains(&format!("bound by joint {}", closest.joint_number)) && summary.contains(closest.kind.name()), "{summary}");
    // Enforced with fitting off: the level tray of obj2 is refused for its torque rate.
    let mut config = Config::default();
    config.kinematics.fit_joint_limits = false;
    let strict = Pipeline::new(config).unwrap();
    let err = strict.plan(&request("obj2", Scurve)).unwrap_err();
    assert!(err.to_string().contains("torque rate limit") && err.to_string().contains("N m/s"), "{err}");
}

/// The reported factors reproduce the returned plan exactly, and the fit is no slower than
/// the plain descent of the previous method (written out here: one jerk and one acceleration
/// factor on the nominal limits, lowered in 2 % steps by the kind of the first broken limit)
/// by more than 0.5 %, wherever that one finds a fit; where it gives up (a level S-curve's
/// jerk on the 1 ms grid does not come down with `j_max`) the fit still succeeds.
#[test]
fn joint_limit_fitting_reproduces_its_plan_and_matches_or_beats_the_plain_descent() {
    use tray_transport::{plan, KinematicsError, MotionLimits, Problem};
    let p = pipeline();
    let start = p.robot().start_configuration();
    let cases = [("obj1", Sampling, 0.4), ("obj2", Sampling, 0.4), ("obj3", Sampling, 0.4), ("obj3", Scurve, 0.3138), ("obj3", Sampling, 0.4374)];
    for (object, planner, distance) in cases {
        let req = TransportRequest { distance, ..request(object, planner) };
        let fitted = p.plan(&req).unwrap_or_else(|e| panic!("{object} {planner} {distance}: {e}"));
        let fit = fitted.limit_scale.clone().unwrap();
        let resolved = p.resolve(&req).unwrap();
        let (problem, kind) = (resolved.problem, resolved.planner);
        // Every limit the pipeline checks, the FR3's torque conditions included.
        let conditions = p.joint_conditions(&problem.object).unwrap();
        let checked = |t: &tray_transport::TrayTrajectory| {
            p.robot().joint_trajectory(&start, t).and_then(|jt| conditions.check(&jt).map(|_| jt).map_err(Error::Kinematics))
        };
        // The reported factors, applied to the request's problem, give the returned plan.
        let again = plan(kind, &fit.apply(&problem)).unwrap();
        assert_eq!(again.trajectory.samples, fitted.plan.trajectory.samples, "{object}");
        assert_eq!(checked(&again.trajectory).unwrap().points, fitted.joint_trajectory.points);
        // The plain descent.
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
        let (mut ij, mut ia) = (0u32, 0u32);
        let mut error = checked(&unscaled.trajectory).unwrap_err();
        let descent = loop {
            // A torque counts as an acceleration, a torque rate as a jerk (LimitKind::time_order).
            match &error {
                Error::Kinematics(KinematicsError::JointLimit { kind, .. }) if kind.time_order() == LimitKind::Jerk => ij += 1,
                Error::Kinematics(KinematicsError::JointLimit { kind, .. }) if kind.time_order() == LimitKind::Acceleration => ia += 1,
                _ => (ij, ia) = (ij + 1, ia + 1),
            }
            let (cj, ca) = (1.0 - ij as f64 * 0.02, 1.0 - ia as f64 * 0.02);
            if cj < 0.3 || ca < 0.3 {
                break None;
            }
            let candidate = plan(kind, &scaled(cj, ca)).unwrap();
            match checked(&candidate.trajectory) {
                Ok(_) => break Some(candidate.duration()),
                Err(e) => error = e,
            }
        };
        println!("{object} {planner} {distance} m: fit {:.3} s after {} candidates, plain descent {descent:?}", fitted.plan.duration(), fit.candidates);
        match descent {
            Some(d) => assert!(fitted.plan.duration() <= d * 1.005, "{object} {planner}: {} vs {d}", fitted.plan.duration()),
            None => assert!(object == "obj3", "{object} {planner}: the plain descent found nothing"),
        }
    }
}

/// No valid request is refused because the fit gave up: random objects (the configured
/// ones and random slender cylinders), distances 0.02-0.6 m, directions in the horizontal
/// plane, every planner, from the default start. Each request either succeeds or is refused
/// for a reason no timing can fix (a pose the arm cannot reach, a singularity or a joint
/// position limit on the way), never for a velocity, acceleration or jerk limit, nor for one
/// of the FR3's position-based velocity, torque and torque-rate limits (enforced by default).
#[test]
fn every_request_fits_the_joint_limits_or_is_refused_for_its_path() {
    use tray_transport::physics::ObjectModel;
    let mut config = Config::default();
    // A coarse DP grid keeps the dp requests quick in a debug build; the fit is the same.
    config.dp.velocity_bins = 400;
    config.dp.tilt_bins = 75;
    config.dp.tilt_rate_bins = 30;
    config.dp.backward_bins = 40;
    let p = Pipeline::new(config.clone()).unwrap();
    let mut rng = Lcg(12);
    let (mut ok, mut refused, mut scaled) = (0, std::collections::BTreeMap::<&str, usize>::new(), 0);
    for i in 0..240 {
        let object = match i % 4 {
            0 => None,
            _ => {
                let r = rng.range(0.006, 0.02);
                Some(ObjectModel {
                    height: rng.range(0.08, 0.3),
                    radius: r,
                    mass: rng.range(0.05, 0.5),
                    friction: rng.range(0.3, 1.0),
                    pressure_center_offset: rng.range(0.3, 0.9) * r,
                })
            }
        };
        let angle = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
        let planner = [Sampling, Scurve, Sampling, Scurve, Sampling, Dp][i % 6];
        let direction = Unit::new_normalize(Vector3::new(angle.cos(), angle.sin(), 0.0));
        let req = TransportRequest {
            object,
            ..TransportRequest::new(rng.range(0.02, 0.6))
                .with_object_id(["obj1", "obj2", "obj3"][i % 3])
                .with_direction(direction)
                .with_planner(planner)
        };
        match p.plan(&req) {
            Ok(plan) => {
                ok += 1;
                scaled += usize::from(plan.limit_scale.is_some());
                let end = p.robot().tray_pose(&plan.joint_trajectory.points.last().unwrap().positions).translation.vector;
                let start = p.robot().tray_pose(&plan.start).translation.vector;
                assert!((end - start - direction.into_inner() * req.distance).norm() < 1e-6, "{req:?}");
            }
            Err(Error::Kinematics(e)) => {
                let why = support::geometric_refusal(&e).unwrap_or_else(|| panic!("refused for a reason a slower plan would fix: {e} ({req:?})"));
                *refused.entry(why).or_default() += 1;
            }
            Err(other) => panic!("{other} ({req:?})"),
        }
    }
    println!("{ok} planned ({scaled} fitted to the joint limits), refused: {refused:?}");
    assert!(ok > 60 && scaled > 20, "the draw must exercise the fit: {ok} planned, {scaled} fitted");
}

/// What goes to the controller: the plan itself for `position` and for `effort_pd` with
/// shaping off; for `effort_pd` (the default) the shaped reference, checked and at rest at its
/// end; a reference that would break a limit is refused with the joint limit error.
#[test]
fn controller_reference_follows_the_controller_and_its_settings() {
    use tray_transport::dynamics::ControllerKind;
    use tray_transport::KinematicsError;
    let p = pipeline();
    let plan = p.plan(&request("obj2", Sampling)).unwrap();
    let position = p.controller_reference(&plan, ControllerKind::Position).unwrap();
    assert_eq!(position.trajectory, plan.joint_trajectory);
    assert!(position.shaped.is_none() && position.summary().contains("sent to position"));
    let shaped = p.controller_reference(&plan, ControllerKind::EffortPd).unwrap();
    let s = shaped.shaped.as_ref().unwrap();
    assert_eq!(s.plan_points, plan.joint_trajectory.points.len());
    assert!(shaped.trajectory.points.len() > s.plan_points && s.tail() > 0.1);
    assert!(s.max_offset.0 > 1e-3 && s.max_offset.0 < 0.05, "{:?}", s.max_offset);
    assert!(s.max_torque_rate.0 < 1000.0, "{:?}", s.max_torque_rate);
    let last = shaped.trajectory.points.last().unwrap();
    assert_eq!((last.velocities, last.accelerations), ([0.0; JOINTS], [0.0; JOINTS]));
    let text = shaped.summary();
    assert!(text.contains("shaped through the PD law") && text.contains("settling"), "{text}");
    // Shaping off: the plan as it is, also for effort_pd.
    let mut config = Config::default();
    config.execution.controller.shaping = false;
    let off = Pipeline::new(config).unwrap().controller_reference(&plan, ControllerKind::EffortPd).unwrap();
    assert_eq!(off.trajectory, plan.joint_trajectory);
    assert!(off.summary().contains("unshaped"), "{}", off.summary());
    // Armature fed forward (a joint whose rotor inertia the PD must drive): the command's
    // torque rate then includes armature x jerk and breaks the FR3's 1000 N m/s here.
    let mut config = Config::default();
    config.execution.controller.feed_forward.armature = true;
    let err = Pipeline::new(config).unwrap().controller_reference(&plan, ControllerKind::EffortPd).unwrap_err();
    assert!(matches!(&err, Error::Kinematics(KinematicsError::JointLimit { kind: LimitKind::TorqueRate, .. })), "{err}");
    // ...unless the torque limits are ignored.
    let mut config = Config::default();
    config.execution.controller.feed_forward.armature = true;
    config.kinematics.torque_limits = tray_transport::dynamics::TorqueLimitPolicy::Ignore;
    assert!(Pipeline::new(config).unwrap().controller_reference(&plan, ControllerKind::EffortPd).is_ok());
    // Soft gains make the offset large: the reference leaves the joint limits and is refused.
    let mut config = Config::default();
    config.execution.controller.p = [5.0; JOINTS];
    config.execution.controller.d = [0.5; JOINTS];
    let err = Pipeline::new(config).unwrap().controller_reference(&plan, ControllerKind::EffortPd).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("violates its") && text.contains("fr3_joint"), "{text}");
}

/// Issue 16, item 2: on the FR3 from the default start the fit starts from the tray limits
/// the joint limits imply (predicted from the unscaled plan's joint trajectory: every broken
/// kind of joint limit split into its causes), so it needs a few candidates instead of 7-8,
/// and the plans are no slower than the stepwise fit they replace (its durations on main at
/// c16dc53, `Pipeline::plan`, README "Results"). Their distance from the tray-only optimum
/// (the direct-collocation reference of issue 16: 1.2342 / 1.1450 / 1.0883 s) is bounded by
/// what was measured (`cargo run --release --example fr3_binding`, docs/optimal.md), and the
/// response names the joint limit that binds.
#[test]
fn fr3_plans_start_from_the_limits_the_joints_imply() {
    use tray_transport::PlannerKind::Optimal;
    let p = pipeline();
    let start = p.robot().start_configuration();
    // (object, planner, duration of the stepwise fit at c16dc53 [s], tray-only optimum [s],
    // bound on the excess over it, the binding joint and limit)
    let cases = [
        ("obj1", Optimal, 1.278, 1.2342, 0.025, 4, LimitKind::Acceleration),
        ("obj2", Optimal, 1.162, 1.1450, 0.012, 4, LimitKind::TorqueRate),
        ("obj3", Optimal, 1.099, 1.0883, 0.010, 6, LimitKind::Acceleration),
        ("obj1", Sampling, 1.309, 1.2342, 0.060, 4, LimitKind::Acceleration),
        ("obj2", Sampling, 1.171, 1.1450, 0.025, 4, LimitKind::Acceleration),
        ("obj3", Sampling, 1.107, 1.0883, 0.015, 6, LimitKind::Acceleration),
    ];
    for (object, planner, stepwise, optimum, excess, joint, kind) in cases {
        let fitted = p.plan(&request(object, planner)).unwrap_or_else(|e| panic!("{object} {planner}: {e}"));
        let d = fitted.plan.duration();
        let fit = fitted.limit_scale.clone().expect("the tray-only plan breaks a joint limit");
        println!("{object} {planner}: {d:.3} s ({:+.2} % vs the optimum), {} candidates; {}", 100.0 * (d / optimum - 1.0), fit.candidates, fitted.summary());
        // Verified, and every joint limit and FR3 condition kept, checked here again.
        assert!(fitted.plan.report.passed(), "{object} {planner}");
        let jt = p.robot().joint_trajectory(&start, &fitted.plan.trajectory).unwrap();
        p.joint_conditions(&fitted.problem.object).unwrap().check(&jt).unwrap();
        assert_eq!(jt.points, fitted.joint_trajectory.points);
        assert!(d <= stepwise + 1e-9, "{object} {planner}: {d} s, the stepwise fit took {stepwise} s");
        assert!(d / optimum - 1.0 <= excess, "{object} {planner}: {d} s vs {optimum} s");
        assert!(fit.candidates <= 4, "{object} {planner}: {} candidates", fit.candidates);
        assert!(fit.unscaled_duration > 0.0 && fit.unscaled_duration < d, "{fit:?}");
        let bound = fitted.binding_joint_limit().unwrap();
        assert_eq!((bound.joint_number, bound.kind), (joint, kind), "{object} {planner}: {bound:?}");
        assert!(bound.ratio > 0.98 && bound.ratio <= 1.0, "{bound:?}");
        let summary = fitted.summary();
        assert!(summary.contains(&format!("bound by joint {joint} (fr3_joint{joint}) {}", kind.name())), "{summary}");
        assert!(summary.contains("longer than on the tray's limits alone"), "{summary}");
    }
}

#[test]
fn a_start_beyond_a_joint_position_limit_is_refused_as_that() {
    // The start configuration with joint 4 past its upper limit: the refusal names joint 4's
    // position limit, as the checked conversion always did, not the tray pose it happens to give
    // (the conversion whole then checked must keep the checked conversion's order).
    let p = pipeline();
    let mut q = p.robot().start_configuration();
    q[3] = p.robot().limits().position_max[3] + 0.3;
    for planner in [Sampling, Scurve] {
        let err = p.plan(&request("obj2", planner).with_start(q)).unwrap_err();
        match &err {
            Error::Kinematics(tray_transport::KinematicsError::JointLimit { number, kind, value, .. }) => {
                assert_eq!((*number, *kind), (4, LimitKind::Position), "{err}");
                assert!((value - q[3]).abs() < 1e-12, "{err}");
            }
            other => panic!("{planner}: expected joint 4's position limit, got {other}"),
        }
        assert!(err.to_string().contains("fr3_joint4"), "{err}");
    }
}
