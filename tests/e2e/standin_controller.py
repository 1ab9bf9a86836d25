"""A Python stand-in for franka_ros2's `fr3_arm_controller` (a ros2_control
joint_trajectory_controller with mock hardware): serves control_msgs/action/FollowJointTrajectory,
plays the received trajectory in real time (linear interpolation between points, as the mock
hardware follows the command exactly) and publishes the joint states (franka_ros2's 1 kHz
source is /franka/joint_states) at `rate` Hz meanwhile and at rest.

Modes (`StandIn.mode`):
  "follow"      play the trajectory, succeed with SUCCESSFUL
  "reject"      reject every goal
  "abort"       play 30 % of it, then abort with PATH_TOLERANCE_VIOLATED
  "aggressive"  play the trajectory `speedup` times faster (accelerations x speedup^2): the
                object would tip, which the node's monitor must catch and cancel
  "silent"      play the trajectory but stop publishing joint states while it runs
"""
from __future__ import annotations

import bisect
import threading
import time

from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

ACTION = "/fr3_arm_controller/follow_joint_trajectory"


class StandIn:
    def __init__(self, node, joint_names, start, rate: float = 500.0, action: str = ACTION,
                 joint_states: str = "/joint_states"):
        self.node = node
        self.joint_names = list(joint_names)
        self.lock = threading.Lock()
        self.q = list(start)
        self.mode = "follow"
        self.speedup = 2.5
        self.goals = []  # received goals (the FollowJointTrajectory.Goal messages)
        self.cancel_requests = 0
        self.results = []  # (error_code, error_string) sent
        self.executing = threading.Event()
        self.rate = rate
        # The motion being played: (t0, time scale, times, points), or None at rest. t0 and
        # every sample time are on the node's clock: /joint_states samples the motion at its
        # own header stamp, so positions and stamps agree exactly (as the hardware reports the
        # state it measured in that control cycle with that cycle's time), however late
        # Python's scheduler lets the message go out.
        self.active = None
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        self.pub = node.create_publisher(JointState, joint_states, qos)
        self.server = ActionServer(
            node,
            FollowJointTrajectory,
            action,
            execute_callback=self._execute,
            goal_callback=self._goal,
            cancel_callback=self._cancel,
            callback_group=ReentrantCallbackGroup(),
        )
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._publish_loop, daemon=True)
        self._thread.start()

    # --- joint states ------------------------------------------------------------------
    max_gap = 0.0

    def reset_gap(self):
        self.max_gap = 0.0

    def set_q(self, q):
        with self.lock:
            self.q = list(q)

    def _publish_loop(self):
        period = 1.0 / self.rate
        next_t = time.monotonic()
        last = None
        while not self._stop.is_set():
            # The longest gap between two publishes since reset_gap(): a Python thread in a
            # loaded test process is sometimes descheduled for a while (docs/simulation.md).
            mono = time.monotonic()
            if last is not None and mono - last > self.max_gap:
                self.max_gap = mono - last
            last = mono
            msg = JointState()
            stamp = self.node.get_clock().now()
            now = stamp.nanoseconds * 1e-9
            msg.header.stamp = stamp.to_msg()
            msg.name = self.joint_names
            with self.lock:
                if self.active is not None and self.mode == "silent":
                    msg = None
                elif self.active is not None:
                    t0, scale, times, points = self.active
                    self.q = sample(times, points, (now - t0) * scale)
                if msg is not None:
                    msg.position = [float(v) for v in self.q]
            try:
                if msg is not None:
                    self.pub.publish(msg)
            except Exception:  # context shut down
                return
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.monotonic()

    def clock(self) -> float:
        """Now on the node's clock (the clock of the joint states' stamps), s."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    def close(self):
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.server.destroy()

    # --- action ------------------------------------------------------------------------
    def _goal(self, goal):
        self.goals.append(goal)
        return GoalResponse.REJECT if self.mode == "reject" else GoalResponse.ACCEPT

    def _cancel(self, _handle):
        self.cancel_requests += 1
        return CancelResponse.ACCEPT

    def _finish(self, handle, code, text, how):
        with self.lock:
            if self.active is not None:
                t0, scale, times, points = self.active
                self.q = sample(times, points, (self.clock() - t0) * scale)
            self.active = None
        res = FollowJointTrajectory.Result()
        res.error_code = code
        res.error_string = text
        self.results.append((code, text))
        getattr(handle, how)()
        self.executing.clear()
        return res

    def _execute(self, handle):
        goal = handle.request
        traj = goal.trajectory
        order = [traj.joint_names.index(n) for n in self.joint_names]
        times = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in traj.points]
        points = [[p.positions[i] for i in order] for p in traj.points]
        if not points:
            return self._finish(handle, FollowJointTrajectory.Result.INVALID_GOAL, "empty trajectory", "abort")
        duration = times[-1]
        scale = self.speedup if self.mode == "aggressive" else 1.0
        stop_at = 0.3 * duration if self.mode == "abort" else None
        self.executing.set()
        t0 = self.clock()
        with self.lock:
            self.active = (t0, scale, times, points)
        last_fb = 0.0
        while True:
            t = (self.clock() - t0) * scale
            if handle.is_cancel_requested:
                return self._finish(handle, FollowJointTrajectory.Result.SUCCESSFUL, "cancelled", "canceled")
            if stop_at is not None and t >= stop_at:
                return self._finish(
                    handle, FollowJointTrajectory.Result.PATH_TOLERANCE_VIOLATED, "stand-in: fr3_joint4 path tolerance", "abort"
                )
            tc = min(t, duration)
            q = sample(times, points, tc)
            if t - last_fb >= 0.02 * scale or t >= duration:
                last_fb = t
                fb = FollowJointTrajectory.Feedback()
                fb.header.stamp = self.node.get_clock().now().to_msg()
                fb.joint_names = self.joint_names
                fb.desired.positions = [float(v) for v in q]
                fb.desired.time_from_start.sec = int(tc)
                fb.desired.time_from_start.nanosec = int((tc - int(tc)) * 1e9)
                fb.actual.positions = fb.desired.positions
                fb.error.positions = [0.0] * len(q)
                handle.publish_feedback(fb)
            # "silent": the controller keeps its goal (as one holding the end) until the node
            # cancels it, so the node's watchdog decides however long it is configured.
            if t >= duration and (self.mode != "silent" or t >= duration + 30.0):
                break
            time.sleep(0.001)
        return self._finish(handle, FollowJointTrajectory.Result.SUCCESSFUL, "", "succeed")


def sample(times, points, t):
    """The trajectory at time t: linear interpolation between points, held at the ends."""
    k = bisect.bisect_right(times, t)
    if k <= 0:
        return list(points[0])
    if k >= len(times):
        return list(points[-1])
    t_a, t_b = times[k - 1], times[k]
    w = (t - t_a) / (t_b - t_a) if t_b > t_a else 1.0
    return [a + w * (b - a) for a, b in zip(points[k - 1], points[k])]
