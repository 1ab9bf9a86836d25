//! Fitting a tray plan to the robot's joint limits: when the joint trajectory of a plan
//! breaks a joint velocity, acceleration or jerk limit, the tray's limits come down (below
//! what the plan uses of them) until it fits; see [`Pipeline::fit_to_joint_limits`].

use super::{Phase, Pipeline};
use crate::error::Error;
use crate::dynamics::JointConditions;
use crate::kinematics::{JointTrajectory, KinematicsError, LimitCause, LimitKind, LimitUsage, JOINTS};
use crate::planning::{plan_valid, Plan, Progress};
use crate::planning::dp::Lattice;
use crate::problem::{MotionLimits, PlanOptions, PlannerKind, Problem};
use crate::trajectory::{TraySample, TrayTrajectory};


impl Pipeline {
    /// A plan whose joint trajectory fits the robot, found by lowering the tray's limits
    /// below what the unscaled plan actually uses (its [`PlanPeaks`]), one [`LimitScale`]
    /// factor per tray limit.
    ///
    /// First the path itself must be feasible: no timing gets past an unreachable pose, a
    /// singularity or a joint position limit, and those are refused at once. When the
    /// unscaled plan's whole joint trajectory is given (`unscaled_joints`), the first
    /// candidate has the factors it implies ([`Pipeline::predicted_scale`]), and each
    /// candidate that still breaks a limit is corrected the same way from its own violation
    /// (at most [`PREDICTION_CORRECTIONS`] times).
    /// Otherwise, and after that, each
    /// candidate that breaks a joint velocity, acceleration or jerk limit lowers the
    /// factors of the order that broke (velocity, acceleration or jerk; translational and
    /// rotational together) by what the dominant cause there needs ([`Robot::limit_cause`]:
    /// the tray's translation or rotation; the arm's velocity products come down by slowing
    /// the whole timing instead): enough for that part alone to take the excess at that
    /// sample, with 5 % to spare, at least one [`LIMIT_SCALE_STEP`] (doubling while the
    /// same cause keeps breaking a limit), at most halving. The descent always ends: all
    /// factors towards zero slow every joint rate towards zero. Lowering only what broke
    /// keeps the rest of the plan fast; a few bisection steps between the last failing and
    /// the first fitting factors take back what the last step lowered too much.
    /// The FR3's further conditions ([`JointConditions`]) count like joint limits of the same
    /// time-scaling order ([`LimitKind::time_order`]): a position-based velocity limit as a
    /// velocity, a torque as an acceleration (its inertial part: the rigid-body torque of the
    /// joint accelerations caused by the translation, the rotation and the velocity products;
    /// gravity does not scale, and a gravity torque beyond the limit is refused at once), a
    /// torque rate as a jerk (mostly inertia times jerk: the same split of the torque's change
    /// over the step, the change of the gravity torque counted with the velocity products).
    /// Factors apply to the plan's peaks, not to the nominal limits: on the 1 ms grid a
    /// plan's jerk is often limited by the sampling, not by `j_max` (a level S-curve reaches
    /// its whole acceleration within one sample), so lowering the nominal limit would change
    /// nothing.
    pub(super) fn fit_to_joint_limits(
        &self,
        kind: PlannerKind,
        problem: &Problem,
        unscaled: &Plan,
        start: &[f64; JOINTS],
        conditions: Option<&JointConditions>,
        first_error: KinematicsError,
        unscaled_joints: Option<Unscaled<'_>>,
        on_progress: &mut dyn FnMut(Phase, Progress) -> bool,
    ) -> Result<(Problem, Plan, JointTrajectory, LimitScale), Error> {
        match &unscaled_joints {
            // Converted at every sample already (IK and singularities checked): the positions.
            Some(u) => self.robot.check_positions(u.joints)?,
            // Checked every few samples: a violation between them still fails the final
            // checked conversion of the candidate.
            None => self.robot.check_path(start, &unscaled.trajectory, PATH_CHECK_STRIDE)?,
        }
        // The conditions' peak use on the unscaled plan, evaluated once (the prediction below
        // needs it twice; the kinematic check that failed first did not get that far).
        let unscaled_joints = unscaled_joints.map(|u| Unscaled {
            conditions_usage: u.conditions_usage.or_else(|| conditions.map(|c| c.usage(u.joints))),
            joints: u.joints,
        });
        let mut scale = LimitScale::new(PlanPeaks::of(&unscaled.trajectory), first_error.to_string());
        scale.unscaled_duration = unscaled.duration();
        // A candidate usually breaks a limit where an earlier one did (at the same fraction of
        // its duration): probing the samples around there rejects it without converting the
        // trajectory up to that point. Only the full, checked conversion accepts a candidate.
        let mut failed_at: Vec<f64> = violation_fraction(&first_error, &unscaled.trajectory).into_iter().collect();
        let remember = |failed_at: &mut Vec<f64>, fraction: Option<f64>| {
            if let Some(f) = fraction {
                failed_at.retain(|&g| (g - f).abs() > 1e-3);
                failed_at.insert(0, f);
                failed_at.truncate(PROBE_PLACES);
            }
        };
        // One candidate: plan it, probe it where earlier ones failed, then convert it fully.
        // With the candidate's plan made already.
        let attempt_planned = |scale: &mut LimitScale, failed_at: &mut Vec<f64>, plan: Plan| -> Attempt {
            let candidate = scale.apply(problem);
            let n = plan.trajectory.samples.len().saturating_sub(1);
            let probed = failed_at.iter().find_map(|&f| {
                let centre = (f * n as f64).round() as usize;
                let window = centre.saturating_sub(PROBE_HALF_WINDOW)..centre + PROBE_HALF_WINDOW + 1;
                self.robot
                    .probe_dynamic_limits(start, &plan.trajectory, window.clone())
                    .or_else(|| self.probe_conditions(conditions, start, &plan.trajectory, window))
            });
            let error = match probed {
                Some(e) => e,
                None => match self.checked_joint_trajectory(conditions, start, &plan.trajectory) {
                    Ok((jt, usage)) => return Attempt::Fits(Box::new((candidate, plan, jt, usage))),
                    Err(Error::Kinematics(e)) if e.is_dynamic_joint_limit() => e,
                    // A position limit, an unreachable pose or a singularity on the way that
                    // the sparse path check did not see: no timing fixes the path.
                    Err(e) => return Attempt::Impossible(e),
                },
            };
            remember(failed_at, violation_fraction(&error, &plan.trajectory));
            Attempt::Breaks(error, plan.trajectory)
        };
        let attempt = |scale: &mut LimitScale, failed_at: &mut Vec<f64>| -> Attempt {
            scale.candidates += 1;
            match plan_valid(kind, &scale.apply(problem), &mut |_| true) {
                Ok(plan) => attempt_planned(scale, failed_at, plan),
                Err(_) => Attempt::Unplannable,
            }
        };
        let mut last = Attempt::Breaks(first_error.clone(), unscaled.trajectory.clone());
        // First the factors the joint limits imply, from the unscaled plan's whole joint
        // trajectory: usually that candidate fits, and the descent below is not needed.
        let mut predicted_fit = None;
        let (mut predicting, mut newton_steps) = (false, 0);
        let spare = PREDICTION_SPARE;
        if let Some(u) = &unscaled_joints {
            if let Some(mut predicted) = self.predicted_scale(conditions, start, &unscaled.trajectory, u, &scale, 1.0 - spare)? {
                match attempt(&mut predicted, &mut failed_at) {
                    Attempt::Fits(fit) => {
                        // The bisection's failing end: the factors aimed as far above the limits.
                        let above = self.predicted_scale(conditions, start, &unscaled.trajectory, u, &scale, 1.0 + spare)?;
                        predicted_fit = Some((*fit, predicted, above));
                    }
                    Attempt::Impossible(e) => return Err(e),
                    other => {
                        predicting = true;
                        last = other;
                        scale = predicted;
                    }
                }
            }
        }
        let mut streak = Streak::default();
        let (failing, mut fitted) = if let Some((fit, predicted, above)) = predicted_fit {
            let mut failing = above.unwrap_or_else(|| scale.clone());
            failing.candidates = predicted.candidates;
            (failing, (fit, predicted))
        } else {
            loop {
                let failing = scale.clone();
                match &last {
                    Attempt::Breaks(error, trajectory) => {
                        let cause = self.cause_of(conditions, start, trajectory, error)?;
                        // After a prediction: the same correction from the candidate's own
                        // violation (a few of these converge on the limit from above), then the
                        // stepwise descent if that does not lower the factors enough.
                        let corrected = predicting
                            && newton_steps < PREDICTION_CORRECTIONS
                            && cause.is_some_and(|c| scale.correct_for(error, c, trajectory, 1.0 - spare));
                        if corrected {
                            newton_steps += 1;
                        } else {
                            streak = scale.lower_for(error, cause, trajectory, streak);
                        }
                    }
                    _ => scale.lower_all(1.0 - LIMIT_SCALE_STEP),
                }
                if scale.candidates >= MAX_FIT_CANDIDATES {
                    let error = match last {
                        Attempt::Breaks(e, _) => e,
                        _ => first_error,
                    };
                    return Err(Error::Kinematics(error));
                }
                let fraction = (scale.candidates as f64 / MAX_FIT_CANDIDATES as f64).min(1.0);
                if !on_progress(Phase::Kinematics, Progress { fraction, steps_expanded: scale.candidates }) {
                    return Err(Error::Cancelled);
                }
                last = attempt(&mut scale, &mut failed_at);
                match last {
                    Attempt::Fits(fit) => break (failing, (*fit, scale)),
                    Attempt::Impossible(e) => return Err(e),
                    _ => {}
                }
            }
        };
        // The last step may have lowered more than needed: bisect (geometrically, factor by
        // factor) between the last failing factors and `lower` (factors that fit, or whose plan
        // is no faster than the fit), keeping the fastest fit. A trial whose plan is not a
        // sample shorter than the fit is not converted (a conversion is about half the node's
        // work on the paper task): durations move in whole samples and a higher limit never
        // makes a plan longer, so nothing between the fit and it is faster; the bracket moves up.
        let mut failing = failing;
        let mut lower = fitted.1.clone();
        for _ in 0..FIT_REFINEMENTS {
            let mid = lower.between(&failing);
            if mid.max_ratio(&lower) < 1.0 + LIMIT_SCALE_STEP / 4.0 {
                break;
            }
            let mut trial = mid.clone();
            trial.candidates = fitted.1.candidates + 1;
            fitted.1.candidates = trial.candidates;
            let Ok(plan) = plan_valid(kind, &trial.apply(problem), &mut |_| true) else {
                failing = mid;
                continue;
            };
            if plan.duration() >= fitted.0 .1.duration() - 0.5 * problem.sample_time {
                lower = mid;
                continue;
            }
            match attempt_planned(&mut trial, &mut failed_at, plan) {
                Attempt::Fits(fit) => {
                    lower = trial.clone();
                    fitted = (*fit, trial);
                }
                _ => failing = mid,
            }
        }
        let ((problem, plan, jt, usage), mut scale) = fitted;
        scale.closest = self.closest_limit(&usage, &jt);
        Ok((problem, plan, jt, scale))
    }

    /// The factors that the joint limits imply for the unscaled plan (`tray`, its joint
    /// trajectory `joints`): for every kind of joint limit it breaks, at that kind's peak,
    /// the split of the broken value by its causes ([`Pipeline::cause_of`]) gives the factor
    /// of the tray's translation and rotation of that time-scaling order (both together, as
    /// [`LimitScale::lower_for`] lowers them) that keeps the value [`PREDICTION_SPARE`] below
    /// its limit, the velocity products and gravity as they are. `None` when a peak cannot be
    /// split or the velocity products alone break the limit (then the descent decides).
    fn predicted_scale(
        &self,
        conditions: Option<&JointConditions>,
        start: &[f64; JOINTS],
        tray: &TrayTrajectory,
        joints: &Unscaled<'_>,
        unscaled: &LimitScale,
        aim: f64,
    ) -> Result<Option<LimitScale>, Error> {
        let mut usage: Vec<LimitUsage> = self.robot.limit_usage(joints.joints).into_iter().filter(|u| u.kind != LimitKind::Position).collect();
        match (&joints.conditions_usage, conditions) {
            (Some(u), _) => usage.extend_from_slice(u),
            (None, Some(c)) => usage.extend(c.usage(joints.joints)),
            (None, None) => {}
        }
        let mut scale = unscaled.clone();
        let ts = tray.sample_time;
        for u in usage.iter().filter(|u| u.ratio > 1.0) {
            let limit = u.value.abs() / u.ratio;
            let error_at = |time: f64| KinematicsError::JointLimit {
                joint: self.robot.joint_names()[u.joint_number - 1].clone(),
                number: u.joint_number,
                time,
                kind: u.kind,
                value: u.value,
                min: -limit,
                max: limit,
            };
            // `limit_usage` times a jerk at the end of its step (the step out of the last
            // sample at the last sample too); causes take the start: the split that adds
            // up to the value is the one.
            let times: &[f64] = if u.kind == LimitKind::Jerk { &[(u.time - ts).max(0.0), u.time] } else { &[u.time] };
            let mut best: Option<(f64, LimitCause)> = None;
            for &time in times {
                if let Some(c) = self.cause_of(conditions, start, tray, &error_at(time)).map_err(Error::Kinematics)? {
                    let miss = (c.translation + c.rotation + c.velocity_terms - u.value).abs();
                    if best.map_or(true, |(m, _)| miss < m) {
                        best = Some((miss, c));
                    }
                }
            }
            let Some((_, cause)) = best else { return Ok(None) };
            if !scale.lower_to_fit(u.kind, u.value, limit * aim, cause, tray, u.time) {
                return Ok(None);
            }
        }
        Ok(Some(scale))
    }
}

/// The unscaled plan's joint trajectory, converted whole (unchecked), for the fit's
/// prediction.
pub(super) struct Unscaled<'a> {
    /// The joint trajectory.
    pub joints: &'a JointTrajectory,
    /// The conditions' peak use on it, when they were evaluated.
    pub conditions_usage: Option<Vec<LimitUsage>>,
}

/// Candidates in a row whose broken joint limit had the same cause (limit kind, part of
/// [`LimitCause`]: 0 translation, 1 rotation, 2 velocity products, 3 unknown).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Streak {
    cause: Option<(LimitKind, usize)>,
    length: usize,
}

/// One candidate of the joint-limit fitting.
enum Attempt {
    /// It fits: the scaled problem, its plan, the joint trajectory and the conditions' peak use.
    Fits(Box<(Problem, Plan, JointTrajectory, Vec<LimitUsage>)>),
    /// It breaks a dynamic joint limit (the error and the candidate's tray trajectory).
    Breaks(KinematicsError, TrayTrajectory),
    /// The planner found no plan with these limits.
    Unplannable,
    /// The path cannot be followed at any speed.
    Impossible(Error),
}

/// Where in a trajectory (fraction of its duration) a joint limit was broken.
fn violation_fraction(error: &KinematicsError, trajectory: &TrayTrajectory) -> Option<f64> {
    match error {
        KinematicsError::JointLimit { time, .. } if trajectory.duration() > 0.0 => Some(time / trajectory.duration()),
        _ => None,
    }
}

/// Samples probed on each side of where an earlier candidate broke a joint limit.
pub const PROBE_HALF_WINDOW: usize = 30;
/// How many places of earlier failures are probed.
pub const PROBE_PLACES: usize = 4;
/// How far below each broken joint limit the predicted candidate of the fit aims
/// ([`Pipeline::predicted_scale`]), as a fraction of the limit.
pub const PREDICTION_SPARE: f64 = 0.01;
/// Corrections of a predicted candidate that breaks a limit, from its own violation, before
/// the stepwise descent.
pub const PREDICTION_CORRECTIONS: usize = 4;
/// Bisection steps after the first fitting candidate (each costs one candidate).
pub const FIT_REFINEMENTS: usize = 3;
/// Smallest step of a factor when fitting a plan to the joint limits.
pub const LIMIT_SCALE_STEP: f64 = 0.02;
/// Every how many samples the path of a plan that needs fitting is checked first.
pub const PATH_CHECK_STRIDE: usize = 10;
/// Candidate plans tried at most when fitting to the joint limits. Every candidate lowers a
/// factor by at least [`LIMIT_SCALE_STEP`], doubling while the same cause keeps breaking a
/// limit, so this is never
/// reached on a feasible path (a property test draws requests to check it); reaching it
/// would be a bug, reported with the last violation.
pub const MAX_FIT_CANDIDATES: usize = 200;

/// What a tray plan actually uses of its limits: the peaks of |v|, |a|, the sampled jerk
/// `|a[i+1] - a[i]| / t_s` (from and to rest included) and their rotational twins.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanPeaks {
    /// Peak |v|, m/s.
    pub velocity: f64,
    /// Peak |a|, m/s^2.
    pub acceleration: f64,
    /// Peak sampled |jerk|, m/s^3.
    pub jerk: f64,
    /// Peak |omega|, rad/s.
    pub rotation_velocity: f64,
    /// Peak |alpha|, rad/s^2.
    pub rotation_acceleration: f64,
    /// Peak sampled rotational |jerk|, rad/s^3.
    pub rotation_jerk: f64,
}

impl PlanPeaks {
    /// The peaks of a tray trajectory.
    pub fn of(trajectory: &TrayTrajectory) -> PlanPeaks {
        let ts = trajectory.sample_time;
        let mut p = PlanPeaks::default();
        let (mut prev_a, mut prev_alpha) = (0.0, 0.0);
        for x in &trajectory.samples {
            p.velocity = p.velocity.max(x.v.abs());
            p.acceleration = p.acceleration.max(x.a.abs());
            p.rotation_velocity = p.rotation_velocity.max(x.omega.abs());
            p.rotation_acceleration = p.rotation_acceleration.max(x.alpha.abs());
            p.jerk = p.jerk.max((x.a - prev_a).abs() / ts);
            p.rotation_jerk = p.rotation_jerk.max((x.alpha - prev_alpha).abs() / ts);
            (prev_a, prev_alpha) = (x.a, x.alpha);
        }
        p.jerk = p.jerk.max(prev_a.abs() / ts);
        p.rotation_jerk = p.rotation_jerk.max(prev_alpha.abs() / ts);
        p
    }
}

/// How a plan was slowed to fit the robot's joint limits: one factor (<= 1) per tray
/// limit, on what the unscaled plan used of it ([`PlanPeaks`]).
#[derive(Debug, Clone, PartialEq)]
pub struct LimitScale {
    /// On the peak sampled jerk (`j_max`).
    pub jerk: f64,
    /// On the peak acceleration (`a_max`).
    pub acceleration: f64,
    /// On the peak velocity (`v_max`).
    pub velocity: f64,
    /// On the peak sampled rotational jerk (`j_rm`).
    pub rotation_jerk: f64,
    /// On the peak rotational acceleration (`alpha_rm`).
    pub rotation_acceleration: f64,
    /// On the peak rotational velocity (`omega_rm`).
    pub rotation_velocity: f64,
    /// The joint limit the unscaled plan broke.
    pub binding: String,
    /// The joint limit the fitted plan comes closest to (the one that bound the fit), with
    /// its peak use.
    pub closest: Option<LimitUsage>,
    /// Candidate plans tried.
    pub candidates: usize,
    /// What the unscaled plan used.
    pub peaks: PlanPeaks,
    /// Duration of the unscaled plan (on the tray's limits alone), s.
    pub unscaled_duration: f64,
}

impl LimitScale {
    fn new(peaks: PlanPeaks, binding: String) -> LimitScale {
        LimitScale {
            jerk: 1.0,
            acceleration: 1.0,
            velocity: 1.0,
            rotation_jerk: 1.0,
            rotation_acceleration: 1.0,
            rotation_velocity: 1.0,
            binding,
            closest: None,
            candidates: 0,
            peaks,
            unscaled_duration: 0.0,
        }
    }

    fn factors_mut(&mut self) -> [&mut f64; 6] {
        [
            &mut self.jerk,
            &mut self.acceleration,
            &mut self.velocity,
            &mut self.rotation_jerk,
            &mut self.rotation_acceleration,
            &mut self.rotation_velocity,
        ]
    }

    fn factors(&self) -> [f64; 6] {
        [self.jerk, self.acceleration, self.velocity, self.rotation_jerk, self.rotation_acceleration, self.rotation_velocity]
    }

    /// Factor by factor, the geometric mean of `self` and `other`.
    fn between(&self, other: &LimitScale) -> LimitScale {
        let mut mid = self.clone();
        for (f, o) in mid.factors_mut().into_iter().zip(other.factors()) {
            *f = (*f * o).sqrt();
        }
        mid
    }

    /// The largest factor-by-factor ratio between `self` and `other` (>= 1).
    fn max_ratio(&self, other: &LimitScale) -> f64 {
        self.factors().iter().zip(other.factors()).fold(1.0f64, |m, (a, b)| m.max(a / b).max(b / a))
    }

    /// All factors times `step`.
    fn lower_all(&mut self, step: f64) {
        self.slow_down(step, 3.0);
    }

    /// Slows everything as a timing longer by `1 / step^(1/order)` would: velocities by
    /// `step^(1/order)`, accelerations by its square, jerks by its cube (order 1: velocity
    /// limits, 2: acceleration, 3: jerk).
    fn slow_down(&mut self, step: f64, order: f64) {
        let k = step.powf(1.0 / order);
        for (f, power) in [
            (&mut self.velocity, 1),
            (&mut self.rotation_velocity, 1),
            (&mut self.acceleration, 2),
            (&mut self.rotation_acceleration, 2),
            (&mut self.jerk, 3),
            (&mut self.rotation_jerk, 3),
        ] {
            *f *= k.powi(power);
        }
    }

    /// Lowers what caused `error` (a broken joint limit of `trajectory`, the last candidate):
    /// the factor of the tray quantity behind the largest part of the broken value, so that
    /// this part alone would take the excess at that sample (with 5 % to spare), or by
    /// [`LIMIT_SCALE_STEP`] doubled for every earlier candidate in a row that broke a limit for
    /// the same cause (`streak`), whichever is more; the arm's velocity products come down by
    /// slowing the whole timing. Returns the new streak.
    fn lower_for(
        &mut self,
        error: &KinematicsError,
        cause: Option<LimitCause>,
        trajectory: &TrayTrajectory,
        streak: Streak,
    ) -> Streak {
        let KinematicsError::JointLimit { kind, value, min, max, time, .. } = error else {
            self.lower_all(1.0 - LIMIT_SCALE_STEP);
            return Streak::default();
        };
        let kind = &kind.time_order();
        let limit = if *value >= 0.0 { *max } else { -*min };
        let excess = (value.abs() - limit).max(0.0);
        let order = match kind {
            LimitKind::Velocity => 1.0,
            LimitKind::Acceleration => 2.0,
            // Jerk (what `time_order` leaves is velocity, acceleration, jerk or position).
            _ => 3.0,
        };
        // The part that carries the broken value (same sign, largest); 3 = unknown.
        let parts = cause.map(|c| [c.translation, c.rotation, c.velocity_terms]);
        let (part, size) = parts
            .and_then(|p| {
                (0..3).filter(|&k| p[k] * value.signum() > 0.0).max_by(|&a, &b| p[a].abs().total_cmp(&p[b].abs())).map(|k| (k, p[k].abs()))
            })
            .unwrap_or((3, value.abs()));
        let cause = (*kind, part);
        let streak = if streak.cause == Some(cause) { Streak { cause: Some(cause), length: streak.length + 1 } } else { Streak { cause: Some(cause), length: 1 } };
        let escalated = 1.0 - LIMIT_SCALE_STEP * f64::from(1u32 << (streak.length - 1).min(5));
        let step = (1.0 - 1.05 * excess / size).min(escalated).clamp(0.5, 1.0 - LIMIT_SCALE_STEP);
        if part >= 2 {
            // Velocity products (velocity squared for accelerations, velocity times
            // acceleration for jerks) or no cause known: slow the timing.
            self.slow_down(step, order);
        } else {
            let ts = trajectory.sample_time;
            let s = &trajectory.samples;
            let i = ((time / ts).round().max(0.0) as usize).min(s.len().saturating_sub(1));
            let next = |f: fn(&TraySample) -> f64| s.get(i + 1).map_or(0.0, f);
            // The tray quantity at that sample and the peak it is a factor of.
            let (here, peak, factor) = match (kind, part) {
                (LimitKind::Velocity, 0) => (s[i].v.abs(), self.peaks.velocity, self.velocity),
                (LimitKind::Velocity, _) => (s[i].omega.abs(), self.peaks.rotation_velocity, self.rotation_velocity),
                (LimitKind::Acceleration, 0) => (s[i].a.abs(), self.peaks.acceleration, self.acceleration),
                (LimitKind::Acceleration, _) => (s[i].alpha.abs(), self.peaks.rotation_acceleration, self.rotation_acceleration),
                (_, 0) => ((next(|x| x.a) - s[i].a).abs() / ts, self.peaks.jerk, self.jerk),
                (_, _) => ((next(|x| x.alpha) - s[i].alpha).abs() / ts, self.peaks.rotation_jerk, self.rotation_jerk),
            };
            let wanted = if peak > 0.0 { here * step / peak } else { factor * step };
            let k = step.min(wanted / factor).max(0.5);
            // Both factors of this order come down together: the other part shapes the plan
            // too, and lowering only the dominant one gave slower fits (docs/node.md).
            let (translational, rotational) = match kind {
                LimitKind::Velocity => (&mut self.velocity, &mut self.rotation_velocity),
                LimitKind::Acceleration => (&mut self.acceleration, &mut self.rotation_acceleration),
                _ => (&mut self.jerk, &mut self.rotation_jerk),
            };
            *translational *= k;
            *rotational *= k;
        }
        streak
    }

    /// [`Self::lower_to_fit`] for `error`, a limit broken by `trajectory` (a candidate), aimed
    /// at `aim` times the limit: true when that lowered a factor by at least 0.1 % (else the
    /// stepwise descent takes over, which always ends).
    fn correct_for(&mut self, error: &KinematicsError, cause: LimitCause, trajectory: &TrayTrajectory, aim: f64) -> bool {
        let KinematicsError::JointLimit { kind, value, min, max, time, .. } = error else { return false };
        let limit = if *value >= 0.0 { *max } else { -*min };
        let before: f64 = self.factors().iter().product();
        self.lower_to_fit(*kind, *value, limit * aim, cause, trajectory, *time) && self.factors().iter().product::<f64>() < before * 0.999
    }

    /// Lowers the factors of `kind`'s time-scaling order so that a value of `value` (limit
    /// `limit`, at `time` of the unscaled `trajectory`), split as `cause`, falls
    /// [`PREDICTION_SPARE`] below its limit when its translational and rotational parts come
    /// down with the tray's quantity there, what remains (velocity products, gravity) staying;
    /// as a factor on the plan's peak (the quantity at `time` may be below it), never above
    /// what an earlier kind asked, at most halving. False when the tray's parts cannot take
    /// the excess (they carry less than it, or the other way).
    fn lower_to_fit(&mut self, kind: LimitKind, value: f64, limit: f64, cause: LimitCause, trajectory: &TrayTrajectory, time: f64) -> bool {
        let sign = value.signum();
        let (t, r, v) = (cause.translation, cause.rotation, cause.velocity_terms);
        let rest = value - (t + r + v);
        let inertial = t + r;
        if !(inertial * sign > 0.0) {
            return false;
        }
        let k = (sign * limit - rest - v) / inertial;
        if !(k > 0.0) {
            return false;
        }
        let k = k.clamp(0.5, 1.0 / 0.9);
        let kind = kind.time_order();
        let ts = trajectory.sample_time;
        let s = &trajectory.samples;
        let i = ((time / ts).round().max(0.0) as usize).min(s.len().saturating_sub(1));
        let step = |f: fn(&TraySample) -> f64| {
            let after = s.get(i).map_or(0.0, f);
            let before = if i == 0 { 0.0 } else { f(&s[i - 1]) };
            (after - before).abs() / ts
        };
        let translational = t * sign >= r * sign;
        let (here, peak) = match (kind, translational) {
            (LimitKind::Velocity, true) => (s[i].v.abs(), self.peaks.velocity),
            (LimitKind::Velocity, false) => (s[i].omega.abs(), self.peaks.rotation_velocity),
            (LimitKind::Acceleration, true) => (s[i].a.abs(), self.peaks.acceleration),
            (LimitKind::Acceleration, false) => (s[i].alpha.abs(), self.peaks.rotation_acceleration),
            (_, true) => (step(|x| x.a).max(step_after(s, i, |x| x.a, ts)), self.peaks.jerk),
            (_, false) => (step(|x| x.alpha).max(step_after(s, i, |x| x.alpha, ts)), self.peaks.rotation_jerk),
        };
        let m = if peak > 0.0 { (k * here / peak).clamp(0.5 * k, k) } else { k }.min(1.0);
        let (translational, rotational) = match kind {
            LimitKind::Velocity => (&mut self.velocity, &mut self.rotation_velocity),
            LimitKind::Acceleration => (&mut self.acceleration, &mut self.rotation_acceleration),
            _ => (&mut self.jerk, &mut self.rotation_jerk),
        };
        *translational = translational.min(m);
        *rotational = rotational.min(m);
        true
    }

    /// The problem with these factors applied to the unscaled plan's peaks (a limit the plan
    /// does not use, e.g. the rotation limits of a level S-curve, stays as it is).
    pub fn apply(&self, problem: &Problem) -> Problem {
        let l = problem.limits;
        let p = &self.peaks;
        let cap = |nominal: f64, factor: f64, peak: f64| if factor < 1.0 && peak > 0.0 { nominal.min(factor * peak) } else { nominal };
        let limits = MotionLimits {
            jerk_max: cap(l.jerk_max, self.jerk, p.jerk),
            acceleration_max: cap(l.acceleration_max, self.acceleration, p.acceleration),
            velocity_max: cap(l.velocity_max, self.velocity, p.velocity),
            rotation_jerk_max: cap(l.rotation_jerk_max, self.rotation_jerk, p.rotation_jerk),
            rotation_acceleration_max: cap(l.rotation_acceleration_max, self.rotation_acceleration, p.rotation_acceleration),
            rotation_velocity_max: cap(l.rotation_velocity_max, self.rotation_velocity, p.rotation_velocity),
            ..l
        };
        // Lower limits cut nodes off the DP's lattice; they must not refine it.
        let dp_grid = Lattice::grid_for_lowered_limits(&problem.options.dp_grid, &l, &limits, problem.sample_time);
        Problem { limits, options: PlanOptions { dp_grid, ..problem.options }, ..*problem }
    }
}


/// The sampled jerk of `f` over the step from sample `i` to the next (to rest after the last).
fn step_after(s: &[TraySample], i: usize, f: fn(&TraySample) -> f64, ts: f64) -> f64 {
    let next = s.get(i + 1).map_or(0.0, f);
    (next - s.get(i).map_or(0.0, f)).abs() / ts
}
