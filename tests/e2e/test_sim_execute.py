"""Execution that knows its controller, judged by the simulated FR3 (issue 14).

The node plans obj1-obj3, 0.4 m, with `sampling` and `dp`, and executes each plan with
`controller: effort_pd` (franka_ros2's stock fr3_arm_controller: the node sends a reference
shaped through the PD law) and with `controller: position`, against a controller that records
what it is sent (tools/fr3_sim/capture.py; node on DOMAIN_ID + 51). Then, without DDS:

- what the node returns and what it sends keep every FR3 condition, checked here in Python
  with the simulation's model (fr3_conditions.py: MuJoCo's inverse dynamics), and the shaped
  reference makes the PD law output exactly the planned motion's torques;
- the simulation plays what was sent with that controller (tools.fr3_sim.sim.replay, the
  default model: Menagerie's joint damping and friction left uncompensated): the object
  tilts less than 1 deg, slides less than 1 mm, the tray ends within 1 mm of the target;
- the same plans sent unshaped to the effort controller (what `shaping: false` sends: the
  plan itself) are recorded, not asserted.

test_sim_execute_ros.py runs a few of these over DDS on the simulation itself."""
from __future__ import annotations

import json
import math
import os
import time

import numpy as np
import pytest
import rclpy
from action_msgs.msg import GoalStatus
from rclpy.executors import MultiThreadedExecutor

import conftest
import fr3_conditions
import sim_support
from conftest import NodeProcess, make_action_client, wait_future
from spinning import Spinner
from tools.fr3_sim.capture import CaptureController
from tools.fr3_sim.reference import JointTrajectory
from tools.fr3_sim.sim import replay
from tray_transport.action import PlanTransport as PlanTransportAction

DOMAIN = conftest.DOMAIN_ID + 51
JOINT_STATE_MAX_AGE = 3.0  # s, as in test_sim_execute_ros.py (stalls measured up to 1.3 s, docs/simulation.md)
OBJECTS = ["obj1", "obj2", "obj3"]
PLANNERS = ["sampling", "dp"]
CONTROLLERS = ["effort_pd", "position"]
CASES = [(o, p, c) for o in OBJECTS for p in PLANNERS for c in CONTROLLERS]
# MuJoCo's soft friction lets the object creep under tangential load, ~0.26 mm over a 0.4 m
# plan in the exact replay (docs/simulation.md): part of every slip measured here.
CREEP = 0.26e-3


@pytest.fixture(scope="module")
def scfg():
    return sim_support.load_config()


@pytest.fixture(scope="module")
def captured(node_binary, cfg):
    """Every case executed once against the capture controller: (result, sent trajectory)."""
    # The capture controller's joint states (200 Hz, this Python process) stop while the
    # process is descheduled: a 0.53 s gap at load average 13 tripped the node's 0.5 s
    # watchdog (2026-12-15). This test is about what is sent, so the watchdog gets
    # JOINT_STATE_MAX_AGE here; test_execute.py tests it against the stand-in.
    args = ["--params-file", str(conftest.tray_config.config_path()), "--ros-args",
            "-p", "joint_states_topic:=franka/joint_states", "-p", f"execution.joint_state_max_age:={JOINT_STATE_MAX_AGE}"]
    node = NodeProcess(node_binary, DOMAIN, "tray_transport_node_capture", args=args)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    ros = rclpy.create_node("tray_transport_e2e_capture", context=context)
    executor = MultiThreadedExecutor(num_threads=4, context=context)
    executor.add_node(ros)
    spinner = Spinner(executor, context, "capture")
    capture = CaptureController(ros, cfg.joint_names, cfg.start)
    out = {}
    try:
        client = make_action_client(ros, node)
        time.sleep(0.5)  # the node's /franka/joint_states subscription sees the arm at rest
        for case in CASES:
            obj, planner, controller = case
            n = len(capture.goals)
            goal = PlanTransportAction.Goal(object_id=obj, distance=0.4, planner=planner, execute=True, controller=controller)
            handle = wait_future(client.send_goal_async(goal), 30, "goal response")
            assert handle.accepted
            res = wait_future(handle.get_result_async(), 120, f"result of {case}")
            r = res.result
            assert res.status == GoalStatus.STATUS_SUCCEEDED and r.success and r.executed, (case, r.message)
            assert len(capture.goals) == n + 1, case
            out[case] = (r, capture.goals[n].trajectory)
        # A controller the node does not know: refused before planning, naming the field,
        # nothing sent.
        n = len(capture.goals)
        bad = PlanTransportAction.Goal(object_id="obj2", distance=0.4, execute=True, controller="velocity")
        handle = wait_future(client.send_goal_async(bad), 30, "goal response")
        res = wait_future(handle.get_result_async(), 30, "result of the bad goal")
        out["bad controller"] = (res, len(capture.goals) - n)
        node.assert_alive()
        yield out
    finally:
        capture.close()
        spinner.stop()
        rc = node.stop()
        executor.shutdown(timeout_sec=2.0)
        ros.destroy_node()
        rclpy.shutdown(context=context)
    assert rc == 0, node.log_text()[-2000:]


def test_unknown_controller_is_refused_naming_the_field(captured):
    res, sent = captured["bad controller"]
    assert res.status == GoalStatus.STATUS_ABORTED and not res.result.success and not res.result.executed
    assert sent == 0
    msg = res.result.message
    assert "invalid controller" in msg and "`velocity`" in msg and "effort_pd" in msg and "position" in msg, msg


def arrays(traj):
    j = JointTrajectory.from_msg(traj)
    return j, j.t, j.q, j.dq, j.ddq


@pytest.mark.parametrize("case", CASES, ids=["-".join(c) for c in CASES])
def test_returned_and_sent_keep_every_fr3_condition(captured, scfg, cfg, case):
    obj_id, planner, controller = case
    result, sent_msg = captured[case]
    obj = scfg.object(obj_id)
    plan, t, q, dq, ddq = arrays(result.trajectory)
    sent, ts, qs, dqs, ddqs = arrays(sent_msg)
    assert list(sent_msg.joint_names) == cfg.joint_names
    # What the node returns: every condition, the torques from MuJoCo's inverse dynamics.
    used = fr3_conditions.plan_usage(scfg, cfg, obj, t, q, dq, ddq)
    assert used.pop("inside position limits")
    print(f"\n[fr3 conditions] {obj_id} {planner}: returned plan " + ", ".join(f"{k} {v[0]:.3f} (joint {v[1]})" for k, v in used.items()))
    for name, (ratio, joint, when) in used.items():
        # 1e-6: the node's own values, from its Rust model, agree with MuJoCo's to ~1e-14.
        assert ratio <= 1.0 + 1e-6, f"{name}: {ratio:.4f} of the limit, joint {joint}, t = {when:.3f} s"
    # What the node sends.
    sent_used = fr3_conditions.sent_usage(scfg, cfg, ts, qs, dqs)
    assert sent_used.pop("inside position limits")
    for name, (ratio, joint, when) in sent_used.items():
        assert ratio <= 1.0 + 1e-9, f"sent {name}: {ratio:.4f} of the limit, joint {joint}, t = {when:.3f} s"
    assert np.all(np.diff(ts) > 0) and abs(ts[0]) < 1e-12
    if controller == "position":
        # The plan itself, point for point.
        assert len(ts) == len(t)
        np.testing.assert_array_equal(qs, q)
        np.testing.assert_array_equal(dqs, dq)
        assert "sent to position: the planned motion" in result.message
        return
    # effort_pd: the plan's points first, then a settling tail that holds the end and ends at
    # rest (joint_trajectory_controller rejects goals that end moving).
    n = len(t)
    assert len(ts) > n and np.allclose(ts[:n], t, atol=1e-9)
    assert np.all(dqs[-1] == 0.0) and np.all(ddqs[-1] == 0.0)
    # The PD law on the plan gives the torques the planned motion needs (computed here by
    # MuJoCo): p (q_ref - q) + d (dq_ref - dq) = tau(arm + payload + object) - g(arm + payload).
    p, d = scfg.p_gains, scfg.d_gains
    pd = p * (qs[:n] - q) + d * (dqs[:n] - dq)
    want = fr3_conditions.feed_forward_torques(scfg, obj, q, dq, ddq)
    err = np.max(np.abs(pd - want))
    assert err <= 1e-6 * np.max(np.abs(want)), err
    # The offset is real: without it the PD would lag (it reaches millimetres at the tray).
    offset = np.max(np.abs(qs[:n] - q))
    assert offset > 1e-3, offset
    # The PD's torque command keeps the torque and torque-rate limits (necessary for the
    # FR3's torque interface): from its hold torque at rest to the end of the tail.
    rest_end = fr3_conditions.feed_forward_torques(scfg, obj, q[-1:], np.zeros((1, 7)), np.zeros((1, 7)))[0]
    tail_pd = p * (qs[n:] - q[-1]) + d * dqs[n:]
    command = np.vstack([want[:1] - (want[0] - fr3_conditions.feed_forward_torques(scfg, obj, q[:1], np.zeros((1, 7)), np.zeros((1, 7)))[0]),
                         want, tail_pd, rest_end])
    rate = np.max(np.abs(np.diff(command, axis=0)) / (t[1] - t[0]) / scfg.torque_rate_limits)
    assert rate <= 1.0 + 1e-6, rate
    assert np.max(np.abs(want) / scfg.torque_limits) <= 1.0
    assert "sent to effort_pd: the reference shaped through the PD law" in result.message
    print(f"[fr3 conditions] {obj_id} {planner}: sent to effort_pd: offset up to {offset * 1e3:.1f} mrad, "
          f"PD torque rate {rate:.3f} of the limit, {len(ts) - n} settling points")


@pytest.mark.parametrize("case", CASES, ids=["-".join(c) for c in CASES])
def test_the_simulation_carries_the_object(captured, scfg, cfg, case):
    obj_id, planner, controller = case
    result, sent_msg = captured[case]
    plan = JointTrajectory.from_msg(result.trajectory)
    sent = JointTrajectory.from_msg(sent_msg)
    rep = replay(scfg, sent, controller, obj_id, after=0.2, planned=plan, model_cop=False)
    s = rep.summary
    print(f"\n[sim execute] {obj_id} {planner} {controller}: " + json.dumps({k: round(s[k], 6) if isinstance(s[k], float) else s[k] for k in (
        "max_tilt_deg", "max_slip_m", "max_abs_cop_over_r0", "max_tray_error_m", "max_line_error_m", "final_tray_error_m",
        "max_torque_over_limit", "max_torque_rate_over_limit")}))
    assert not s["fell"] and s["max_tilt_deg"] < 1.0, s
    # Includes MuJoCo's creep (CREEP), which the exact replay shows as well.
    assert s["max_slip_m"] < 1e-3, s
    # The tray ends at the target: start + 0.4 m along +x (FK of the plan's last point).
    start, end = cfg.tray_pose(plan.q[0])[:3, 3], cfg.tray_pose(plan.q[-1])[:3, 3]
    np.testing.assert_allclose(end - start, [0.4, 0.0, 0.0], atol=1e-6)
    assert s["final_tray_error_m"] < 1e-3, s
    assert rep.tilt[-1] < math.radians(0.1)


def test_unshaped_effort_pd_record(captured, scfg):
    """Recorded, not asserted: the plans sent unshaped to the stock effort controller (what
    `execution.controller.shaping: false` sends, the plan itself). The sampling plans by
    default; TRAY_TRANSPORT_SIM_RECORD=all adds the dp plans (docs/execute.md has the table).
    Asserted only that it is the stock controller's known lag, so that the record stays what
    it claims to be."""
    lines = []
    planners = PLANNERS if os.environ.get("TRAY_TRANSPORT_SIM_RECORD") == "all" else ["sampling"]
    for obj_id in OBJECTS:
        for planner in planners:
            result, _ = captured[(obj_id, planner, "position")]
            plan = JointTrajectory.from_msg(result.trajectory)
            s = replay(scfg, plan, "effort_pd", obj_id, after=0.2, model_cop=False).summary
            lag = max(s["max_joint_error_rad"])
            lines.append(f"{obj_id} {planner}: fell {s['fell']}, max tilt {s['max_tilt_deg']:.2f} deg, slip "
                         f"{s['max_slip_m'] * 1e3:.2f} mm, max |cop| {s['max_abs_cop_over_r0']:.2f} r0, joint lag {lag:.4f} rad, "
                         f"tray error {s['max_tray_error_m'] * 1e3:.1f} mm (final {s['final_tray_error_m'] * 1e3:.2f} mm)")
            assert 0.005 < lag < 0.05, s
    print("\n[sim unshaped effort_pd] " + "\n[sim unshaped effort_pd] ".join(lines))
