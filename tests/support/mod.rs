//! Helpers shared by the integration tests.
#![allow(dead_code)]
pub mod paper_like;
pub mod rng;

use tray_transport::kinematics::KinematicsError;
use tray_transport::LimitKind;

/// Why the arm cannot follow a plan when no slower plan would help: out of reach, a
/// singularity, a joint position limit; `None` for anything else (a rate limit, a torque).
pub fn geometric_refusal(e: &KinematicsError) -> Option<&'static str> {
    match e {
        KinematicsError::Ik { .. } => Some("unreachable"),
        KinematicsError::Singular { .. } => Some("singular"),
        KinematicsError::JointLimit { kind: LimitKind::Position, .. } => Some("position limit"),
        _ => None,
    }
}
