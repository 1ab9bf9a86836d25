//! From a transport request to a checked joint trajectory: the one call the ROS node and the
//! CLI share. No ROS types here; the node converts its messages to and from these.

use nalgebra::Vector3;

use crate::config::Config;
use crate::kinematics::{JointTrajectory, KinematicsError, Robot, JOINTS};
use crate::physics::ObjectModel;
use crate::planning::{MotionLimits, Plan, PlanError, Problem, Progress};

/// A transport request, as the ROS service/action goal carries it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TransportRequest {
    /// Configured object id; empty = default object.
    pub object_id: String,
    /// Object parameters overriding the configured ones.
    pub object: Option<ObjectModel>,
    /// Distance, m.
    pub distance: f64,
    /// Direction in the base frame; zero = +x.
    pub direction: Vector3<f64>,
    /// Planner name; empty = configured default.
    pub planner: String,
    /// Start joint positions, rad; empty = `current_joints` or the configured start.
    pub start_joint_positions: Vec<f64>,
    /// Limits overriding the configured ones.
    pub limits: Option<MotionLimits>,
    /// Sample time, s; None = configured.
    pub sample_time: Option<f64>,
    /// Forbid backward motion.
    pub forbid_backward_motion: bool,
}

/// The stage a long request is in, for feedback.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Running the planner.
    Planning,
    /// Converting to joint space.
    Kinematics,
    /// Running the verifier.
    Verifying,
}

impl Phase {
    /// Name used in feedback messages.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Planning => "planning",
            Phase::Kinematics => "kinematics",
            Phase::Verifying => "verifying",
        }
    }
}

/// A planned, verified transport.
#[derive(Debug, Clone)]
pub struct TransportPlan {
    /// The object id used (the default's id if the request left it empty; "custom" for overrides).
    pub object_id: String,
    /// The planning problem as solved.
    pub problem: Problem,
    /// The tray plan with its verification report.
    pub plan: Plan,
    /// The joint trajectory.
    pub joint_trajectory: JointTrajectory,
    /// Start configuration used, rad.
    pub start: [f64; JOINTS],
}

/// Why a request failed.
#[derive(Debug, Clone, PartialEq)]
pub enum TransportError {
    /// The request is malformed (unknown object, wrong joint count, NaN...).
    InvalidRequest { field: String, message: String },
    /// The planner failed.
    Plan(PlanError),
    /// IK or joint limits failed.
    Kinematics(KinematicsError),
}

impl std::fmt::Display for TransportError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TransportError::InvalidRequest { field, message } => write!(f, "invalid {field}: {message}"),
            TransportError::Plan(e) => write!(f, "{e}"),
            TransportError::Kinematics(e) => write!(f, "kinematics: {e}"),
        }
    }
}

impl std::error::Error for TransportError {}

/// The configured robot and limits, ready to serve requests. Cheap to share across threads.
#[derive(Debug, Clone)]
pub struct Pipeline {
    /// The configuration.
    pub config: Config,
    /// The robot with its tray.
    pub robot: Robot,
}

impl Pipeline {
    /// Builds the pipeline from a configuration.
    pub fn new(config: Config) -> Result<Pipeline, TransportError> {
        let robot = Robot::from_config(&config).map_err(TransportError::Kinematics)?;
        Ok(Pipeline { config, robot })
    }

    /// Plans a request. `current_joints` is the latest measured configuration, if any.
    /// `on_progress` gets the phase and progress; returning false cancels.
    pub fn plan_transport(
        &self,
        request: &TransportRequest,
        current_joints: Option<&[f64; JOINTS]>,
        on_progress: &mut dyn FnMut(Phase, Progress) -> bool,
    ) -> Result<TransportPlan, TransportError> {
        let _ = (request, current_joints, on_progress);
        Err(TransportError::Plan(PlanError::Unsupported("pipeline under construction".into())))
    }
}
