"""The simulated FR3 on ROS 2 (rclpy): serves control_msgs/action/FollowJointTrajectory under
franka_ros2's name, publishes the joint states at 1 kHz stamped with the simulated time of
their positions, and publishes the object's true state.

Topics and actions (defaults):
  <execution.controller_action>   FollowJointTrajectory server (/fr3_arm_controller/follow_joint_trajectory)
  /franka/joint_states            sensor_msgs/JointState, 1 kHz (position, velocity, effort = joint torque)
  /fr3_sim/tray_state             tray_transport/TrayState: true pose, twist of R (100 Hz)
  /fr3_sim/object_state           tray_transport/ObjectState: true pose of the object's centre of mass,
                                  centre of pressure from the contact forces, normal force (100 Hz)
  /fr3_sim/object_truth           std_msgs/Float64MultiArray [t, tilt, slip, cop_x, cop_y, normal_force] (100 Hz)
  /fr3_sim/execution              std_msgs/String, JSON summary of each finished goal (transient local)
  /fr3_sim/reset                  std_msgs/String (subscribed): object id ("" = keep) -> arm back to the
                                  start configuration, object standing anew (refused while a goal runs)

Time: the simulation's clock starts at the wall-clock time of the start (ROS time, epoch
`epoch`) and advances one 1 ms control period at a time, paced by the wall clock (real-time
factor 1 when the machine keeps up). When it falls behind it steps without sleeping until it
has caught up; every message carries the simulated time of its state, never the wall time.
"""
from __future__ import annotations

import json
import math
import threading
import time

import mujoco
import numpy as np
import rclpy
from builtin_interfaces.msg import Duration as DurationMsg
from builtin_interfaces.msg import Time as TimeMsg
from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from tray_transport.msg import ObjectState, TrayState

from .config import SimConfig, matrix_to_quat
from .reference import JointTrajectory
from .sim import CONTROL_PERIOD, FALLEN_TILT, Sim

Result = FollowJointTrajectory.Result


def _time_msg(t: float) -> TimeMsg:
    sec = math.floor(t)
    return TimeMsg(sec=int(sec), nanosec=min(999_999_999, int(round((t - sec) * 1e9))))


def _duration_msg(t: float) -> DurationMsg:
    t = max(0.0, t)
    sec = math.floor(t)
    return DurationMsg(sec=int(sec), nanosec=min(999_999_999, int(round((t - sec) * 1e9))))


class Execution:
    """One goal being executed, and what the object and arm did meanwhile."""

    def __init__(self, trajectory: JointTrajectory, start_time: float, obj_name: str, controller: str):
        self.trajectory = trajectory
        self.start_time = start_time  # simulated time at which the trajectory starts
        self.started = False
        self.done = threading.Event()
        self.outcome = None  # ("succeed" | "abort" | "canceled", error_code, error_string)
        self.preempted = False
        self.cancel = False
        self.stats = {
            "object": obj_name, "controller": controller, "points": len(trajectory.t),
            "duration_s": trajectory.duration, "max_tilt_rad": 0.0, "max_slip_m": 0.0,
            "max_abs_cop_m": 0.0, "min_normal_force_n": math.inf, "max_tray_error_m": 0.0,
            "max_joint_error_rad": 0.0, "max_torque_over_limit": 0.0, "max_torque_rate_over_limit": 0.0,
            "behind_max_s": 0.0,  # largest lag of the simulated behind the wall clock while executing
        }
        self.prev_tau = None


class SimNode:
    def __init__(self, cfg: SimConfig, obj: str | None = None, controller: str | None = None,
                 joint_states_topic: str = "/franka/joint_states", action: str | None = None,
                 joint_friction: bool = True, truth_rate: float = 100.0, feedback_rate: float = 20.0,
                 torque_loop: bool = False,
                 node_name: str = "fr3_sim", context=None, start=None):
        self.cfg = cfg
        self.controller = controller or cfg.controller_kind
        self.joint_friction = joint_friction
        self.torque_loop = torque_loop
        self.start_q = cfg.start.copy() if start is None else np.asarray(start, float)
        self.sim = Sim(cfg, obj, self.controller, joint_friction=joint_friction, torque_loop=torque_loop)
        self.sim.reset(self.start_q)
        self.lock = threading.RLock()
        self.execution: Execution | None = None
        self.truth_every = max(1, int(round(1.0 / (truth_rate * CONTROL_PERIOD))))
        self.feedback_period = 1.0 / feedback_rate
        self.context = context
        self.node = rclpy.create_node(node_name, context=context)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_js = self.node.create_publisher(JointState, joint_states_topic, reliable)
        self.pub_tray = self.node.create_publisher(TrayState, "/fr3_sim/tray_state", reliable)
        self.pub_obj = self.node.create_publisher(ObjectState, "/fr3_sim/object_state", reliable)
        self.pub_truth = self.node.create_publisher(Float64MultiArray, "/fr3_sim/object_truth", reliable)
        self.pub_summary = self.node.create_publisher(String, "/fr3_sim/execution", latched)
        self.node.create_subscription(String, "/fr3_sim/reset", self._on_reset, reliable)
        self.group = ReentrantCallbackGroup()
        self.server = ActionServer(
            self.node, FollowJointTrajectory, action or cfg.controller_action,
            execute_callback=self._execute, goal_callback=self._goal, cancel_callback=self._cancel,
            callback_group=self.group,
        )
        self.frame_id = f"{cfg.joint_names[0][: -len('joint1')]}link0"
        self.epoch = time.time()  # ROS time of simulated time 0
        self.behind_max = 0.0  # s, largest lag of the simulated behind the wall clock
        self._stop = threading.Event()
        self.failed: str | None = None  # the simulation loop's exception, if it ended with one
        self._thread = threading.Thread(target=self._loop, name="fr3_sim", daemon=True)

    # --- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        self._wall0 = time.monotonic()
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.server.destroy()
        self.node.destroy_node()

    def now(self) -> float:
        """ROS time of the current simulated state."""
        return self.epoch + self.sim.t

    # --- the 1 kHz loop ----------------------------------------------------------------
    def _loop(self) -> None:
        try:
            self._step_forever()
        except Exception as e:  # noqa: BLE001 - say it, then let the process end with an error
            self.node.get_logger().fatal(f"the simulation loop failed: {e!r}")
            self.failed = repr(e)
            self.node.context.try_shutdown()  # ends spin(): the process exits with status 1

    def _step_forever(self) -> None:
        sim = self.sim
        k = 0
        while not self._stop.is_set():
            lag = (time.monotonic() - self._wall0) - self.sim.t
            if lag < 0:
                time.sleep(min(-lag, 0.002))
                continue
            self.behind_max = max(self.behind_max, lag)
            with self.lock:
                sim = self.sim
                ex = self.execution
                if ex is not None and not ex.started and sim.t >= ex.start_time - 1e-9:
                    sim.follow(ex.trajectory)
                    ex.started = True
                sim.step()
                k += 1
                self._publish_joint_states(sim)
                if ex is not None and ex.started:
                    ex.stats["behind_max_s"] = max(ex.stats["behind_max_s"], lag)
                    self._track(ex, sim)
                if k % self.truth_every == 0:
                    self._publish_truth(sim)

    def _publish_joint_states(self, sim: Sim) -> None:
        msg = JointState()
        msg.header.stamp = _time_msg(self.epoch + sim.t)
        msg.header.frame_id = ""
        msg.name = self.cfg.joint_names
        msg.position = sim.d.qpos[:7].tolist()
        msg.velocity = sim.d.qvel[:7].tolist()
        msg.effort = sim.tau.tolist()
        self._publish(self.pub_js, msg)

    def _track(self, ex: Execution, sim: Sim) -> None:
        st = ex.stats
        q_ref, _, _ = sim.reference(sim.t)
        st["max_joint_error_rad"] = max(st["max_joint_error_rad"], float(np.max(np.abs(sim.d.qpos[:7] - q_ref))))
        st["max_torque_over_limit"] = max(st["max_torque_over_limit"], float(np.max(np.abs(sim.tau) / self.cfg.torque_limits)))
        if ex.prev_tau is not None:
            rate = np.abs(sim.tau - ex.prev_tau) / CONTROL_PERIOD
            st["max_torque_rate_over_limit"] = max(st["max_torque_rate_over_limit"], float(np.max(rate / self.cfg.torque_rate_limits)))
        ex.prev_tau = sim.tau.copy()
        if (round(sim.t / CONTROL_PERIOD)) % 5 == 0 or sim.trajectory_done():  # truth every 5 ms while executing
            tr = sim.truth()
            planned, _ = sim.tray_pose_at(q_ref)
            st["max_tilt_rad"] = max(st["max_tilt_rad"], tr.tilt)
            st["max_slip_m"] = max(st["max_slip_m"], float(np.linalg.norm(tr.slip)))
            if tr.normal_force > 0 and tr.tilt < FALLEN_TILT:
                st["max_abs_cop_m"] = max(st["max_abs_cop_m"], float(np.linalg.norm(tr.cop)))
            st["min_normal_force_n"] = min(st["min_normal_force_n"], tr.normal_force)
            st["max_tray_error_m"] = max(st["max_tray_error_m"], float(np.linalg.norm(tr.tray_pos - planned)))
        if sim.trajectory_done() and ex.outcome is None and not ex.cancel:
            ex.outcome = ("succeed", Result.SUCCESSFUL, "")
            ex.done.set()

    def _publish_truth(self, sim: Sim) -> None:
        tr = sim.truth()
        stamp = _time_msg(self.epoch + sim.t)
        r = tr.tray_rot
        tray = TrayState()
        tray.header.stamp = stamp
        tray.header.frame_id = self.frame_id
        _pose(tray.pose, tr.tray_pos, matrix_to_quat(r))
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(sim.m, sim.d, mujoco.mjtObj.mjOBJ_SITE, sim.site_r, vel, 0)
        tray.twist.linear.x, tray.twist.linear.y, tray.twist.linear.z = (float(v) for v in vel[3:])
        tray.twist.angular.x, tray.twist.angular.y, tray.twist.angular.z = (float(v) for v in vel[:3])
        tray.tilt = tr.tray_tilt
        tray.source = "simulation"
        obj = ObjectState()
        obj.header.stamp = stamp
        obj.header.frame_id = self.frame_id
        obj.object_id = sim.obj.name
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, tr.object_quat)
        com = tr.object_pos + rot.reshape(3, 3)[:, 2] * sim.obj.height / 2
        _pose(obj.pose, com, tr.object_quat)
        cop_t = sim.cop_along_travel(tr) if tr.normal_force > 0 else math.nan
        obj.pressure_center_offset = float(cop_t)
        obj.pressure_center_limit = sim.obj.r0
        obj.tipping_margin = float(sim.obj.r0 - abs(cop_t)) if math.isfinite(cop_t) else -math.inf
        obj.friction_use = float(tr.tangential_force / (sim.obj.friction * tr.normal_force)) if tr.normal_force > 0 else math.inf
        obj.normal_force = tr.normal_force
        obj.stable = bool(tr.normal_force > 0 and tr.tilt < math.radians(1.0) and obj.friction_use <= 1.0)
        truth = Float64MultiArray()
        truth.data = [self.epoch + sim.t, tr.tilt, float(np.linalg.norm(tr.slip)), float(tr.cop[0]), float(tr.cop[1]), tr.normal_force]
        for pub, m in ((self.pub_tray, tray), (self.pub_obj, obj), (self.pub_truth, truth)):
            self._publish(pub, m)

    def _publish(self, pub, msg) -> None:
        """Publishes from the 1 kHz loop. A failed publish while the context is up is logged and
        the loop steps on: it used to stop the loop for good, silently, so the process stayed up
        with no joint states and no truth, which a test could only see as a 30 s timeout."""
        try:
            pub.publish(msg)
        except Exception as e:  # noqa: BLE001
            if not self.node.context.ok():  # shutting down
                self._stop.set()
            else:
                self.node.get_logger().error(f"publishing on {pub.topic_name} failed: {e!r} (stepping on)",
                                             throttle_duration_sec=1.0)

    # --- reset -------------------------------------------------------------------------
    def _on_reset(self, msg: String) -> None:
        with self.lock:
            if self.execution is not None:
                self.node.get_logger().warning("reset refused: a goal is executing")
                return
            name = msg.data.strip() or self.sim.obj.name
            try:
                sim = Sim(self.cfg, name, self.controller, joint_friction=self.joint_friction, torque_loop=self.torque_loop)
            except Exception as e:  # noqa: BLE001 - an unknown object id
                self.node.get_logger().error(f"reset refused: {e}")
                return
            t = self.sim.t
            sim.reset(self.start_q)
            sim.t = t  # the clock goes on
            self.sim = sim
            self.node.get_logger().info(f"reset: {name} standing on the tray at the start configuration")

    # --- action ------------------------------------------------------------------------
    def _goal(self, goal) -> GoalResponse:
        traj = goal.trajectory
        missing = [n for n in self.cfg.joint_names if n not in list(traj.joint_names)]
        if missing or not traj.points:
            self.node.get_logger().warning(f"goal rejected: missing joints {missing}" if missing else "goal rejected: empty trajectory")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _cancel(self, _handle) -> CancelResponse:
        return CancelResponse.ACCEPT

    def _execute(self, handle):
        goal = handle.request
        try:
            traj = JointTrajectory.from_msg(goal.trajectory).reordered(self.cfg.joint_names)
        except ValueError as e:
            res = Result(error_code=Result.INVALID_GOAL, error_string=str(e))
            handle.abort()
            return res
        stamp = goal.trajectory.header.stamp.sec + 1e-9 * goal.trajectory.header.stamp.nanosec
        with self.lock:
            start = self.sim.t + CONTROL_PERIOD if stamp == 0 else max(self.sim.t + CONTROL_PERIOD, stamp - self.epoch)
            ex = Execution(traj, start, self.sim.obj.name, self.controller)
            if self.execution is not None:  # JTC: a new goal preempts the running one
                self.execution.preempted = True
                self.execution.outcome = ("abort", Result.INVALID_GOAL, "Current goal cancelled due to new incoming action.")
                self.execution.done.set()
            self.execution = ex
        last_fb = 0.0
        while not ex.done.wait(0.002):
            if handle.is_cancel_requested:
                with self.lock:
                    ex.cancel = True
                    self.sim.stop()
                    ex.outcome = ("canceled", Result.SUCCESSFUL, "canceled")
                    ex.done.set()
                break
            now = time.monotonic()
            if now - last_fb >= self.feedback_period:
                last_fb = now
                self._feedback(handle, ex)
        with self.lock:
            if self.execution is ex:
                self.execution = None
            sim_t = self.sim.t
        self._feedback(handle, ex)
        how, code, text = ex.outcome
        st = dict(ex.stats)
        st["fell"] = bool(st["max_tilt_rad"] >= FALLEN_TILT)
        st["outcome"] = how
        st["end_time"] = self.epoch + sim_t
        summary = json.dumps(st)
        self.node.get_logger().info(f"goal {how}: {summary}")
        try:
            self.pub_summary.publish(String(data=summary))
        except Exception:  # noqa: BLE001
            pass
        getattr(handle, "succeed" if how == "succeed" else how)()
        return Result(error_code=code, error_string=text)

    def _feedback(self, handle, ex: Execution) -> None:
        with self.lock:
            sim = self.sim
            t = sim.t
            q, dq = sim.d.qpos[:7].copy(), sim.d.qvel[:7].copy()
            q_ref, dq_ref, ddq_ref = sim.reference(t)
            tfs = min(max(0.0, t - ex.start_time), ex.trajectory.duration) if ex.started else 0.0
        fb = FollowJointTrajectory.Feedback()
        fb.header.stamp = _time_msg(self.epoch + t)
        fb.joint_names = self.cfg.joint_names
        fb.desired.positions, fb.desired.velocities, fb.desired.accelerations = q_ref.tolist(), dq_ref.tolist(), ddq_ref.tolist()
        fb.desired.time_from_start = _duration_msg(tfs)
        fb.actual.positions, fb.actual.velocities = q.tolist(), dq.tolist()
        fb.actual.time_from_start = _duration_msg(tfs)
        fb.error.positions, fb.error.velocities = (q_ref - q).tolist(), (dq_ref - dq).tolist()
        fb.error.time_from_start = _duration_msg(tfs)
        try:
            handle.publish_feedback(fb)
        except Exception:  # noqa: BLE001
            pass


def _pose(pose, pos, quat_wxyz) -> None:
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in pos)
    pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = (float(v) for v in quat_wxyz)


def spin(sim_node: SimNode, threads: int = 4) -> None:
    """Runs the node until SIGINT/SIGTERM (rclpy's default handlers shut the context down)."""
    executor = MultiThreadedExecutor(num_threads=threads, context=sim_node.context)
    executor.add_node(sim_node.node)
    sim_node.start()
    try:
        executor.spin()
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        sim_node.close()
        executor.shutdown(timeout_sec=1.0)
    if sim_node.failed:
        raise SystemExit(1)
