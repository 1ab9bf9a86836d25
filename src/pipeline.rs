//! From a transport request to a checked joint trajectory: the one call the ROS node and the
//! CLI share. No ROS types here; the node converts its messages to and from these.

use nalgebra::Vector3;

use crate::config::Config;
use crate::kinematics::{JointTrajectory, KinematicsError, LimitKind, Robot, JOINTS};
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

    /// A plan whose joint trajectory fits the robot, found by lowering the tray's limits in
    /// steps of [`LIMIT_SCALE_STEP`]: the jerk limits (`j_max`, `j_rm`) by a factor
    /// `c_jerk` and the acceleration limits (`a_max`, capped at the unscaled plan's peak, and
    /// `alpha_rm`) by `c_acc`. Each candidate that breaks a joint jerk limit lowers `c_jerk`,
    /// one that breaks a joint acceleration limit lowers `c_acc`, anything else lowers both;
    /// the first candidate that fits is returned (both factors at least
    /// [`MIN_LIMIT_SCALE`]). Joint jerks grow mostly with the tray's jerks and joint
    /// accelerations with its accelerations, so lowering only what broke keeps the rest of the
    /// plan fast (obj3 on the FR3: 1.103 s, against 1.190 s with one common factor).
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
        let scaled = |scale: &LimitScale| scale.apply(problem, peak_a);
        // A candidate usually breaks a limit where an earlier one did (at the same fraction of
        // its duration): probing the samples around there rejects it without converting the
        // trajectory up to that point. Only the full, checked conversion accepts a candidate.
        let steps = ((1.0 - MIN_LIMIT_SCALE) / LIMIT_SCALE_STEP).round() as usize;
        let max_candidates = 2 * steps;
        // Where earlier candidates failed (fractions of their durations), newest first.
        let mut failed_at: Vec<f64> = violation_fraction(&first_error, &unscaled.trajectory).into_iter().collect();
        let remember = |failed_at: &mut Vec<f64>, fraction: Option<f64>| {
            if let Some(f) = fraction {
                failed_at.retain(|&g| (g - f).abs() > 1e-3);
                failed_at.insert(0, f);
                failed_at.truncate(PROBE_PLACES);
            }
        };
        let mut scale =
            LimitScale { jerk: 1.0, acceleration: 1.0, binding: first_error.to_string(), candidates: 0 };
        let mut last_error = Some(first_error.clone());
        loop {
            scale.lower_for(last_error.as_ref());
            if scale.jerk < MIN_LIMIT_SCALE - 1e-9 || scale.acceleration < MIN_LIMIT_SCALE - 1e-9 {
                return Err(TransportError::Kinematics(first_error));
            }
            scale.candidates += 1;
            let fraction = (scale.candidates as f64 / max_candidates as f64).min(1.0);
            if !on_progress(Phase::Kinematics, Progress { fraction, steps_expanded: scale.candidates }) {
                return Err(TransportError::Plan(PlanError::Cancelled));
            }
            let Ok(plan) = plan_with_progress(kind, &scaled(&scale), &mut |_| true) else {
                last_error = None;
                continue;
            };
            let last = plan.trajectory.samples.len().saturating_sub(1);
            let probed = failed_at.iter().find_map(|&f| {
                let centre = (f * last as f64).round() as usize;
                let window = centre.saturating_sub(PROBE_HALF_WINDOW)..centre + PROBE_HALF_WINDOW + 1;
                self.robot.probe_dynamic_limits(start, &plan.trajectory, window)
            });
            let error = match probed {
                Some(e) => e,
                None => match self.robot.joint_trajectory(start, &plan.trajectory) {
                    Ok(jt) => return Ok((scaled(&scale), plan, jt, scale)),
                    Err(e) => e,
                },
            };
            remember(&mut failed_at, violation_fraction(&error, &plan.trajectory));
            last_error = Some(error);
        }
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
/// Smallest factor on the tray limits tried when fitting a plan to the joint limits.
pub const MIN_LIMIT_SCALE: f64 = 0.3;
/// Step of the factors.
pub const LIMIT_SCALE_STEP: f64 = 0.02;

/// How a plan was slowed to fit the robot's joint limits.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitScale {
    /// Factor on the tray's jerk limits `j_max` and `j_rm` (<= 1).
    pub jerk: f64,
    /// Factor on the tray's acceleration limits: `alpha_rm`, and `a_max` capped at this factor
    /// times the unscaled plan's peak acceleration (<= 1).
    pub acceleration: f64,
    /// The joint limit the unscaled plan broke.
    pub binding: String,
    /// Candidate plans tried.
    pub candidates: usize,
}

impl LimitScale {
    /// One step lower for what `error` broke: jerk for a joint jerk limit, acceleration for a
    /// joint acceleration limit, both otherwise.
    fn lower_for(&mut self, error: Option<&KinematicsError>) {
        let kind = match error {
            Some(KinematicsError::JointLimit { kind, .. }) => Some(*kind),
            _ => None,
        };
        // Whole steps from 1, so the factors stay on the grid.
        let down = |x: f64| 1.0 - (((1.0 - x) / LIMIT_SCALE_STEP).round() + 1.0) * LIMIT_SCALE_STEP;
        match kind {
            Some(LimitKind::Jerk) => self.jerk = down(self.jerk),
            Some(LimitKind::Acceleration) => self.acceleration = down(self.acceleration),
            _ => {
                self.jerk = down(self.jerk);
                self.acceleration = down(self.acceleration);
            }
        }
    }

    /// The problem with these factors applied (`peak_a`: the unscaled plan's peak |a|, m/s^2).
    pub fn apply(&self, problem: &Problem, peak_a: f64) -> Problem {
        let l = problem.limits;
        Problem {
            limits: MotionLimits {
                jerk_max: l.jerk_max * self.jerk,
                acceleration_max: l.acceleration_max.min(peak_a * self.acceleration),
                rotation_jerk_max: l.rotation_jerk_max * self.jerk,
                rotation_acceleration_max: l.rotation_acceleration_max * self.acceleration,
                ..l
            },
            ..*problem
        }
    }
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
            s.push_str(&format!(
                "; tray limits scaled to fit the joint limits: jerk {:.0} %, acceleration {:.0} % ({} candidates; unscaled: {})",
                l.jerk * 100.0,
                l.acceleration * 100.0,
                l.candidates,
                l.binding
            ));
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
