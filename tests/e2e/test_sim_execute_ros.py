"""The real path over DDS: the node executes plans on the simulated FR3 running franka_ros2's
stock controller (`python -m tools.fr3_sim serve --controller effort_pd --torque-loop`, its
own process: the PD's command goes to the FR3's joint torque controller, which the simulation
models as ideal, rotor inertia and joint friction supplied by the motor), with the goal's
controller left to the configuration (effort_pd): the node sends the reference shaped through
the PD law, the simulation runs the PD at 1 kHz on its joint states and the node's stability
monitor watches them (on the bare Menagerie joints, where the PD must drive the rotors too,
the tray lags by up to ~7 mrad of tilt and the monitor's default abort_margin cancels obj2
at 0.16 s although the object would have stood: docs/execute.md). The
object's true tilt and slip come from the simulation's execution summary, the tray's final
pose from its true state (/fr3_sim/tray_state). Node and simulation on DOMAIN_ID + 54.
test_sim_execute.py covers every object, planner and controller offline."""
from __future__ import annotations

import json
import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

import conftest
from conftest import NodeProcess, wait_future, wait_until
from sim_support import SimProcess, SimSession
from tray_transport.action import PlanTransport as PlanTransportAction
from tray_transport.msg import ObjectState, TrayState

DOMAIN = conftest.DOMAIN_ID + 54
JOINT_STATE_MAX_AGE = 3.0  # s, see env()


@pytest.fixture(scope="module")
def env(node_binary):
    sim = SimProcess(DOMAIN, "fr3_sim_effort_pd", "--controller", "effort_pd", "--torque-loop", "--object", "obj2")
    # The simulation is a Python process stepping MuJoCo at 1 kHz: on a loaded machine it is
    # descheduled for a while and its joint states stop meanwhile (lags of 0.03-1.3 s measured
    # inside the e2e suite at load average 9-12, docs/simulation.md; one 1.03 s gap at load
    # 20 aborted a run through the node's 0.5 s watchdog). This test is about the controller
    # path, so the watchdog gets 3 s here; test_execute.py tests it against the stand-in.
    args = ["--params-file", str(conftest.tray_config.config_path()), "--ros-args",
            "-p", "joint_states_topic:=franka/joint_states", "-p", f"execution.joint_state_max_age:={JOINT_STATE_MAX_AGE}"]
    node = NodeProcess(node_binary, DOMAIN, "tray_transport_node_sim_effort", args=args)
    session = SimSession(sim, node, "tray_transport_e2e_sim_effort", DOMAIN)
    with session.setting_up():
        ros = session.ros
        state = {"summaries": [], "tray": None, "objects": []}
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        ros.create_subscription(String, "/fr3_sim/execution", lambda m: state["summaries"].append(json.loads(m.data)), latched)
        ros.create_subscription(TrayState, "/fr3_sim/tray_state", lambda m: state.__setitem__("tray", m), reliable)
        ros.create_subscription(ObjectState, "/fr3_sim/object_state", lambda m: state["objects"].append(m.object_id), reliable)
        reset = ros.create_publisher(String, "/fr3_sim/reset", reliable)
        client = ActionClient(ros, PlanTransportAction, "/plan_transport")
        sim.wait_ready()
        session.wait_for_action_server(client, conftest.DISCOVERY_TIMEOUT)
        wait_until(lambda: state["tray"] is not None, conftest.DISCOVERY_TIMEOUT, "the simulation's tray state")
        time.sleep(0.5)  # the node's own /franka/joint_states subscription
    yield dict(sim=sim, node=node, client=client, state=state, reset=reset)
    session.close()


def tray_position(msg: TrayState) -> np.ndarray:
    p = msg.pose.position
    return np.array([p.x, p.y, p.z])


@pytest.mark.parametrize("object_id,planner", [("obj2", "sampling"), ("obj3", "dp")])
def test_stock_controller_carries_the_object_with_the_shaped_reference(env, cfg, object_id, planner):
    state = env["state"]
    env["reset"].publish(String(data=object_id))
    wait_until(lambda: state["objects"] and state["objects"][-1] == object_id, 30, f"{object_id} on the tray")
    time.sleep(0.5)  # the arm settles at the start under the PD; the node sees it in /franka/joint_states
    n_before = len(state["summaries"])
    goal = PlanTransportAction.Goal(object_id=object_id, distance=0.4, planner=planner, execute=True)
    handle = wait_future(env["client"].send_goal_async(goal), 30, "goal response")
    assert handle.accepted
    res = wait_future(handle.get_result_async(), 120, "action result")
    r = res.result
    assert res.status == GoalStatus.STATUS_SUCCEEDED and r.success and r.executed, r.message
    assert "sent to effort_pd: the reference shaped through the PD law" in r.message, r.message
    wait_until(lambda: len(state["summaries"]) > n_before, 30, "the simulation's execution summary")
    s = state["summaries"][-1]
    print(f"\n[sim over DDS] effort_pd, {object_id} {planner} 0.4 m, shaped: {json.dumps(s)}")
    assert s["controller"] == "effort_pd" and s["outcome"] == "succeed" and s["object"] == object_id
    assert s["points"] > len(r.trajectory.points), "the shaped reference has its settling tail"
    assert not s["fell"] and s["max_tilt_rad"] < np.radians(1.0), s
    assert s["max_slip_m"] < 1e-3, s  # includes MuJoCo's ~0.26 mm creep (docs/simulation.md)
    # The tray ends at the target: the plan's last point, by the FK of the configured mount.
    time.sleep(0.3)
    target = cfg.tray_pose([float(v) for v in r.trajectory.points[-1].positions])[:3, 3]
    start = cfg.tray_pose([float(v) for v in r.trajectory.points[0].positions])[:3, 3]
    np.testing.assert_allclose(target - start, [0.4, 0.0, 0.0], atol=1e-6)
    final = np.linalg.norm(tray_position(state["tray"]) - target)
    print(f"[sim over DDS] tray {final * 1e3:.3f} mm from the target")
    assert final < 1e-3, final
    env["node"].assert_alive()
    env["sim"].assert_alive()
