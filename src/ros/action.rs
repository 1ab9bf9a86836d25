//! The `/plan_transport` action: goals are planned like service requests (on blocking
//! threads, concurrently), with feedback (phase, progress, DP steps, elapsed time), cancel,
//! and an optional real-time preview of the planned motion on the state topics.
//!
//! The goal bookkeeping is our own, on top of `ros2-client`'s plain `ActionServer` endpoints:
//! one pump task owns them, reads goal, cancel and result requests, publishes status and
//! feedback, and answers result requests whenever they arrive (before or after the goal ends).
//! That keeps concurrent goals independent: no goal waits for another client's result request.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use futures::FutureExt;
use ros2_client::action::{
    ActionServer, CancelGoalResponse, GetResultRequest, GetResultResponse, GoalEndStatus, GoalId, GoalInfo, GoalStatusEnum,
    SendGoalRequest, SendGoalResponse,
};
use ros2_client::action_msgs::{CancelGoalResponseEnum, GoalStatus, GoalStatusArray};
use ros2_client::builtin_interfaces::Time as RosTime;
use ros2_client::RmwRequestId;

use super::messages::{
    Duration as RosDuration, JointTrajectoryPoint, ObjectState, PlanTransportFeedback, PlanTransportGoal, PlanTransportResult,
    TrayState,
};
use super::state::{play_preview, PreviewEnd};
use super::Core;

/// The action server type.
pub type PlanActionServer = ActionServer<PlanTransportGoal, PlanTransportResult, PlanTransportFeedback>;

/// How long a finished goal's result stays available (rclpy's default result timeout).
pub const RESULT_TIMEOUT: Duration = Duration::from_secs(900);
/// Poll period of the endpoints (the plain `ActionServer` has no async receive).
const POLL: Duration = Duration::from_millis(2);
/// Finished goals kept at most (a result holds a whole trajectory, up to ~0.5 MB).
const MAX_FINISHED: usize = 64;
/// The kept results' size at most, in bytes ([`KeptResult::bytes`]); the newest result is
/// always kept. What is kept moves with the sizes of the last results, and the node's
/// resident memory with it, one for one, so the budget is what sets how much the idle node's
/// memory moves (the soaks behind this value: docs/reliability.md, Soak). It holds a few
/// recent plans, for late result requests only: clients ask for the result when the goal is
/// accepted, and that request is answered whatever the budget.
const MAX_FINISHED_BYTES: usize = 2 << 20;

enum Event {
    Feedback(GoalId, PlanTransportFeedback),
    Done(GoalId, GoalEndStatus, PlanTransportResult),
}

/// Where a goal is: running (canceling once a cancel was accepted) or finished, with how it
/// ended and its result. A finished goal's status is a type, not a runtime check.
enum GoalState {
    Running { canceling: bool },
    Finished { end: GoalEndStatus, result: KeptResult, at: Instant },
}

struct Goal {
    accepted: RosTime,
    cancel: Arc<AtomicBool>,
    state: GoalState,
    waiting: Vec<RmwRequestId>,
}

impl Goal {
    /// The status published in `GoalStatusArray`.
    fn status(&self) -> GoalStatusEnum {
        match &self.state {
            GoalState::Running { canceling: false } => GoalStatusEnum::Executing,
            GoalState::Running { canceling: true } => GoalStatusEnum::Canceling,
            GoalState::Finished { end, .. } => status_of(*end),
        }
    }

    fn finished_at(&self) -> Option<Instant> {
        match &self.state {
            GoalState::Finished { at, .. } => Some(*at),
            GoalState::Running { .. } => None,
        }
    }
}

/// The terminal `action_msgs/GoalStatus` of an end.
pub fn status_of(end: GoalEndStatus) -> GoalStatusEnum {
    match end {
        GoalEndStatus::Succeeded => GoalStatusEnum::Succeeded,
        GoalEndStatus::Aborted => GoalStatusEnum::Aborted,
        GoalEndStatus::Canceled => GoalStatusEnum::Canceled,
    }
}

/// Sends the state topics' messages (the node's publishers).
pub type PublishState = Arc<dyn Fn(TrayState, ObjectState) + Send + Sync>;

/// Serves until `stop` resolves.
pub async fn serve(
    core: Arc<Core>,
    server: PlanActionServer,
    publish_state: PublishState,
    stop: impl std::future::Future<Output = ()>,
) {
    let (tx, rx) = smol::channel::unbounded::<Event>();
    let mut goals: BTreeMap<GoalId, Goal> = BTreeMap::new();
    let stop = stop.fuse();
    futures::pin_mut!(stop);
    let mut pending: Vec<Event> = Vec::new();
    loop {
        let mut changed = false;

        // New goals: accept every well-formed one; bad requests end with success = false.
        loop {
            match server.receive_goal() {
                Ok(Some((req_id, SendGoalRequest { goal_id, goal }))) => {
                    let stamp = RosTime::now();
                    log::debug!("goal {goal_id:?}: goal request {:?}#{}", req_id.writer_gid, req_id.sequence_number);
                    if goals.contains_key(&goal_id) {
                        log::warn!("plan_transport action: duplicate goal id {goal_id:?}, rejected");
                        let _ = server.send_goal_response(req_id, SendGoalResponse { accepted: false, stamp });
                        continue;
                    }
                    let cancel = Arc::new(AtomicBool::new(false));
                    goals.insert(
                        goal_id,
                        Goal {
                            accepted: stamp,
                            cancel: Arc::clone(&cancel),
                            state: GoalState::Running { canceling: false },
                            waiting: Vec::new(),
                        },
                    );
                    if let Err(e) = server.send_goal_response(req_id, SendGoalResponse { accepted: true, stamp }) {
                        log::error!("plan_transport action: cannot answer a goal request: {e}");
                    }
                    smol::spawn(run_goal(Arc::clone(&core), Arc::clone(&publish_state), tx.clone(), goal_id, goal, cancel))
                        .detach();
                    changed = true;
                }
                Ok(None) => break,
                Err(e) => {
                    log::warn!("plan_transport action: cannot read a goal request: {e:?}");
                    break;
                }
            }
        }

        // Cancel requests, with the policy of action_msgs/srv/CancelGoal.
        loop {
            match server.receive_cancel_request() {
                Ok(Some((req_id, request))) => {
                    let response = match goal_info_of(&request) {
                        Some(info) => cancel_goals(&mut goals, &info),
                        None => CancelGoalResponse { return_code: CancelGoalResponseEnum::Rejected, goals_canceling: vec![] },
                    };
                    changed |= !response.goals_canceling.is_empty();
                    if let Err(e) = server.send_cancel_response(req_id, response) {
                        log::error!("plan_transport action: cannot answer a cancel request: {e}");
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    log::warn!("plan_transport action: cannot read a cancel request: {e:?}");
                    break;
                }
            }
        }

        // Result requests: answer now if the goal is done, else when it is.
        loop {
            match server.receive_result_request() {
                Ok(Some((req_id, GetResultRequest { goal_id }))) => {
                    log::debug!(
                        "goal {goal_id:?}: result request {:?}#{}",
                        req_id.writer_gid,
                        req_id.sequence_number
                    );
                    match goals.get_mut(&goal_id) {
                        Some(g) => match &g.state {
                            GoalState::Finished { end, result, .. } => send_result(&server, req_id, status_of(*end), result.unpack()),
                            GoalState::Running { .. } => g.waiting.push(req_id),
                        },
                        None => send_result(&server, req_id, GoalStatusEnum::Unknown, PlanTransportResult::default()),
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    log::warn!("plan_transport action: cannot read a result request: {e:?}");
                    break;
                }
            }
        }

        // Events from the goal runners.
        while let Ok(ev) = rx.try_recv() {
            pending.push(ev);
        }
        for ev in pending.drain(..) {
            match ev {
                Event::Feedback(goal_id, fb) => {
                    if goals.get(&goal_id).is_some_and(|g| matches!(g.state, GoalState::Running { .. })) {
                        if let Err(e) = server.send_feedback(goal_id, fb) {
                            log::warn!("plan_transport action: cannot publish feedback: {e}");
                        }
                    }
                }
                Event::Done(goal_id, end, result) => {
                    if let Some(g) = goals.get_mut(&goal_id) {
                        for req_id in g.waiting.drain(..) {
                            send_result(&server, req_id, status_of(end), result.clone());
                        }
                        g.state = GoalState::Finished { end, result: KeptResult::pack(result), at: Instant::now() };
                        changed = true;
                    }
                }
            }
        }

        changed |= forget_old_results(&mut goals, Instant::now()) > 0;

        if changed {
            let status_list = goals
                .iter()
                .map(|(id, g)| GoalStatus { goal_info: GoalInfo { goal_id: *id, stamp: g.accepted }, status: g.status() })
                .collect();
            if let Err(e) = server.send_goal_statuses(GoalStatusArray { status_list }) {
                log::warn!("plan_transport action: cannot publish status: {e}");
            }
        }

        futures::select! {
            _ = stop => break,
            ev = rx.recv().fuse() => if let Ok(ev) = ev { pending.push(ev) },
            _ = FutureExt::fuse(smol::Timer::after(POLL)) => {},
        }
    }
    for g in goals.values() {
        g.cancel.store(true, Ordering::SeqCst);
    }
}

/// Forgets finished goals older than [`RESULT_TIMEOUT`], then the oldest beyond
/// [`MAX_FINISHED`] or beyond [`MAX_FINISHED_BYTES`] (never the newest). Returns how many.
fn forget_old_results(goals: &mut BTreeMap<GoalId, Goal>, now: Instant) -> usize {
    let before = goals.len();
    goals.retain(|_, g| g.finished_at().map_or(true, |t| now.duration_since(t) < RESULT_TIMEOUT));
    let mut finished: Vec<(Instant, GoalId, usize)> = goals
        .iter()
        .filter_map(|(id, g)| match &g.state {
            GoalState::Finished { result, at, .. } => Some((*at, *id, result.bytes())),
            GoalState::Running { .. } => None,
        })
        .collect();
    // Newest first: keep while both budgets hold.
    finished.sort_by(|a, b| b.0.cmp(&a.0));
    let mut bytes = 0;
    for (k, (_, id, size)) in finished.iter().enumerate() {
        bytes += size;
        if k > 0 && (k >= MAX_FINISHED || bytes > MAX_FINISHED_BYTES) {
            goals.remove(id);
        }
    }
    before - goals.len()
}

/// A finished goal's result as kept for late result requests (up to [`MAX_FINISHED`] of them
/// and [`MAX_FINISHED_BYTES`], for up to [`RESULT_TIMEOUT`]), with the trajectory's points packed into three buffers.
/// As a message, a result holds three small vectors per point: thousands of small heap blocks
/// per result, made on the planning threads next to a request's working memory. Kept for
/// minutes, such blocks pin the allocator pages around them after the request's own memory is
/// freed (the soak's idle resident memory, docs/reliability.md); three blocks pin nothing.
struct KeptResult {
    /// The result with an empty point list.
    result: PlanTransportResult,
    /// Per point: the lengths of positions, velocities, accelerations and effort.
    lengths: Vec<[u32; 4]>,
    /// Per point: time_from_start.
    times: Vec<RosDuration>,
    /// Every point's positions, velocities, accelerations and effort, in that order.
    values: Vec<f64>,
}

impl KeptResult {
    fn pack(mut result: PlanTransportResult) -> KeptResult {
        let points = std::mem::take(&mut result.trajectory.points);
        let n_values = points.iter().map(|p| p.positions.len() + p.velocities.len() + p.accelerations.len() + p.effort.len()).sum();
        let mut kept = KeptResult {
            result,
            lengths: Vec::with_capacity(points.len()),
            times: Vec::with_capacity(points.len()),
            values: Vec::with_capacity(n_values),
        };
        for p in points {
            let parts = [&p.positions, &p.velocities, &p.accelerations, &p.effort];
            kept.lengths.push(parts.map(|v| v.len() as u32));
            kept.times.push(p.time_from_start);
            for v in parts {
                kept.values.extend_from_slice(v);
            }
        }
        kept
    }

    /// Heap bytes held: the packed points and the result's variable-size fields.
    fn bytes(&self) -> usize {
        use std::mem::size_of;
        let r = &self.result;
        size_of::<KeptResult>()
            + self.lengths.capacity() * size_of::<[u32; 4]>()
            + self.times.capacity() * size_of::<RosDuration>()
            + self.values.capacity() * size_of::<f64>()
            + r.tray_samples.capacity() * size_of::<super::messages::TraySample>()
            + r.message.capacity()
            + r.controller_error_string.capacity()
            + r.trajectory.joint_names.iter().map(|n| n.capacity() + size_of::<String>()).sum::<usize>()
    }

    /// The result message again, as it was packed.
    fn unpack(&self) -> PlanTransportResult {
        let mut result = self.result.clone();
        let mut rest = &self.values[..];
        let mut take = |n: u32| {
            let (head, tail) = rest.split_at(n as usize);
            rest = tail;
            head.to_vec()
        };
        result.trajectory.points = self
            .lengths
            .iter()
            .zip(&self.times)
            .map(|(&[np, nv, na, ne], time_from_start)| JointTrajectoryPoint {
                positions: take(np),
                velocities: take(nv),
                accelerations: take(na),
                effort: take(ne),
                time_from_start: time_from_start.clone(),
            })
            .collect();
        result
    }
}

fn send_result(server: &PlanActionServer, req_id: RmwRequestId, status: GoalStatusEnum, result: PlanTransportResult) {
    log::debug!("result {status:?} to {:?}#{}", req_id.writer_gid, req_id.sequence_number);
    if let Err(e) = server.send_result(req_id, GetResultResponse { status, result }) {
        log::error!("plan_transport action: cannot send a result: {e}");
    }
}

/// `CancelGoalRequest`'s field is crate-private in ros2-client; read it through serde.
fn goal_info_of(request: &ros2_client::action::CancelGoalRequest) -> Option<GoalInfo> {
    #[derive(serde::Deserialize)]
    struct Mirror {
        goal_info: GoalInfo,
    }
    let value = serde_json::to_value(request).ok()?;
    serde_json::from_value::<Mirror>(value).ok().map(|m| m.goal_info)
}

/// Applies a cancel request (action_msgs/srv/CancelGoal semantics) and builds the answer.
fn cancel_goals(goals: &mut BTreeMap<GoalId, Goal>, info: &GoalInfo) -> CancelGoalResponse {
    let zero_id = info.goal_id == GoalId::ZERO;
    let zero_stamp = info.stamp == RosTime::ZERO;
    let mut canceling = Vec::new();
    for (id, g) in goals.iter_mut() {
        let selected = (zero_id && zero_stamp) || *id == info.goal_id || (!zero_stamp && g.accepted <= info.stamp);
        if selected && matches!(g.state, GoalState::Running { canceling: false }) {
            g.state = GoalState::Running { canceling: true };
            g.cancel.store(true, Ordering::SeqCst);
            canceling.push(GoalInfo { goal_id: *id, stamp: g.accepted });
        }
    }
    let return_code = if !canceling.is_empty() {
        CancelGoalResponseEnum::None
    } else if !zero_id && !goals.contains_key(&info.goal_id) {
        CancelGoalResponseEnum::UnknownGoal
    } else if !zero_id && goals.get(&info.goal_id).is_some_and(|g| g.finished_at().is_some()) {
        CancelGoalResponseEnum::GoalTerminated
    } else {
        CancelGoalResponseEnum::Rejected
    };
    CancelGoalResponse { return_code, goals_canceling: canceling }
}

/// Plans one goal, previews it if asked, and reports the end.
async fn run_goal(
    core: Arc<Core>,
    publish_state: PublishState,
    tx: smol::channel::Sender<Event>,
    goal_id: GoalId,
    goal: PlanTransportGoal,
    cancel: Arc<AtomicBool>,
) {
    let accepted = Instant::now();
    let feedback = |phase: &str, progress: f64, steps: u64| PlanTransportFeedback {
        phase: phase.to_string(),
        progress,
        steps_expanded: steps,
        elapsed: accepted.elapsed().as_secs_f64(),
        ..Default::default()
    };
    let _ = tx.try_send(Event::Feedback(goal_id, feedback("planning", 0.0, 0)));
    let progress_tx = tx.clone();
    let mut last_sent: Option<Instant> = None;
    let on_progress = Box::new(move |phase: crate::pipeline::Phase, p: crate::planning::Progress| {
        // At most 20 feedback messages per second.
        if last_sent.is_some_and(|t| t.elapsed() < Duration::from_millis(50)) {
            return;
        }
        last_sent = Some(Instant::now());
        let fb = PlanTransportFeedback {
            phase: phase.name().to_string(),
            progress: p.fraction,
            steps_expanded: p.steps_expanded as u64,
            elapsed: accepted.elapsed().as_secs_f64(),
            ..Default::default()
        };
        let _ = progress_tx.try_send(Event::Feedback(goal_id, fb));
    });
    let origin = format!("action, goal {goal_id:?}");
    if goal.execute && goal.preview {
        let result = PlanTransportResult {
            message: "execute and preview cannot be combined: the state topics show the measured motion while executing"
                .into(),
            ..Default::default()
        };
        let _ = tx.send(Event::Done(goal_id, GoalEndStatus::Aborted, result)).await;
        return;
    }
    // The controller asked for ("" = configured), checked before planning.
    let controller_kind = match super::convert::controller_from_goal(&goal.controller, core.pipeline.config().execution.controller.kind) {
        Ok(kind) => kind,
        Err(e) => {
            let result = PlanTransportResult { message: e.to_string(), ..Default::default() };
            let _ = tx.send(Event::Done(goal_id, GoalEndStatus::Aborted, result)).await;
            return;
        }
    };
    let outcome = core.plan(&origin, goal.to_request(), Arc::clone(&cancel), on_progress).await;
    outcome.publish(&core);
    let mut result = PlanTransportResult::from(outcome.response);
    let status = if outcome.cancelled {
        GoalEndStatus::Canceled
    } else if !result.success {
        GoalEndStatus::Aborted
    } else if let (true, Some(plan)) = (goal.execute, outcome.plan.as_ref()) {
        match &core.controller {
            None => {
                result.success = false;
                result.message = "execution is not available in this node (no controller client)".into();
                GoalEndStatus::Aborted
            }
            Some(controller) => 'execute: {
                // What is sent: the plan, or for effort_pd the reference shaped through the PD
                // law (library maths, on a blocking thread: ~2 RNEA passes per point).
                let (pipeline, shared) = (Arc::clone(&core.pipeline), Arc::clone(plan));
                let reference =
                    smol::unblock(move || pipeline.controller_reference_for(shared.joint_trajectory(), &shared.object(), controller_kind)).await;
                let reference = match reference {
                    Ok(r) => r,
                    Err(e) => {
                        let why = format!("the reference for {} breaks a limit, nothing sent: {e}", controller_kind.name());
                        result.success = false;
                        result.controller_error_string = why.clone();
                        result.message = format!("{}; {why}", result.message);
                        break 'execute GoalEndStatus::Aborted;
                    }
                };
                let sent = super::convert::trajectory_to_msg(&reference.trajectory, &core.frame_id);
                log::info!("execution: {}", reference.summary());
                let _ = tx.try_send(Event::Feedback(goal_id, feedback("executing", 0.0, 0)));
                let exec_tx = tx.clone();
                let mut on_progress = move |p: super::execute::ExecutionProgress| {
                    let fb = PlanTransportFeedback {
                        phase: "executing".into(),
                        progress: p.fraction,
                        steps_expanded: 0,
                        elapsed: accepted.elapsed().as_secs_f64(),
                        margin: p.margin,
                        worst_margin: p.worst_margin,
                    };
                    let _ = exec_tx.try_send(Event::Feedback(goal_id, fb));
                };
                let end = controller
                    .execute(
                        &core.hub,
                        &result.trajectory,
                        &sent,
                        match plan.as_ref() {
                            crate::pipeline::Planned::Line(p) => Some(p.plan.trajectory.direction),
                            crate::pipeline::Planned::Path(_) => None,
                        },
                        &plan.object(),
                        &cancel,
                        &mut on_progress,
                    )
                    .await;
                result.executed = end.executed;
                result.controller_error_code = end.error_code;
                result.controller_error_string = end.error_string;
                result.min_measured_margin = end.min_margin;
                result.success = end.executed;
                result.message = format!("{}; {}; {}", result.message, reference.summary(), end.message);
                end.status
            }
        }
    } else if let (true, Some(plan)) = (goal.preview, outcome.plan) {
        let _ = tx.try_send(Event::Feedback(goal_id, feedback("previewing", 0.0, 0)));
        let mut last = Instant::now();
        let preview_tx = tx.clone();
        let mut on_tick = |fraction: f64| {
            if last.elapsed() >= Duration::from_millis(50) || fraction >= 1.0 {
                last = Instant::now();
                let fb = PlanTransportFeedback {
                    phase: "previewing".into(),
                    progress: fraction,
                    steps_expanded: 0,
                    elapsed: accepted.elapsed().as_secs_f64(),
                    ..Default::default()
                };
                let _ = preview_tx.try_send(Event::Feedback(goal_id, fb));
            }
        };
        let publish = |t: TrayState, o: ObjectState| publish_state(t, o);
        match play_preview(&core.hub, &plan, core.pipeline.config().state_rate, &cancel, &publish, &mut on_tick).await {
            PreviewEnd::Completed => GoalEndStatus::Succeeded,
            PreviewEnd::Cancelled => {
                result.message = format!("{} (preview cancelled)", result.message);
                GoalEndStatus::Canceled
            }
            PreviewEnd::Superseded => {
                result.message = format!("{} (preview cut short by a newer preview)", result.message);
                GoalEndStatus::Succeeded
            }
        }
    } else {
        GoalEndStatus::Succeeded
    };
    let _ = tx.send(Event::Done(goal_id, status, result)).await;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(i: usize, n_effort: usize) -> JointTrajectoryPoint {
        let f = i as f64;
        JointTrajectoryPoint {
            positions: (0..7).map(|j| f + 0.1 * j as f64).collect(),
            velocities: (0..7).map(|j| -f - 0.01 * j as f64).collect(),
            accelerations: if i % 3 == 0 { Vec::new() } else { (0..7).map(|j| f * j as f64).collect() },
            effort: vec![f; n_effort],
            time_from_start: RosDuration { sec: i as i32, nanosec: (i * 1000) as u32 },
        }
    }

    #[test]
    fn a_kept_result_gives_back_the_result_it_was_made_of() {
        let mut result = PlanTransportResult { success: true, message: "ok".into(), duration: 1.25, ..Default::default() };
        result.trajectory.joint_names = (1..=7).map(|j| format!("fr3_joint{j}")).collect();
        result.trajectory.points = (0..1200).map(|i| point(i, i % 2)).collect();
        let kept = KeptResult::pack(result.clone());
        assert!(kept.result.trajectory.points.is_empty());
        assert_eq!(kept.lengths.len(), 1200);
        assert_eq!(kept.unpack(), result);
        // Twice: unpacking does not consume what is kept.
        assert_eq!(kept.unpack(), result);
    }

    fn goal_in(state: GoalState) -> (GoalId, Goal) {
        let goal = Goal { accepted: RosTime::ZERO, cancel: Arc::new(AtomicBool::new(false)), state, waiting: Vec::new() };
        (GoalId::new_random(), goal)
    }

    /// A goal that finished `age` before `now` with a result of `points` 7-joint points.
    fn finished(now: Instant, age: Duration, points: usize) -> (GoalId, Goal) {
        let mut result = PlanTransportResult { success: true, ..Default::default() };
        result.trajectory.points = (0..points).map(|i| point(i, 0)).collect();
        goal_in(GoalState::Finished { end: GoalEndStatus::Succeeded, result: KeptResult::pack(result), at: now - age })
    }

    fn running() -> (GoalId, Goal) {
        goal_in(GoalState::Running { canceling: false })
    }

    /// `n` goals of `points` points each that finished 1 ms apart before `now`, oldest first,
    /// and their ids in that order.
    fn finished_in_a_row(now: Instant, n: u64, points: usize) -> (BTreeMap<GoalId, Goal>, Vec<GoalId>) {
        let goals: Vec<(GoalId, Goal)> = (0..n).map(|k| finished(now, Duration::from_millis(n - k), points)).collect();
        let ids = goals.iter().map(|(id, _)| *id).collect();
        (goals.into_iter().collect(), ids)
    }

    #[test]
    fn results_beyond_the_count_are_forgotten_oldest_first() {
        let now = Instant::now();
        let (mut goals, ids) = finished_in_a_row(now, 70, 10);
        let (run_id, run) = running();
        goals.insert(run_id, run);
        assert_eq!(forget_old_results(&mut goals, now), 6);
        assert_eq!(goals.len(), MAX_FINISHED + 1);
        assert!(ids[..6].iter().all(|id| !goals.contains_key(id)), "the six oldest go");
        assert!(ids[6..].iter().all(|id| goals.contains_key(id)));
        assert!(goals.contains_key(&run_id), "a running goal is never forgotten");
    }

    #[test]
    fn results_beyond_the_byte_budget_are_forgotten_but_never_the_newest() {
        let now = Instant::now();
        // 1200 points of 14 values (no accelerations every third point): about 0.13 MiB each.
        let one = finished(now, Duration::ZERO, 1200).1.state;
        let GoalState::Finished { result, .. } = &one else { unreachable!() };
        let size = result.bytes();
        assert!(size > 1200 * 14 * 8 && size < 1200 * 21 * 8 + 64 * 1024, "{size} bytes");
        let (mut goals, ids) = finished_in_a_row(now, 60, 1200);
        forget_old_results(&mut goals, now);
        let kept = MAX_FINISHED_BYTES / size;
        assert_eq!(goals.len(), kept, "{size} bytes each");
        assert!(ids[60 - kept..].iter().all(|id| goals.contains_key(id)), "the newest are kept");
        let total: usize = goals
            .values()
            .map(|g| match &g.state {
                GoalState::Finished { result, .. } => result.bytes(),
                GoalState::Running { .. } => 0,
            })
            .sum();
        assert!(total <= MAX_FINISHED_BYTES);

        // One result larger than the whole budget is still kept, alone.
        let (big_id, big) = finished(now, Duration::ZERO, 2 * MAX_FINISHED_BYTES / (21 * 8));
        goals.insert(big_id, big);
        forget_old_results(&mut goals, now);
        assert_eq!(goals.keys().collect::<Vec<_>>(), vec![&big_id]);
    }

    #[test]
    fn results_older_than_the_result_timeout_are_forgotten() {
        let now = Instant::now() + RESULT_TIMEOUT + Duration::from_secs(1);
        let mut goals = BTreeMap::from([finished(now, RESULT_TIMEOUT, 1), finished(now, Duration::from_secs(1), 1)]);
        assert_eq!(forget_old_results(&mut goals, now), 1);
        assert_eq!(goals.len(), 1);
    }

    #[test]
    fn a_kept_failure_without_points_stays_empty() {
        let result = PlanTransportResult { success: false, message: "distance: must be > 0 m".into(), ..Default::default() };
        let kept = KeptResult::pack(result.clone());
        assert!(kept.values.is_empty() && kept.lengths.is_empty());
        assert_eq!(kept.unpack(), result);
    }
}
