//! Franka kinematics: robot models, forward kinematics, analytical inverse kinematics and the
//! tray trajectory -> joint trajectory conversion (paper Sec. V-A: Cartesian tray motion to
//! 1 kHz joint commands through analytical IK). Plain nalgebra types, no ROS.
//!
//! - `robot`: robot models and limits, tray mount, [`Robot`] (the arm + tray);
//! - [`fk`]: modified-DH forward kinematics, Jacobian and `dJ dq`;
//! - [`ik`]: analytical IK with q7 as redundancy parameter, all eight branches;
//! - `joint_trajectory`: the per-sample conversion and the joint limit checks;
//! - `path`: the same conversion for a 3-D path with a tilt vector (`Robot::path_joint_trajectory`);
//! - `error`: [`KinematicsError`], naming joint, time and limit.
//!
//! The public surface used by `pipeline` and the node: [`JointTrajectory`], [`JointPoint`],
//! [`KinematicsError`], [`Robot`] with `joint_names`, `start_configuration`, `tray_pose`,
//! `joint_trajectory`; [`fk`] and [`ik`] for direct use. Kinematics knows nothing of the
//! configuration: a [`Robot`] is built from its parts (`Config::robot` does that).

mod error;
pub mod fk;
pub mod ik;
mod joint_trajectory;
mod path;
mod robot;

pub use error::{KinematicsError, LimitKind};
pub use ik::{Branch, IkError, IkSolution};
pub use joint_trajectory::{LimitCause, LimitUsage, MotionParts};
pub use robot::{JointLimits, KinematicsSettings, Robot, RobotModel, TrayMount};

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

/// Largest absolute joint difference, rad.
pub(crate) fn distance(a: &[f64; JOINTS], b: &[f64; JOINTS]) -> f64 {
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}
