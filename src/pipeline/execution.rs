//! What is sent to the controller that executes a plan (`execution.controller`, overridable
//! per goal): for `position`, the planned motion as it is; for `effort_pd` (franka_ros2's
//! stock `fr3_arm_controller`), the reference shaped through its PD law
//! ([`crate::dynamics::shaping`]) unless `execution.controller.shaping` is false. The
//! returned plan stays the planned motion; what is sent is checked against the joint
//! position and velocity limits (without the planning margin) and the position-based
//! velocity limits before it goes out, and for effort_pd (with `kinematics.torque_limits:
//! enforce`) the PD's torque command along the plan against the torque and torque-rate
//! limits. ROS-free: the node only sends it.

// Checks are written `!(lo <= x && x <= hi)` on purpose: NaN fails them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{Pipeline, TransportPlan};
use crate::error::Error;
use crate::dynamics::{shaping, ArmModel, ControllerKind, ShapedReference, TorqueLimitPolicy};
use crate::kinematics::{JointTrajectory, KinematicsError, LimitKind, JOINTS};
use crate::physics::ObjectModel;

/// The trajectory for the controller and how it was made.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerReference {
    /// The controller it is made for.
    pub kind: ControllerKind,
    /// What is sent.
    pub trajectory: JointTrajectory,
    /// The shaping, when the reference was shaped (effort_pd with `shaping: true`).
    pub shaped: Option<ShapedReference>,
}

impl ControllerReference {
    /// One line for the result message: what was sent.
    pub fn summary(&self) -> String {
        let n = self.trajectory.points.len();
        match (&self.shaped, self.kind) {
            (Some(s), _) => format!(
                "sent to effort_pd: the reference shaped through the PD law ({} points: the plan's {} + {:.3} s settling), \
                 offset up to {:.4} rad (joint {}) and {:.4} rad/s (joint {}), PD torque rate up to {:.0} N m/s (joint {})",
                n,
                s.plan_points,
                s.tail(),
                s.max_offset.0,
                s.max_offset.1 + 1,
                s.max_velocity_offset.0,
                s.max_velocity_offset.1 + 1,
                s.max_torque_rate.0,
                s.max_torque_rate.1 + 1
            ),
            (None, ControllerKind::EffortPd) => format!("sent to effort_pd: the planned motion unshaped ({n} points; execution.controller.shaping is false)"),
            (None, ControllerKind::Position) => format!("sent to position: the planned motion ({n} points)"),
        }
    }
}

impl Pipeline {
    /// The reference to send for `plan` to a controller of `kind`, checked.
    pub fn controller_reference(&self, plan: &TransportPlan, kind: ControllerKind) -> Result<ControllerReference, Error> {
        self.controller_reference_for(&plan.joint_trajectory, &plan.problem.object, kind)
    }

    /// The reference to send for a planned joint trajectory carrying `object` (a line's or a
    /// path's) to a controller of `kind`, checked.
    pub fn controller_reference_for(&self, planned: &JointTrajectory, object: &ObjectModel, kind: ControllerKind) -> Result<ControllerReference, Error> {
        let settings = &self.config.execution.controller;
        let shaped = match kind {
            ControllerKind::EffortPd if settings.shaping => {
                let config_field = |message: String| Error::config("execution.controller.shaping", message);
                let model = self.config.robots.get(&self.config.robot_model).and_then(|m| m.dynamics.as_ref()).ok_or_else(|| {
                    config_field(format!("needs the rigid-body model `robots.{}.dynamics`", self.config.robot_model))
                })?;
                let mut compensated = ArmModel::new(model, self.robot.mount());
                if let Some(p) = &self.config.tray_mount.payload {
                    compensated = compensated.with_payload(p);
                }
                let full = compensated.with_object(object);
                let shaped = shaping::shape(planned, &full, &compensated, &settings.p, &settings.d, &settings.feed_forward);
                // The command of the torque interface: with the torque limits enforced, the
                // PD's torque along the plan keeps them too (the FR3 needs the torque rate of
                // a torque command).
                if self.config.kinematics.torque_limits == TorqueLimitPolicy::Enforce {
                    if let Some((kind, j, time, value, limit)) = shaped.torque_violation(&model.torque_limits, &model.torque_rate_limits) {
                        return Err(Error::Kinematics(KinematicsError::JointLimit {
                            joint: self.robot.joint_names()[j].clone(),
                            number: j + 1,
                            time,
                            kind,
                            value,
                            min: -limit,
                            max: limit,
                        }));
                    }
                }
                Some(shaped)
            }
            _ => None,
        };
        let trajectory = shaped.as_ref().map_or_else(|| planned.clone(), |s| s.trajectory.clone());
        self.check_sent(&trajectory)?;
        Ok(ControllerReference { kind, trajectory, shaped })
    }

    /// Positions within the joint limits, velocities within the velocity limits and the
    /// position-based velocity limits, at every point of what is sent.
    fn check_sent(&self, trajectory: &JointTrajectory) -> Result<(), KinematicsError> {
        let l = self.robot.limits();
        let laws = self.config.robots.get(&self.config.robot_model).and_then(|m| m.dynamics.as_ref()).and_then(|d| d.position_based_velocity);
        let names = self.robot.joint_names();
        let error = |j: usize, time: f64, kind: LimitKind, value: f64, min: f64, max: f64| KinematicsError::JointLimit {
            joint: names[j].clone(),
            number: j + 1,
            time,
            kind,
            value,
            min,
            max,
        };
        for p in &trajectory.points {
            let t = p.time_from_start;
            for j in 0..JOINTS {
                let (q, v) = (p.positions[j], p.velocities[j]);
                if !(l.position_min[j] <= q && q <= l.position_max[j]) {
                    return Err(error(j, t, LimitKind::Position, q, l.position_min[j], l.position_max[j]));
                }
                if !(v.abs() <= l.velocity[j]) {
                    return Err(error(j, t, LimitKind::Velocity, v, -l.velocity[j], l.velocity[j]));
                }
                if let Some(laws) = &laws {
                    let (lo, hi) = laws[j].bounds(q);
                    if !(lo <= v && v <= hi) {
                        return Err(error(j, t, LimitKind::PositionVelocity, v, lo, hi));
                    }
                }
            }
        }
        Ok(())
    }
}
