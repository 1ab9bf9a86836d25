//! Watching the object live: the tray's measured motion (from poses, e.g. the forward
//! kinematics of `/joint_states`), the object's contact state on it and a stability monitor
//! that follows every estimate. No ROS here; the node feeds it.
//!
//! - [`PoseFilter`]: Savitzky-Golay velocity and acceleration from time-stamped poses;
//! - [`TraySnapshot`]: the tray's motion at one instant (measured or planned), and
//!   [`contact_of`]: the object's contact state for it, by the same vector model the planners
//!   and the verifier use ([`crate::physics::contact_state`], margin
//!   [`crate::physics::ContactState::margin`]);
//! - [`StabilityMonitor`]: the margin of every complete estimate, the worst one, and the
//!   first one below an abort threshold, so the verdict does not depend on when anybody asks.

mod filter;

pub use filter::{Estimate, PoseFilter, COMPLETE_FRACTION, MIN_SAMPLES};

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector2, Vector3};

use crate::path::PathTrajectory;
use crate::physics::spatial::{angular_motion, contact_state_3d, tilt_rotation, SpatialContact};
use crate::physics::{contact_state, ContactState, ObjectModel, TrayMotion};
use crate::trajectory::TrayTrajectory;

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
    /// Progress along the planned direction, m (planned motion), else 0.
    pub progress: f64,
    /// Unit direction of travel, when known.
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

    /// A filter estimate moving along `direction` (if known). An incomplete estimate is the
    /// latest pose at rest.
    pub fn measured(estimate: &Estimate, direction: Option<Unit<Vector3<f64>>>) -> TraySnapshot {
        TraySnapshot {
            pose: estimate.pose,
            linear_velocity: estimate.linear_velocity,
            angular_velocity: estimate.angular_velocity,
            linear_acceleration: estimate.linear_acceleration,
            angular_acceleration: estimate.angular_acceleration,
            progress: 0.0,
            direction,
        }
    }

    /// The planned motion at sample `index` of `trajectory`, starting from the tray pose
    /// `start`.
    pub fn planned(trajectory: &TrayTrajectory, start: &Isometry3<f64>, index: usize) -> TraySnapshot {
        let s = trajectory.samples[index.min(trajectory.samples.len() - 1)];
        let d = trajectory.direction;
        let axis = trajectory.tilt_axis();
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
}

impl TraySnapshot {
    /// The planned motion at sample `index` of a path that starts at the (level) tray pose
    /// `start`: R at the sample's position, orientation `exp([phi]x) start.rotation`, angular
    /// velocity and acceleration from the tilt vector's derivatives
    /// ([`crate::physics::spatial::angular_motion`]); `progress` is the arc length travelled
    /// (m), the direction of travel the horizontal velocity where the tray moves.
    pub fn planned_path(trajectory: &PathTrajectory, start: &Isometry3<f64>, index: usize, progress: f64) -> TraySnapshot {
        let s = trajectory.samples[index.min(trajectory.samples.len() - 1)];
        let (omega, alpha) = angular_motion(&s.tilt, &s.tilt_rate, &s.tilt_acceleration);
        let horizontal = Vector3::new(s.velocity.x, s.velocity.y, 0.0);
        TraySnapshot {
            pose: Isometry3::from_parts(Translation3::from(s.position), tilt_rotation(&s.tilt) * start.rotation),
            linear_velocity: s.velocity,
            angular_velocity: omega,
            linear_acceleration: s.acceleration,
            angular_acceleration: alpha,
            progress,
            direction: (horizontal.norm() > 1e-9).then(|| Unit::new_normalize(horizontal)),
        }
    }
}

/// The object's contact state for a snapshot in 3-D: the 2-D centre of pressure in the tray's
/// axes, friction and torsion ([`crate::physics::spatial::contact_state_3d`], the model of the
/// path verifier), with no projection into a plane. On a straight line its
/// [`SpatialContact::along`] the direction of travel is [`contact_of`]'s.
pub fn spatial_contact_of(snap: &TraySnapshot, object: &ObjectModel) -> SpatialContact {
    let normal = snap.pose.rotation * Vector3::z();
    contact_state_3d(object, &normal, &snap.linear_acceleration, &snap.angular_velocity, &snap.angular_acceleration)
}

/// The object's contact state for a snapshot: the tray acceleration and tilt projected into
/// the transport plane (the vertical plane through the direction of travel when known, else
/// through the horizontal acceleration, else through the tilt direction).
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

/// The margin at which the model predicts the object to tip: the centre of pressure at the
/// object's edge `r` (margins are relative to the planning offset r0 <= r).
pub fn tipping_edge_margin(object: &ObjectModel) -> f64 {
    (object.pressure_center_offset - object.radius) / object.pressure_center_offset
}

/// The margin below which an execution is stopped: `abort_margin`, but never past 90 % of the
/// way to the tipping edge, so the motion is stopped *before* the model predicts the object to
/// tip (for an object with r0 = 0.75 r that is -0.3, not -0.5).
pub fn abort_threshold(abort_margin: f64, object: &ObjectModel) -> f64 {
    abort_margin.max(0.9 * tipping_edge_margin(object))
}

/// One margin the monitor measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredMargin {
    /// Time of the estimate (the filter window's centre), s, on the stamps' clock.
    pub time: f64,
    /// The stability margin ([`ContactState::margin`]).
    pub margin: f64,
}

/// Follows the stability margin of one object through every complete filter estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityMonitor {
    object: ObjectModel,
    direction: Option<Unit<Vector3<f64>>>,
    threshold: f64,
    latest: Option<MeasuredMargin>,
    worst: Option<MeasuredMargin>,
    crossed: Option<MeasuredMargin>,
    spatial: bool,
}

impl StabilityMonitor {
    /// A monitor of `object` carried along `direction` that flags the first margin below
    /// `threshold` (see [`abort_threshold`]).
    pub fn new(object: ObjectModel, direction: Option<Unit<Vector3<f64>>>, threshold: f64) -> StabilityMonitor {
        StabilityMonitor { object, direction, threshold, latest: None, worst: None, crossed: None, spatial: false }
    }

    /// A monitor for a path (no single direction of travel): every estimate is judged by the
    /// 3-D model ([`spatial_contact_of`]: 2-D centre of pressure, friction with torsion), not
    /// projected into a plane.
    pub fn spatial(object: ObjectModel, threshold: f64) -> StabilityMonitor {
        StabilityMonitor { spatial: true, ..StabilityMonitor::new(object, None, threshold) }
    }

    /// The direction of travel it projects measured accelerations on.
    pub fn direction(&self) -> Option<Unit<Vector3<f64>>> {
        self.direction
    }

    /// Takes one filter estimate; returns its margin (None for an incomplete estimate, which
    /// has no acceleration to judge by).
    pub fn observe(&mut self, estimate: &Estimate) -> Option<f64> {
        if !estimate.complete {
            return None;
        }
        let snapshot = TraySnapshot::measured(estimate, self.direction);
        let margin = if self.spatial {
            spatial_contact_of(&snapshot, &self.object).margin(&self.object)
        } else {
            contact_of(&snapshot, &self.object).margin(&self.object)
        };
        let m = MeasuredMargin { time: estimate.time, margin };
        self.latest = Some(m);
        if self.worst.map_or(true, |w| m.margin < w.margin) {
            self.worst = Some(m);
        }
        if self.crossed.is_none() && m.margin < self.threshold {
            self.crossed = Some(m);
        }
        Some(m.margin)
    }

    /// The latest measured margin.
    pub fn latest(&self) -> Option<MeasuredMargin> {
        self.latest
    }

    /// The worst measured margin so far.
    pub fn worst(&self) -> Option<MeasuredMargin> {
        self.worst
    }

    /// The first margin below the threshold, if any.
    pub fn crossed(&self) -> Option<MeasuredMargin> {
        self.crossed
    }

    /// The threshold.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }
}

#[cfg(test)]
mod tests;
