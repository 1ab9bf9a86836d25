//! The pipeline's hooks into the FR3's conditions beyond the kinematic limits
//! ([`crate::dynamics::conditions`]): which apply to a request, the checked conversion that
//! the plan and every candidate of the joint-limit fit go through, and what broke a limit.

use super::Pipeline;
use crate::config::Config;
use crate::error::Error;
use crate::dynamics::{JointConditions, TorqueCause, TorqueLimitPolicy};
use crate::kinematics::{JointTrajectory, KinematicsError, LimitCause, LimitKind, LimitUsage, JOINTS};
use crate::physics::ObjectModel;
use crate::trajectory::TrayTrajectory;

/// Enforced torque limits need the arm's rigid-body model and the payload in the config.
pub(super) fn validate(config: &Config) -> Result<(), Error> {
    if config.kinematics.torque_limits == TorqueLimitPolicy::Ignore {
        return Ok(());
    }
    let model = &config.robot_model;
    let missing = match (config.robots.get(model).and_then(|m| m.dynamics.as_ref()), &config.tray_mount.payload) {
        (None, _) => format!("robots.{model}.dynamics"),
        (_, None) => "tray_mount.payload".to_string(),
        _ => return Ok(()),
    };
    Err(Error::config("kinematics.torque_limits", format!("`enforce` needs the rigid-body model, but `{missing}` is missing (or set `ignore`)")))
}

impl Pipeline {
    /// The conditions that apply to a transport of `object` (none without a rigid-body model,
    /// which also holds the position-based velocity limits).
    pub fn joint_conditions(&self, object: &ObjectModel) -> Option<JointConditions> {
        let dynamics = self.config.robots.get(&self.config.robot_model)?.dynamics.as_ref()?;
        Some(JointConditions::new(
            dynamics,
            self.config.tray_mount.payload.as_ref(),
            self.robot.mount(),
            object,
            self.config.kinematics.torque_limits,
            self.robot.joint_names(),
        ))
    }

    /// The joint trajectory of `tray` from `start` with every limit checked: the kinematic
    /// ones first (position, velocity, acceleration, jerk), then `conditions`, with their
    /// peak use (from the same pass).
    pub(super) fn checked_joint_trajectory(
        &self,
        conditions: Option<&JointConditions>,
        start: &[f64; JOINTS],
        tray: &TrayTrajectory,
    ) -> Result<(JointTrajectory, Vec<LimitUsage>), Error> {
        let jt = self.robot.joint_trajectory(start, tray)?;
        let usage = match conditions {
            Some(c) => {
                let (check, usage) = c.check_and_usage(&jt);
                check?;
                usage
            }
            None => Vec::new(),
        };
        Ok((jt, usage))
    }

    /// The checks of [`Self::checked_joint_trajectory`] on a joint trajectory converted
    /// unchecked from `start`: the same first violation, and the conditions' peak use when
    /// the kinematic limits hold (`None` otherwise: not evaluated).
    pub(super) fn check_converted(
        &self,
        conditions: Option<&JointConditions>,
        start: &[f64; JOINTS],
        jt: &JointTrajectory,
    ) -> (Result<(), KinematicsError>, Option<Vec<LimitUsage>>) {
        if let Err(e) = self.robot.check_joint_trajectory(start, jt) {
            return (Err(e), None);
        }
        match conditions {
            Some(c) => {
                let (check, usage) = c.check_and_usage(jt);
                (check, Some(usage))
            }
            None => (Ok(()), Some(Vec::new())),
        }
    }

    /// A torque or torque-rate limit that the samples `window` of `tray` break (probing a fit
    /// candidate where an earlier one failed, as `Robot::probe_dynamic_limits` does for the
    /// kinematic limits): `Some` is a violation the whole trajectory has too.
    pub(super) fn probe_conditions(
        &self,
        conditions: Option<&JointConditions>,
        start: &[f64; JOINTS],
        tray: &TrayTrajectory,
        window: std::ops::Range<usize>,
    ) -> Option<KinematicsError> {
        let c = conditions.filter(|c| c.checks_torques())?;
        let n = tray.samples.len();
        let (starts, ends) = (window.start == 0, window.end >= n);
        let points = self.robot.joint_points(start, tray, window)?;
        if points.is_empty() {
            return None;
        }
        let part = JointTrajectory { joint_names: self.robot.joint_names().to_vec(), sample_time: tray.sample_time, points };
        c.probe_torques(&part, starts, ends)
    }

    /// What caused `error` (a broken joint limit of `trajectory`) for the fit; an error when
    /// the gravity torque alone breaks a torque limit (no timing fixes that).
    pub(super) fn cause_of(
        &self,
        conditions: Option<&JointConditions>,
        start: &[f64; JOINTS],
        trajectory: &TrayTrajectory,
        error: &KinematicsError,
    ) -> Result<Option<LimitCause>, KinematicsError> {
        let KinematicsError::JointLimit { kind, number, time, .. } = error else { return Ok(None) };
        match kind {
            LimitKind::Torque | LimitKind::TorqueRate => match conditions.and_then(|c| c.cause(&self.robot, start, trajectory, *kind, number - 1, *time)) {
                Some(TorqueCause::Static(e)) => Err(e),
                Some(TorqueCause::Dynamic(c)) => Ok(Some(c)),
                None => Ok(None),
            },
            _ => Ok(self.robot.limit_cause(start, trajectory, *kind, number - 1, *time)),
        }
    }

    /// The joint limit `trajectory` comes closest to (highest use of its limit), among the
    /// velocity, acceleration and jerk limits and the conditions (their peak use
    /// `conditions_usage`, as [`JointConditions::usage`] gives it; positions excluded: their
    /// use is measured differently).
    pub(super) fn closest_limit(&self, conditions_usage: &[LimitUsage], trajectory: &JointTrajectory) -> Option<LimitUsage> {
        let mut all: Vec<LimitUsage> = self.robot.limit_usage(trajectory).into_iter().filter(|u| u.kind != LimitKind::Position).collect();
        all.extend_from_slice(conditions_usage);
        all.into_iter().max_by(|a, b| a.ratio.total_cmp(&b.ratio))
    }
}
