//! The ROS 2 node (feature `node`): a thin layer over the pipeline ([`crate::Pipeline`]) built on
//! `ros2-client` (no ROS installation needed).
//!
//! - [`messages`]: serde mirrors of the interfaces, in IDL order (checked by a test).
//! - [`convert`]: messages <-> pipeline types.
//! - [`params`]: command line (`--params-file`, `--ros-args ...`) and environment.
//! - [`state`]: `/tray_state`, `/object_state` from previews or `/joint_states`.
//! - [`service`], [`action`]: `/plan_transport` as a service and as an action.
//! - [`execute`]: running a plan on a FollowJointTrajectory controller, watched by the
//!   library's [`crate::monitor`] through [`state`].
//! - [`node`]: DDS context, QoS, wiring, signals.

pub mod action;
pub mod convert;
pub mod execute;
pub mod memory;
pub mod messages;
pub mod node;
pub mod params;
pub mod service;
pub mod state;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use crate::pipeline::{Phase, Pipeline, Planned};
use crate::planning::Progress;
use crate::Error;

/// What a planning request needs from the node, shared by the service and the action.
pub struct Core {
    /// The pipeline (cheap to share across threads).
    pub pipeline: Arc<Pipeline>,
    /// State topics' shared state (current joints, previews).
    pub hub: state::SharedHub,
    /// `frame_id` of published messages.
    pub frame_id: String,
    /// Publishes the last successful plan on `/tray_trajectory`.
    pub publish_trajectory: Box<dyn Fn(messages::JointTrajectory) + Send + Sync>,
    /// Request counter for the log.
    pub requests: AtomicU64,
    /// The FollowJointTrajectory controller that `execute` goals run on.
    pub controller: Option<Arc<execute::Controller>>,
    /// Requests in flight; gives freed memory back to the OS when the node goes idle.
    pub trimmer: Arc<memory::Trimmer>,
}

/// A planning outcome: the response, and the plan when it succeeded.
pub struct Outcome {
    /// The response (for the service; the action converts it to its result).
    pub response: messages::PlanTransportResponse,
    /// The plan (a line's or a path's), for previews and execution.
    pub plan: Option<Arc<Planned>>,
    /// True when the request was cancelled.
    pub cancelled: bool,
}

impl Outcome {
    /// Publishes a successful plan on `/tray_trajectory` (callers do it after answering,
    /// so the reply does not queue behind a second copy of a large trajectory).
    pub fn publish(&self, core: &Core) {
        if self.plan.is_some() {
            (core.publish_trajectory)(self.response.trajectory.clone());
        }
    }
}

impl Core {
    /// Plans one request on a blocking thread (so long DP requests never block the node).
    /// `on_progress` is called from that thread; `cancel` is polled by the planner and by
    /// this future, which returns promptly after a cancel even if the planner does not poll.
    pub async fn plan(
        self: &Arc<Self>,
        origin: &str,
        request: messages::PlanTransportRequest,
        cancel: Arc<AtomicBool>,
        on_progress: Box<dyn FnMut(Phase, Progress) + Send>,
    ) -> Outcome {
        let n = self.requests.fetch_add(1, Ordering::SeqCst) + 1;
        let started = Instant::now();
        self.trimmer.begin();
        let outcome = self.plan_inner(n, started, origin, request, cancel, on_progress).await;
        if self.trimmer.end() {
            let trimmer = Arc::clone(&self.trimmer);
            smol::spawn(smol::unblock(move || {
                let took = trimmer.trim();
                let (in_use, free) = memory::heap_bytes().unwrap_or_default();
                log::debug!(
                    "malloc_trim after request {n}: {:.2} ms, heap in use {:.2} MiB, free {:.2} MiB",
                    took.as_secs_f64() * 1e3,
                    in_use as f64 / 1048576.0,
                    free as f64 / 1048576.0
                );
            }))
            .detach();
        }
        outcome
    }

    async fn plan_inner(
        self: &Arc<Self>,
        n: u64,
        started: Instant,
        origin: &str,
        request: messages::PlanTransportRequest,
        cancel: Arc<AtomicBool>,
        on_progress: Box<dyn FnMut(Phase, Progress) + Send>,
    ) -> Outcome {
        let planner_name = if request.planner.is_empty() {
            self.pipeline.config().default_planner.name().to_string()
        } else {
            request.planner.clone()
        };
        let include_samples = request.include_tray_samples;
        let result: Result<Planned, Error> = match convert::to_transport_request(&request) {
            Err(e) => Err(e),
            Ok(treq) => {
                let pipeline = Arc::clone(&self.pipeline);
                let current = self.hub.current_joints();
                let flag = Arc::clone(&cancel);
                let mut on_progress = on_progress;
                let work = smol::unblock(move || {
                    // A panicking planner must not leave the caller without an answer.
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        pipeline.plan_request_with_progress(&treq, current.as_ref(), &mut |phase, progress| {
                            on_progress(phase, progress);
                            !flag.load(Ordering::SeqCst)
                        })
                    }))
                    .unwrap_or_else(|panic| {
                        let what = panic
                            .downcast_ref::<&str>()
                            .map(|s| s.to_string())
                            .or_else(|| panic.downcast_ref::<String>().cloned())
                            .unwrap_or_default();
                        log::error!("the pipeline panicked: {what}");
                        Err(Error::Internal(format!("the planner panicked: {what}")))
                    })
                });
                let watch = async {
                    while !cancel.load(Ordering::SeqCst) {
                        smol::Timer::after(std::time::Duration::from_millis(10)).await;
                    }
                    Err(Error::Cancelled)
                };
                smol::future::or(work, watch).await
            }
        };
        let planning_time = started.elapsed().as_secs_f64();
        let cancelled = cancel.load(Ordering::SeqCst) || matches!(result, Err(Error::Cancelled));
        match result {
            Ok(plan) if !cancelled => {
                let start_position = self.pipeline.robot().tray_pose(&plan.start()).translation.vector;
                let response = convert::planned_to_response(&plan, &start_position, planning_time, include_samples, &self.frame_id);
                let what = match &plan {
                    Planned::Line(_) => "distance",
                    Planned::Path(_) => "path",
                };
                log::info!(
                    "request {n} ({origin}): planner={} object={} {what}={:.3} m -> ok, duration={:.4} s, planning_time={:.2} ms, {} points",
                    response.planner,
                    plan.object_id(),
                    plan.length(),
                    response.duration,
                    planning_time * 1e3,
                    response.trajectory.points.len()
                );
                self.hub.set_object(plan.object_id(), plan.object());
                Outcome { response, plan: Some(Arc::new(plan)), cancelled: false }
            }
            _ if cancelled => {
                log::info!(
                    "request {n} ({origin}): planner={planner_name} distance={:.3} m -> cancelled after {:.2} ms",
                    request.distance,
                    planning_time * 1e3
                );
                let e = Error::Cancelled;
                Outcome { response: convert::error_to_response(&e, &planner_name, planning_time), plan: None, cancelled: true }
            }
            Ok(_) => unreachable!("handled above"),
            Err(e) => {
                log::info!(
                    "request {n} ({origin}): planner={planner_name} distance={} m -> failed after {:.2} ms: {e}",
                    request.distance,
                    planning_time * 1e3
                );
                Outcome { response: convert::error_to_response(&e, &planner_name, planning_time), plan: None, cancelled: false }
            }
        }
    }
}
