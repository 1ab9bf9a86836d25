//! Franka kinematics: robot models, forward kinematics, analytical inverse kinematics and the
//! tray trajectory -> joint trajectory conversion. (Being written; see issue 4.)
//!
//! The public surface below is relied on by `pipeline` and the node; keep these names.

use nalgebra::Isometry3;

use crate::config::Config;
use crate::trajectory::TrayTrajectory;

/// Number of joints of the Franka arms.
pub const JOINTS: usize = 7;

/// A joint trajectory sampled at a fixed period.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct JointTrajectory {
    /// Joint names in order (`fr3_joint1` ... `fr3_joint7` by default).
    pub joint_names: Vec<String>,
    /// Sample period, s.
    pub sample_time: f64,
    /// The points, first at `time_from_start = 0`.
    pub points: Vec<JointPoint>,
}

/// One point of a joint trajectory.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct JointPoint {
    /// Time from start, s.
    pub time_from_start: f64,
    /// Joint positions, rad.
    pub positions: [f64; JOINTS],
    /// Joint velocities, rad/s.
    pub velocities: [f64; JOINTS],
    /// Joint accelerations, rad/s^2.
    pub accelerations: [f64; JOINTS],
}

/// Why kinematics failed; messages name the joint, the time and the limit.
#[derive(Debug, Clone, PartialEq)]
pub enum KinematicsError {
    /// Placeholder until the module lands.
    Unsupported(String),
}

impl std::fmt::Display for KinematicsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            KinematicsError::Unsupported(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for KinematicsError {}

/// The configured robot with its tray.
#[derive(Debug, Clone)]
pub struct Robot {
    joint_names: Vec<String>,
}

impl Robot {
    /// The robot model selected in the config, with joint prefix and tray mount.
    pub fn from_config(config: &Config) -> Result<Robot, KinematicsError> {
        let _ = config;
        Ok(Robot { joint_names: (1..=7).map(|i| format!("fr3_joint{i}")).collect() })
    }

    /// Joint names in order.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// The configured default start configuration, rad.
    pub fn start_configuration(&self) -> [f64; JOINTS] {
        [0.0; JOINTS]
    }

    /// Pose of the tray centre R in the base frame for joint positions `q`.
    pub fn tray_pose(&self, q: &[f64; JOINTS]) -> Isometry3<f64> {
        let _ = q;
        Isometry3::identity()
    }

    /// Converts a tray trajectory into a joint trajectory starting at `q_start`.
    pub fn joint_trajectory(&self, q_start: &[f64; JOINTS], tray: &TrayTrajectory) -> Result<JointTrajectory, KinematicsError> {
        let _ = (q_start, tray);
        Err(KinematicsError::Unsupported("kinematics under construction".into()))
    }
}
