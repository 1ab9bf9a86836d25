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
    /// The planning problem as solved (with the scaled limits if [`Self::limit_scale`] is set).
    pub problem: Problem,
    /// The tray plan with its verification report.
    pub plan: Plan,
    /// The joint trajectory.
    pub joint_trajectory: JointTrajectory,
    /// Start configuration used, rad.
    pub start: [f64; JOINTS],
    /// Set when the tray limits were scaled down to fit the robot's joint limits.
    pub limit_scale: Option<LimitScale>,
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
        let (problem, plan, joint_trajectory, limit_scale) = match self.robot.joint_trajectory(&start, &plan.trajectory) {
            Ok(jt) => (problem, plan, jt, None),
            Err(e) if e.is_dynamic_joint_limit() && self.config.kinematics.fit_joint_limits => {
                let (problem, plan, jt, scale) = self.fit_to_joint_limits(kind, &problem, &plan, &start, e, on_progress)?;
                (problem, plan, jt, Some(scale))
            }
            Err(e) => return Err(TransportError::Kinematics(e)),
        };
        on_progress(Phase::Kinematics, Progress { fraction: 1.0, steps_expanded: 0 });
        Ok(TransportPlan { object_id, problem, plan, joint_trajectory, start, limit_scale, total_time: started.elapsed().as_secs_f64() })
    }

    /// The fastest plan whose joint trajectory fits the robot: the largest scale `c` in
    /// [`MIN_LIMIT_SCALE`, 1) on a grid of [`LIMIT_SCALE_STEP`] applied to the tray's jerk and
    /// acceleration limits (rotation and translation; `a_max` is capped at `c` times the
    /// unscaled plan's peak). Joint accelerations grow with the tray's tilt acceleration and
    /// jerks with its jerks, so a smaller `c` lowers them.
    fn fit_to_joint_limits(
        &self,
        kind: PlannerKind,
        problem: &Problem,
        unscaled: &Plan,
        start: &[f64; JOINTS],
        first_error: KinematicsError,
        on_progress: &mut dyn FnMut(Phase, Progress) -> bool,
    ) -> Result<(Problem, Plan, JointTrajectory, LimitScale), TransportError> {
        let peak_a = unscaled.trajectory.samples.iter().fold(0.0f64, |m, s| m.max(s.a.abs()));
        let scaled = |c: f64| {
            let l = problem.limits;
            Problem {
                limits: MotionLimits {
                    jerk_max: l.jerk_max * c,
                    acceleration_max: l.acceleration_max.min(peak_a * c),
                    rotation_jerk_max: l.rotation_jerk_max * c,
                    rotation_acceleration_max: l.rotation_acceleration_max * c,
                    ..l
                },
                ..*problem
            }
        };
        // Joint limit use is not monotonic in the scale (phase lengths are whole samples and the
        // case can change), so scan downwards and keep the first scale that fits. A candidate
        // usually breaks the limit where the previous one did (at the same fraction of its
        // duration): probing the samples around there rejects it without converting the
        // trajectory up to that point. Only the full, checked conversion accepts a candidate.
        let steps = ((1.0 - MIN_LIMIT_SCALE) / LIMIT_SCALE_STEP).round() as usize;
        let mut best = None;
        // Where earlier candidates failed (fractions of their durations), newest first.
        let mut failed_at: Vec<f64> = violation_fraction(&first_error, &unscaled.trajectory).into_iter().collect();
        let remember = |failed_at: &mut Vec<f64>, fraction: Option<f64>| {
            if let Some(f) = fraction {
                failed_at.retain(|&g| (g - f).abs() > 1e-3);
                failed_at.insert(0, f);
                failed_at.truncate(PROBE_PLACES);
            }
        };
        'candidates: for i in 1..=steps {
            let c = 1.0 - i as f64 * LIMIT_SCALE_STEP;
            if !on_progress(Phase::Kinematics, Progress { fraction: i as f64 / steps as f64, steps_expanded: i }) {
                return Err(TransportError::Plan(PlanError::Cancelled));
            }
            let Ok(plan) = plan_with_progress(kind, &scaled(c), &mut |_| true) else { continue };
            let last = plan.trajectory.samples.len().saturating_sub(1);
            for k in 0..failed_at.len() {
                let centre = (failed_at[k] * last as f64).round() as usize;
                let window = centre.saturating_sub(PROBE_HALF_WINDOW)..centre + PROBE_HALF_WINDOW + 1;
                if let Some(e) = self.robot.probe_dynamic_limits(start, &plan.trajectory, window) {
                    remember(&mut failed_at, violation_fraction(&e, &plan.trajectory));
                    continue 'candidates;
                }
            }
            match self.robot.joint_trajectory(start, &plan.trajectory) {
                Ok(jt) => {
                    best = Some((plan, jt, c));
                    break;
                }
                Err(e) => remember(&mut failed_at, violation_fraction(&e, &plan.trajectory)),
            }
        }
        let (plan, jt, scale) = best.ok_or(TransportError::Kinematics(first_error.clone()))?;
        Ok((scaled(scale), plan, jt, LimitScale { scale, binding: first_error.to_string() }))
    }
}

/// Where in a trajectory (fraction of its duration) a joint limit was broken.
fn violation_fraction(error: &KinematicsError, trajectory: &crate::trajectory::TrayTrajectory) -> Option<f64> {
    match error {
        KinematicsError::JointLimit { time, .. } if trajectory.duration() > 0.0 => Some(time / trajectory.duration()),
        _ => None,
    }
}

/// Samples probed on each side of where an earlier candidate broke a joint limit.
pub const PROBE_HALF_WINDOW: usize = 30;
/// How many places of earlier failures are probed.
pub const PROBE_PLACES: usize = 4;
/// Smallest scale of the tray limits tried when fitting a plan to the joint limits.
pub const MIN_LIMIT_SCALE: f64 = 0.3;
/// Step of the scale scan.
pub const LIMIT_SCALE_STEP: f64 = 0.02;

/// How a plan was slowed to fit the robot's joint limits.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitScale {
    /// Factor applied to the tray's jerk and acceleration limits (< 1).
    pub scale: f64,
    /// The joint limit the unscaled plan broke.
    pub binding: String,
}

impl TransportPlan {
    /// A one-line summary for logs and the ROS response message.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{} plan for {}: {:.3} s, case {}, planned in {:.2} ms, min margin {:.3}",
            self.plan.planner,
            self.object_id,
            self.plan.duration(),
            self.plan.case.map_or("-".into(), |c| c.to_string()),
            self.total_time * 1e3,
            if self.plan.report.min_margin.abs() < 1e-9 { 0.0 } else { self.plan.report.min_margin }
        );
        if let Some(l) = &self.limit_scale {
            s.push_str(&format!("; tray limits scaled to {:.0} % to fit the joint limits ({})", l.scale * 100.0, l.binding));
        }
        s
    }
}

impl Pipeline {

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
            options: PlanOptions { forbid_backward_motion: request.forbid_backward_motion, dp_grid: config.dp },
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
