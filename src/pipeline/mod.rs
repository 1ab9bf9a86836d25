//! From a transport request to a checked joint trajectory: the one call the ROS node and the
//! CLI share. No ROS types here; the node converts its messages to and from these
//! (`src/ros/convert.rs`), once.

mod conditions;
mod execution;
mod fit;
mod path;

pub use execution::ControllerReference;
pub use fit::{LimitScale, PlanPeaks};
pub use path::{PathRequest, PathTransportPlan, Planned};

use nalgebra::{Unit, Vector3};

use crate::config::Config;
use crate::error::{Error, FieldError};
use crate::kinematics::{JointTrajectory, LimitUsage, Robot, JOINTS};
use crate::physics::ObjectModel;
use crate::planning::{plan_valid, Plan, Progress};
use crate::problem::{MotionLimits, PlanOptions, PlannerKind, Problem, Task};

/// A transport request. Every optional field falls back to the configuration (the start
/// to the latest measured joints first); [`Pipeline::resolve`] checks it all, once.
#[derive(Debug, Clone, PartialEq)]
pub struct TransportRequest {
    /// Distance to travel along `direction`, m (> 0).
    pub distance: f64,
    /// Direction of travel in the robot base frame; `None` = +x.
    pub direction: Option<Unit<Vector3<f64>>>,
    /// A configured object; `None` = the configured default (unless `object` is given).
    pub object_id: Option<String>,
    /// The object's parameters, instead of a configured object (reported as `object_id`, or
    /// `custom`).
    pub object: Option<ObjectModel>,
    /// The planner; `None` = the configured default.
    pub planner: Option<PlannerKind>,
    /// Start joint positions, rad; `None` = the latest measured joints, else the configured
    /// start configuration.
    pub start_joint_positions: Option<[f64; JOINTS]>,
    /// Tray motion limits; `None` = the configured ones.
    pub limits: Option<MotionLimits>,
    /// Output sample time, s; `None` = the configured one.
    pub sample_time: Option<f64>,
    /// Never move the tray backwards (the tilt then starts more gently; slower).
    pub forbid_backward_motion: bool,
    /// A path instead of a line: positions of R (base frame, m) to pass in order from where R
    /// is at the start, the last is the goal. Empty = the line of `distance` along
    /// `direction`; with waypoints `distance` must be 0 and `direction` `None` (see
    /// [`Pipeline::plan_request_with_progress`]).
    pub waypoints: Vec<Vector3<f64>>,
    /// With waypoints: 0 = stop at every waypoint (each segment planned by `planner`),
    /// > 0 = through the corners, at most this far from each inner waypoint, m.
    pub blend_radius: f64,
}

impl TransportRequest {
    /// `distance` m along +x with everything else from the configuration.
    pub fn new(distance: f64) -> TransportRequest {
        TransportRequest {
            distance,
            direction: None,
            object_id: None,
            object: None,
            planner: None,
            start_joint_positions: None,
            limits: None,
            sample_time: None,
            forbid_backward_motion: false,
            waypoints: Vec::new(),
            blend_radius: 0.0,
        }
    }

    /// The same request for the configured object `id`.
    pub fn with_object_id(self, id: &str) -> TransportRequest {
        TransportRequest { object_id: Some(id.to_string()), ..self }
    }

    /// The same request for an object given by its parameters.
    pub fn with_object(self, object: ObjectModel) -> TransportRequest {
        TransportRequest { object: Some(object), ..self }
    }

    /// The same request with planner `kind`.
    pub fn with_planner(self, kind: PlannerKind) -> TransportRequest {
        TransportRequest { planner: Some(kind), ..self }
    }

    /// The same request along `direction` (base frame).
    pub fn with_direction(self, direction: Unit<Vector3<f64>>) -> TransportRequest {
        TransportRequest { direction: Some(direction), ..self }
    }

    /// The same request from joint positions `q` (rad).
    pub fn with_start(self, q: [f64; JOINTS]) -> TransportRequest {
        TransportRequest { start_joint_positions: Some(q), ..self }
    }

    /// The same request with tray limits `limits`.
    pub fn with_limits(self, limits: MotionLimits) -> TransportRequest {
        TransportRequest { limits: Some(limits), ..self }
    }

    /// The same request sampled every `sample_time` s.
    pub fn with_sample_time(self, sample_time: f64) -> TransportRequest {
        TransportRequest { sample_time: Some(sample_time), ..self }
    }
}

/// A request resolved against the configuration and checked: what gets planned.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedRequest {
    /// The object's id (`custom` for an object given by its parameters without an id).
    pub object_id: String,
    /// The planning problem.
    pub problem: Problem,
    /// The planner.
    pub planner: PlannerKind,
    /// The start configuration, if the request gave one.
    pub start: Option<[f64; JOINTS]>,
    /// A path request's waypoints and blend radius (then `problem.task.distance` is 0 and only
    /// the object, limits and sample time of `problem` apply); `None` for a line.
    pub path: Option<PathRequest>,
}

/// The stage a long request is in, for feedback.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Running the planner.
    Planning,
    /// Converting to joint space (and fitting the joint limits).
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
    /// The object id used (the default's id if the request left it empty; `custom` for an
    /// object given by its parameters).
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

/// The configured robot and limits, ready to serve requests. Cheap to share across threads.
#[derive(Debug, Clone)]
pub struct Pipeline {
    config: Config,
    robot: Robot,
}

impl Pipeline {
    /// Builds the pipeline from a configuration.
    pub fn new(config: Config) -> Result<Pipeline, Error> {
        let robot = config.robot()?;
        conditions::validate(&config)?;
        Ok(Pipeline { config, robot })
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The robot with its tray.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// Plans a request from its own start (or the configured start configuration).
    pub fn plan(&self, request: &TransportRequest) -> Result<TransportPlan, Error> {
        self.plan_with_progress(request, None, &mut |_, _| true)
    }

    /// Plans a request. `current_joints` is the latest measured configuration, the start when
    /// the request gives none. `on_progress` gets the phase and progress; returning false
    /// cancels ([`Error::Cancelled`]).
    pub fn plan_with_progress(
        &self,
        request: &TransportRequest,
        current_joints: Option<&[f64; JOINTS]>,
        on_progress: &mut dyn FnMut(Phase, Progress) -> bool,
    ) -> Result<TransportPlan, Error> {
        let started = std::time::Instant::now();
        let resolved = self.resolve(request)?;
        if resolved.path.is_some() {
            return Err(Error::input("waypoints", "a path request: plan it with Pipeline::plan_request_with_progress (or plan_path_with_progress)"));
        }
        let ResolvedRequest { object_id, problem, planner: kind, .. } = resolved;
        let start = resolved.start.or(current_joints.copied()).unwrap_or_else(|| self.robot.start_configuration());
        let plan = plan_valid(kind, &problem, &mut |p| on_progress(Phase::Planning, p))?;
        if !on_progress(Phase::Kinematics, Progress { fraction: 0.0, steps_expanded: 0 }) {
            return Err(Error::Cancelled);
        }
        let conditions = self.joint_conditions(&problem.object);
        let conditions = conditions.as_ref();
        // Converted whole, then checked (the checked conversion's errors, in its order: the
        // start's position limits first): a plan that breaks a joint limit hands its joint
        // trajectory to the fit, which predicts from it.
        self.robot.check_start(&start)?;
        let checked = self.robot.joint_trajectory_unchecked(&start, &plan.trajectory).map(|jt| {
            let check = self.check_converted(conditions, &start, &jt);
            (jt, check)
        });
        let (problem, plan, joint_trajectory, limit_scale) = match checked {
            Ok((jt, (Ok(()), _))) => (problem, plan, jt, None),
            Ok((jt, (Err(e), usage))) if e.is_dynamic_joint_limit() && self.config.kinematics.fit_joint_limits => {
                let unscaled = fit::Unscaled { joints: &jt, conditions_usage: usage };
                let (problem, plan, jt, scale) = self.fit_to_joint_limits(kind, &problem, &plan, &start, conditions, e, Some(unscaled), on_progress)?;
                (problem, plan, jt, Some(scale))
            }
            Ok((_, (Err(e), _))) => return Err(e.into()),
            Err(e) => return Err(e),
        };
        on_progress(Phase::Kinematics, Progress { fraction: 1.0, steps_expanded: 0 });
        Ok(TransportPlan { object_id, problem, plan, joint_trajectory, start, limit_scale, total_time: started.elapsed().as_secs_f64() })
    }

    /// The request resolved against the configuration, every field checked once; errors name
    /// the request field and the limit.
    pub fn resolve(&self, request: &TransportRequest) -> Result<ResolvedRequest, Error> {
        let config = &self.config;
        let planner = request.planner.unwrap_or(config.default_planner);
        let (object_id, object) = match (&request.object, &request.object_id) {
            (Some(o), id) => (id.clone().unwrap_or_else(|| "custom".to_string()), *o),
            (None, id) => {
                let id = id.as_deref().unwrap_or(&config.default_object);
                let o = config.objects.get(id).ok_or_else(|| {
                    FieldError::new(
                        "object_id",
                        format!(
                            "unknown object `{id}` (configured: {}; or give the object's parameters)",
                            config.objects.keys().cloned().collect::<Vec<_>>().join(", ")
                        ),
                    )
                })?;
                (id.to_string(), *o)
            }
        };
        let direction = request.direction.map_or_else(Vector3::x, |d| d.into_inner());
        let path = path::resolve_path(request, planner)?;
        let problem = Problem {
            object,
            limits: request.limits.unwrap_or(config.limits),
            task: Task { distance: if path.is_some() { 0.0 } else { request.distance }, direction },
            sample_time: request.sample_time.unwrap_or(config.sample_time),
            options: PlanOptions { forbid_backward_motion: request.forbid_backward_motion, dp_grid: config.dp },
        };
        match path {
            None => problem.validate()?,
            Some(_) => path::validate_path_problem(&problem)?,
        }
        if let Some(q) = &request.start_joint_positions {
            let names = self.robot.joint_names();
            if let Some(i) = q.iter().position(|x| !x.is_finite()) {
                return Err(Error::input("start_joint_positions", format!("{} is {} (must be finite, rad)", names[i], q[i])));
            }
        }
        Ok(ResolvedRequest { object_id, problem, planner, start: request.start_joint_positions, path })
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
        if let Some(fit) = self.fit_summary() {
            s.push_str("; ");
            s.push_str(&fit);
        }
        s
    }
    /// The joint limit that bound the plan when it was fitted to the joint limits (the one the
    /// fitted plan comes closest to: joint, kind, time, peak use), `None` when the plan on the
    /// tray's limits alone fitted the robot.
    pub fn binding_joint_limit(&self) -> Option<LimitUsage> {
        self.limit_scale.as_ref().and_then(|l| l.closest)
    }

    /// When the plan was fitted to the joint limits: the scaled tray limits, the limit that
    /// bound the fit and what the unscaled plan broke (part of the ROS response message).
    pub fn fit_summary(&self) -> Option<String> {
        let l = self.limit_scale.as_ref()?;
        let m = &self.problem.limits;
        let bound = l.closest.map_or(String::new(), |u| {
            let name = self.joint_trajectory.joint_names.get(u.joint_number - 1).cloned().unwrap_or_default();
            format!(
                "; bound by joint {} ({name}) {} at {:.0} % of its limit (t = {:.3} s)",
                u.joint_number,
                u.kind.name(),
                100.0 * u.ratio,
                u.time
            )
        });
        let slower = if l.unscaled_duration > 0.0 {
            format!(
                "; {:.3} s, {:.1} % longer than on the tray's limits alone ({:.3} s)",
                self.plan.duration(),
                100.0 * (self.plan.duration() / l.unscaled_duration - 1.0),
                l.unscaled_duration
            )
        } else {
            String::new()
        };
        Some(format!(
            "tray limits scaled to fit the joint limits: j_max {:.0} m/s^3, a_max {:.3} m/s^2, v_max {:.3} m/s, j_rm {:.0} rad/s^3, alpha_rm {:.3} rad/s^2, omega_rm {:.3} rad/s ({} candidates{bound}{slower}; unscaled: {})",
            m.jerk_max,
            m.acceleration_max,
            m.velocity_max,
            m.rotation_jerk_max,
            m.rotation_acceleration_max,
            m.rotation_velocity_max,
            l.candidates,
            l.binding
        ))
    }
}
