//! The FR3's conditions on a joint trajectory beyond the kinematic box limits that
//! `kinematics` checks (position, velocity, acceleration, jerk):
//!
//! - **position-based velocity limits** (`dynamics.position_based_velocity`, necessary: the
//!   robot aborts a motion that breaks them): `dq_min(q) <= dq <= dq_max(q)` at every
//!   sample, always checked when the model has them (the Panda has none);
//! - **torque limits** (`dynamics.torque_limits`, recommended by Franka) on the link-side
//!   joint torques of the rigid bodies with payload and object ([`super::rnea`]), at every
//!   sample;
//! - **torque-rate limits** (`dynamics.torque_rate_limits`, recommended; necessary for the
//!   torque interface) on the finite difference of consecutive torques,
//!   `(tau[i+1] - tau[i]) / dt`, as jerk is taken from accelerations: the rate over each step
//!   that a controller interpolating the torques would command. The arm holds its gravity
//!   torques at rest before the first and after the last sample, so the steps into the first
//!   and out of the last torque count too.
//!
//! Torque and torque-rate limits are enforced by default (`kinematics.torque_limits:
//! enforce`); `ignore` skips them. Violations are [`KinematicsError::JointLimit`]s with kinds
//! [`LimitKind::PositionVelocity`], [`LimitKind::Torque`] and [`LimitKind::TorqueRate`],
//! naming joint, time (for a rate: the start of the step), value and allowed interval; the
//! first one in time is reported.

// Checks are written `!(lo <= x && x <= hi)` on purpose: NaN fails them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::rnea::ArmModel;
use super::{Payload, PositionVelocityLaw, RobotDynamics};
use crate::kinematics::{JointTrajectory, KinematicsError, LimitCause, LimitKind, LimitUsage, Robot, JOINTS};
use crate::physics::{ObjectModel, GRAVITY};
use crate::trajectory::TrayTrajectory;

/// `kinematics.torque_limits`: whether plans must keep the torque and torque-rate limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TorqueLimitPolicy {
    /// Check them and fit plans to them like the other joint limits (the default).
    #[default]
    Enforce,
    /// Do not check them (position-based velocity limits are still checked).
    Ignore,
}

/// The conditions for one transport (one object on the tray).
#[derive(Debug, Clone)]
pub struct JointConditions {
    model: ArmModel,
    torque: Option<([f64; JOINTS], [f64; JOINTS])>,
    position_velocity: Option<[PositionVelocityLaw; JOINTS]>,
    joint_names: Vec<String>,
}

/// Which part of a trajectory a scan sees.
#[derive(Debug, Clone, Copy)]
struct Part {
    /// It starts with the trajectory's first sample (the step from rest counts).
    starts: bool,
    /// It ends with the last one (the step to rest counts).
    ends: bool,
    /// Check the position-based velocity limits.
    position_velocity: bool,
}

impl Part {
    const WHOLE: Part = Part { starts: true, ends: true, position_velocity: true };
}

/// What broke a torque or torque-rate limit, for the joint-limit fit.
#[derive(Debug, Clone, PartialEq)]
pub enum TorqueCause {
    /// The dynamic part of the broken value, split by its causes (as [`LimitCause`]): the
    /// tray's translation, its rotation, the velocity products (for a rate also the change
    /// of the gravity torques, which comes down with the speed).
    Dynamic(LimitCause),
    /// The gravity torque alone is beyond the limit: no timing fixes it.
    Static(KinematicsError),
}

impl JointConditions {
    /// The conditions of `dynamics` (the arm), `payload` (on the flange; `None` = nothing
    /// but the object) and `object` (on R, which `mount` places on the flange); torque limits
    /// per `policy`.
    pub fn new(
        dynamics: &RobotDynamics,
        payload: Option<&Payload>,
        mount: &Isometry3<f64>,
        object: &ObjectModel,
        policy: TorqueLimitPolicy,
        joint_names: &[String],
    ) -> JointConditions {
        let arm = ArmModel::new(dynamics, mount);
        let arm = payload.map_or(arm.clone(), |p| arm.with_payload(p));
        JointConditions {
            model: arm.with_object(object),
            torque: (policy == TorqueLimitPolicy::Enforce).then_some((dynamics.torque_limits, dynamics.torque_rate_limits)),
            position_velocity: dynamics.position_based_velocity,
            joint_names: joint_names.to_vec(),
        }
    }

    /// The rigid-body model with payload and object.
    pub fn model(&self) -> &ArmModel {
        &self.model
    }

    /// Whether torque and torque-rate limits are checked.
    pub fn checks_torques(&self) -> bool {
        self.torque.is_some()
    }

    /// Link-side joint torques at every point of `trajectory`, N m.
    pub fn torques(&self, trajectory: &JointTrajectory) -> Vec<[f64; JOINTS]> {
        trajectory.points.iter().map(|p| self.model.inverse_dynamics(&p.positions, &p.velocities, &p.accelerations, GRAVITY)).collect()
    }

    /// The first condition `trajectory` breaks, in time.
    pub fn check(&self, trajectory: &JointTrajectory) -> Result<(), KinematicsError> {
        self.check_part(trajectory, Part::WHOLE)
    }

    /// The first torque or torque-rate limit that a part of a trajectory (consecutive
    /// samples, as [`crate::kinematics::Robot::joint_points`] gives them) breaks: the rates
    /// between its samples, and from rest into it when `starts` (it begins with the first
    /// sample) or out of it to rest when `ends`. Position-based velocities are left to the
    /// full check (they see whole turns of a joint). `Some` is a violation the whole
    /// trajectory has as well; `None` proves nothing for the rest of it.
    pub fn probe_torques(&self, part: &JointTrajectory, starts: bool, ends: bool) -> Option<KinematicsError> {
        self.check_part(part, Part { starts, ends, position_velocity: false }).err()
    }

    fn check_part(&self, trajectory: &JointTrajectory, part: Part) -> Result<(), KinematicsError> {
        let mut first = None;
        self.scan(trajectory, part, &mut |kind, j, time, value, lo, hi| {
            if !(lo <= value && value <= hi) {
                first = Some(self.error(j, time, kind, value, lo, hi));
                return false;
            }
            true
        });
        first.map_or(Ok(()), Err)
    }

    /// Peak use of each condition checked (position-based velocity, torque, torque rate):
    /// `ratio` = value / the bound on its side (1 = at the limit).
    pub fn usage(&self, trajectory: &JointTrajectory) -> Vec<LimitUsage> {
        self.check_and_usage(trajectory).1
    }

    /// [`Self::check`] and [`Self::usage`] in one pass (one inverse dynamics per sample instead
    /// of two): the first violation, and the peak use of each condition over the whole
    /// trajectory.
    pub fn check_and_usage(&self, trajectory: &JointTrajectory) -> (Result<(), KinematicsError>, Vec<LimitUsage>) {
        let mut kinds = Vec::new();
        if self.position_velocity.is_some() {
            kinds.push(LimitKind::PositionVelocity);
        }
        if self.torque.is_some() {
            kinds.extend([LimitKind::Torque, LimitKind::TorqueRate]);
        }
        let mut out: Vec<LimitUsage> =
            kinds.iter().map(|&kind| LimitUsage { kind, joint_number: 1, time: 0.0, value: 0.0, ratio: 0.0 }).collect();
        let mut first = None;
        self.scan(trajectory, Part::WHOLE, &mut |kind, j, time, value, lo, hi| {
            if first.is_none() && !(lo <= value && value <= hi) {
                first = Some(self.error(j, time, kind, value, lo, hi));
            }
            let bound = if value >= 0.0 { hi } else { lo };
            let ratio = if value == 0.0 { 0.0 } else if bound == 0.0 { f64::INFINITY } else { value / bound };
            if let Some(u) = out.iter_mut().find(|u| u.kind == kind) {
                if ratio > u.ratio {
                    *u = LimitUsage { kind, joint_number: j + 1, time, value, ratio };
                }
            }
            true
        });
        (first.map_or(Ok(()), Err), out)
    }

    /// Visits every checked value in time order: `(kind, joint, time, value, min, max)`;
    /// stops when `visit` returns false.
    fn scan(&self, trajectory: &JointTrajectory, part: Part, visit: &mut dyn FnMut(LimitKind, usize, f64, f64, f64, f64) -> bool) {
        let pts = &trajectory.points;
        let Some(first) = pts.first() else { return };
        let ts = trajectory.sample_time;
        let laws = if part.position_velocity { self.position_velocity.as_ref() } else { None };
        let mut prev: Option<(f64, [f64; JOINTS])> = None;
        for (i, p) in pts.iter().enumerate() {
            let t = p.time_from_start;
            if let Some((limits, rates)) = &self.torque {
                let tau = self.model.inverse_dynamics(&p.positions, &p.velocities, &p.accelerations, GRAVITY);
                // The step into this sample (from rest before the first one).
                let step = match prev {
                    Some((pt, tau0)) => Some((pt, tau0, t - pt)),
                    None => part.starts.then(|| (0.0, self.model.gravity_torques(&first.positions), ts)),
                };
                if let Some((t0, before, dt)) = step {
                    for j in 0..JOINTS {
                        if !visit(LimitKind::TorqueRate, j, t0, (tau[j] - before[j]) / dt, -rates[j], rates[j]) {
                            return;
                        }
                    }
                }
                if let Some(laws) = laws {
                    for j in 0..JOINTS {
                        let (lo, hi) = laws[j].bounds(p.positions[j]);
                        if !visit(LimitKind::PositionVelocity, j, t, p.velocities[j], lo, hi) {
                            return;
                        }
                    }
                }
                for j in 0..JOINTS {
                    if !visit(LimitKind::Torque, j, t, tau[j], -limits[j], limits[j]) {
                        return;
                    }
                }
                if i + 1 == pts.len() && part.ends {
                    let rest = self.model.gravity_torques(&p.positions);
                    for j in 0..JOINTS {
                        if !visit(LimitKind::TorqueRate, j, t, (rest[j] - tau[j]) / ts, -rates[j], rates[j]) {
                            return;
                        }
                    }
                }
                prev = Some((t, tau));
            } else if let Some(laws) = laws {
                for j in 0..JOINTS {
                    let (lo, hi) = laws[j].bounds(p.positions[j]);
                    if !visit(LimitKind::PositionVelocity, j, t, p.velocities[j], lo, hi) {
                        return;
                    }
                }
            }
        }
    }

    fn error(&self, j: usize, time: f64, kind: LimitKind, value: f64, min: f64, max: f64) -> KinematicsError {
        let joint = self.joint_names.get(j).cloned().unwrap_or_else(|| format!("joint{}", j + 1));
        KinematicsError::JointLimit { joint, number: j + 1, time, kind, value, min, max }
    }

    /// What broke a torque (`kind` [`LimitKind::Torque`], at the sample at `time`) or torque
    /// rate ([`LimitKind::TorqueRate`], over the step starting at `time`) of `joint`
    /// (0-based) on `robot`'s conversion of `tray`: the torque split into the rigid-body
    /// torques of the joint accelerations caused by the tray's translation, by its rotation and
    /// by the velocity products (`M a_translation`, `M a_rotation`, `M a_velocity + C dq`),
    /// plus gravity, which no timing changes. `None` when the sample cannot be evaluated.
    pub fn cause(
        &self,
        robot: &Robot,
        q_start: &[f64; JOINTS],
        tray: &TrayTrajectory,
        kind: LimitKind,
        joint: usize,
        time: f64,
    ) -> Option<TorqueCause> {
        let (limits, _) = self.torque.as_ref()?;
        let n = tray.samples.len();
        if n == 0 || joint >= JOINTS || !(time.is_finite() && tray.sample_time > 0.0) {
            return None;
        }
        let i = ((time / tray.sample_time).round().max(0.0) as usize).min(n - 1);
        // [translation, rotation, velocity products, gravity] of joint `joint` at sample k.
        let parts_at = |k: usize| -> Option<[f64; 4]> {
            let m = robot.motion_parts(q_start, tray, k)?;
            let q = &m.positions;
            let dq: [f64; JOINTS] = std::array::from_fn(|j| m.velocity[0][j] + m.velocity[1][j]);
            let zero = [0.0; JOINTS];
            Some([
                self.model.inverse_dynamics(q, &zero, &m.acceleration[0], 0.0)[joint],
                self.model.inverse_dynamics(q, &zero, &m.acceleration[1], 0.0)[joint],
                self.model.inverse_dynamics(q, &dq, &m.acceleration[2], 0.0)[joint],
                self.model.gravity_torques(q)[joint],
            ])
        };
        match kind {
            LimitKind::Torque => {
                let p = parts_at(i)?;
                let limit = limits[joint];
                if !(p[3].abs() < limit) {
                    let t = tray.samples[i].t;
                    return Some(TorqueCause::Static(self.error(joint, t, LimitKind::Torque, p[3], -limit, limit)));
                }
                Some(TorqueCause::Dynamic(LimitCause { translation: p[0], rotation: p[1], velocity_terms: p[2] }))
            }
            LimitKind::TorqueRate => {
                let ts = tray.sample_time;
                let here = parts_at(i)?;
                // From rest into the first sample: only the accelerations jump (no speed yet).
                let from_rest = [here[0] / ts, here[1] / ts, here[2] / ts];
                let after = if i + 1 < n { parts_at(i + 1)? } else { [0.0, 0.0, 0.0, here[3]] };
                let d: [f64; 4] = std::array::from_fn(|k| (after[k] - here[k]) / ts);
                let step = [d[0], d[1], d[2] + d[3]];
                let sum = |v: &[f64; 3]| v.iter().sum::<f64>().abs();
                let [translation, rotation, velocity_terms] = if i == 0 && sum(&from_rest) > sum(&step) { from_rest } else { step };
                Some(TorqueCause::Dynamic(LimitCause { translation, rotation, velocity_terms }))
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::kinematics::JointPoint;

    fn conditions(policy: TorqueLimitPolicy) -> (Config, JointConditions) {
        let c = Config::default();
        let d = c.robots["fr3"].dynamics.as_ref().unwrap();
        let names: Vec<String> = (1..=7).map(|i| format!("fr3_joint{i}")).collect();
        let jc = JointConditions::new(d, c.tray_mount.payload.as_ref(), &c.tray_mount.isometry(), &c.objects["obj2"], policy, &names);
        (c, jc)
    }

    fn at_rest(q: [f64; JOINTS], n: usize) -> JointTrajectory {
        JointTrajectory {
            joint_names: (1..=7).map(|i| format!("fr3_joint{i}")).collect(),
            sample_time: 0.001,
            points: (0..n)
                .map(|i| JointPoint { time_from_start: i as f64 * 0.001, positions: q, velocities: [0.0; 7], accelerations: [0.0; 7] })
                .collect(),
        }
    }

    #[test]
    fn position_based_velocity_bounds_follow_the_formula() {
        let c = Config::default();
        let laws = c.robots["fr3"].dynamics.as_ref().unwrap().position_based_velocity.unwrap();
        let l = laws[3]; // joint 4: a_up = -0.1458, a_lo = 3.0481
        assert_eq!(l.bounds(-1.5), (-l.v_max, l.v_max));
        // Near the upper limit the positive speed shrinks to 0, the negative one stays.
        let (lo, hi) = l.bounds(-0.16);
        assert!((hi - (-0.3 + (8.0f64 * (-0.1458 + 0.16)).sqrt()).max(0.0)).abs() < 1e-15 && hi < 0.05, "{hi}");
        assert_eq!(lo, -l.v_max);
        assert_eq!(l.bounds(-0.1458).1, 0.0);
        // Near the lower limit the negative speed shrinks.
        let (lo, _) = l.bounds(-3.04);
        assert!((lo - (0.3 - (8.0f64 * (3.0481 - 3.04)).sqrt()).min(0.0)).abs() < 1e-15, "{lo}");
    }

    #[test]
    fn holding_still_keeps_every_condition_and_torque_equals_gravity() {
        let (c, jc) = conditions(TorqueLimitPolicy::Enforce);
        let q = c.robots["fr3"].start_configuration;
        let traj = at_rest(q, 10);
        jc.check(&traj).unwrap();
        let u = jc.usage(&traj);
        assert_eq!(u.iter().map(|u| u.kind).collect::<Vec<_>>(), [LimitKind::PositionVelocity, LimitKind::Torque, LimitKind::TorqueRate]);
        assert_eq!(u[2].ratio, 0.0, "at rest the torque does not change");
        assert!(u[1].ratio > 0.05 && u[1].ratio < 0.6, "{:?}", u[1]);
        assert_eq!(jc.torques(&traj)[3], jc.model().gravity_torques(&q));
    }

    #[test]
    fn violations_name_joint_time_value_and_limit() {
        let (c, jc) = conditions(TorqueLimitPolicy::Enforce);
        let q = c.robots["fr3"].start_configuration;
        // A 20 rad/s^2 step of joint 2 for one sample: M22 * 20 / 1 ms is far beyond 1000 N m/s
        // (and the coupling M12 may break joint 1's limit first: joints are checked in order).
        let mut traj = at_rest(q, 10);
        traj.points[4].accelerations[1] = 20.0;
        let e = jc.check(&traj).unwrap_err();
        match &e {
            KinematicsError::JointLimit { kind: LimitKind::TorqueRate, number, time, value, min, max, joint } => {
                assert!(*number <= 2 && *joint == format!("fr3_joint{number}"), "{e}");
                assert!((time - 0.003).abs() < 1e-12, "the step into sample 4 starts at 3 ms: {time}");
                assert!(value.abs() > 1000.0 && (*min, *max) == (-1000.0, 1000.0), "{e}");
            }
            other => panic!("{other}"),
        }
        let text = e.to_string();
        assert!(text.contains("torque rate limit") && text.contains("N m/s") && text.contains("t = 0.003 s"), "{text}");
        // Ignored torque limits: the same trajectory passes.
        let (_, lenient) = conditions(TorqueLimitPolicy::Ignore);
        lenient.check(&traj).unwrap();
        // Too fast towards joint 4's upper limit: the position-based velocity limit.
        let mut q4 = q;
        q4[3] = -0.17;
        let mut traj = at_rest(q4, 3);
        traj.points[1].velocities[3] = 0.3;
        let e = lenient.check(&traj).unwrap_err();
        assert!(matches!(e, KinematicsError::JointLimit { kind: LimitKind::PositionVelocity, number: 4, .. }), "{e}");
        assert!(e.to_string().contains("position-based velocity limit"), "{e}");
        // A torque beyond the limit: joint 6 given 20 rad/s^2 held (no rate check: ignore it
        // by spreading the ramp) is still caught as a torque.
        let mut traj = at_rest(q, 2000);
        for (k, p) in traj.points.iter_mut().enumerate() {
            p.accelerations[5] = 400.0 * (k as f64 / 1999.0);
        }
        let e = jc.check(&traj).unwrap_err();
        assert!(matches!(e, KinematicsError::JointLimit { kind: LimitKind::Torque, number: 6, .. }), "{e}");
    }
}
