//! Robot models (joint limits, joint names, default start) and the tray mount, as read from
//! `config/tray_transport.yaml`, plus [`Robot`]: the configured arm with its tray.
//!
//! FR3 and Panda share Franka's kinematic parameters (see [`super::fk`]); they differ in
//! joint limits and names only. Limits are Franka's published control parameters.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use super::error::{KinematicsError, LimitKind};
use super::fk;
use super::ik::{self, Branch, IkError};
use super::JOINTS;
use crate::config::Config;

/// Per-joint limits of one robot model, rad, rad/s, rad/s^2, rad/s^3.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointLimits {
    /// Lower position limits, rad.
    pub position_min: [f64; JOINTS],
    /// Upper position limits, rad.
    pub position_max: [f64; JOINTS],
    /// Velocity limits (symmetric), rad/s.
    pub velocity: [f64; JOINTS],
    /// Acceleration limits (symmetric), rad/s^2.
    pub acceleration: [f64; JOINTS],
    /// Jerk limits (symmetric), rad/s^3.
    pub jerk: [f64; JOINTS],
}

impl JointLimits {
    /// The limit of one kind for joint index `j` (0-based): `(min, max)`.
    pub fn bounds(&self, kind: LimitKind, j: usize) -> (f64, f64) {
        match kind {
            LimitKind::Position => (self.position_min[j], self.position_max[j]),
            LimitKind::Velocity => (-self.velocity[j], self.velocity[j]),
            LimitKind::Acceleration => (-self.acceleration[j], self.acceleration[j]),
            LimitKind::Jerk => (-self.jerk[j], self.jerk[j]),
        }
    }

    /// Checks that every limit is finite, rates positive and `min < max`.
    /// Errors name the sub-field, e.g. `velocity[3]` (0-based index into the array).
    pub fn validate(&self) -> Result<(), (String, String)> {
        for j in 0..JOINTS {
            let (lo, hi) = (self.position_min[j], self.position_max[j]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err((
                    format!("position_min[{j}]/position_max[{j}]"),
                    format!("need finite min < max, got [{lo}, {hi}]"),
                ));
            }
            for (name, arr) in [("velocity", &self.velocity), ("acceleration", &self.acceleration), ("jerk", &self.jerk)] {
                if !(arr[j].is_finite() && arr[j] > 0.0) {
                    return Err((format!("{name}[{j}]"), format!("must be a positive finite number, got {}", arr[j])));
                }
            }
        }
        Ok(())
    }
}

/// One robot model as configured under `robots.<model>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotModel {
    /// The model's own joint name prefix (`fr3_`, `panda_`); names are `{prefix}joint1..7`.
    pub joint_prefix: String,
    /// Joint limits.
    pub limits: JointLimits,
    /// Default start configuration, rad (tray level, in front of the robot).
    pub start_configuration: [f64; JOINTS],
}

impl RobotModel {
    /// Checks limits and that the start configuration lies within the position limits
    /// shrunk by `margin`. Errors are `(field, message)` relative to the model.
    pub fn validate(&self, margin: f64) -> Result<(), (String, String)> {
        self.limits.validate().map_err(|(f, m)| (format!("limits.{f}"), m))?;
        for (j, &q) in self.start_configuration.iter().enumerate() {
            let (lo, hi) = (self.limits.position_min[j] + margin, self.limits.position_max[j] - margin);
            if !(q.is_finite() && lo <= q && q <= hi) {
                return Err((
                    format!("start_configuration[{j}]"),
                    format!("joint {} = {q} rad is outside [{lo}, {hi}] (limits with margin {margin} rad)", j + 1),
                ));
            }
        }
        Ok(())
    }
}

/// The rigid transform from the flange frame to the tray's rotation centre R (the centre
/// of the tray's top surface, where the object stands). The tray normal is R's +z axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrayMount {
    /// Position of R in the flange frame, m.
    pub translation: [f64; 3],
    /// Orientation of R's frame in the flange frame as roll, pitch, yaw (rad, URDF
    /// convention: `Rz(yaw) * Ry(pitch) * Rx(roll)`).
    pub rotation_rpy: [f64; 3],
}

impl TrayMount {
    /// The flange -> R transform.
    pub fn isometry(&self) -> Isometry3<f64> {
        let [x, y, z] = self.translation;
        let [r, p, yaw] = self.rotation_rpy;
        Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, p, yaw))
    }

    /// Checks that every number is finite and the offset is below 1 m.
    pub fn validate(&self) -> Result<(), (String, String)> {
        if let Some(v) = self.translation.iter().find(|v| !v.is_finite() || v.abs() > 1.0) {
            return Err(("translation".into(), format!("components must be finite and within 1 m, got {v}")));
        }
        if let Some(v) = self.rotation_rpy.iter().find(|v| !v.is_finite()) {
            return Err(("rotation_rpy".into(), format!("angles must be finite, got {v}")));
        }
        Ok(())
    }
}

/// Settings of the joint trajectory conversion (`kinematics:` in the config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinematicsSettings {
    /// Joint positions must stay this far inside the position limits, rad.
    pub position_margin: f64,
    /// Largest angle between the start tray normal and +z, rad.
    pub level_tolerance: f64,
}

impl Default for KinematicsSettings {
    fn default() -> Self {
        KinematicsSettings { position_margin: 0.01, level_tolerance: 0.01 }
    }
}

impl KinematicsSettings {
    /// Margin in [0, 0.2] rad, tolerance in (0, 0.5] rad.
    pub fn validate(&self) -> Result<(), (String, String)> {
        if !(self.position_margin.is_finite() && (0.0..=0.2).contains(&self.position_margin)) {
            return Err(("position_margin".into(), format!("must be in [0, 0.2] rad, got {}", self.position_margin)));
        }
        if !(self.level_tolerance.is_finite() && self.level_tolerance > 0.0 && self.level_tolerance <= 0.5) {
            return Err(("level_tolerance".into(), format!("must be in (0, 0.5] rad, got {}", self.level_tolerance)));
        }
        Ok(())
    }
}

/// An inverse kinematics solution with its branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Which of the eight analytical branches.
    pub branch: Branch,
    /// Joint positions, rad (`q7` as given).
    pub q: [f64; JOINTS],
}

/// The configured robot with its tray.
#[derive(Debug, Clone)]
pub struct Robot {
    pub(super) model_name: String,
    pub(super) joint_names: Vec<String>,
    pub(super) limits: JointLimits,
    pub(super) start: [f64; JOINTS],
    pub(super) mount: Isometry3<f64>,
    pub(super) mount_inverse: Isometry3<f64>,
    pub(super) settings: KinematicsSettings,
}

impl Robot {
    /// The robot model selected in the config, with joint prefix and tray mount.
    pub fn from_config(config: &Config) -> Result<Robot, KinematicsError> {
        let invalid = |field: String, message: String| KinematicsError::InvalidConfig { field, message };
        let model = config.robots.get(&config.robot_model).ok_or_else(|| {
            invalid(
                "robot_model".into(),
                format!(
                    "`{}` is not in `robots` (have: {})",
                    config.robot_model,
                    config.robots.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            )
        })?;
        config.kinematics.validate().map_err(|(f, m)| invalid(format!("kinematics.{f}"), m))?;
        model
            .validate(config.kinematics.position_margin)
            .map_err(|(f, m)| invalid(format!("robots.{}.{f}", config.robot_model), m))?;
        config.tray_mount.validate().map_err(|(f, m)| invalid(format!("tray_mount.{f}"), m))?;
        let prefix = if config.joint_prefix.is_empty() { &model.joint_prefix } else { &config.joint_prefix };
        Ok(Robot::new(
            &config.robot_model,
            prefix,
            model.limits,
            model.start_configuration,
            config.tray_mount.isometry(),
            config.kinematics,
        ))
    }

    /// A robot from parts (no validation beyond what the types give; used by tests and
    /// tools that explore mounts).
    pub fn new(
        model_name: &str,
        joint_prefix: &str,
        limits: JointLimits,
        start: [f64; JOINTS],
        mount: Isometry3<f64>,
        settings: KinematicsSettings,
    ) -> Robot {
        Robot {
            model_name: model_name.to_string(),
            joint_names: (1..=JOINTS).map(|i| format!("{joint_prefix}joint{i}")).collect(),
            limits,
            start,
            mount,
            mount_inverse: mount.inverse(),
            settings,
        }
    }

    /// The model key (`fr3`, `panda`).
    pub fn model_name(&self) -> &str {
        &self.model_name
    }

    /// Joint names in order.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// The configured default start configuration, rad.
    pub fn start_configuration(&self) -> [f64; JOINTS] {
        self.start
    }

    /// The joint limits.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    /// The flange -> R transform.
    pub fn mount(&self) -> &Isometry3<f64> {
        &self.mount
    }

    /// The conversion settings.
    pub fn settings(&self) -> &KinematicsSettings {
        &self.settings
    }

    /// Pose of the tray centre R in the base frame for joint positions `q`.
    pub fn tray_pose(&self, q: &[f64; JOINTS]) -> Isometry3<f64> {
        fk::flange_pose(q) * self.mount
    }

    /// The flange pose that puts R at `tray`.
    pub fn flange_for_tray(&self, tray: &Isometry3<f64>) -> Isometry3<f64> {
        tray * self.mount_inverse
    }

    /// All analytical IK solutions for tray pose `tray` with the given `q7` that lie within
    /// the position limits (no margin), nearest to `reference` first. Revolute angles are
    /// taken in the 2 pi window nearest `reference`. An empty list means every branch hits a
    /// position limit; an error means no branch reaches the pose at all.
    pub fn inverse_kinematics(
        &self,
        tray: &Isometry3<f64>,
        q7: f64,
        reference: &[f64; JOINTS],
    ) -> Result<Vec<IkSolution>, IkError> {
        let flange = self.flange_for_tray(tray);
        let mut out: Vec<IkSolution> = ik::solve_all(&flange, q7, reference)?
            .into_iter()
            .filter(|s| self.first_position_violation(&s.q, 0.0).is_none())
            .collect();
        out.sort_by(|a, b| distance(&a.q, reference).total_cmp(&distance(&b.q, reference)));
        Ok(out)
    }

    /// The branch `q` is on (the IK branch whose solution for `q`'s own pose is `q`).
    pub fn branch_of(&self, q: &[f64; JOINTS]) -> Result<Branch, IkError> {
        ik::branch_of(q)
    }

    /// First joint (0-based) outside the position limits shrunk by `margin`, with its bounds.
    pub(super) fn first_position_violation(&self, q: &[f64; JOINTS], margin: f64) -> Option<(usize, f64, f64)> {
        (0..JOINTS).find_map(|j| {
            let (lo, hi) = (self.limits.position_min[j] + margin, self.limits.position_max[j] - margin);
            (!(lo <= q[j] && q[j] <= hi)).then_some((j, lo, hi))
        })
    }
}

/// Largest absolute joint difference.
pub(super) fn distance(a: &[f64; JOINTS], b: &[f64; JOINTS]) -> f64 {
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}
