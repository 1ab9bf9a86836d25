//! Tray trajectory -> joint trajectory, sample by sample, with every joint limit checked.
//!
//! ## Per sample
//! - **Target pose.** R moves from its start position `c0` along the unit direction `d` by
//!   `p`; the tray turns by `theta` about the horizontal tilt axis `z x d_h` through R:
//!   `R(t) = Rot(axis, theta) * R0`, `c(t) = c0 + p d`. `(c0, R0)` is the tray pose at the
//!   start configuration, which must be level within the configured tolerance.
//! - **Positions** from the analytical IK on the start configuration's branch, q7 held at its
//!   start value (the redundancy parameter), angles kept in the 2 pi window of the previous
//!   sample: no branch flips mid-trajectory.
//! - **Velocities** from the tray twist `(v d, omega axis)` at R (R is the rotation centre, so
//!   rotation adds no velocity at R) through the 6x6 Jacobian of joints 1-6 (dq7 = 0).
//! - **Accelerations** from `J6 ddq = (a d, alpha axis) - dJ dq` with the analytical `dJ dq`.
//!   Both are exact time derivatives of the IK positions (when the tray samples are exact
//!   derivatives of each other), so they agree with finite differences of the positions up to
//!   the finite-difference error.
//! - **Jerk** is the finite difference of consecutive exact accelerations,
//!   `(ddq[i+1] - ddq[i]) / dt`: the mean jerk over each 1 ms step, which is what a controller
//!   interpolating the commanded accelerations executes. It is exact for the planners'
//!   piecewise-constant tray jerk up to the arm's nonlinearity within one step; third
//!   differences of positions would instead amplify rounding by 1/dt^3. The robot is at rest
//!   before the first and after the last sample, so the steps into the first and out of the
//!   last acceleration count too.
//!
//! ## Limits
//! Position (with `position_margin`), velocity, acceleration and jerk of every joint, plus
//! the velocity implied by each position step (catches any discontinuity). The first
//! violation in time is reported with joint name, number, time, value and bounds.

// Checks are written `!(x <= limit)` on purpose: NaN fails them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{Unit, UnitQuaternion, Vector3, Vector6};

use super::distance;
use super::error::{KinematicsError, LimitKind};
use crate::error::{Error, FieldError};
use super::fk;
use super::ik;
use super::robot::Robot;
use super::{JointPoint, JointTrajectory, JOINTS};
use crate::trajectory::TrayTrajectory;

/// |det J6| below this counts as singular. J6 mixes metres (rows 1-3) and radians; at the
/// default start it is about 1e-2, and velocities blow up as it approaches zero.
pub const SINGULAR_DETERMINANT: f64 = 1e-6;

/// The first IK solution must be this close to the start configuration, rad.
pub const START_MATCH_TOLERANCE: f64 = 1e-6;

/// The peak use of one kind of joint limit over a trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitUsage {
    /// Which limit.
    pub kind: LimitKind,
    /// 1-based joint number with the peak.
    pub joint_number: usize,
    /// Time of the peak, s.
    pub time: f64,
    /// The value at the peak (rad, rad/s, ...). For position: distance to the nearer limit.
    pub value: f64,
    /// |value| / limit (for position: 1 - distance / half the range, so 1 = at the limit).
    pub ratio: f64,
}

impl Robot {
    /// Converts a tray trajectory into a joint trajectory starting at `q_start`, rejecting it
    /// at the first violated joint limit (see the module docs for what is checked).
    pub fn joint_trajectory(&self, q_start: &[f64; JOINTS], tray: &TrayTrajectory) -> Result<JointTrajectory, Error> {
        validate_inputs(q_start, tray)?;
        Ok(self.convert(q_start, tray, true)?)
    }

    /// As [`Robot::joint_trajectory`] but without joint limit checks (IK failures,
    /// singularities and a non-level start are still errors). For studying how close a
    /// trajectory comes to the limits with [`Robot::limit_usage`].
    pub fn joint_trajectory_unchecked(&self, q_start: &[f64; JOINTS], tray: &TrayTrajectory) -> Result<JointTrajectory, Error> {
        validate_inputs(q_start, tray)?;
        Ok(self.convert(q_start, tray, false)?)
    }

    /// Peak usage of the position, velocity, acceleration and jerk limits (jerk as in the
    /// conversion, including the steps from and to rest), in that order.
    pub fn limit_usage(&self, trajectory: &JointTrajectory) -> [LimitUsage; 4] {
        let l = &self.limits;
        let mut out = [LimitKind::Position, LimitKind::Velocity, LimitKind::Acceleration, LimitKind::Jerk]
            .map(|kind| LimitUsage { kind, joint_number: 1, time: 0.0, value: 0.0, ratio: 0.0 });
        let mut update = |k: usize, j: usize, t: f64, value: f64, ratio: f64| {
            if ratio > out[k].ratio {
                out[k] = LimitUsage { kind: out[k].kind, joint_number: j + 1, time: t, value, ratio };
            }
        };
        let pts = &trajectory.points;
        for (i, p) in pts.iter().enumerate() {
            for j in 0..JOINTS {
                let half = 0.5 * (l.position_max[j] - l.position_min[j]);
                let dist = (p.positions[j] - l.position_min[j]).min(l.position_max[j] - p.positions[j]);
                update(0, j, p.time_from_start, dist, 1.0 - dist / half);
                update(1, j, p.time_from_start, p.velocities[j], p.velocities[j].abs() / l.velocity[j]);
                update(2, j, p.time_from_start, p.accelerations[j], p.accelerations[j].abs() / l.acceleration[j]);
                let prev = if i == 0 { 0.0 } else { pts[i - 1].accelerations[j] };
                let dt = if i == 0 { trajectory.sample_time } else { p.time_from_start - pts[i - 1].time_from_start };
                let jerk = (p.accelerations[j] - prev) / dt;
                update(3, j, p.time_from_start, jerk, jerk.abs() / l.jerk[j]);
                if i + 1 == pts.len() {
                    let jerk = -p.accelerations[j] / trajectory.sample_time;
                    update(3, j, p.time_from_start, jerk, jerk.abs() / l.jerk[j]);
                }
            }
        }
        out
    }

    pub(super) fn limit_error(&self, j: usize, time: f64, kind: LimitKind, value: f64, min: f64, max: f64) -> KinematicsError {
        KinematicsError::JointLimit { joint: self.joint_names[j].clone(), number: j + 1, time, kind, value, min, max }
    }

    /// The first joint whose `values` leave the symmetric `limits`.
    pub(super) fn check_symmetric(
        &self,
        kind: LimitKind,
        time: f64,
        values: &[f64; JOINTS],
        limits: &[f64; JOINTS],
    ) -> Result<(), KinematicsError> {
        match (0..JOINTS).find(|&j| !(values[j].abs() <= limits[j])) {
            Some(j) => Err(self.limit_error(j, time, kind, values[j], -limits[j], limits[j])),
            None => Ok(()),
        }
    }

    pub(super) fn check_position(&self, time: f64, q: &[f64; JOINTS]) -> Result<(), KinematicsError> {
        match self.first_position_violation(q, self.settings.position_margin) {
            Some((j, lo, hi)) => Err(self.limit_error(j, time, LimitKind::Position, q[j], lo, hi)),
            None => Ok(()),
        }
    }

    /// Whether the joint velocities, accelerations or jerks of `tray` break a limit at one of
    /// the samples `range`, computed exactly as [`Robot::joint_trajectory`] computes them
    /// (same IK branch and q7, same Jacobian solve; the Jacobian does not depend on the 2 pi
    /// window of the angles, so starting the IK mid-trajectory gives the same values). Jerks
    /// are checked between consecutive samples of the range and into the first / out of the
    /// last sample of the trajectory when the range contains them. Positions are not checked.
    ///
    /// `Some` is a violation the full conversion also has, so the trajectory cannot fit;
    /// `None` proves nothing (no violation there, or the probe could not decide: IK failure,
    /// singularity, a shoulder-singular pose): convert the whole trajectory to be sure. The
    /// joint-limit fitting uses it to reject a candidate scale from a few dozen samples around
    /// where the previous candidate failed instead of converting the trajectory up to there.
    pub fn probe_dynamic_limits(
        &self,
        q_start: &[f64; JOINTS],
        tray: &TrayTrajectory,
        range: std::ops::Range<usize>,
    ) -> Option<KinematicsError> {
        let n = tray.samples.len();
        let range = range.start.min(n)..range.end.min(n);
        if range.is_empty() || validate_inputs(q_start, tray).is_err() {
            return None;
        }
        let ctx = self.context(q_start, tray).ok()?;
        let mut prev: Option<(f64, [f64; JOINTS])> = None;
        for i in range {
            let s = &tray.samples[i];
            let (q, dq, ddq) = self.sample_state(&ctx, s, q_start).ok()?;
            if q[1] == 0.0 {
                return None; // shoulder singular: q1 came from the reference
            }
            let t = s.t;
            let before = prev.or((i == 0).then_some((0.0, [0.0; JOINTS])));
            let checked = self.check_dynamics(i, t, &dq, &ddq, before, tray.sample_time).and_then(|_| {
                if i + 1 == n {
                    self.check_jerk_to_rest(t, &ddq, tray.sample_time)
                } else {
                    Ok(())
                }
            });
            if let Err(e) = checked {
                return Some(e);
            }
            prev = Some((t, ddq));
        }
        None
    }

    /// The joint points of `tray` at the samples `range` (clamped to the trajectory), computed
    /// as [`Robot::joint_trajectory`] computes them (same IK branch and q7, same Jacobian
    /// solve; angles in the 2 pi window of `q_start`, so positions may differ from the full
    /// conversion's by whole turns, which no trigonometric quantity sees). No limits checked;
    /// `None` when a sample cannot be evaluated. For probing conditions that need the joint
    /// state (the torques of `dynamics::JointConditions`) around where a candidate failed.
    pub fn joint_points(&self, q_start: &[f64; JOINTS], tray: &TrayTrajectory, range: std::ops::Range<usize>) -> Option<Vec<JointPoint>> {
        let n = tray.samples.len();
        let range = range.start.min(n)..range.end.min(n);
        if validate_inputs(q_start, tray).is_err() {
            return None;
        }
        let ctx = self.context(q_start, tray).ok()?;
        range
            .map(|i| {
                let s = &tray.samples[i];
                let (q, dq, ddq) = self.sample_state(&ctx, s, q_start).ok()?;
                (q[1] != 0.0).then_some(JointPoint { time_from_start: s.t, positions: q, velocities: dq, accelerations: ddq })
            })
            .collect()
    }

    /// Whether the path of `tray` itself (its positions and tilts, whatever the timing) can
    /// be followed from `q_start`: IK on the start branch, no singularity and the joint
    /// position limits (with the configured margin) at every `stride`-th sample and the last.
    /// An error here is not fixed by moving slower; the joint-limit fitting checks it before
    /// it slows a plan down.
    pub fn check_path(&self, q_start: &[f64; JOINTS], tray: &TrayTrajectory, stride: usize) -> Result<(), Error> {
        validate_inputs(q_start, tray)?;
        let ctx = self.context(q_start, tray)?;
        let n = tray.samples.len();
        let mut reference = *q_start;
        for i in (0..n).step_by(stride.max(1)).chain(std::iter::once(n - 1)) {
            let s = &tray.samples[i];
            let (q, _, _) = self.sample_state(&ctx, s, &reference)?;
            self.check_position(s.t, &q)?;
            reference = q;
        }
        Ok(())
    }

    /// Velocity and acceleration limits at sample `i` (time `t`), and the jerk limit over
    /// the step from `previous` (its time and accelerations; for `i = 0` the rest before the
    /// start, one sample time earlier). No jerk check when `previous` is `None`.
    pub(super) fn check_dynamics(
        &self,
        i: usize,
        t: f64,
        dq: &[f64; JOINTS],
        ddq: &[f64; JOINTS],
        previous: Option<(f64, [f64; JOINTS])>,
        sample_time: f64,
    ) -> Result<(), KinematicsError> {
        let limits = &self.limits;
        self.check_symmetric(LimitKind::Velocity, t, dq, &limits.velocity)?;
        self.check_symmetric(LimitKind::Acceleration, t, ddq, &limits.acceleration)?;
        if let Some((prev_t, prev_acc)) = previous {
            let dt = if i == 0 { sample_time } else { t - prev_t };
            let jerk: [f64; JOINTS] = std::array::from_fn(|j| (ddq[j] - prev_acc[j]) / dt);
            self.check_symmetric(LimitKind::Jerk, if i == 0 { 0.0 } else { prev_t }, &jerk, &limits.jerk)?;
        }
        Ok(())
    }

    /// The jerk limit over the step from the last sample (time `t`) to rest.
    pub(super) fn check_jerk_to_rest(&self, t: f64, ddq: &[f64; JOINTS], sample_time: f64) -> Result<(), KinematicsError> {
        let jerk: [f64; JOINTS] = std::array::from_fn(|j| -ddq[j] / sample_time);
        self.check_symmetric(LimitKind::Jerk, t, &jerk, &self.limits.jerk)
    }

    /// The start pose and IK branch every sample of a conversion uses.
    fn context(&self, q_start: &[f64; JOINTS], tray: &TrayTrajectory) -> Result<Context, KinematicsError> {
        let start_pose = self.tray_pose(q_start);
        let normal = start_pose.rotation * Vector3::z();
        let tilt = normal.z.clamp(-1.0, 1.0).acos();
        if !(tilt <= self.settings.level_tolerance) {
            return Err(KinematicsError::StartNotLevel { tilt, tolerance: self.settings.level_tolerance });
        }
        let branch = ik::branch_of(q_start).map_err(|error| KinematicsError::Ik { time: 0.0, error })?;
        Ok(Context {
            direction: tray.direction.into_inner(),
            axis: tray.tilt_axis(),
            c0: start_pose.translation.vector,
            r0: start_pose.rotation,
            q7: q_start[6],
            branch,
        })
    }

    /// IK at one tray sample (angles in the 2 pi window of `reference`) with the LU of the
    /// 6x6 Jacobian of joints 1-6 at R and the frames, or the singularity.
    fn sample_pose(
        &self,
        ctx: &Context,
        s: &crate::trajectory::TraySample,
        reference: &[f64; JOINTS],
    ) -> Result<SamplePose, KinematicsError> {
        let t = s.t;
        let target = nalgebra::Isometry3::from_parts(
            (ctx.c0 + ctx.direction * s.p).into(),
            UnitQuaternion::from_axis_angle(&ctx.axis, s.theta) * ctx.r0,
        );
        let flange = self.flange_for_tray(&target);
        let q = ik::solve(&flange, ctx.q7, ctx.branch, reference).map_err(|error| KinematicsError::Ik { time: t, error })?;
        let frames = fk::frames(&q);
        let point = frames.flange_position + frames.flange_rotation * self.mount.translation.vector;
        let lu = fk::jacobian6(&frames, &point).lu();
        let determinant = lu.determinant().abs();
        if !(determinant >= SINGULAR_DETERMINANT) {
            return Err(KinematicsError::Singular { time: t, determinant, threshold: SINGULAR_DETERMINANT });
        }
        Ok(SamplePose { q, frames, point, lu })
    }

    /// Joint positions, velocities and accelerations at one tray sample (IK angles in the
    /// 2 pi window of `reference`).
    fn sample_state(
        &self,
        ctx: &Context,
        s: &crate::trajectory::TraySample,
        reference: &[f64; JOINTS],
    ) -> Result<([f64; JOINTS], [f64; JOINTS], [f64; JOINTS]), KinematicsError> {
        let pose = self.sample_pose(ctx, s, reference)?;
        let singular = || KinematicsError::Singular { time: s.t, determinant: 0.0, threshold: SINGULAR_DETERMINANT };
        let twist = stack(&(ctx.direction * s.v), &(ctx.axis.into_inner() * s.omega));
        let dq6 = pose.lu.solve(&twist).ok_or_else(singular)?;
        let dq: [f64; JOINTS] = std::array::from_fn(|j| if j < 6 { dq6[j] } else { 0.0 });
        let bias = fk::jacobian_derivative_times_rate(&pose.frames, &pose.point, &dq);
        let accel = stack(&(ctx.direction * s.a), &(ctx.axis.into_inner() * s.alpha)) - bias;
        let ddq6 = pose.lu.solve(&accel).ok_or_else(singular)?;
        let ddq: [f64; JOINTS] = std::array::from_fn(|j| if j < 6 { ddq6[j] } else { 0.0 });
        Ok((pose.q, dq, ddq))
    }

    /// The joint velocities and accelerations at one tray sample split by what causes them:
    /// the tray's translation (`J^-1 (v d, 0)`, `J^-1 (a d, 0)`), its rotation
    /// (`J^-1 (0, omega axis)`, `J^-1 (0, alpha axis)`) and, for accelerations, the velocity
    /// product term `-J^-1 dJ dq`. The parts sum to [`Self::sample_state`]'s values.
    fn sample_parts(
        &self,
        ctx: &Context,
        s: &crate::trajectory::TraySample,
        reference: &[f64; JOINTS],
    ) -> Result<SampleParts, KinematicsError> {
        let pose = self.sample_pose(ctx, s, reference)?;
        let singular = || KinematicsError::Singular { time: s.t, determinant: 0.0, threshold: SINGULAR_DETERMINANT };
        let zero = Vector3::zeros();
        let axis = ctx.axis.into_inner();
        let solve = |v: Vector6<f64>| -> Result<[f64; JOINTS], KinematicsError> {
            let x = pose.lu.solve(&v).ok_or_else(singular)?;
            Ok(std::array::from_fn(|j| if j < 6 { x[j] } else { 0.0 }))
        };
        let velocity = [solve(stack(&(ctx.direction * s.v), &zero))?, solve(stack(&zero, &(axis * s.omega)))?];
        let dq: [f64; JOINTS] = std::array::from_fn(|j| velocity[0][j] + velocity[1][j]);
        let bias = fk::jacobian_derivative_times_rate(&pose.frames, &pose.point, &dq);
        let acceleration = [
            solve(stack(&(ctx.direction * s.a), &zero))?,
            solve(stack(&zero, &(axis * s.alpha)))?,
            solve(-bias)?,
        ];
        Ok(SampleParts { positions: pose.q, velocity, acceleration })
    }

    /// Where a broken velocity, acceleration or jerk limit of `joint` (0-based) at `time`
    /// comes from: the tray's translation, its rotation, or the velocity product terms of the
    /// arm (see [`LimitCause`]). `time` is as in [`KinematicsError::JointLimit`] (for jerk, the
    /// start of the step). `None` when the sample cannot be evaluated or `kind` is a position.
    pub fn limit_cause(
        &self,
        q_start: &[f64; JOINTS],
        tray: &TrayTrajectory,
        kind: LimitKind,
        joint: usize,
        time: f64,
    ) -> Option<LimitCause> {
        let n = tray.samples.len();
        if validate_inputs(q_start, tray).is_err() || joint >= JOINTS || n == 0 {
            return None;
        }
        let ctx = self.context(q_start, tray).ok()?;
        let i = ((time / tray.sample_time).round().max(0.0) as usize).min(n - 1);
        let parts_at = |k: usize| self.sample_parts(&ctx, &tray.samples[k], q_start).ok();
        let ts = tray.sample_time;
        let (translation, rotation, velocity_terms) = match kind {
            // Torques need the arm's inertia: `dynamics::JointConditions::cause`.
            LimitKind::Position | LimitKind::Torque | LimitKind::TorqueRate => return None,
            LimitKind::Velocity | LimitKind::PositionVelocity => {
                let p = parts_at(i)?;
                (p.velocity[0][joint], p.velocity[1][joint], 0.0)
            }
            LimitKind::Acceleration => {
                let p = parts_at(i)?;
                (p.acceleration[0][joint], p.acceleration[1][joint], p.acceleration[2][joint])
            }
            LimitKind::Jerk => {
                // The step from sample i to i + 1; into the first sample from rest when the
                // first sample's own acceleration jumps, out of the last one to rest.
                let at = |k: usize| parts_at(k).map(|p| [p.acceleration[0][joint], p.acceleration[1][joint], p.acceleration[2][joint]]);
                let (before, after) = if i + 1 < n { (at(i)?, at(i + 1)?) } else { (at(i)?, [0.0; 3]) };
                let d = |k: usize| (after[k] - before[k]) / ts;
                let from_rest = at(0)?;
                let (d0, d1, d2) = (d(0), d(1), d(2));
                // At t = 0 the step from rest may be the one that broke the limit.
                let jump = from_rest.iter().sum::<f64>().abs() / ts;
                if i == 0 && jump > (d0 + d1 + d2).abs() {
                    (from_rest[0] / ts, from_rest[1] / ts, from_rest[2] / ts)
                } else {
                    (d0, d1, d2)
                }
            }
        };
        Some(LimitCause { translation, rotation, velocity_terms })
    }

    /// Joint positions and every joint's velocity and acceleration at sample `i` of `tray`
    /// split by cause as in [`Robot::limit_cause`] (for the torques, which mix all joints'
    /// accelerations through the arm's inertia). `None` when the sample cannot be evaluated.
    pub fn motion_parts(&self, q_start: &[f64; JOINTS], tray: &TrayTrajectory, i: usize) -> Option<MotionParts> {
        if validate_inputs(q_start, tray).is_err() || i >= tray.samples.len() {
            return None;
        }
        let ctx = self.context(q_start, tray).ok()?;
        let p = self.sample_parts(&ctx, &tray.samples[i], q_start).ok()?;
        Some(MotionParts { positions: p.positions, velocity: p.velocity, acceleration: p.acceleration })
    }

    /// The conversion of validated inputs; with `check`, every limit checked afterwards by
    /// [`Robot::check_joint_trajectory`] (the first violation in time, as the module docs say).
    fn convert(
        &self,
        q_start: &[f64; JOINTS],
        tray: &TrayTrajectory,
        check: bool,
    ) -> Result<JointTrajectory, KinematicsError> {
        if check {
            self.check_position(0.0, q_start)?;
        }
        let ctx = self.context(q_start, tray)?;
        let mut points: Vec<JointPoint> = Vec::with_capacity(tray.samples.len());
        let mut prev_q = *q_start;
        for (i, s) in tray.samples.iter().enumerate() {
            let (q, dq, ddq) = match self.sample_state(&ctx, s, &prev_q) {
                Ok(state) => state,
                // A limit broken before the sample that cannot be evaluated comes first.
                Err(e) if check => {
                    self.check_points(q_start, &points, tray.sample_time, false)?;
                    return Err(e);
                }
                Err(e) => return Err(e),
            };
            if i == 0 {
                let difference = distance(&q, q_start);
                if !(difference <= START_MATCH_TOLERANCE) {
                    return Err(KinematicsError::StartMismatch { difference });
                }
            }
            points.push(JointPoint { time_from_start: s.t, positions: q, velocities: dq, accelerations: ddq });
            prev_q = q;
        }
        if check {
            self.check_points(q_start, &points, tray.sample_time, true)?;
        }
        Ok(JointTrajectory { joint_names: self.joint_names.clone(), sample_time: tray.sample_time, points })
    }

    /// The first joint limit that a conversion from `q_start` (as
    /// [`Robot::joint_trajectory_unchecked`] gives it) breaks, in time: exactly the checks of
    /// [`Robot::joint_trajectory`] (positions with the margin, the velocity of each position
    /// step, velocities, accelerations, jerks from and to rest), so converting unchecked and
    /// then checking is the checked conversion, with the trajectory kept for a fit.
    pub fn check_joint_trajectory(&self, q_start: &[f64; JOINTS], trajectory: &JointTrajectory) -> Result<(), KinematicsError> {
        self.check_start(q_start)?;
        self.check_points(q_start, &trajectory.points, trajectory.sample_time, true)
    }

    /// The start configuration's joint position limits: the checked conversion's first check,
    /// before anything about the start pose (a start beyond a limit is reported as that, not as
    /// the tray pose it gives).
    pub fn check_start(&self, q_start: &[f64; JOINTS]) -> Result<(), KinematicsError> {
        self.check_position(0.0, q_start)
    }

    /// The first joint position limit (with the configured margin) that `trajectory` breaks:
    /// what [`Robot::check_path`] checks, on a trajectory already converted (every sample).
    pub fn check_positions(&self, trajectory: &JointTrajectory) -> Result<(), KinematicsError> {
        trajectory.points.iter().try_for_each(|p| self.check_position(p.time_from_start, &p.positions))
    }

    /// The checks of the conversion over `points` (the first at the first sample); `ends`:
    /// they are the whole trajectory, so the jerk to rest after the last counts.
    fn check_points(&self, q_start: &[f64; JOINTS], points: &[JointPoint], sample_time: f64, ends: bool) -> Result<(), KinematicsError> {
        let limits = &self.limits;
        let mut prev_q = *q_start;
        let mut prev_acc = [0.0; JOINTS];
        let mut prev_t = 0.0;
        for (i, p) in points.iter().enumerate() {
            let (t, q) = (p.time_from_start, &p.positions);
            self.check_position(t, q)?;
            if i > 0 {
                let dt = t - prev_t;
                let step: [f64; JOINTS] = std::array::from_fn(|j| (q[j] - prev_q[j]) / dt);
                self.check_symmetric(LimitKind::Velocity, prev_t, &step, &limits.velocity)?;
            }
            self.check_dynamics(i, t, &p.velocities, &p.accelerations, Some((prev_t, prev_acc)), sample_time)?;
            prev_q = *q;
            prev_acc = p.accelerations;
            prev_t = t;
        }
        if ends {
            self.check_jerk_to_rest(prev_t, &prev_acc, sample_time)?;
        }
        Ok(())
    }
}

/// A broken joint rate split by its causes (signed, summing to the joint's value): see
/// [`Robot::limit_cause`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitCause {
    /// From the tray's translation (velocity, acceleration or jerk along the direction).
    pub translation: f64,
    /// From the tray's rotation about the tilt axis.
    pub rotation: f64,
    /// From the arm's velocity products (`-J^-1 dJ dq` and its change): grows with the
    /// squared speed, not with the tray's acceleration.
    pub velocity_terms: f64,
}

struct SamplePose {
    q: [f64; JOINTS],
    frames: fk::Frames,
    point: Vector3<f64>,
    lu: nalgebra::LU<f64, nalgebra::Const<6>, nalgebra::Const<6>>,
}

/// One sample's joint motion split by cause (see [`Robot::motion_parts`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionParts {
    /// Joint positions, rad.
    pub positions: [f64; JOINTS],
    /// Joint velocities from the tray's translation and from its rotation, rad/s.
    pub velocity: [[f64; JOINTS]; 2],
    /// Joint accelerations from the translation, the rotation and the velocity products, rad/s^2.
    pub acceleration: [[f64; JOINTS]; 3],
}

struct SampleParts {
    positions: [f64; JOINTS],
    /// Translation, rotation.
    velocity: [[f64; JOINTS]; 2],
    /// Translation, rotation, velocity products.
    acceleration: [[f64; JOINTS]; 3],
}

/// What every sample of one conversion shares.
struct Context {
    direction: Vector3<f64>,
    axis: Unit<Vector3<f64>>,
    c0: Vector3<f64>,
    r0: UnitQuaternion<f64>,
    q7: f64,
    branch: ik::Branch,
}

fn stack(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

fn validate_inputs(q_start: &[f64; JOINTS], tray: &TrayTrajectory) -> Result<(), FieldError> {
    let invalid = |field: String, message: String| FieldError::new(field, message);
    if let Some(j) = (0..JOINTS).find(|&j| !q_start[j].is_finite()) {
        return Err(invalid(format!("q_start[{j}]"), format!("joint {} is not finite: {}", j + 1, q_start[j])));
    }
    if !(tray.sample_time.is_finite() && tray.sample_time > 0.0) {
        return Err(invalid("tray.sample_time".into(), format!("must be positive, got {}", tray.sample_time)));
    }
    if tray.samples.is_empty() {
        return Err(invalid("tray.samples".into(), "the trajectory has no samples".into()));
    }
    let d = tray.direction.into_inner();
    if !(d.iter().all(|v| v.is_finite()) && (d.norm() - 1.0).abs() < 1e-9) {
        return Err(invalid("tray.direction".into(), format!("must be a finite unit vector, got {d:?}")));
    }
    if !tray.tilt_axis().iter().all(|v| v.is_finite()) {
        return Err(invalid("tray.direction".into(), "is vertical: no horizontal tilt axis".into()));
    }
    let mut prev_t = f64::NEG_INFINITY;
    for (i, s) in tray.samples.iter().enumerate() {
        let fields = [
            ("t", s.t),
            ("p", s.p),
            ("v", s.v),
            ("a", s.a),
            ("theta", s.theta),
            ("omega", s.omega),
            ("alpha", s.alpha),
        ];
        if let Some((name, v)) = fields.iter().find(|(_, v)| !v.is_finite()) {
            return Err(invalid(format!("tray.samples[{i}].{name}"), format!("not finite: {v}")));
        }
        if !(s.t > prev_t) {
            return Err(invalid(format!("tray.samples[{i}].t"), format!("time {} does not increase", s.t)));
        }
        prev_t = s.t;
    }
    Ok(())
}
