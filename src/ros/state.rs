//! `/tray_state` and `/object_state`: the tray and the object on it, either while a plan is
//! previewed (played back in real time from the planned tray samples) or, otherwise, from the
//! forward kinematics of the latest `/joint_states`.
//!
//! The physics is the library's ([`crate::physics::contact_state`]) in the vertical transport
//! plane: for a preview the plane of the planned direction; for measured states the plane of
//! the tray's horizontal acceleration (or of its tilt when it does not accelerate). The tray
//! normal is the z axis of the tray pose.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector2, Vector3};

use super::convert::{pose_to_msg, vec_to_msg};
use super::messages as m;
use crate::kinematics::{Robot, JOINTS};
use super::filter::PoseFilter;
use crate::physics::{contact_state, ContactState, ObjectModel, TrayMotion};
use crate::pipeline::TransportPlan;

/// The tray's motion at one instant, in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraySnapshot {
    /// Pose of R (tray top-surface centre); its z axis is the tray normal.
    pub pose: Isometry3<f64>,
    /// Linear velocity of R, m/s.
    pub linear_velocity: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Linear acceleration of R, m/s^2.
    pub linear_acceleration: Vector3<f64>,
    /// Angular acceleration, rad/s^2.
    pub angular_acceleration: Vector3<f64>,
    /// Progress along the planned direction, m (preview), else 0.
    pub progress: f64,
    /// Unit direction of travel, when known (preview).
    pub direction: Option<Unit<Vector3<f64>>>,
}

impl TraySnapshot {
    /// At rest at `pose`.
    pub fn at_rest(pose: Isometry3<f64>) -> TraySnapshot {
        TraySnapshot {
            pose,
            linear_velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            linear_acceleration: Vector3::zeros(),
            angular_acceleration: Vector3::zeros(),
            progress: 0.0,
            direction: None,
        }
    }
}

/// The planned motion at sample `index` of a plan, starting from the tray pose `start`.
pub fn preview_snapshot(plan: &TransportPlan, start: &Isometry3<f64>, index: usize) -> TraySnapshot {
    let traj = &plan.plan.trajectory;
    let s = traj.samples[index.min(traj.samples.len() - 1)];
    let d = traj.direction;
    let axis = traj.tilt_axis();
    let rotation = UnitQuaternion::from_axis_angle(&axis, s.theta) * start.rotation;
    let position = start.translation.vector + d.into_inner() * s.p;
    TraySnapshot {
        pose: Isometry3::from_parts(Translation3::from(position), rotation),
        linear_velocity: d.into_inner() * s.v,
        angular_velocity: axis.into_inner() * s.omega,
        linear_acceleration: d.into_inner() * s.a,
        angular_acceleration: axis.into_inner() * s.alpha,
        progress: s.p,
        direction: Some(d),
    }
}

/// The messages for a snapshot of the tray carrying `object`.
pub fn state_messages(
    snap: &TraySnapshot,
    object_id: &str,
    object: &ObjectModel,
    header: &m::Header,
    source: &str,
) -> (m::TrayState, m::ObjectState) {
    let normal = snap.pose.rotation * Vector3::z();
    let contact = contact_of(snap, object);
    let tray = m::TrayState {
        header: header.clone(),
        pose: pose_to_msg(&snap.pose),
        twist: m::Twist { linear: vec_to_msg(&snap.linear_velocity), angular: vec_to_msg(&snap.angular_velocity) },
        accel: m::Accel {
            linear: vec_to_msg(&snap.linear_acceleration),
            angular: vec_to_msg(&snap.angular_acceleration),
        },
        tilt: normal.z.clamp(-1.0, 1.0).acos(),
        progress: snap.progress,
        source: source.to_string(),
    };
    let com = snap.pose.translation.vector + normal * object.half_height();
    let object_state = m::ObjectState {
        header: header.clone(),
        object_id: object_id.to_string(),
        pose: pose_to_msg(&Isometry3::from_parts(Translation3::from(com), snap.pose.rotation)),
        pressure_center_offset: contact.pressure_center_offset,
        pressure_center_limit: object.pressure_center_offset,
        tipping_margin: contact.tipping_margin(object),
        friction_use: contact.friction_use(object),
        normal_force: contact.normal_force * object.mass,
        stable: contact.is_stable(object, crate::verify::POSITION_TOLERANCE),
    };
    (tray, object_state)
}

/// The object's contact state for a snapshot: the tray acceleration and tilt projected into
/// the transport plane (vertical plane through the direction of travel when known, else the
/// horizontal acceleration, else the tilt direction).
pub fn contact_of(snap: &TraySnapshot, object: &ObjectModel) -> ContactState {
    let z = Vector3::z();
    let normal = snap.pose.rotation * z;
    let horizontal = |v: Vector3<f64>| {
        let h = Vector3::new(v.x, v.y, 0.0);
        (h.norm() > 1e-9).then(|| h.normalize())
    };
    let x = snap
        .direction
        .and_then(|d| horizontal(d.into_inner()))
        .or_else(|| horizontal(snap.linear_acceleration).filter(|_| snap.linear_acceleration.norm() > 1e-6))
        .or_else(|| horizontal(normal))
        .unwrap_or_else(Vector3::x);
    let axis = z.cross(&x);
    let a = snap.linear_acceleration;
    let motion = TrayMotion {
        acceleration: Vector2::new(a.dot(&x), a.z),
        tilt: normal.dot(&x).atan2(normal.z),
        tilt_rate: snap.angular_velocity.dot(&axis),
        tilt_acceleration: snap.angular_acceleration.dot(&axis),
    };
    contact_state(object, &motion)
}

/// The stability margin of a contact state, as the planner's `min_margin`:
/// `min((r0 - |s|) / r0, 1 - friction use)`; 1 at rest on a level tray, 0 at the edge of the
/// stable set, negative beyond it; -1 when the object lifts off (`F_n <= 0`).
pub fn stability_margin(contact: &ContactState, object: &ObjectModel) -> f64 {
    if contact.normal_force.is_nan() || contact.normal_force <= 0.0 {
        return -1.0;
    }
    (contact.tipping_margin(object) / object.pressure_center_offset).min(1.0 - contact.friction_use(object))
}

/// Linear and angular velocity of the tray for joint positions `q` moving at `qdot`
/// (central difference of the FK along `qdot`).
pub fn tray_velocity(robot: &Robot, q: &[f64; JOINTS], qdot: &[f64; JOINTS]) -> (Vector3<f64>, Vector3<f64>) {
    let h = 1e-4;
    let plus: [f64; JOINTS] = std::array::from_fn(|i| q[i] + h * qdot[i]);
    let minus: [f64; JOINTS] = std::array::from_fn(|i| q[i] - h * qdot[i]);
    let (p, mn) = (robot.tray_pose(&plus), robot.tray_pose(&minus));
    twist_between(&mn, &p, 2.0 * h)
}

/// The constant twist that takes `a` to `b` in `dt` seconds.
pub fn twist_between(a: &Isometry3<f64>, b: &Isometry3<f64>, dt: f64) -> (Vector3<f64>, Vector3<f64>) {
    let linear = (b.translation.vector - a.translation.vector) / dt;
    let angular = (b.rotation * a.rotation.inverse()).scaled_axis() / dt;
    (linear, angular)
}

/// A measured configuration and the tray motion derived from it.
#[derive(Debug, Clone, Copy)]
struct Measured {
    q: [f64; JOINTS],
    at: Instant,
    snapshot: TraySnapshot,
}

/// The state topics' shared state: the latest measurement, the object on the tray and the
/// preview that owns the topics (if any).
pub struct StateHub {
    robot: Robot,
    frame_id: String,
    latest: Mutex<Option<Measured>>,
    object: Mutex<(String, ObjectModel)>,
    preview_owner: AtomicU64,
    next_preview: AtomicU64,
    filter: Mutex<PoseFilter>,
    direction: Mutex<Option<Unit<Vector3<f64>>>>,
    created: Instant,
}

impl StateHub {
    /// A hub for this robot; `object` is what is on the tray until a plan says otherwise;
    /// `filter_window` samples of `/joint_states` estimate the tray's velocity and acceleration.
    pub fn new(robot: Robot, frame_id: String, object: (String, ObjectModel), filter_window: usize) -> StateHub {
        StateHub {
            robot,
            frame_id,
            latest: Mutex::new(None),
            object: Mutex::new(object),
            preview_owner: AtomicU64::new(0),
            next_preview: AtomicU64::new(1),
            filter: Mutex::new(PoseFilter::new(filter_window, 0.1)),
            direction: Mutex::new(None),
            created: Instant::now(),
        }
    }

    /// The latest measured joint positions and their age, s.
    pub fn current_joints_with_age(&self) -> Option<([f64; JOINTS], f64)> {
        self.latest.lock().unwrap().map(|m| (m.q, m.at.elapsed().as_secs_f64()))
    }

    /// The direction of travel used to project measured accelerations (set while executing).
    pub fn set_direction(&self, direction: Option<Unit<Vector3<f64>>>) {
        *self.direction.lock().unwrap() = direction;
    }

    /// The stability margin of `object` (see [`stability_margin`]) from the latest filtered
    /// measurement, with the measurement's age in s.
    pub fn measured_margin(&self, object: &ObjectModel) -> Option<(f64, f64)> {
        let latest = *self.latest.lock().unwrap();
        let m = latest?;
        let contact = contact_of(&m.snapshot, object);
        Some((stability_margin(&contact, object), m.at.elapsed().as_secs_f64()))
    }

    /// The latest measured joint positions, if any.
    pub fn current_joints(&self) -> Option<[f64; JOINTS]> {
        self.latest.lock().unwrap().map(|m| m.q)
    }

    /// Sets the object on the tray (the object of the latest successful plan).
    pub fn set_object(&self, id: &str, object: ObjectModel) {
        *self.object.lock().unwrap() = (id.to_string(), object);
    }

    /// Takes a `/joint_states` message: positions in robot order (velocities, when given, are
    /// not needed: the tray's velocity and acceleration come from the Savitzky-Golay filter
    /// over the FK poses, see [`super::filter`]). `stamp` is the header stamp in seconds
    /// (0 = none: the arrival time is used).
    pub fn on_joint_state(&self, q: [f64; JOINTS], _qdot: Option<[f64; JOINTS]>, stamp: f64) {
        let now = Instant::now();
        let pose = self.robot.tray_pose(&q);
        let t = if stamp > 0.0 { stamp } else { now.duration_since(self.created).as_secs_f64() };
        let estimate = {
            let mut filter = self.filter.lock().unwrap();
            filter.push(t, pose);
            filter.estimate()
        };
        let direction = *self.direction.lock().unwrap();
        let snapshot = match estimate {
            Some(e) => TraySnapshot {
                pose: e.pose,
                linear_velocity: e.linear_velocity,
                angular_velocity: e.angular_velocity,
                linear_acceleration: e.linear_acceleration,
                angular_acceleration: e.angular_acceleration,
                progress: 0.0,
                direction,
            },
            None => TraySnapshot { direction, ..TraySnapshot::at_rest(pose) },
        };
        *self.latest.lock().unwrap() = Some(Measured { q, at: now, snapshot });
    }

    fn header(&self) -> m::Header {
        m::Header { stamp: m::Time::now(), frame_id: self.frame_id.clone() }
    }

    /// The messages from the latest measurement, unless a preview owns the topics or nothing
    /// was measured yet.
    pub fn measured_messages(&self) -> Option<(m::TrayState, m::ObjectState)> {
        if self.preview_owner.load(Ordering::SeqCst) != 0 {
            return None;
        }
        let snap = self.latest.lock().unwrap().as_ref()?.snapshot;
        let (id, object) = self.object.lock().unwrap().clone();
        Some(state_messages(&snap, &id, &object, &self.header(), "joint_states"))
    }

    /// Starts a preview; it owns the state topics until it ends or a newer one starts.
    pub fn begin_preview(&self) -> u64 {
        let id = self.next_preview.fetch_add(1, Ordering::SeqCst);
        self.preview_owner.store(id, Ordering::SeqCst);
        id
    }

    /// True while preview `id` owns the topics.
    pub fn preview_is_current(&self, id: u64) -> bool {
        self.preview_owner.load(Ordering::SeqCst) == id
    }

    /// Ends preview `id` (no-op if a newer one took over).
    pub fn end_preview(&self, id: u64) {
        let _ = self.preview_owner.compare_exchange(id, 0, Ordering::SeqCst, Ordering::SeqCst);
    }

    /// The preview messages of `plan` at sample `index`.
    pub fn preview_messages(&self, plan: &TransportPlan, index: usize) -> (m::TrayState, m::ObjectState) {
        let start = self.robot.tray_pose(&plan.start);
        let snap = preview_snapshot(plan, &start, index);
        state_messages(&snap, &plan.object_id, &plan.problem.object, &self.header(), "preview")
    }
}

/// How a preview ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PreviewEnd {
    /// Played to the end.
    Completed,
    /// Cancelled through the flag.
    Cancelled,
    /// A newer preview took over the topics.
    Superseded,
}

/// Plays `plan` on the state topics in real time at `rate` Hz (plus its final sample).
/// `publish` sends one pair; `on_progress` gets the fraction played.
pub async fn play_preview(
    hub: &StateHub,
    plan: &TransportPlan,
    rate: f64,
    cancel: &AtomicBool,
    publish: &(dyn Fn(m::TrayState, m::ObjectState) + Sync),
    on_progress: &mut (dyn FnMut(f64) + Send),
) -> PreviewEnd {
    let traj = &plan.plan.trajectory;
    if traj.samples.is_empty() {
        return PreviewEnd::Completed;
    }
    let id = hub.begin_preview();
    let duration = traj.duration();
    let ts = traj.sample_time;
    let period = 1.0 / rate;
    let ticks = (duration / period).ceil() as usize;
    let start = Instant::now();
    let mut end = PreviewEnd::Completed;
    for k in 0..=ticks {
        let t = (k as f64 * period).min(duration);
        smol::Timer::at(start + Duration::from_secs_f64(t)).await;
        if cancel.load(Ordering::SeqCst) {
            end = PreviewEnd::Cancelled;
            break;
        }
        if !hub.preview_is_current(id) {
            end = PreviewEnd::Superseded;
            break;
        }
        let index = ((t / ts).round() as usize).min(traj.samples.len() - 1);
        let (tray, object) = hub.preview_messages(plan, index);
        publish(tray, object);
        on_progress(if duration > 0.0 { t / duration } else { 1.0 });
    }
    hub.end_preview(id);
    end
}

/// Shared handle used by the node.
pub type SharedHub = Arc<StateHub>;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::GRAVITY;

    fn obj2() -> ObjectModel {
        ObjectModel { height: 0.18, radius: 0.01, mass: 0.1527, friction: 0.5, pressure_center_offset: 0.006 }
    }

    fn header() -> m::Header {
        m::Header::default()
    }

    #[test]
    fn level_tray_at_rest_is_stable_with_full_margin() {
        let snap = TraySnapshot::at_rest(Isometry3::translation(0.5, 0.0, 0.4));
        let (tray, obj) = state_messages(&snap, "obj2", &obj2(), &header(), "joint_states");
        assert_eq!(tray.tilt, 0.0);
        assert!((obj.pose.position.z - 0.49).abs() < 1e-12, "centre of mass h/2 above R");
        assert!(obj.pressure_center_offset.abs() < 1e-15);
        assert!((obj.tipping_margin - 0.006).abs() < 1e-15);
        assert!((obj.normal_force - 0.1527 * GRAVITY).abs() < 1e-12);
        assert!(obj.stable);
    }

    #[test]
    fn forward_acceleration_moves_pressure_centre_back_in_any_direction() {
        // 1 m/s^2 along +y on a level tray: s = -(h/2) a / g, as in the physics tests.
        let mut snap = TraySnapshot::at_rest(Isometry3::identity());
        snap.linear_acceleration = Vector3::new(0.0, 1.0, 0.0);
        let (_, obj) = state_messages(&snap, "obj2", &obj2(), &header(), "joint_states");
        assert!((obj.pressure_center_offset + 0.09 / GRAVITY).abs() < 1e-12);
        // Too much acceleration tips it.
        snap.linear_acceleration = Vector3::new(0.0, 2.0, 0.0);
        let (_, obj) = state_messages(&snap, "obj2", &obj2(), &header(), "joint_states");
        assert!(!obj.stable && obj.tipping_margin < 0.0);
    }

    #[test]
    fn leaning_into_acceleration_compensates() {
        // Tilt theta about the axis z x d with a = g tan(theta) along d: s = 0 for a
        // quasi-static lean (no angular motion).
        let theta: f64 = 0.1;
        let d = Unit::new_normalize(Vector3::new(1.0, 1.0, 0.0));
        let axis = Unit::new_normalize(Vector3::z().cross(&d));
        let mut snap = TraySnapshot::at_rest(Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&axis, theta),
        ));
        snap.linear_acceleration = d.into_inner() * GRAVITY * theta.tan();
        let (tray, obj) = state_messages(&snap, "obj2", &obj2(), &header(), "preview");
        assert!((tray.tilt - theta).abs() < 1e-12);
        assert!(obj.pressure_center_offset.abs() < 1e-12, "s = {}", obj.pressure_center_offset);
    }

    #[test]
    fn measured_margins_follow_the_planned_ones_at_1khz() {
        // The plan's own joint trajectory as /joint_states at 1 kHz (exact, as mock hardware):
        // the filtered margin at the window centre against the planned margin there.
        use crate::config::Config;
        use crate::pipeline::{Pipeline, TransportRequest};
        let pipeline = Pipeline::new(Config::default()).unwrap();
        let req = TransportRequest { object_id: "obj2".into(), distance: 0.3, planner: "sampling".into(), ..Default::default() };
        let plan = pipeline.plan_transport(&req, None, &mut |_, _| true).unwrap();
        let object = plan.problem.object;
        let hub = StateHub::new(pipeline.robot.clone(), "b".into(), ("obj2".into(), object), 21);
        hub.set_direction(Some(plan.plan.trajectory.direction));
        let start = pipeline.robot.tray_pose(&plan.start);
        let (mut worst_measured, mut worst_planned) = (f64::INFINITY, f64::INFINITY);
        let mut diffs = Vec::new();
        for (i, pt) in plan.joint_trajectory.points.iter().enumerate() {
            hub.on_joint_state(pt.positions, None, 1.0 + pt.time_from_start);
            if i < 20 {
                continue;
            }
            let (measured, _) = hub.measured_margin(&object).unwrap();
            let mut snap = preview_snapshot(&plan, &start, i - 10);
            snap.direction = Some(plan.plan.trajectory.direction);
            let planned = stability_margin(&contact_of(&snap, &object), &object);
            diffs.push((measured - planned).abs());
            worst_measured = worst_measured.min(measured);
            worst_planned = worst_planned.min(planned);
        }
        diffs.sort_by(f64::total_cmp);
        let pct = |p: f64| diffs[((diffs.len() - 1) as f64 * p) as usize];
        eprintln!(
            "1 kHz, N = 21: |measured - planned| margin median {:.4}, 95% {:.4}, max {:.3}; worst measured {worst_measured:.3}, worst planned {worst_planned:.3}",
            pct(0.5),
            pct(0.95),
            pct(1.0)
        );
        // The worst margins agree; pointwise the quadratic fit rounds off the steps of the tilt
        // acceleration (rotation jerk phases of ~2 ms) over the 20 ms window.
        assert!((worst_measured - worst_planned).abs() < 0.05, "{worst_measured} vs {worst_planned}");
        assert!(pct(0.5) < 0.01 && pct(0.95) < 0.05, "median {}, 95% {}", pct(0.5), pct(0.95));
    }

    #[test]
    fn twist_between_recovers_linear_and_angular_velocity() {
        let a = Isometry3::identity();
        let b = Isometry3::from_parts(
            Translation3::new(0.01, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.002),
        );
        let (l, w) = twist_between(&a, &b, 0.01);
        assert!((l - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((w - Vector3::new(0.0, 0.2, 0.0)).norm() < 1e-9);
    }
}
