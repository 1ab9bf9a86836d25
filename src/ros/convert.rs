//! Messages <-> pipeline types. No DDS here, so all of it is unit tested.

use std::str::FromStr;

use nalgebra::{Isometry3, Unit, Vector3 as V3};

use super::messages as m;
use crate::dynamics::ControllerKind;
use crate::kinematics::{JointTrajectory, JOINTS};
use crate::physics::ObjectModel;
use crate::path::PathTrajectory;
use crate::pipeline::{PathTransportPlan, Planned, TransportPlan, TransportRequest};
use crate::problem::{MotionLimits, PlannerKind};
use crate::trajectory::{TraySample, TrayTrajectory};
use crate::{Error, FieldError};

/// The request message as a [`TransportRequest`]: the message's conventions translated, once
/// ("" = configured object or planner, a zero `direction` = +x, no `start_joint_positions` =
/// the current joints, `sample_time` 0 = configured, `use_object` / `use_limits` flags).
/// Only what the typed request cannot hold is refused here (a planner name, a joint count, a
/// direction that is not a finite non-zero vector); every range is checked once, by the
/// pipeline (also `waypoints` and `blend_radius`: empty waypoints = a line).
pub fn to_transport_request(req: &m::PlanTransportRequest) -> Result<TransportRequest, Error> {
    let d = &req.direction;
    let direction = if [d.x, d.y, d.z] == [0.0; 3] {
        None
    } else {
        let v = V3::new(d.x, d.y, d.z);
        let unit = v.iter().all(|x| x.is_finite()).then(|| Unit::try_new(v, 1e-12)).flatten();
        Some(unit.ok_or_else(|| {
            FieldError::new("direction", format!("must be a finite non-zero vector (or zero for +x), got [{}, {}, {}]", d.x, d.y, d.z))
        })?)
    };
    let planner = if req.planner.is_empty() { None } else { Some(PlannerKind::from_str(&req.planner)?) };
    let q = &req.start_joint_positions;
    let start_joint_positions = match q.len() {
        0 => None,
        JOINTS => Some(std::array::from_fn(|i| q[i])),
        n => {
            return Err(Error::input(
                "start_joint_positions",
                format!("needs {JOINTS} values (or none for the current/configured start), got {n}"),
            ))
        }
    };
    Ok(TransportRequest {
        distance: req.distance,
        direction,
        object_id: (!req.object_id.is_empty()).then(|| req.object_id.clone()),
        object: req.use_object.then(|| object_from_msg(&req.object)),
        planner,
        start_joint_positions,
        limits: req.use_limits.then(|| limits_from_msg(&req.limits)),
        sample_time: (req.sample_time != 0.0).then_some(req.sample_time),
        forbid_backward_motion: req.forbid_backward_motion,
        waypoints: req.waypoints.iter().map(|p| V3::new(p.x, p.y, p.z)).collect(),
        blend_radius: req.blend_radius,
    })
}

/// Object message -> model.
pub fn object_from_msg(o: &m::ObjectModel) -> ObjectModel {
    ObjectModel {
        height: o.height,
        radius: o.radius,
        mass: o.mass,
        friction: o.friction,
        pressure_center_offset: o.pressure_center_offset,
    }
}

/// Limits message -> limits.
pub fn limits_from_msg(l: &m::MotionLimits) -> MotionLimits {
    MotionLimits {
        jerk_max: l.jerk_max,
        acceleration_max: l.acceleration_max,
        velocity_max: l.velocity_max,
        rotation_jerk_max: l.rotation_jerk_max,
        rotation_acceleration_max: l.rotation_acceleration_max,
        rotation_velocity_max: l.rotation_velocity_max,
        tilt_max: l.tilt_max,
    }
}

/// Joint trajectory -> `trajectory_msgs/JointTrajectory`. `header.stamp` stays zero
/// ("start when received", as controllers read it); `frame_id` is the base frame.
pub fn trajectory_to_msg(t: &JointTrajectory, frame_id: &str) -> m::JointTrajectory {
    m::JointTrajectory {
        header: m::Header { stamp: m::Time::default(), frame_id: frame_id.to_string() },
        joint_names: t.joint_names.clone(),
        points: t
            .points
            .iter()
            .map(|p| m::JointTrajectoryPoint {
                positions: p.positions.to_vec(),
                velocities: p.velocities.to_vec(),
                accelerations: p.accelerations.to_vec(),
                effort: Vec::new(),
                time_from_start: m::Duration::from_secs_f64(p.time_from_start),
            })
            .collect(),
    }
}

/// Tray sample of a line starting with R at `start` -> message (the 3-D fields from the
/// line's direction and tilt axis).
pub fn tray_sample_to_msg(s: &TraySample, trajectory: &TrayTrajectory, start: &V3<f64>) -> m::TraySample {
    let d = trajectory.direction.into_inner();
    let axis = trajectory.tilt_axis().into_inner();
    m::TraySample {
        time_from_start: s.t,
        position: s.p,
        velocity: s.v,
        acceleration: s.a,
        jerk: s.jerk,
        tilt: s.theta,
        tilt_rate: s.omega,
        tilt_acceleration: s.alpha,
        rotation_jerk: s.rotation_jerk,
        center_position: point_to_msg(&(start + d * s.p)),
        center_velocity: vec_to_msg(&(d * s.v)),
        center_acceleration: vec_to_msg(&(d * s.a)),
        tilt_vector: vec_to_msg(&(axis * s.theta)),
        tilt_vector_rate: vec_to_msg(&(axis * s.omega)),
        tilt_vector_acceleration: vec_to_msg(&(axis * s.alpha)),
    }
}

/// A path's samples -> messages: the 3-D fields as planned; the scalar fields as
/// `msg/TraySample.msg` defines them for a path (arc length, speed, its rate and the step's
/// change of that; norms of the tilt vector and of its derivatives, the last over the step).
pub fn path_samples_to_msg(path: &PathTrajectory) -> Vec<m::TraySample> {
    let ts = path.sample_time;
    let samples = &path.samples;
    let tangential = |k: usize| {
        let s = &samples[k];
        let speed = s.velocity.norm();
        if speed > 1e-12 {
            s.acceleration.dot(&s.velocity) / speed
        } else {
            0.0
        }
    };
    let mut arc = 0.0;
    (0..samples.len())
        .map(|k| {
            let s = &samples[k];
            if k > 0 {
                arc += (s.position - samples[k - 1].position).norm();
            }
            let (jerk, rotation_jerk) = match samples.get(k + 1) {
                Some(next) => ((tangential(k + 1) - tangential(k)) / ts, (next.tilt_acceleration - s.tilt_acceleration).norm() / ts),
                None => (0.0, 0.0),
            };
            let tilt3 = |v: &nalgebra::Vector2<f64>| m::Vector3 { x: v.x, y: v.y, z: 0.0 };
            m::TraySample {
                time_from_start: s.t,
                position: arc,
                velocity: s.velocity.norm(),
                acceleration: tangential(k),
                jerk,
                tilt: s.tilt.norm(),
                tilt_rate: s.tilt_rate.norm(),
                tilt_acceleration: s.tilt_acceleration.norm(),
                rotation_jerk,
                center_position: point_to_msg(&s.position),
                center_velocity: vec_to_msg(&s.velocity),
                center_acceleration: vec_to_msg(&s.acceleration),
                tilt_vector: tilt3(&s.tilt),
                tilt_vector_rate: tilt3(&s.tilt_rate),
                tilt_vector_acceleration: tilt3(&s.tilt_acceleration),
            }
        })
        .collect()
}

/// A successful line or path plan -> response; `start_position` is R at the start (FK of
/// the plan's start configuration), for the 3-D fields of a line's tray samples.
pub fn planned_to_response(
    planned: &Planned,
    start_position: &V3<f64>,
    planning_time: f64,
    include_tray_samples: bool,
    frame_id: &str,
) -> m::PlanTransportResponse {
    match planned {
        Planned::Line(plan) => plan_to_response(plan, start_position, planning_time, include_tray_samples, frame_id),
        Planned::Path(plan) => path_plan_to_response(plan, planning_time, include_tray_samples, frame_id),
    }
}

/// A successful path plan -> response (`trajectory_case` empty).
pub fn path_plan_to_response(plan: &PathTransportPlan, planning_time: f64, include_tray_samples: bool, frame_id: &str) -> m::PlanTransportResponse {
    let p = &plan.plan;
    let duration = plan.joint_trajectory.points.last().map_or(p.duration(), |pt| pt.time_from_start);
    m::PlanTransportResponse {
        success: true,
        message: plan.summary(),
        trajectory: trajectory_to_msg(&plan.joint_trajectory, frame_id),
        duration,
        planning_time,
        planner: plan.planner.name().to_string(),
        trajectory_case: String::new(),
        min_margin: p.report.min_margin,
        min_tipping_margin: p.report.min_tipping_margin,
        max_tilt: p.trajectory.max_tilt(),
        tray_samples: if include_tray_samples { path_samples_to_msg(&p.trajectory) } else { Vec::new() },
    }
}

/// A successful plan -> response. `planning_time` is the node's wall time for the request.
pub fn plan_to_response(
    plan: &TransportPlan,
    start_position: &V3<f64>,
    planning_time: f64,
    include_tray_samples: bool,
    frame_id: &str,
) -> m::PlanTransportResponse {
    let p = &plan.plan;
    let duration = plan.joint_trajectory.points.last().map_or(p.duration(), |pt| pt.time_from_start);
    let mut message = format!(
        "{} planner: {:.3} m of {} in {:.4} s, min margin {:.3}",
        p.planner,
        plan.problem.task.distance,
        plan.object_id,
        duration,
        p.report.min_margin
    );
    if let Some(mpc) = &p.mpc {
        // The MPC's transport time is its arrival; the plan then lands exactly on the goal.
        message.push_str(&format!(
            ", arrival (transport time) {:.4} s, per-step QP solve p50 {:.2} ms p99 {:.2} ms",
            mpc.arrival_time,
            mpc.solve_time_p50 * 1e3,
            mpc.solve_time_p99 * 1e3
        ));
    }
    if let Some(fit) = plan.fit_summary() {
        message.push_str(&format!("; {fit}"));
    }
    m::PlanTransportResponse {
        success: true,
        message,
        trajectory: trajectory_to_msg(&plan.joint_trajectory, frame_id),
        duration,
        planning_time,
        planner: p.planner.name().to_string(),
        trajectory_case: p.case.map(|c| c.to_string()).unwrap_or_default(),
        min_margin: p.report.min_margin,
        min_tipping_margin: p.report.min_tipping_margin,
        max_tilt: p.trajectory.max_tilt(),
        tray_samples: if include_tray_samples {
            p.trajectory.samples.iter().map(|s| tray_sample_to_msg(s, &p.trajectory, start_position)).collect()
        } else {
            Vec::new()
        },
    }
}

/// The goal's `controller` ("" = `configured`); a bad name is an invalid `controller` field.
pub fn controller_from_goal(name: &str, configured: ControllerKind) -> Result<ControllerKind, Error> {
    if name.is_empty() {
        return Ok(configured);
    }
    name.parse().map_err(|e: String| Error::input("controller", e))
}

/// A failure -> response: `success = false`, the message names the field or the cause.
pub fn error_to_response(error: &Error, planner: &str, planning_time: f64) -> m::PlanTransportResponse {
    m::PlanTransportResponse {
        success: false,
        message: error.to_string(),
        planning_time,
        planner: planner.to_string(),
        ..Default::default()
    }
}

/// The joint positions of a `JointState` in the robot's joint order: by name when names are
/// given (extra joints are ignored), else positionally. `None` if a joint is missing.
pub fn joints_from_state<const N: usize>(msg: &m::JointState, joint_names: &[String]) -> Option<[f64; N]> {
    let mut q = [0.0; N];
    if joint_names.len() != N {
        return None;
    }
    if msg.name.is_empty() {
        if msg.position.len() != N {
            return None;
        }
        q.copy_from_slice(&msg.position);
    } else {
        for (i, name) in joint_names.iter().enumerate() {
            let k = msg.name.iter().position(|n| n == name)?;
            q[i] = *msg.position.get(k)?;
        }
    }
    q.iter().all(|x| x.is_finite()).then_some(q)
}

/// Isometry -> `geometry_msgs/Pose`.
pub fn pose_to_msg(p: &Isometry3<f64>) -> m::Pose {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    m::Pose {
        position: m::Point { x: t.x, y: t.y, z: t.z },
        orientation: m::Quaternion { x: q.i, y: q.j, z: q.k, w: q.w },
    }
}

/// nalgebra vector -> `geometry_msgs/Point`.
pub fn point_to_msg(v: &V3<f64>) -> m::Point {
    m::Point { x: v.x, y: v.y, z: v.z }
}

/// nalgebra vector -> `geometry_msgs/Vector3`.
pub fn vec_to_msg(v: &V3<f64>) -> m::Vector3 {
    m::Vector3 { x: v.x, y: v.y, z: v.z }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> m::PlanTransportRequest {
        m::PlanTransportRequest { distance: 0.4, ..Default::default() }
    }

    fn field_of(e: Error) -> String {
        e.field().unwrap_or_else(|| panic!("not an invalid request: {e}")).to_string()
    }

    #[test]
    fn conventions_map_to_none() {
        let r = to_transport_request(&good()).unwrap();
        assert_eq!((r.direction, r.object_id.clone(), r.planner, r.sample_time), (None, None, None, None));
        assert!(r.object.is_none() && r.limits.is_none() && r.start_joint_positions.is_none());
        let mut m = good();
        m.direction = m::Vector3 { x: 0.0, y: 2.0, z: 0.0 };
        m.planner = "dp".into();
        m.object_id = "obj1".into();
        m.sample_time = 0.002;
        m.start_joint_positions = vec![0.5; 7];
        let r = to_transport_request(&m).unwrap();
        assert_eq!(r.direction.unwrap().into_inner(), V3::y());
        assert_eq!((r.planner, r.object_id.as_deref(), r.sample_time), (Some(PlannerKind::Dp), Some("obj1"), Some(0.002)));
        assert_eq!(r.start_joint_positions, Some([0.5; 7]));
        for kind in PlannerKind::ALL {
            let req = m::PlanTransportRequest { planner: kind.name().into(), ..good() };
            assert_eq!(to_transport_request(&req).unwrap().planner, Some(kind));
        }
    }

    #[test]
    fn what_the_typed_request_cannot_hold_is_refused_here() {
        let mut r = good();
        r.planner = "rrt".into();
        let e = to_transport_request(&r).unwrap_err();
        assert!(e.to_string().contains("sampling, scurve, dp, mpc or optimal"), "{e}");
        assert_eq!(field_of(e), "planner");
        r = good();
        r.start_joint_positions = vec![0.0; 6];
        assert_eq!(field_of(to_transport_request(&r).unwrap_err()), "start_joint_positions");
        r = good();
        r.direction.y = f64::NAN;
        assert_eq!(field_of(to_transport_request(&r).unwrap_err()), "direction");
        r.direction = m::Vector3 { x: 1e-300, y: 0.0, z: 0.0 };
        assert_eq!(field_of(to_transport_request(&r).unwrap_err()), "direction");
        // The goal's controller: "" = configured, a name, or an invalid `controller`.
        assert_eq!(controller_from_goal("", ControllerKind::Position).unwrap(), ControllerKind::Position);
        assert_eq!(controller_from_goal("effort_pd", ControllerKind::Position).unwrap(), ControllerKind::EffortPd);
        let e = controller_from_goal("velocity", ControllerKind::EffortPd).unwrap_err();
        assert!(e.to_string().starts_with("invalid controller: unknown controller `velocity`"), "{e}");
        assert_eq!(field_of(e), "controller");
    }

    #[test]
    fn every_range_is_checked_by_the_pipeline_and_names_the_message_field() {
        let pipeline = crate::Pipeline::new(crate::Config::default()).unwrap();
        let check = |r: &m::PlanTransportRequest| {
            to_transport_request(r).and_then(|t| pipeline.resolve(&t).map(|_| ())).map_err(field_of)
        };
        assert_eq!(check(&good()), Ok(()));
        let mut r = good();
        r.distance = f64::NAN;
        assert_eq!(check(&r).unwrap_err(), "distance");
        r.distance = -1.0;
        assert_eq!(check(&r).unwrap_err(), "distance");
        r = good();
        r.start_joint_positions = vec![0.0, 0.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0];
        assert_eq!(check(&r).unwrap_err(), "start_joint_positions");
        r = good();
        r.sample_time = -0.001;
        assert_eq!(check(&r).unwrap_err(), "sample_time");
        r = good();
        r.object_id = "obj9".into();
        assert_eq!(check(&r).unwrap_err(), "object_id");
        r.use_object = true;
        r.object = m::ObjectModel { height: 0.2, radius: 0.01, mass: 0.1, friction: 0.5, pressure_center_offset: 0.02 };
        assert_eq!(check(&r).unwrap_err(), "object.pressure_center_offset");
        r = good();
        r.use_limits = true;
        assert_eq!(check(&r).unwrap_err(), "limits.jerk_max", "all-zero limits");
        r = good();
        r.sample_time = 0.5;
        assert_eq!(check(&r).unwrap_err(), "sample_time");
        r = good();
        r.distance = 1e6;
        assert_eq!(check(&r).unwrap_err(), "distance");
    }

    #[test]
    fn waypoints_map_to_the_request_and_are_checked_by_the_pipeline() {
        let pipeline = crate::Pipeline::new(crate::Config::default()).unwrap();
        let start = pipeline.robot().tray_pose(&pipeline.robot().start_configuration()).translation.vector;
        let point = |dx: f64, dy: f64| m::Point { x: start.x + dx, y: start.y + dy, z: start.z };
        let mut r = m::PlanTransportRequest { waypoints: vec![point(0.2, 0.0), point(0.2, 0.1)], blend_radius: 0.05, ..Default::default() };
        let t = to_transport_request(&r).unwrap();
        assert_eq!(t.waypoints, vec![start + V3::new(0.2, 0.0, 0.0), start + V3::new(0.2, 0.1, 0.0)]);
        assert_eq!((t.blend_radius, t.distance, t.direction), (0.05, 0.0, None));
        assert!(pipeline.resolve(&t).unwrap().path.is_some());
        let check = |r: &m::PlanTransportRequest| to_transport_request(r).and_then(|t| pipeline.resolve(&t).map(|_| ())).map_err(field_of);
        r.waypoints[1].z = f64::NAN;
        assert_eq!(check(&r).unwrap_err(), "waypoints[1]");
        r.waypoints[1].z = start.z;
        r.distance = 0.4;
        assert_eq!(check(&r).unwrap_err(), "distance");
        r.distance = 0.0;
        r.blend_radius = -1.0;
        assert_eq!(check(&r).unwrap_err(), "blend_radius");
        // The goal carries them to the same request.
        let g = m::PlanTransportGoal { waypoints: r.waypoints.clone(), blend_radius: 0.05, ..Default::default() };
        let req = g.to_request();
        assert_eq!((req.waypoints, req.blend_radius), (r.waypoints.clone(), 0.05));
    }

    #[test]
    fn path_samples_carry_the_3d_motion_and_norms() {
        use crate::path::PathSample;
        use nalgebra::Vector2;
        let s = |t: f64, x: f64, v: f64| PathSample {
            t,
            position: V3::new(x, 0.5 * x, 0.0),
            velocity: V3::new(v, 0.5 * v, 0.0),
            acceleration: V3::new(1.0, 0.5, 0.0),
            tilt: Vector2::new(0.03, 0.04),
            tilt_rate: Vector2::new(0.0, 2.0),
            tilt_acceleration: Vector2::new(3.0, 4.0),
        };
        let path = PathTrajectory { sample_time: 0.5, samples: vec![s(0.0, 0.0, 0.0), s(0.5, 0.1, 1.0), s(1.0, 0.3, 2.0)] };
        let out = path_samples_to_msg(&path);
        let k = 1.25f64.sqrt();
        assert!((out[2].position - 0.3 * k).abs() < 1e-12, "arc length {}", out[2].position);
        assert!((out[1].velocity - k).abs() < 1e-12);
        assert!((out[1].acceleration - k).abs() < 1e-12, "tangential acceleration");
        assert_eq!(out[0].acceleration, 0.0);
        assert!((out[1].tilt - 0.05).abs() < 1e-12 && (out[1].tilt_acceleration - 5.0).abs() < 1e-12);
        assert_eq!((out[2].tilt_vector.x, out[2].tilt_vector.y, out[2].tilt_vector.z), (0.03, 0.04, 0.0));
        assert_eq!((out[2].center_position.x, out[2].center_position.y), (0.3, 0.15));
        assert_eq!(out[2].jerk, 0.0);
    }

    #[test]
    fn overrides_are_taken_only_when_flagged() {
        let mut r = good();
        r.object.height = 0.3;
        r.limits.velocity_max = 0.1;
        let t = to_transport_request(&r).unwrap();
        assert!(t.object.is_none() && t.limits.is_none());
        r.use_object = true;
        r.use_limits = true;
        let t = to_transport_request(&r).unwrap();
        assert_eq!(t.object.unwrap().height, 0.3);
        assert_eq!(t.limits.unwrap().velocity_max, 0.1);
    }

    #[test]
    fn joint_states_are_reordered_by_name() {
        let names: Vec<String> = (1..=7).map(|i| format!("fr3_joint{i}")).collect();
        let mut msg = m::JointState {
            name: names.iter().rev().cloned().chain(["fr3_finger_joint1".to_string()]).collect(),
            position: vec![7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0, 0.04],
            ..Default::default()
        };
        assert_eq!(joints_from_state::<7>(&msg, &names), Some([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]));
        msg.name[0] = "other".into();
        assert_eq!(joints_from_state::<7>(&msg, &names), None);
    }

    #[test]
    fn durations_round_to_nanoseconds() {
        let d = m::Duration::from_secs_f64(1.2345);
        assert_eq!((d.sec, d.nanosec), (1, 234_500_000));
        assert_eq!(m::Duration::from_secs_f64(0.003).nanosec, 3_000_000);
    }
}
