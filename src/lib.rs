#![doc = include_str!("../README.md")]
//!
//! ## The library
//!
//! The modules follow the pipeline (see `ARCHITECTURE.md`); the types a user needs are
//! re-exported here:
//!
//! 1. physics: the object on the tray ([`ObjectModel`]) and the vector model of its contact
//!    ([`physics::contact_state`], [`physics::acceleration_bounds`]);
//! 2. the problem ([`Problem`], [`MotionLimits`], [`PlannerKind`]) and the planners
//!    ([`planning`]: sampling, DP, level S-curve) producing a verified [`Plan`] of a
//!    [`TrayTrajectory`] ([`verify()`] re-checks every sample);
//! 3. kinematics: Franka FK / analytical IK ([`kinematics`]) and the tray trajectory -> 1 kHz
//!    [`JointTrajectory`] with every joint limit checked ([`Robot`]);
//! 4. the [`Pipeline`]: one call from a [`TransportRequest`] to a checked [`TransportPlan`];
//! 5. the live [`monitor`] of an executed plan (from measured poses);
//! 6. the ROS 2 node (feature `node`, module `ros`), a thin layer over the pipeline.
//!
//! Everything but `ros` is plain Rust with no ROS in it. SI units and radians everywhere.
//! Errors are one [`Error`] enum; a bad request or configuration field is a [`FieldError`]
//! naming its path.

mod config;
pub mod dynamics;
mod error;
pub mod kinematics;
pub mod monitor;
pub mod physics;
mod path;
mod pipeline;
pub mod planning;
mod problem;
#[cfg(test)]
mod testing;
#[cfg(feature = "node")]
pub mod ros;
mod trajectory;
mod verify;
mod verify_path;

pub use config::{Config, ExecutionSettings, DEFAULT_CONFIG_YAML, NODE_NAME};
pub use error::{Error, FieldError};
pub use kinematics::{JointPoint, JointTrajectory, KinematicsError, LimitKind, Robot, JOINTS};
pub use path::{PathProblem, PathSample, PathTask, PathTrajectory, SEGMENT_MIN, WAYPOINTS_MAX};
pub use physics::ObjectModel;
pub use pipeline::{
    ControllerReference, LimitScale, PathRequest, PathTransportPlan, Phase, Pipeline, PlanPeaks, Planned, ResolvedRequest, TransportPlan,
    TransportRequest,
};
pub use planning::{plan, plan_with_progress, Case, Plan, Progress};
pub use problem::{validate_sample_time, DpGrid, MotionLimits, PlanOptions, PlannerKind, Problem, Task};
pub use trajectory::{TraySample, TrayTrajectory};
pub use verify::{contact_along, verify, VerificationReport, Violation};
pub use verify_path::{spatial_contact_along, verify_path, PathVerificationReport};
