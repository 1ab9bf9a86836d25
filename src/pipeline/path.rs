//! Path requests (issue #15): a [`TransportRequest`] with `waypoints` is planned through
//! the path planners ([`crate::planning::path`]), converted to joints along the 3-D path
//! ([`crate::Robot::path_joint_trajectory`]) and checked against every joint limit and the
//! FR3's conditions, as a line plan is.
//!
//! What a path request means (checked once, in [`Pipeline::resolve`]):
//! - the path starts where R (the tray's top-surface centre) is at the start configuration
//!   and passes through every waypoint in order (base frame, m); the last is the goal;
//! - `distance` must be 0 and `direction` `None`: the waypoints alone say where to go (a
//!   request with both is refused rather than one of them silently ignored);
//! - `blend_radius` 0 = stop, at rest and level, at every waypoint, every segment planned by
//!   the requested planner ([`plan_stop_at_waypoints`]); > 0 = through the corners
//!   ([`plan_through_corners`], the sampling law along the path), so `planner` must then be
//!   `None` or `sampling`;
//! - `forbid_backward_motion` is refused (the through-corners law already never moves back;
//!   the stop-at-waypoints chain plans every segment with the planner's defaults).
//!
//! **Joint limits.** The joint trajectory of the whole path is checked against every joint
//! limit (position, velocity, acceleration, jerk) and the FR3's conditions (position-based
//! velocity, torque, torque rate) as a line's is. When a rate limit breaks (and
//! `kinematics.fit_joint_limits` is on), the path's geometry is checked first (IK,
//! singularities, joint positions: refused at once, no timing fixes them); then the path is
//! replanned with *all* tray limits scaled as a slower time law would use them (`v_max`,
//! `omega_rm` by `k`; `a_max`, `alpha_rm` by `k^2`; `j_max`, `j_rm` by `k^3`; `theta_max`
//! kept), `k` lowered in steps of 0.8 until the joints fit and then bisected up (4 steps). This
//! uniform scale is not the line fit of `fit.rs` (one factor per limit, by cause), which
//! works on a straight-line plan only; [`PathFit`] reports it.

use nalgebra::{Isometry3, Vector3};

use super::{Phase, Pipeline, ResolvedRequest, TransportPlan, TransportRequest};
use crate::error::{Error, FieldError};
use crate::kinematics::{JointTrajectory, JOINTS};
use crate::path::{PathProblem, PathTask, SEGMENT_MIN, WAYPOINTS_MAX};
use crate::physics::ObjectModel;
use crate::planning::path::{plan_stop_at_waypoints, plan_through_corners, PathPlan};
use crate::planning::Progress;
use crate::problem::{validate_sample_time, MotionLimits, PlannerKind, Problem, DISTANCE_MAX};

/// A path request's own fields, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct PathRequest {
    /// Positions of R to pass, base frame, m; the last is the goal.
    pub waypoints: Vec<Vector3<f64>>,
    /// 0 = stop at every waypoint, > 0 = through the corners, m.
    pub blend_radius: f64,
}

/// A planned, verified transport along a path.
#[derive(Debug, Clone)]
pub struct PathTransportPlan {
    /// The object id used.
    pub object_id: String,
    /// The path problem as solved (its `path.start` is R at the start configuration).
    pub problem: PathProblem,
    /// The tray's path plan with its 3-D verification report.
    pub plan: PathPlan,
    /// The planner: the requested one for stop-at-every-waypoint; `sampling` through corners.
    pub planner: PlannerKind,
    /// The joint trajectory of the whole path.
    pub joint_trajectory: JointTrajectory,
    /// Start configuration used, rad.
    pub start: [f64; JOINTS],
    /// Tray pose (R) at the start configuration.
    pub start_pose: Isometry3<f64>,
    /// Set when the tray limits were scaled to fit the joint limits (`problem.limits` are the
    /// scaled ones).
    pub fit: Option<PathFit>,
    /// Wall time of the whole request, s.
    pub total_time: f64,
}

impl PathTransportPlan {
    /// Duration, s.
    pub fn duration(&self) -> f64 {
        self.plan.duration()
    }

    /// How the corners were taken: "through corners" or "stop at every waypoint".
    pub fn mode(&self) -> &'static str {
        if self.plan.blended {
            "through corners"
        } else {
            "stop at every waypoint"
        }
    }

    /// A one-line summary for logs and the ROS response message.
    pub fn summary(&self) -> String {
        let r = &self.plan.report;
        let fit = self.fit.as_ref().map_or(String::new(), |f| {
            format!(
                "; tray limits scaled by {:.3} (v_max, omega_rm x k; a_max, alpha_rm x k^2; j_max, j_rm x k^3) to fit the joint limits ({} candidates; unscaled: {})",
                f.scale, f.candidates, f.unscaled
            )
        });
        format!(
            "{} path plan for {}: {} waypoints, {:.3} m, {} (blend radius {} m), {:.4} s, planned in {:.2} ms, min margin {:.3}, max |centre of pressure| {:.2} mm",
            self.planner,
            self.object_id,
            self.problem.path.waypoints.len(),
            self.problem.path.polyline_length(),
            self.mode(),
            self.problem.path.blend_radius,
            self.duration(),
            self.total_time * 1e3,
            r.min_margin,
            r.max_pressure_center_distance * 1e3
        ) + &fit
    }
}

/// How a path plan was fitted to the joint limits: the uniform scale of the tray limits.
#[derive(Debug, Clone, PartialEq)]
pub struct PathFit {
    /// `k`: `v_max`, `omega_rm` times `k`, `a_max`, `alpha_rm` times `k^2`, `j_max`, `j_rm`
    /// times `k^3`.
    pub scale: f64,
    /// What the plan with the requested limits broke.
    pub unscaled: String,
    /// Plans tried (the unscaled one included).
    pub candidates: usize,
}

/// The tray limits scaled by `k` as a slower time law uses them.
fn scaled(limits: &MotionLimits, k: f64) -> MotionLimits {
    MotionLimits {
        velocity_max: limits.velocity_max * k,
        acceleration_max: limits.acceleration_max * k * k,
        jerk_max: limits.jerk_max * k * k * k,
        rotation_velocity_max: limits.rotation_velocity_max * k,
        rotation_acceleration_max: limits.rotation_acceleration_max * k * k,
        rotation_jerk_max: limits.rotation_jerk_max * k * k * k,
        tilt_max: limits.tilt_max,
    }
}

/// Step of the descending scan of the fit's scale.
const FIT_STEP: f64 = 0.8;
/// Smallest scale the fit tries.
const FIT_SCALE_MIN: f64 = 0.05;
/// Bisection steps after the scan.
const FIT_BISECTIONS: usize = 4;

/// A line or a path plan: what [`Pipeline::plan_request_with_progress`] returns.
#[derive(Debug, Clone)]
pub enum Planned {
    /// A straight-line transport.
    Line(TransportPlan),
    /// A transport along a path of waypoints.
    Path(PathTransportPlan),
}

impl Planned {
    /// The joint trajectory.
    pub fn joint_trajectory(&self) -> &JointTrajectory {
        match self {
            Planned::Line(p) => &p.joint_trajectory,
            Planned::Path(p) => &p.joint_trajectory,
        }
    }

    /// The object id.
    pub fn object_id(&self) -> &str {
        match self {
            Planned::Line(p) => &p.object_id,
            Planned::Path(p) => &p.object_id,
        }
    }

    /// The object.
    pub fn object(&self) -> ObjectModel {
        match self {
            Planned::Line(p) => p.problem.object,
            Planned::Path(p) => p.problem.object,
        }
    }

    /// Start configuration used, rad.
    pub fn start(&self) -> [f64; JOINTS] {
        match self {
            Planned::Line(p) => p.start,
            Planned::Path(p) => p.start,
        }
    }

    /// Tray plan duration, s.
    pub fn duration(&self) -> f64 {
        match self {
            Planned::Line(p) => p.plan.duration(),
            Planned::Path(p) => p.duration(),
        }
    }

    /// Length travelled by R, m (the distance of a line, the polyline length of a path).
    pub fn length(&self) -> f64 {
        match self {
            Planned::Line(p) => p.problem.task.distance,
            Planned::Path(p) => p.problem.path.polyline_length(),
        }
    }
}

/// The path part of a request, checked: `None` for a line. Everything that does not need the
/// start configuration is checked here (count, finite points, segments between waypoints,
/// blend radius, the fields a path excludes); the first segment, the elevation of every
/// segment and the path's length are checked when the start is known
/// ([`PathTask::validate`], same field names).
pub(super) fn resolve_path(request: &TransportRequest, planner: PlannerKind) -> Result<Option<PathRequest>, Error> {
    let b = request.blend_radius;
    if request.waypoints.is_empty() {
        if b != 0.0 {
            return Err(Error::input("blend_radius", format!("needs waypoints (a straight line has no corners), got {b}")));
        }
        return Ok(None);
    }
    let w = &request.waypoints;
    if w.len() > WAYPOINTS_MAX {
        return Err(Error::input("waypoints", format!("at most {WAYPOINTS_MAX} points, got {}", w.len())));
    }
    for (i, p) in w.iter().enumerate() {
        if !p.iter().all(|x| x.is_finite()) {
            return Err(Error::input(format!("waypoints[{i}]"), format!("must be a finite point, got [{}, {}, {}] m", p.x, p.y, p.z)));
        }
        if i > 0 {
            let len = (p - w[i - 1]).norm();
            if len < SEGMENT_MIN {
                return Err(Error::input(
                    format!("waypoints[{i}]"),
                    format!("is {len:.2e} m from waypoints[{}], less than the {SEGMENT_MIN} m a segment needs", i - 1),
                ));
            }
        }
    }
    if !(b.is_finite() && (0.0..=DISTANCE_MAX).contains(&b)) {
        return Err(Error::input("blend_radius", format!("must be a finite number in [0, {DISTANCE_MAX}] m, got {b}")));
    }
    if request.distance != 0.0 {
        return Err(Error::input(
            "distance",
            format!("must be 0 with waypoints (the waypoints give the path and its goal), got {}", request.distance),
        ));
    }
    if let Some(d) = request.direction {
        return Err(Error::input("direction", format!("must be zero with waypoints, got [{}, {}, {}]", d.x, d.y, d.z)));
    }
    if request.forbid_backward_motion {
        return Err(Error::input("forbid_backward_motion", "is not supported with waypoints (must be false)"));
    }
    if b > 0.0 && request.planner.is_some_and(|k| k != PlannerKind::Sampling) {
        return Err(Error::input(
            "planner",
            format!(
                "`{}` cannot plan through corners: with blend_radius > 0 the path uses the sampling law (give `sampling` or none), or set blend_radius 0 to stop at every waypoint with `{}`",
                planner, planner
            ),
        ));
    }
    Ok(Some(PathRequest { waypoints: w.clone(), blend_radius: b }))
}

/// The object, limits and sample time of a path request's problem (its task is unused).
pub(super) fn validate_path_problem(problem: &Problem) -> Result<(), FieldError> {
    problem.object.validate().map_err(|e| e.within("object"))?;
    problem.limits.validate().map_err(|e| e.within("limits"))?;
    validate_sample_time(problem.sample_time)
}

impl TransportRequest {
    /// A path through `waypoints` (base frame, m) from where R is at the start, with
    /// `blend_radius` (m, 0 = stop at every waypoint); everything else from the configuration.
    pub fn path(waypoints: Vec<Vector3<f64>>, blend_radius: f64) -> TransportRequest {
        TransportRequest { waypoints, blend_radius, ..TransportRequest::new(0.0) }
    }
}

impl Pipeline {
    /// Plans a line or a path request (a path when it has waypoints); as
    /// [`Pipeline::plan_with_progress`].
    pub fn plan_request_with_progress(
        &self,
        request: &TransportRequest,
        current_joints: Option<&[f64; JOINTS]>,
        on_progress: &mut dyn FnMut(Phase, Progress) -> bool,
    ) -> Result<Planned, Error> {
        if request.waypoints.is_empty() && request.blend_radius == 0.0 {
            self.plan_with_progress(request, current_joints, on_progress).map(Planned::Line)
        } else {
            self.plan_path_with_progress(request, current_joints, on_progress).map(Planned::Path)
        }
    }

    /// Plans a path request from its own start (or the configured start configuration).
    pub fn plan_path(&self, request: &TransportRequest) -> Result<PathTransportPlan, Error> {
        self.plan_path_with_progress(request, None, &mut |_, _| true)
    }

    /// Plans a path request: the path planner, then the joint trajectory of the whole path
    /// with every joint limit and the FR3's conditions checked (see the module docs).
    pub fn plan_path_with_progress(
        &self,
        request: &TransportRequest,
        current_joints: Option<&[f64; JOINTS]>,
        on_progress: &mut dyn FnMut(Phase, Progress) -> bool,
    ) -> Result<PathTransportPlan, Error> {
        let started = std::time::Instant::now();
        let resolved = self.resolve(request)?;
        let ResolvedRequest { object_id, problem, planner, start, path } = resolved;
        let Some(path) = path else {
            return Err(Error::input("waypoints", "must hold at least one point (the goal) for a path request"));
        };
        let start = start.or(current_joints.copied()).unwrap_or_else(|| self.robot.start_configuration());
        let start_pose = self.robot.tray_pose(&start);
        let problem = PathProblem {
            object: problem.object,
            limits: problem.limits,
            path: PathTask { start: start_pose.translation.vector, waypoints: path.waypoints, blend_radius: path.blend_radius },
            sample_time: problem.sample_time,
        };
        problem.validate()?;
        if !on_progress(Phase::Planning, Progress { fraction: 0.0, steps_expanded: 0 }) {
            return Err(Error::Cancelled);
        }
        let attempt = |problem: &PathProblem| -> Result<(PathPlan, PlannerKind, JointTrajectory), Error> {
            let (plan, kind) = if problem.path.blend_radius > 0.0 {
                (plan_through_corners(problem)?, PlannerKind::Sampling)
            } else {
                (plan_stop_at_waypoints(planner, problem)?, planner)
            };
            let jt = self.checked_path_joint_trajectory(&start, problem, &plan)?;
            Ok((plan, kind, jt))
        };
        let (problem, (plan, planner, joint_trajectory), fit) = match attempt(&problem) {
            Ok(done) => (problem, done, None),
            Err(e) if e.is_dynamic_joint_limit() && self.config.kinematics.fit_joint_limits => {
                if !on_progress(Phase::Kinematics, Progress { fraction: 0.0, steps_expanded: 0 }) {
                    return Err(Error::Cancelled);
                }
                self.fit_path(&start, problem, e, &attempt, on_progress)?
            }
            Err(e) if e.is_dynamic_joint_limit() => {
                return Err(Error::Infeasible(format!("the path's joint trajectory breaks a joint limit: {e} (kinematics.fit_joint_limits is off)")))
            }
            Err(e) => return Err(e),
        };
        on_progress(Phase::Kinematics, Progress { fraction: 1.0, steps_expanded: 0 });
        Ok(PathTransportPlan {
            object_id,
            problem,
            plan,
            planner,
            joint_trajectory,
            start,
            start_pose,
            fit,
            total_time: started.elapsed().as_secs_f64(),
        })
    }

    /// The uniform-scale fit (module docs): the geometry first, then the scale scan and its
    /// bisection. `unscaled` is what the plan with the requested limits broke.
    #[allow(clippy::type_complexity)]
    fn fit_path(
        &self,
        start: &[f64; JOINTS],
        problem: PathProblem,
        unscaled: Error,
        attempt: &dyn Fn(&PathProblem) -> Result<(PathPlan, PlannerKind, JointTrajectory), Error>,
        on_progress: &mut dyn FnMut(Phase, Progress) -> bool,
    ) -> Result<(PathProblem, (PathPlan, PlannerKind, JointTrajectory), Option<PathFit>), Error> {
        // The geometry (IK, singularities, joint positions) of the unscaled plan: no timing
        // fixes it. The scaled plans follow the same path with a different lean, so they are
        // checked again by their own conversion.
        let first = if problem.path.blend_radius > 0.0 { plan_through_corners(&problem)? } else { plan_stop_at_waypoints(PlannerKind::Sampling, &problem)? };
        let geometry = self.robot.path_joint_trajectory_unchecked(start, &first.trajectory)?;
        self.check_path_positions(&geometry)?;
        let mut candidates = 1;
        let with_scale = |k: f64| PathProblem { limits: scaled(&problem.limits, k), ..problem.clone() };
        let mut k = 1.0;
        let mut best: Option<(f64, PathProblem, (PathPlan, PlannerKind, JointTrajectory))> = None;
        while k * FIT_STEP >= FIT_SCALE_MIN {
            k *= FIT_STEP;
            candidates += 1;
            if !on_progress(Phase::Kinematics, Progress { fraction: 0.5 * (1.0 - k), steps_expanded: candidates }) {
                return Err(Error::Cancelled);
            }
            let p = with_scale(k);
            if let Ok(done) = attempt(&p) {
                best = Some((k, p, done));
                break;
            }
        }
        let Some((mut lo, mut p, mut done)) = best else {
            return Err(Error::Infeasible(format!(
                "the path's joint trajectory breaks a joint limit: {unscaled}; no tray limit scale down to {FIT_SCALE_MIN} fits the joint limits"
            )));
        };
        let mut hi = lo / FIT_STEP;
        for _ in 0..FIT_BISECTIONS {
            let mid = 0.5 * (lo + hi);
            candidates += 1;
            if !on_progress(Phase::Kinematics, Progress { fraction: 0.9, steps_expanded: candidates }) {
                return Err(Error::Cancelled);
            }
            let q = with_scale(mid);
            match attempt(&q) {
                Ok(d) => {
                    (lo, p, done) = (mid, q, d);
                }
                Err(_) => hi = mid,
            }
        }
        Ok((p, done, Some(PathFit { scale: lo, unscaled: unscaled.to_string(), candidates })))
    }

    /// The joint positions of `jt` within the position limits less the configured margin.
    fn check_path_positions(&self, jt: &JointTrajectory) -> Result<(), Error> {
        let l = self.robot.limits();
        let margin = self.robot.settings().position_margin;
        for pt in &jt.points {
            for j in 0..JOINTS {
                let (lo, hi) = (l.position_min[j] + margin, l.position_max[j] - margin);
                let q = pt.positions[j];
                if !(lo <= q && q <= hi) {
                    return Err(Error::Kinematics(crate::kinematics::KinematicsError::JointLimit {
                        joint: self.robot.joint_names()[j].clone(),
                        number: j + 1,
                        time: pt.time_from_start,
                        kind: crate::kinematics::LimitKind::Position,
                        value: q,
                        min: lo,
                        max: hi,
                    }));
                }
            }
        }
        Ok(())
    }

    /// The joint trajectory of `plan` with the kinematic limits and the FR3's conditions
    /// checked.
    fn checked_path_joint_trajectory(&self, start: &[f64; JOINTS], problem: &PathProblem, plan: &PathPlan) -> Result<JointTrajectory, Error> {
        let jt = self.robot.path_joint_trajectory(start, &plan.trajectory)?;
        if let Some(c) = self.joint_conditions(&problem.object) {
            c.check(&jt)?;
        }
        Ok(jt)
    }
}
