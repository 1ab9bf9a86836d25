//! The level-tray S-curve baseline.
use super::{PlanError, Problem};
use crate::trajectory::TrayTrajectory;

/// Plans the baseline trajectory.
pub fn plan(_problem: &Problem) -> Result<TrayTrajectory, PlanError> {
    Err(PlanError::Unsupported("scurve planner under construction".into()))
}
