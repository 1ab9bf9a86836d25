//! From a transport request to a checked joint trajectory: the one call the ROS node and the
//! CLI share. No ROS types here; the node converts its messages to and from these.

use nalgebra::Vector3;

use crate::config::Config;
use crate::kinematics::{JointTrajectory, KinematicsError, Robot, JOINTS};
use crate::physics::ObjectModel;
use crate::planning::{plan_with_progress, MotionLimits, Plan, PlanError, PlanOptions, PlannerKind, Problem, Progress, Task};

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
    /// Wall time of the whole request (planner, verifier, kinematics), s.
    pub total_time: f64,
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
        let started = std::time::Instant::now();
        let (object_id, problem, kind) = self.problem(request)?;
        let start = self.start_configuration(request, current_joints)?;
        let plan = plan_with_progress(kind, &problem, &mut |p| on_progress(Phase::Planning, p)).map_err(TransportError::Plan)?;
        if !on_progress(Phase::Kinematics, Progress { fraction: 0.0, steps_expanded: 0 }) {
            return Err(TransportError::Plan(PlanError::Cancelled));
        }
        let joint_trajectory = self.robot.joint_trajectory(&start, &plan.trajectory).map_err(TransportError::Kinematics)?;
        on_progress(Phase::Kinematics, Progress { fraction: 1.0, steps_expanded: 0 });
        Ok(TransportPlan { object_id, problem, plan, joint_trajectory, start, total_time: started.elapsed().as_secs_f64() })
    }

    /// The planning problem a request asks for (object, limits, task, sample time, planner).
    pub fn problem(&self, request: &TransportRequest) -> Result<(String, Problem, PlannerKind), TransportError> {
        let config = &self.config;
        let kind = if request.planner.is_empty() {
            config.default_planner
        } else {
            request.planner.parse::<PlannerKind>().map_err(TransportError::Plan)?
        };
        let (object_id, object) = match (&request.object, request.object_id.as_str()) {
            (Some(o), id) => (if id.is_empty() { "custom".to_string() } else { id.to_string() }, *o),
            (None, id) => {
                let id = if id.is_empty() { config.default_object.as_str() } else { id };
                let o = config.objects.get(id).ok_or_else(|| TransportError::InvalidRequest {
                    field: "object_id".into(),
                    message: format!(
                        "unknown object `{id}` (configured: {})",
                        config.objects.keys().cloned().collect::<Vec<_>>().join(", ")
                    ),
                })?;
                (id.to_string(), *o)
            }
        };
        let direction = if request.direction.iter().all(|x| *x == 0.0) { Vector3::x() } else { request.direction };
        let problem = Problem {
            object,
            limits: request.limits.unwrap_or(config.limits),
            task: Task { distance: request.distance, direction },
            sample_time: request.sample_time.unwrap_or(config.sample_time),
            options: PlanOptions { forbid_backward_motion: request.forbid_backward_motion },
        };
        problem.validate().map_err(TransportError::Plan)?;
        Ok((object_id, problem, kind))
    }

    /// The start configuration: the request's, else the latest measured, else the configured one.
    pub fn start_configuration(&self, request: &TransportRequest, current_joints: Option<&[f64; JOINTS]>) -> Result<[f64; JOINTS], TransportError> {
        let q = &request.start_joint_positions;
        if q.is_empty() {
            return Ok(current_joints.copied().unwrap_or_else(|| self.robot.start_configuration()));
        }
        let names = self.robot.joint_names();
        if q.len() != JOINTS {
            return Err(TransportError::InvalidRequest {
                field: "start_joint_positions".into(),
                message: format!("expected {JOINTS} values ({} .. {}), got {}", names[0], names[JOINTS - 1], q.len()),
            });
        }
        if let Some(i) = q.iter().position(|x| !x.is_finite()) {
            return Err(TransportError::InvalidRequest {
                field: "start_joint_positions".into(),
                message: format!("{} is {} (must be finite, rad)", names[i], q[i]),
            });
        }
        let mut out = [0.0; JOINTS];
        out.copy_from_slice(q);
        Ok(out)
    }
}
