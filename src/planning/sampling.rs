//! The sampling planner (paper Alg. 1, cases A-D).
use super::{Case, PlanError, Problem};
use crate::trajectory::TrayTrajectory;

/// Plans the point-to-point tray trajectory.
pub fn plan(_problem: &Problem) -> Result<(TrayTrajectory, Case), PlanError> {
    Err(PlanError::Unsupported("sampling planner under construction".into()))
}
