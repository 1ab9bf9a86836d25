"""PlanTransport goals with `execute: true` against a Python stand-in for franka_ros2's
fr3_arm_controller (standin_controller.py): success and feedback, live margins against the
planned ones, cancel propagation, a rejected goal, an aborting controller, a start-state
mismatch, an absent controller and the stability monitor's abort.

These tests publish /joint_states, so they run their own node on their own domain
(DOMAIN_ID + 50) and do not disturb the rest of the suite.
"""
from __future__ import annotations

import re
import threading
import time

import numpy as np
import pytest
import rclpy
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

import conftest
from conftest import NodeProcess, wait_future, wait_until
from spinning import Spinner
from standin_controller import StandIn
from tray_transport.action import PlanTransport as PlanTransportAction
from tray_transport.msg import ObjectState

# Timing bound (conftest.timing), from 15 suite runs on this 2-core VM (2026-12-15,
# load average 1-13; tools/e2e_series.sh + tools/timing_report.py): an absent controller fails
# the goal after the test's execution.server_timeout of 1.5 s plus discovery: median 2434
# ms, max 2498 ms. 10 s still fails a goal that hangs on the missing server.
ABSENT_CONTROLLER_BOUND = 10.0

DOMAIN = conftest.DOMAIN_ID + 50
# The final feedback was there when the result came, or within 0.1 ms, in all 15 runs; 2 s
# is far beyond any DDS delivery on loopback and still fails one that never comes.
FINAL_FEEDBACK_TIMEOUT = 2.0
# The live monitor's worst margin vs the plan's, same motion: the monitor's unit test bounds
# its worst-margin error at 0.015 for jittered/dropped/duplicated samples (src/monitor); over
# DDS from the stand-in (1 kHz, Python scheduling) the measured deviation was -0.015..-0.006
# (14 runs, 2026-12-15, tools/timing_report.py). 0.05 leaves room
# for a loaded machine without hiding a filter that smooths the edge away (0.12-0.36 before).
MARGIN_DEVIATION_BOUND = 0.05
DISTANCE = 0.3
# The node's watchdog (execution.joint_state_max_age, shipped 0.5 s for franka_ros2's 1 kHz
# real-time publisher) gets 3 s here, as in test_sim_execute*.py: the stand-in is a Python
# thread in the test process, and on a loaded machine such a thread is descheduled for a while
# (0.03-1.3 s measured for the simulation inside the suite, docs/simulation.md; one series run
# at load ~5 aborted this test's execution through the 0.5 s watchdog, 2026-12-15). The
# stand-in's worst gap is recorded per execution (conftest.timing) against this bound;
# test_lost_joint_states_abort_the_execution still trips the watchdog (the silent stand-in
# keeps its goal until cancelled).
JOINT_STATE_MAX_AGE = 3.0
FR3_JOINTS = [f"fr3_joint{i}" for i in range(1, 8)]


class Ctx:
    """An rclpy context on DOMAIN spun in the background."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=DOMAIN)
        self.node = rclpy.create_node("tray_transport_e2e_execute", context=self.context)
        self.ctrl_node = rclpy.create_node("fr3_arm_controller_standin", context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=6, context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.ctrl_node)
        self.spinner = Spinner(self.executor, self.context, "execute")

    def close(self):
        self.spinner.stop()
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.ctrl_node.destroy_node()
        rclpy.shutdown(context=self.context)


def start_node(binary, name, *params, remaps=()):
    args = ["--params-file", str(conftest.tray_config.config_path()), "--ros-args"]
    # The stand-in follows its command exactly, as a joint position interface does: the node
    # must send it the plan itself (the shipped default, effort_pd, shapes the reference for
    # a PD controller; test_sim_execute*.py checks that path).
    for p in ("execution.server_timeout:=1.5", "execution.controller.kind:=position", *params):
        args += ["-p", p]
    for r in remaps:
        args += ["-r", r]
    node = NodeProcess(binary, DOMAIN, name, args=args)
    time.sleep(0.3)
    node.assert_alive()
    return node


@pytest.fixture(scope="module")
def env(node_binary, cfg):
    start = list(cfg.start) if cfg.start is not None else None
    assert start is not None, "the config names no start configuration"
    ctx = Ctx()
    # As franka_ros2: the measured joints at the controller rate on /franka/joint_states.
    standin = StandIn(ctx.ctrl_node, FR3_JOINTS, start, rate=500.0, joint_states="/franka/joint_states")
    node = start_node(node_binary, "tray_transport_node_execute", "joint_states_topic:=franka/joint_states",
                      f"execution.joint_state_max_age:={JOINT_STATE_MAX_AGE}")
    client = ActionClient(ctx.node, PlanTransportAction, "/plan_transport")
    deadline = time.monotonic() + conftest.DISCOVERY_TIMEOUT
    while not client.wait_for_server(timeout_sec=0.2):
        node.assert_alive()
        assert time.monotonic() < deadline, "the node's action server was not discovered"
    conftest.settle()
    # The node must see the stand-in's action server and /joint_states before the first goal.
    time.sleep(1.0)
    yield dict(ctx=ctx, standin=standin, node=node, client=client, start=start)
    standin.close()
    rc = node.stop()
    ctx.close()
    assert rc == 0, f"the execute node did not stop cleanly:\n{node.log_text()[-3000:]}"


@pytest.fixture(autouse=True)
def at_start(env):
    """Each test starts with the stand-in at rest in the start configuration."""
    s = env["standin"]
    wait_until(lambda: not s.executing.is_set(), 30, "the stand-in to finish")
    s.mode = "follow"
    s.set_q(env["start"])
    s.goals.clear()
    s.results.clear()
    s.cancel_requests = 0
    time.sleep(0.3)  # the node's filter window forgets the jump
    s.reset_gap()
    yield
    env["node"].assert_alive()


class Run:
    def __init__(self, client, goal):
        self.feedback = []
        self.lock = threading.Lock()
        self.handle = wait_future(client.send_goal_async(goal, feedback_callback=self._fb), 30, "goal response")
        assert self.handle.accepted
        self.result_future = self.handle.get_result_async()

    def _fb(self, msg):
        with self.lock:
            self.feedback.append((time.monotonic(), msg.feedback))

    def executing(self):
        with self.lock:
            return [f for _, f in self.feedback if f.phase == "executing"]

    def final_feedback(self, timeout=FINAL_FEEDBACK_TIMEOUT):
        """The executing feedback once the last one (progress 1) is in. The node publishes it
        before the result, but feedback (a topic) and result (a service reply) travel on
        different DDS readers and rclpy's executor may run the result callback first: ROS 2
        does not order them, so a client must not assume it."""
        t0 = time.monotonic()
        wait_until(lambda: (self.executing() or [None])[-1] is not None and self.executing()[-1].progress == 1.0,
                   timeout, "the final executing feedback (progress 1)")
        return self.executing(), time.monotonic() - t0

    def result(self, timeout=60):
        return wait_future(self.result_future, timeout, "action result")


def goal(**fields):
    g = PlanTransportAction.Goal()
    g.object_id = fields.pop("object_id", "obj2")
    g.distance = float(fields.pop("distance", DISTANCE))
    g.planner = fields.pop("planner", "sampling")
    g.execute = fields.pop("execute", True)
    for k, v in fields.items():
        setattr(g, k, v)
    return g


def test_execute_succeeds_with_feedback_and_live_margins(env):
    s, client = env["standin"], env["client"]
    states = []
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    sub = env["ctx"].node.create_subscription(ObjectState, "/object_state", states.append, qos)
    try:
        run = Run(client, goal())
        res = run.result()
    finally:
        env["ctx"].node.destroy_subscription(sub)
    r = res.result
    conftest.timing("stand-in's longest joint-state gap during an execution", s.max_gap, JOINT_STATE_MAX_AGE)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, f"{r.message} (stand-in's longest gap {s.max_gap:.3f} s)"
    assert r.success and r.executed, r.message
    assert r.controller_error_code == 0 and r.controller_error_string == ""
    # The controller got exactly the plan, stamp zero = start now, all joints.
    assert len(s.goals) == 1
    sent = s.goals[0].trajectory
    assert (sent.header.stamp.sec, sent.header.stamp.nanosec) == (0, 0)
    assert list(sent.joint_names) == FR3_JOINTS
    assert len(sent.points) == len(r.trajectory.points)
    tfs = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in sent.points]
    assert all(b > a for a, b in zip(tfs, tfs[1:])), "time_from_start strictly increasing"
    assert list(sent.points[0].positions) == pytest.approx(env["start"], abs=0.01)
    # Feedback: executing phase, progress rising to 1, margins present.
    ex, late = run.final_feedback()
    conftest.timing("final executing feedback after the result", late, FINAL_FEEDBACK_TIMEOUT)
    assert len(ex) >= 5, f"{len(ex)} executing feedback messages"
    progress = [f.progress for f in ex]
    # Intermediate values come only from the controller's FollowJointTrajectory feedback
    # (desired.time_from_start): proof that our mirror reads its wire layout.
    assert sum(1 for p in progress if 0.05 < p < 0.95) >= 3, progress
    assert progress[-1] == pytest.approx(1.0, abs=1e-6)
    assert all(b >= a - 1e-9 for a, b in zip(progress, progress[1:]))
    assert all(f.worst_margin <= f.margin + 1e-12 for f in ex)
    worst_fb = min(f.worst_margin for f in ex)
    assert worst_fb == pytest.approx(r.min_measured_margin, abs=1e-9)
    # Live margins vs planned: the plan runs close to the stability edge (min_margin ~ 0);
    # the measured worst margin follows it within the filter's smoothing, stays above the
    # abort threshold, and the object moves (margin well below 1 at some point).
    print(f"\n[execute] planned min_margin {r.min_margin:.3f}, measured worst {r.min_measured_margin:.3f}, "
          f"{len(ex)} executing feedback messages")
    assert r.min_measured_margin > -0.5, (r.min_measured_margin, r.min_margin)
    conftest.measured("measured minus planned worst margin", r.min_measured_margin - r.min_margin, MARGIN_DEVIATION_BOUND, "")
    assert r.min_measured_margin < 0.6
    # /object_state from the measured motion during execution.
    live = [o for o in states if o.object_id == "obj2"]
    assert len(live) > 10
    assert min(o.tipping_margin for o in live) < 0.8 * 0.006


def test_execute_a_path_plan(env, cfg):
    """A path (the L of test_paths.py, through its corner) executes like a line: the controller
    gets the whole path, the monitor judges the measured motion in 3-D, the goal succeeds."""
    from geometry_msgs.msg import Point
    from test_paths import E2E_LIMITS, L_PATH

    s, client = env["standin"], env["client"]
    r = cfg.tray_pose(env["start"])[:3, 3]
    g = goal(distance=0.0, blend_radius=0.1,
             waypoints=[Point(x=float(r[0] + o[0]), y=float(r[1] + o[1]), z=float(r[2] + o[2])) for o in L_PATH])
    g.use_limits = True
    for k, v in E2E_LIMITS.items():
        setattr(g.limits, k, float(v))
    run = Run(client, g)
    res = run.result()
    out = res.result
    assert res.status == GoalStatus.STATUS_SUCCEEDED, out.message
    assert out.success and out.executed and out.controller_error_code == 0, out.message
    assert "path plan" in out.message and "through corners" in out.message, out.message
    assert len(s.goals) == 1
    sent = s.goals[0].trajectory
    assert len(sent.points) == len(out.trajectory.points)
    end = cfg.tray_pose(list(sent.points[-1].positions))[:3, 3]
    goal_r = r + np.asarray(L_PATH[-1])
    assert np.linalg.norm(end - goal_r) < 1e-4, f"the sent path ends {np.linalg.norm(end - goal_r):.3g} m from the goal"
    # The monitor measured the motion (the 3-D margin); its worst is above the abort threshold
    # (the goal succeeded). Its deviation from the planned worst margin is printed, not bounded:
    # no distribution of it has been measured for paths yet.
    ex, _ = run.final_feedback()
    assert len(ex) >= 5
    assert out.min_measured_margin < 0.9, "the monitor saw no load on the object"
    print(f"\n[execute path] planned min_margin {out.min_margin:.3f}, measured worst {out.min_measured_margin:.3f}")


def test_cancel_propagates_to_the_controller(env):
    s, client = env["standin"], env["client"]
    run = Run(client, goal(distance=0.4))
    wait_until(lambda: s.executing.is_set(), 30, "the controller to start")
    time.sleep(0.1)
    wait_future(run.handle.cancel_goal_async(), 10, "cancel response")
    res = run.result()
    assert res.status == GoalStatus.STATUS_CANCELED, res.result.message
    assert not res.result.success and not res.result.executed
    assert s.cancel_requests == 1
    assert "cancel" in res.result.message


def test_second_execution_while_one_runs_is_refused(env):
    s, client = env["standin"], env["client"]
    first = Run(client, goal(distance=0.4))
    wait_until(lambda: s.executing.is_set(), 30, "the controller to start")
    second = Run(client, goal(distance=0.2, start_joint_positions=env["start"])).result()
    assert second.status == GoalStatus.STATUS_ABORTED
    assert "another execution is running" in second.result.message, second.result.message
    res = first.result()
    assert res.status == GoalStatus.STATUS_SUCCEEDED and res.result.executed, res.result.message
    assert len(s.goals) == 1


def test_rejected_goal_fails_clearly(env):
    s, client = env["standin"], env["client"]
    s.mode = "reject"
    res = Run(client, goal()).result()
    assert res.status == GoalStatus.STATUS_ABORTED
    assert not res.result.success and not res.result.executed
    assert "rejected" in res.result.message, res.result.message
    assert len(s.goals) == 1


def test_controller_abort_is_reported_with_its_error(env):
    s, client = env["standin"], env["client"]
    s.mode = "abort"
    res = Run(client, goal()).result()
    r = res.result
    assert res.status == GoalStatus.STATUS_ABORTED
    assert not r.success and not r.executed
    assert r.controller_error_code == -4, r.message  # PATH_TOLERANCE_VIOLATED
    assert "path tolerance" in r.controller_error_string
    assert "path tolerance" in r.message


def test_start_state_mismatch_is_refused(env):
    s, client = env["standin"], env["client"]
    start = list(env["start"])
    off = list(start)
    off[0] += 0.05
    # Plan from a configuration 0.05 rad away from where the robot is.
    res = Run(client, goal(start_joint_positions=off)).result()
    r = res.result
    assert res.status == GoalStatus.STATUS_ABORTED
    assert not r.success and not r.executed
    assert "start state mismatch" in r.message and "fr3_joint1" in r.message, r.message
    assert s.goals == [], "nothing may reach the controller"
    assert len(r.trajectory.points) > 0, "the plan itself is still returned"


def test_stability_monitor_aborts_a_too_aggressive_motion(env):
    s, client = env["standin"], env["client"]
    s.mode = "aggressive"  # plays the plan 2.5x faster: 6x the acceleration
    res = Run(client, goal(distance=0.4)).result()
    r = res.result
    assert res.status == GoalStatus.STATUS_ABORTED, r.message
    assert not r.success and not r.executed
    assert "stability monitor" in r.message, r.message
    print(f"\n[execute] aggressive: {r.message}")
    assert r.min_measured_margin < -0.5
    assert s.cancel_requests == 1, "the controller goal is cancelled"


def test_lost_joint_states_abort_the_execution(env):
    s, client = env["standin"], env["client"]
    s.mode = "silent"  # the controller runs, the measurements stop
    res = Run(client, goal(distance=0.4)).result()
    r = res.result
    assert res.status == GoalStatus.STATUS_ABORTED, r.message
    assert "no joint states" in r.message and "blind" in r.message, r.message
    # Not before the configured age: "no joint states for 3.01 s (...".
    silent_for = float(re.search(r"no joint states for ([0-9.]+) s", r.message).group(1))
    assert silent_for >= JOINT_STATE_MAX_AGE, r.message
    assert s.cancel_requests == 1


def test_execute_with_preview_is_refused(env):
    res = Run(env["client"], goal(preview=True)).result()
    assert res.status == GoalStatus.STATUS_ABORTED
    assert "cannot be combined" in res.result.message
    assert env["standin"].goals == []


def test_absent_controller_fails_and_node_keeps_serving(env, node_binary):
    node = start_node(
        node_binary,
        "tray_transport_node_no_controller",
        "execution.controller_action:=/absent_controller/follow_joint_trajectory",
        remaps=("__ns:=/b",),
    )
    # Node B (namespace /b, default joint_states_topic) listens on /b/joint_states: publish the
    # start there (the start check passes, so the goal really goes to the absent controller).
    from sensor_msgs.msg import JointState

    pub = env["ctx"].node.create_publisher(JointState, "/b/joint_states", 10)
    stop = threading.Event()

    def publish():
        while not stop.is_set():
            msg = JointState()
            msg.header.stamp = env["ctx"].node.get_clock().now().to_msg()
            msg.name = FR3_JOINTS
            msg.position = [float(v) for v in env["start"]]
            pub.publish(msg)
            time.sleep(0.01)

    th = threading.Thread(target=publish, daemon=True)
    th.start()
    client = None
    try:
        client = ActionClient(env["ctx"].node, PlanTransportAction, "/b/plan_transport")
        wait_until(lambda: client.wait_for_server(timeout_sec=0.1), 30, "/b/plan_transport")
        conftest.settle()
        t0 = time.monotonic()
        res = Run(client, goal()).result()
        r = res.result
        assert res.status == GoalStatus.STATUS_ABORTED
        assert not r.success and "did not answer" in r.message and "/absent_controller" in r.message, r.message
        conftest.timing("absent controller -> the goal fails", time.monotonic() - t0, ABSENT_CONTROLLER_BOUND)
        # Still serving: a plain plan works.
        res = Run(client, goal(execute=False)).result()
        assert res.status == GoalStatus.STATUS_SUCCEEDED and res.result.success
        node.assert_alive()
    finally:
        stop.set()
        th.join(2.0)
        env["ctx"].node.destroy_publisher(pub)
        if client is not None:
            client.destroy()
        assert node.stop() == 0
