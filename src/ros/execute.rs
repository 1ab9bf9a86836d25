//! Executing a plan on a ros2_control `joint_trajectory_controller` through
//! `control_msgs/action/FollowJointTrajectory` (franka_ros2: `/fr3_arm_controller/follow_joint_trajectory`),
//! while watching the object's stability live from `/joint_states` (see [`super::state`]).
//!
//! One execution at a time (one arm). Before sending: the latest `/joint_states` must be fresh
//! and equal to the first point within `execution.start_tolerance` (the controller would
//! otherwise jump). The goal's header stamp is zero (start now). While the controller runs,
//! its feedback and the measured margin become our feedback; our cancel is forwarded; a
//! margin below `execution.abort_margin` cancels the controller goal and fails the goal.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use futures::{FutureExt, StreamExt};
use ros2_client::action::{ActionClient, GoalEndStatus, GoalStatusEnum};

use super::messages as m;
use super::state::{MonitorReport, StateHub};
use crate::config::ExecutionSettings;
use crate::monitor::{abort_threshold, tipping_edge_margin, StabilityMonitor};

/// The controller's action client.
pub type ControllerClient =
    ActionClient<m::FollowJointTrajectoryGoal, m::FollowJointTrajectoryResult, m::FollowJointTrajectoryFeedback>;

/// The configured controller.
pub struct Controller {
    /// Action client, created at start so discovery is done before the first goal.
    pub client: ControllerClient,
    /// Action name, for messages.
    pub name: String,
    /// Settings.
    pub settings: ExecutionSettings,
    busy: smol::lock::Mutex<()>,
}

/// How an execution ended.
#[derive(Debug, Clone, PartialEq)]
pub struct ExecutionEnd {
    /// How our goal ends.
    pub status: GoalEndStatus,
    /// True when the controller reported SUCCESSFUL.
    pub executed: bool,
    /// The controller's error code (0 when nothing was sent).
    pub error_code: i32,
    /// The controller's error string, or why nothing was sent.
    pub error_string: String,
    /// Worst measured margin (0 when nothing ran).
    pub min_margin: f64,
    /// Summary for the result message.
    pub message: String,
}

impl ExecutionEnd {
    fn refused(message: String) -> ExecutionEnd {
        ExecutionEnd {
            status: GoalEndStatus::Aborted,
            executed: false,
            error_code: 0,
            error_string: message.clone(),
            min_margin: 0.0,
            message,
        }
    }
}

/// Progress of a running execution, for the goal's feedback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExecutionProgress {
    /// Controller's desired time over the duration, 0..1.
    pub fraction: f64,
    /// Current measured margin.
    pub margin: f64,
    /// Worst measured margin so far.
    pub worst_margin: f64,
}

/// The feedback for a controller progress `fraction` and what the monitor has seen (margins 1,
/// at rest, before the first complete estimate).
fn progress_of(fraction: f64, report: &MonitorReport) -> ExecutionProgress {
    let margin = report.latest.map_or(1.0, |m| m.margin);
    ExecutionProgress { fraction, margin, worst_margin: report.worst.map_or(margin, |w| w.margin.min(margin)) }
}

/// Checks the measured start against the first point of `trajectory`.
pub fn check_start(
    measured: Option<([f64; crate::kinematics::JOINTS], f64)>,
    trajectory: &m::JointTrajectory,
    settings: &ExecutionSettings,
) -> Result<(), String> {
    let Some((q, age)) = measured else {
        return Err("no /joint_states received: cannot check the start state, nothing sent to the controller".into());
    };
    if age > settings.joint_state_max_age {
        return Err(format!(
            "the latest /joint_states is {age:.2} s old (execution.joint_state_max_age = {} s): nothing sent",
            settings.joint_state_max_age
        ));
    }
    let Some(first) = trajectory.points.first() else {
        return Err("empty trajectory: nothing sent".into());
    };
    let mut worst = (0usize, 0.0f64);
    for (i, (a, b)) in q.iter().zip(&first.positions).enumerate() {
        let d = (a - b).abs();
        if d > worst.1 {
            worst = (i, d);
        }
    }
    if worst.1 > settings.start_tolerance {
        let name = trajectory.joint_names.get(worst.0).cloned().unwrap_or_default();
        return Err(format!(
            "start state mismatch: {name} is at {:.4} rad, the trajectory starts at {:.4} rad (|diff| {:.4} > execution.start_tolerance {} rad): nothing sent",
            q[worst.0], first.positions[worst.0], worst.1, settings.start_tolerance
        ));
    }
    Ok(())
}

/// The FollowJointTrajectory goal for a planned trajectory: stamp zero (start now).
pub fn goal_for(trajectory: &m::JointTrajectory, settings: &ExecutionSettings) -> m::FollowJointTrajectoryGoal {
    let mut trajectory = trajectory.clone();
    trajectory.header.stamp = m::Time::default();
    m::FollowJointTrajectoryGoal {
        trajectory,
        goal_time_tolerance: m::Duration::from_secs_f64(settings.goal_time_tolerance),
        ..Default::default()
    }
}

impl Controller {
    /// A controller behind `client`.
    pub fn new(client: ControllerClient, settings: ExecutionSettings) -> Controller {
        Controller { client, name: settings.controller_action.clone(), settings, busy: smol::lock::Mutex::new(()) }
    }

    /// Sends `sent` (what the controller gets for the plan `trajectory`: the plan itself, or
    /// the reference shaped for it, see `Pipeline::controller_reference`), the tray moving
    /// along `direction` (`None` for a path: the monitor then judges in 3-D), and watches
    /// `object`. The start check compares the measured joints
    /// with the plan's first point.
    pub async fn execute(
        &self,
        hub: &StateHub,
        trajectory: &m::JointTrajectory,
        sent: &m::JointTrajectory,
        direction: Option<nalgebra::Unit<nalgebra::Vector3<f64>>>,
        object: &crate::physics::ObjectModel,
        cancel: &AtomicBool,
        on_progress: &mut (dyn FnMut(ExecutionProgress) + Send),
    ) -> ExecutionEnd {
        let Some(_guard) = self.busy.try_lock() else {
            return ExecutionEnd::refused("another execution is running on the controller: nothing sent".into());
        };
        if let Err(e) = check_start(hub.current_joints_with_age(), trajectory, &self.settings) {
            return ExecutionEnd::refused(e);
        }
        let duration = sent.points.last().map_or(0.0, |p| p.time_from_start.as_secs_f64());
        let goal = goal_for(sent, &self.settings);
        let timeout = Duration::from_secs_f64(self.settings.server_timeout);
        let answer = smol::future::or(self.client.async_send_goal(goal).map(Some), async {
            smol::Timer::after(timeout).await;
            None
        })
        .await;
        let goal_id = match answer {
            None => {
                return ExecutionEnd::refused(format!(
                    "controller action {} did not answer within {} s (execution.server_timeout): is the controller running?",
                    self.name, self.settings.server_timeout
                ))
            }
            Some(Err(e)) => return ExecutionEnd::refused(format!("cannot send the goal to {}: {e:?}", self.name)),
            Some(Ok((_, response))) if !response.accepted => {
                return ExecutionEnd::refused(format!("controller {} rejected the goal", self.name))
            }
            Some(Ok((id, _))) => id,
        };
        log::info!("execution: goal accepted by {} ({:.3} s, {} points)", self.name, duration, sent.points.len());

        let threshold = abort_threshold(self.settings.abort_margin, object);
        hub.start_monitor(match direction {
            Some(d) => StabilityMonitor::new(*object, Some(d), threshold),
            // A path: no single direction, the 3-D model judges every estimate.
            None => StabilityMonitor::spatial(*object, threshold),
        });
        let started = Instant::now();
        let mut result = Box::pin(self.client.async_request_result(goal_id).fuse());
        let feedback = self.client.feedback_stream(goal_id);
        futures::pin_mut!(feedback);
        let mut ticks = StreamExt::fuse(smol::Timer::interval(Duration::from_millis(5)));
        let mut fraction = 0.0;
        let mut cancel_sent = false;
        let mut user_cancel = false;
        let mut abort_reason: Option<String> = None;
        let mut last_feedback = Instant::now();
        let deadline = Duration::from_secs_f64(duration + self.settings.goal_time_tolerance + 30.0);
        // The monitor judges every joint state as it arrives (StateHub::on_joint_state); this
        // loop only reads its verdict, so when it looks does not change the outcome.
        let report = || hub.monitor_report().expect("the monitor runs until this execution ends");
        let outcome = loop {
            futures::select! {
                r = result => break Some(r),
                fb = feedback.select_next_some() => {
                    if let Ok(fb) = fb {
                        if duration > 0.0 {
                            fraction = (fb.desired.time_from_start.as_secs_f64() / duration).clamp(0.0, 1.0);
                        }
                    }
                },
                _ = ticks.select_next_some() => {},
            }
            let now = report();
            if now.joint_state_age > self.settings.joint_state_max_age && abort_reason.is_none() {
                abort_reason = Some(format!(
                    "stability monitor: no joint states for {:.2} s (execution.joint_state_max_age {} s): watching blind",
                    now.joint_state_age, self.settings.joint_state_max_age
                ));
                log::warn!("execution: {}: cancelling the controller goal", abort_reason.as_deref().unwrap_or(""));
            }
            // After a user cancel the controller stops the arm: the monitor measuring that stop
            // does not turn the cancel into an abort (the full e2e suite once ended a cancelled
            // goal ABORTED that way under load).
            if let (Some(crossed), None, false) = (now.crossed, &abort_reason, user_cancel) {
                abort_reason = Some(format!(
                    "stability monitor: measured margin {:.3} < abort threshold {threshold:.3} (execution.abort_margin {}, tipping edge {:.3}) at {:.3} s",
                    crossed.margin,
                    self.settings.abort_margin,
                    tipping_edge_margin(object),
                    started.elapsed().as_secs_f64()
                ));
                log::warn!("execution: {}: cancelling the controller goal", abort_reason.as_deref().unwrap_or(""));
            }
            if cancel.load(Ordering::SeqCst) && !user_cancel && abort_reason.is_none() {
                user_cancel = true;
            }
            if (user_cancel || abort_reason.is_some()) && !cancel_sent {
                cancel_sent = true;
                if let Err(e) = self.client.cancel_goal(goal_id) {
                    log::error!("execution: cannot send the cancel to {}: {e:?}", self.name);
                }
            }
            if last_feedback.elapsed() >= Duration::from_millis(50) {
                last_feedback = Instant::now();
                on_progress(progress_of(fraction, &now));
            }
            if started.elapsed() > deadline {
                break None;
            }
        };
        let monitor = hub.stop_monitor();
        let worst = monitor.as_ref().and_then(|m| m.worst()).map_or(1.0, |w| w.margin);
        let Some(outcome) = outcome else {
            let _ = self.client.cancel_goal(goal_id);
            return ExecutionEnd {
                min_margin: worst,
                ..ExecutionEnd::refused(format!("controller {} sent no result within {:.1} s", self.name, deadline.as_secs_f64()))
            };
        };
        let (status, res) = match outcome {
            Ok(r) => r,
            Err(e) => {
                return ExecutionEnd {
                    min_margin: worst,
                    ..ExecutionEnd::refused(format!("cannot read the result of {}: {e:?}", self.name))
                }
            }
        };
        let last = MonitorReport { latest: monitor.as_ref().and_then(|m| m.latest()), worst: monitor.as_ref().and_then(|m| m.worst()), crossed: None, joint_state_age: 0.0 };
        on_progress(progress_of(if status == GoalStatusEnum::Succeeded { 1.0 } else { fraction }, &last));
        let code = res.error_code;
        let text = res.error_string.clone();
        let detail = if text.is_empty() { format!("error_code {code}") } else { format!("error_code {code}: {text}") };
        let (status, executed, message) = match (status, &abort_reason) {
            (_, Some(reason)) => (GoalEndStatus::Aborted, false, format!("execution aborted by the {reason}; controller: {status:?}, {detail}")),
            (GoalStatusEnum::Succeeded, None) if code == m::FollowJointTrajectoryResult::SUCCESSFUL => {
                (GoalEndStatus::Succeeded, true, format!("executed on {} (worst measured margin {worst:.3})", self.name))
            }
            (GoalStatusEnum::Canceled, None) if user_cancel => {
                (GoalEndStatus::Canceled, false, format!("execution cancelled; controller {detail}"))
            }
            (s, None) => (GoalEndStatus::Aborted, false, format!("controller {} ended the goal as {s:?}, {detail}", self.name)),
        };
        log::info!("execution: {message}");
        ExecutionEnd { status, executed, error_code: code, error_string: text, min_margin: worst, message }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj(first: [f64; 7]) -> m::JointTrajectory {
        m::JointTrajectory {
            header: m::Header { stamp: m::Time { sec: 5, nanosec: 1 }, frame_id: "fr3_link0".into() },
            joint_names: (1..=7).map(|i| format!("fr3_joint{i}")).collect(),
            points: vec![m::JointTrajectoryPoint { positions: first.to_vec(), ..Default::default() }],
        }
    }

    #[test]
    fn start_check_refuses_missing_stale_and_mismatched_states() {
        let s = ExecutionSettings::default();
        let q = [0.1; 7];
        assert!(check_start(None, &traj(q), &s).unwrap_err().contains("no /joint_states"));
        assert!(check_start(Some((q, 2.0)), &traj(q), &s).unwrap_err().contains("old"));
        let mut off = q;
        off[3] += 0.05;
        let e = check_start(Some((off, 0.01)), &traj(q), &s).unwrap_err();
        assert!(e.contains("fr3_joint4") && e.contains("mismatch"), "{e}");
        assert!(check_start(Some((q, 0.01)), &traj(q), &s).is_ok());
    }

    #[test]
    fn goal_starts_now() {
        let g = goal_for(&traj([0.0; 7]), &ExecutionSettings::default());
        assert_eq!(g.trajectory.header.stamp, m::Time::default());
        assert_eq!(g.trajectory.header.frame_id, "fr3_link0");
        assert!(g.path_tolerance.is_empty() && g.multi_dof_trajectory.points.is_empty());
    }
}
