//! A tray path ([`PathTrajectory`]: R's 3-D position and the tilt vector) -> joint trajectory,
//! sample by sample, with the same joint limit checks as a straight line
//! (`joint_trajectory.rs`).
//!
//! ## Per sample
//! - **Target pose.** R at the sample's position (base frame); the tray's orientation is
//!   `exp([phi]x) R0`, the tilt vector's rotation ([`crate::physics::spatial::tilt_rotation`])
//!   applied to the start orientation `R0`, which must be level within the configured
//!   tolerance (on a straight line this is exactly the line's `Rot(z x d_h, theta) R0`).
//! - **Positions** from the analytical IK on the start configuration's branch with q7 held at
//!   its start value, each angle in the 2 pi window of the previous sample.
//! - **Velocities** from the twist `(v, omega)` at R, `omega = J_l(phi) dphi/dt`, through the
//!   6x6 Jacobian of joints 1-6; **accelerations** from `J6 ddq = (a, alpha) - dJ dq`,
//!   `alpha = J_l ddphi + dJ_l dphi` ([`crate::physics::spatial::angular_motion`]);
//!   **jerk** as on a line: the difference of consecutive accelerations over one step,
//!   including the steps from and to rest.
//!
//! ## Limits
//! Position (with `position_margin`), velocity (also the one implied by each position step),
//! acceleration and jerk of every joint; the first violation in time is reported with joint
//! name, number, time, value and bounds. The torque conditions (`dynamics::JointConditions`)
//! take the joint trajectory as it is and are applied by the pipeline.

// Checks are written `!(x <= limit)` on purpose: NaN fails them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{Isometry3, Vector3, Vector6};

use super::distance;
use super::error::{KinematicsError, LimitKind};
use super::fk;
use super::ik;
use super::joint_trajectory::{SINGULAR_DETERMINANT, START_MATCH_TOLERANCE};
use super::robot::Robot;
use super::{JointPoint, JointTrajectory, JOINTS};
use crate::error::{Error, FieldError};
use crate::path::{PathSample, PathTrajectory};
use crate::physics::spatial::{angular_motion, tilt_rotation};

impl Robot {
    /// The tray pose of path sample `s` for a path that starts at the tray pose `start`
    /// (level): R at `s.position`, orientation `exp([phi]x) * start.rotation`.
    pub fn path_tray_pose(&self, start: &Isometry3<f64>, s: &PathSample) -> Isometry3<f64> {
        Isometry3::from_parts(s.position.into(), tilt_rotation(&s.tilt) * start.rotation)
    }

    /// Converts a tray path into a joint trajectory starting at `q_start`, rejecting it at the
    /// first violated joint limit (see the module docs). The path's first sample must be where
    /// R is at `q_start` (it is the planners' start).
    pub fn path_joint_trajectory(&self, q_start: &[f64; JOINTS], path: &PathTrajectory) -> Result<JointTrajectory, Error> {
        validate_path_inputs(q_start, path)?;
        Ok(self.convert_path(q_start, path, true)?)
    }

    /// As [`Robot::path_joint_trajectory`] without the joint limit checks (IK failures,
    /// singularities and a non-level start are still errors).
    pub fn path_joint_trajectory_unchecked(&self, q_start: &[f64; JOINTS], path: &PathTrajectory) -> Result<JointTrajectory, Error> {
        validate_path_inputs(q_start, path)?;
        Ok(self.convert_path(q_start, path, false)?)
    }

    fn convert_path(&self, q_start: &[f64; JOINTS], path: &PathTrajectory, check: bool) -> Result<JointTrajectory, KinematicsError> {
        if check {
            self.check_position(0.0, q_start)?;
        }
        let start = self.tray_pose(q_start);
        let normal = start.rotation * Vector3::z();
        let tilt = normal.z.clamp(-1.0, 1.0).acos();
        if !(tilt <= self.settings.level_tolerance) {
            return Err(KinematicsError::StartNotLevel { tilt, tolerance: self.settings.level_tolerance });
        }
        let branch = ik::branch_of(q_start).map_err(|error| KinematicsError::Ik { time: 0.0, error })?;
        let q7 = q_start[6];
        let limits = self.limits;
        let mut points: Vec<JointPoint> = Vec::with_capacity(path.samples.len());
        let mut prev_q = *q_start;
        let mut prev_acc = [0.0; JOINTS];
        let mut prev_t = 0.0;
        for (i, s) in path.samples.iter().enumerate() {
            let t = s.t;
            let (q, dq, ddq) = self.path_sample_state(&start, s, q7, branch, &prev_q)?;
            if i == 0 {
                let difference = distance(&q, q_start);
                if !(difference <= START_MATCH_TOLERANCE) {
                    return Err(KinematicsError::StartMismatch { difference });
                }
            }
            if check {
                self.check_position(t, &q)?;
                if i > 0 {
                    let dt = t - prev_t;
                    let step: [f64; JOINTS] = std::array::from_fn(|j| (q[j] - prev_q[j]) / dt);
                    self.check_symmetric(LimitKind::Velocity, prev_t, &step, &limits.velocity)?;
                }
                self.check_dynamics(i, t, &dq, &ddq, Some((prev_t, prev_acc)), path.sample_time)?;
            }
            points.push(JointPoint { time_from_start: t, positions: q, velocities: dq, accelerations: ddq });
            prev_q = q;
            prev_acc = ddq;
            prev_t = t;
        }
        if check {
            self.check_jerk_to_rest(prev_t, &prev_acc, path.sample_time)?;
        }
        Ok(JointTrajectory { joint_names: self.joint_names.clone(), sample_time: path.sample_time, points })
    }

    /// Joint positions, velocities and accelerations at one path sample.
    fn path_sample_state(
        &self,
        start: &Isometry3<f64>,
        s: &PathSample,
        q7: f64,
        branch: ik::Branch,
        reference: &[f64; JOINTS],
    ) -> Result<([f64; JOINTS], [f64; JOINTS], [f64; JOINTS]), KinematicsError> {
        let t = s.t;
        let target = self.path_tray_pose(start, s);
        let flange = self.flange_for_tray(&target);
        let q = ik::solve(&flange, q7, branch, reference).map_err(|error| KinematicsError::Ik { time: t, error })?;
        let frames = fk::frames(&q);
        let point = frames.flange_position + frames.flange_rotation * self.mount.translation.vector;
        let lu = fk::jacobian6(&frames, &point).lu();
        let determinant = lu.determinant().abs();
        if !(determinant >= SINGULAR_DETERMINANT) {
            return Err(KinematicsError::Singular { time: t, determinant, threshold: SINGULAR_DETERMINANT });
        }
        let singular = || KinematicsError::Singular { time: t, determinant: 0.0, threshold: SINGULAR_DETERMINANT };
        let (omega, alpha) = angular_motion(&s.tilt, &s.tilt_rate, &s.tilt_acceleration);
        let dq6 = lu.solve(&stack(&s.velocity, &omega)).ok_or_else(singular)?;
        let dq: [f64; JOINTS] = std::array::from_fn(|j| if j < 6 { dq6[j] } else { 0.0 });
        let bias = fk::jacobian_derivative_times_rate(&frames, &point, &dq);
        let ddq6 = lu.solve(&(stack(&s.acceleration, &alpha) - bias)).ok_or_else(singular)?;
        let ddq: [f64; JOINTS] = std::array::from_fn(|j| if j < 6 { ddq6[j] } else { 0.0 });
        Ok((q, dq, ddq))
    }
}

fn stack(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

fn validate_path_inputs(q_start: &[f64; JOINTS], path: &PathTrajectory) -> Result<(), FieldError> {
    if let Some(j) = (0..JOINTS).find(|&j| !q_start[j].is_finite()) {
        return Err(FieldError::new(format!("q_start[{j}]"), format!("joint {} is not finite: {}", j + 1, q_start[j])));
    }
    if !(path.sample_time.is_finite() && path.sample_time > 0.0) {
        return Err(FieldError::new("path.sample_time", format!("must be positive, got {}", path.sample_time)));
    }
    if path.samples.is_empty() {
        return Err(FieldError::new("path.samples", "the path has no samples"));
    }
    let mut prev_t = f64::NEG_INFINITY;
    for (i, s) in path.samples.iter().enumerate() {
        let finite = s.t.is_finite()
            && [s.position, s.velocity, s.acceleration].iter().all(|v| v.iter().all(|x| x.is_finite()))
            && [s.tilt, s.tilt_rate, s.tilt_acceleration].iter().all(|v| v.iter().all(|x| x.is_finite()));
        if !finite {
            return Err(FieldError::new(format!("path.samples[{i}]"), "not finite"));
        }
        if !(s.t > prev_t) {
            return Err(FieldError::new(format!("path.samples[{i}].t"), format!("time {} does not increase", s.t)));
        }
        prev_t = s.t;
    }
    Ok(())
}
