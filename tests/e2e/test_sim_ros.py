"""The simulated FR3 over DDS: `python -m tools.fr3_sim serve` as its own process, the node
executing a plan on it (execute: true) through FollowJointTrajectory, and the simulation's
joint states (1 kHz, stamped with the simulated time of the positions) and truth topics.

Runs its own node and simulation on DOMAIN_ID + 52 (the simulation publishes
/franka/joint_states, which must not reach the other tests' nodes)."""
from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String

import conftest
from conftest import NodeProcess, wait_future, wait_until
from sim_support import SimProcess, SimSession
from tray_transport.action import PlanTransport as PlanTransportAction
from tray_transport.msg import ObjectState

DOMAIN = conftest.DOMAIN_ID + 52


@pytest.fixture(scope="module")
def env(node_binary):
    sim = SimProcess(DOMAIN, "fr3_sim", "--controller", "position", "--object", "obj2")
    args = ["--params-file", str(conftest.tray_config.config_path()), "--ros-args",
            "-p", "joint_states_topic:=franka/joint_states"]
    node = NodeProcess(node_binary, DOMAIN, "tray_transport_node_sim", args=args)
    session = SimSession(sim, node, "tray_transport_e2e_sim", DOMAIN)
    with session.setting_up():
        ros = session.ros
        state = {"js": [], "summaries": [], "objects": []}
        lock = threading.Lock()

        def on_js(msg):
            with lock:
                state["js"].append((time.time(), msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, list(msg.position)))

        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        ros.create_subscription(JointState, "/franka/joint_states", on_js, reliable)
        ros.create_subscription(String, "/fr3_sim/execution", lambda m: state["summaries"].append(json.loads(m.data)), latched)
        ros.create_subscription(ObjectState, "/fr3_sim/object_state", lambda m: state["objects"].append(m.object_id), reliable)
        reset = ros.create_publisher(String, "/fr3_sim/reset", reliable)
        client = ActionClient(ros, PlanTransportAction, "/plan_transport")
        sim.wait_ready()
        session.wait_for_action_server(client, conftest.DISCOVERY_TIMEOUT)
        wait_until(lambda: len(state["js"]) > 100, conftest.DISCOVERY_TIMEOUT, "the simulation's joint states")
        time.sleep(0.5)  # the node's own /franka/joint_states subscription
    yield dict(sim=sim, node=node, client=client, state=state, lock=lock, reset=reset)
    session.close()


def test_joint_states_carry_the_simulated_time(env):
    with env["lock"]:
        env["state"]["js"].clear()
    # 500 messages: 0.5 s at 1 kHz when machine and subscriber keep up (on a loaded 2-core VM
    # this rclpy subscriber has received as few as 62 per second).
    wait_until(lambda: len(env["state"]["js"]) >= 500, 60, "500 joint states")
    with env["lock"]:
        js = list(env["state"]["js"])
    arrival = np.array([a for a, _, _ in js])
    stamps = np.array([s for _, s, _ in js])
    steps = np.diff(stamps)
    # One message per 1 ms control period, each stamped with its period's simulated time
    # (a multiple of 1 ms after the simulation's epoch), in order. The simulation publishes
    # every period (tools/fr3_sim/ros_node.py), but this subscriber, a Python callback sharing
    # the test's interpreter, does not always take them all: the writer's KeepLast history
    # overwrites what it has not delivered. With a CPU hog on one core the median step was
    # 2 ms once (series of 2026-12-15 14:17; 1 ms in every other run), so the period is the
    # smallest step, and the median is printed, not asserted.
    assert np.all(steps > 0)
    assert np.allclose(steps / 1e-3, np.round(steps / 1e-3), atol=1e-3)
    assert np.min(steps) == pytest.approx(1e-3, abs=1e-6)
    print(f"[sim joint states] median step {np.median(steps) * 1e3:.1f} ms, "
          f"{np.mean(np.isclose(steps, 1e-3, atol=1e-6)) * 100:.0f} % of steps one period")
    # Simulated time never runs ahead of the wall clock (it is paced by it).
    assert np.all(stamps <= arrival + 1e-3)
    q = np.array([p for _, _, p in js])
    start = np.array(conftest.tray_config.TrayConfig().start)
    assert np.max(np.abs(q[-1] - start)) < 1e-3, "at rest at the configured start"


def test_execute_on_the_simulation_carries_the_object(env):
    # The simulation runs the position interface here: the goal says so (the configured default
    # is effort_pd, for which the node would shape the reference).
    g = PlanTransportAction.Goal(object_id="obj2", distance=0.4, planner="sampling", execute=True, controller="position")
    n_before = len(env["state"]["summaries"])
    handle = wait_future(env["client"].send_goal_async(g), 30, "goal response")
    assert handle.accepted
    res = wait_future(handle.get_result_async(), 60, "action result")
    r = res.result
    assert res.status == GoalStatus.STATUS_SUCCEEDED, r.message
    assert r.success and r.executed and r.controller_error_code == 0, r.message
    wait_until(lambda: len(env["state"]["summaries"]) > n_before, 30, "the simulation's execution summary")
    s = env["state"]["summaries"][-1]
    print(f"\n[sim over DDS] position interface, obj2 0.4 m: {json.dumps(s)}")
    assert s["outcome"] == "succeed" and s["object"] == "obj2" and s["points"] == len(r.trajectory.points)
    assert s["max_tilt_rad"] < np.radians(1.0) and s["max_slip_m"] < 1e-3 and not s["fell"]
    assert s["max_tray_error_m"] < 1e-3
    env["node"].assert_alive()
    env["sim"].assert_alive()


def test_reset_stands_another_object_at_the_start(env):
    env["reset"].publish(String(data="obj1"))
    wait_until(lambda: env["state"]["objects"] and env["state"]["objects"][-1] == "obj1", 30, "obj1 on the tray")
    # The arm is back at the start (the subscriber may still be working through older messages).
    start = np.array(conftest.tray_config.TrayConfig().start)

    def at_start():
        with env["lock"]:
            return np.max(np.abs(np.array(env["state"]["js"][-1][2]) - start)) < 1e-3

    wait_until(at_start, 30, "joint states at the start configuration")
    env["reset"].publish(String(data="no_such_object"))
    wait_until(lambda: "reset refused" in env["sim"].log_text(), 30, "the simulation to refuse an unknown object")
    assert "no_such_object" in env["sim"].log_text()
    assert env["state"]["objects"][-1] == "obj1"
    env["sim"].assert_alive()
