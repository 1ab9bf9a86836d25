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

use nalgebra::{Isometry3, Translation3, Vector3};

use super::convert::{pose_to_msg, vec_to_msg};
use super::messages as m;
use crate::kinematics::{Robot, JOINTS};
use crate::monitor::{contact_of, spatial_contact_of, MeasuredMargin, PoseFilter, StabilityMonitor, TraySnapshot};
use crate::physics::ObjectModel;
use crate::pipeline::Planned;

/// A gap between two `/joint_states` messages during an execution longer than this is logged
/// (s); franka_ros2 publishes at 1 kHz.
const JOINT_STATE_GAP_LOGGED: f64 = 0.1;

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
    // The 2-D centre of pressure, in the tray's axes (no transport plane).
    let spatial = spatial_contact_of(snap, object).pressure_center;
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
        pressure_center_x: spatial.x,
        pressure_center_y: spatial.y,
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
        pressure_center_x: spatial.x,
        pressure_center_y: spatial.y,
    };
    (tray, object_state)
}

/// Longest pause between `/joint_states` samples that keeps the filter's window (a longer one
/// restarts it), s.
pub const MAX_JOINT_STATE_GAP: f64 = 0.1;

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
    monitor: Mutex<Option<StabilityMonitor>>,
    created: Instant,
}

/// What the stability monitor has seen of a running execution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorReport {
    /// The latest measured margin.
    pub latest: Option<MeasuredMargin>,
    /// The worst margin so far.
    pub worst: Option<MeasuredMargin>,
    /// The first margin below the threshold.
    pub crossed: Option<MeasuredMargin>,
    /// Age of the latest joint state, s (infinite before the first).
    pub joint_state_age: f64,
}

impl StateHub {
    /// A hub for this robot; `object` is what is on the tray until a plan says otherwise;
    /// the `/joint_states` of the last `filter_span` seconds estimate the tray's velocity and
    /// acceleration.
    pub fn new(robot: Robot, frame_id: String, object: (String, ObjectModel), filter_span: f64) -> StateHub {
        StateHub {
            robot,
            frame_id,
            latest: Mutex::new(None),
            object: Mutex::new(object),
            preview_owner: AtomicU64::new(0),
            next_preview: AtomicU64::new(1),
            filter: Mutex::new(PoseFilter::new(filter_span, MAX_JOINT_STATE_GAP)),
            monitor: Mutex::new(None),
            created: Instant::now(),
        }
    }

    /// The latest measured joint positions and their age, s.
    pub fn current_joints_with_age(&self) -> Option<([f64; JOINTS], f64)> {
        self.latest.lock().unwrap().map(|m| (m.q, m.at.elapsed().as_secs_f64()))
    }

    /// Starts watching `monitor`'s object (an execution): every complete estimate from now on
    /// goes through it, and the state topics project on its direction of travel.
    pub fn start_monitor(&self, monitor: StabilityMonitor) {
        *self.monitor.lock().unwrap() = Some(monitor);
    }

    /// Stops the monitor and returns it.
    pub fn stop_monitor(&self) -> Option<StabilityMonitor> {
        self.monitor.lock().unwrap().take()
    }

    /// What the running monitor has seen (None when none runs).
    pub fn monitor_report(&self) -> Option<MonitorReport> {
        let age = self.latest.lock().unwrap().map_or(f64::INFINITY, |m| m.at.elapsed().as_secs_f64());
        let monitor = self.monitor.lock().unwrap();
        let m = monitor.as_ref()?;
        Some(MonitorReport {
            latest: m.latest(),
            worst: m.worst(),
            crossed: m.crossed(),
            joint_state_age: age,
        })
    }

    /// The latest measured joint positions, if any.
    pub fn current_joints(&self) -> Option<[f64; JOINTS]> {
        self.latest.lock().unwrap().map(|m| m.q)
    }

    /// Sets the object on the tray (the object of the latest successful plan).
    pub fn set_object(&self, id: &str, object: ObjectModel) {
        *self.object.lock().unwrap() = (id.to_string(), object);
    }

    /// Takes a `/joint_states` message: positions in robot order and the header stamp in
    /// seconds (0 = none: the arrival time is used). The tray's velocity and acceleration come
    /// from the Savitzky-Golay filter over the FK poses on the stamps' clock
    /// ([`crate::monitor::PoseFilter`]); a running monitor judges every complete estimate.
    pub fn on_joint_state(&self, q: [f64; JOINTS], stamp: f64) {
        let now = Instant::now();
        let pose = self.robot.tray_pose(&q);
        let t = if stamp > 0.0 { stamp } else { now.duration_since(self.created).as_secs_f64() };
        let estimate = {
            let mut filter = self.filter.lock().unwrap();
            filter.push(t, pose);
            filter.estimate()
        };
        let gap = self.latest.lock().unwrap().map(|m| now.duration_since(m.at).as_secs_f64());
        let direction = {
            let mut monitor = self.monitor.lock().unwrap();
            // While executing, a long gap is worth a line in the log: next to the publisher's
            // own record it tells whether a watchdog abort came from the publisher or from
            // this node being too busy to take the messages.
            if let (true, Some(gap)) = (monitor.is_some(), gap.filter(|&g| g > JOINT_STATE_GAP_LOGGED)) {
                log::warn!("/joint_states: {gap:.3} s since the previous message during an execution");
            }
            if let (Some(monitor), Some(e)) = (monitor.as_mut(), estimate.as_ref()) {
                monitor.observe(e);
            }
            monitor.as_ref().and_then(|m| m.direction())
        };
        let snapshot = match estimate {
            Some(e) if e.complete => TraySnapshot::measured(&e, direction),
            _ => TraySnapshot { direction, ..TraySnapshot::at_rest(pose) },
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

    /// The preview messages of `plan` (a line or a path) at sample `index`.
    pub fn preview_messages(&self, plan: &Planned, index: usize) -> (m::TrayState, m::ObjectState) {
        let start = self.robot.tray_pose(&plan.start());
        let snap = match plan {
            Planned::Line(p) => TraySnapshot::planned(&p.plan.trajectory, &start, index),
            Planned::Path(p) => {
                let samples = &p.plan.trajectory.samples;
                let last = index.min(samples.len() - 1);
                let arc = samples[..=last].windows(2).map(|w| (w[1].position - w[0].position).norm()).sum();
                TraySnapshot::planned_path(&p.plan.trajectory, &start, index, arc)
            }
        };
        state_messages(&snap, plan.object_id(), &plan.object(), &self.header(), "preview")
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
    plan: &Planned,
    rate: f64,
    cancel: &AtomicBool,
    publish: &(dyn Fn(m::TrayState, m::ObjectState) + Sync),
    on_progress: &mut (dyn FnMut(f64) + Send),
) -> PreviewEnd {
    let (samples, ts, duration) = match plan {
        Planned::Line(p) => (p.plan.trajectory.samples.len(), p.plan.trajectory.sample_time, p.plan.trajectory.duration()),
        Planned::Path(p) => (p.plan.trajectory.samples.len(), p.plan.trajectory.sample_time, p.plan.trajectory.duration()),
    };
    if samples == 0 {
        return PreviewEnd::Completed;
    }
    let id = hub.begin_preview();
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
        let index = ((t / ts).round() as usize).min(samples - 1);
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
    use nalgebra::{Unit, UnitQuaternion};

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
        // The 2-D centre of pressure (tray axes = base axes on a level tray): the same offset,
        // along y, on both topics.
        assert!((obj.pressure_center_y - obj.pressure_center_offset).abs() < 1e-15 && obj.pressure_center_x.abs() < 1e-15);
        let (tray, _) = state_messages(&snap, "obj2", &obj2(), &header(), "joint_states");
        assert_eq!((tray.pressure_center_x, tray.pressure_center_y), (obj.pressure_center_x, obj.pressure_center_y));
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
        assert!(obj.pressure_center_x.hypot(obj.pressure_center_y) < 1e-12, "2-D centre of pressure off R");
    }

    #[test]
    fn measured_margins_follow_the_planned_ones_at_1khz() {
        // The plan's own joint trajectory as /joint_states at 1 kHz (exact, as mock hardware)
        // through the hub's FK and filter into the monitor: every margin measured at a window
        // centre against the planned margin there.
        use crate::config::Config;
        use crate::pipeline::{Pipeline, TransportRequest};
        let pipeline = Pipeline::new(Config::default()).unwrap();
        let req = TransportRequest::new(0.3).with_object_id("obj2").with_planner(crate::PlannerKind::Sampling);
        let plan = pipeline.plan(&req).unwrap();
        let object = plan.problem.object;
        let traj = &plan.plan.trajectory;
        let hub = StateHub::new(pipeline.robot().clone(), "b".into(), ("obj2".into(), object), 0.020);
        hub.start_monitor(StabilityMonitor::new(object, Some(traj.direction), -0.5));
        let start = pipeline.robot().tray_pose(&plan.start);
        let mut diffs = Vec::new();
        let mut worst_planned = f64::INFINITY;
        for pt in &plan.joint_trajectory.points {
            hub.on_joint_state(pt.positions, 1.0 + pt.time_from_start);
            let Some(measured) = hub.monitor_report().unwrap().latest else { continue };
            let index = ((measured.time - 1.0) / traj.sample_time).round() as usize;
            let planned = contact_of(&TraySnapshot::planned(traj, &start, index), &object).margin(&object);
            diffs.push((measured.margin - planned).abs());
            worst_planned = worst_planned.min(planned);
        }
        let worst_measured = hub.stop_monitor().unwrap().worst().unwrap().margin;
        diffs.sort_by(f64::total_cmp);
        let pct = |p: f64| diffs[((diffs.len() - 1) as f64 * p) as usize];
        eprintln!(
            "1 kHz, 20 ms: |measured - planned| margin median {:.4}, 95% {:.4}, max {:.3}; worst measured {worst_measured:.3}, worst planned {worst_planned:.3}",
            pct(0.5),
            pct(0.95),
            pct(1.0)
        );
        // The worst margins agree; pointwise the quadratic fit rounds off the steps of the tilt
        // acceleration (rotation jerk phases of ~2 ms) over the 20 ms window.
        assert!((worst_measured - worst_planned).abs() < 0.05, "{worst_measured} vs {worst_planned}");
        assert!(pct(0.5) < 0.01 && pct(0.95) < 0.05, "median {}, 95% {}", pct(0.5), pct(0.95));
    }
}
