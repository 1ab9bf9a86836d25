"""/plan_transport action: feedback, result == service response, cancel of a running DP goal,
preview on /tray_state and /object_state."""
import math
import threading
import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy

import franka_fk
from checks import arrays, check_plan, tfs
from conftest import make_action_client, skip_if_planner_unavailable, wait_future
from tray_transport.action import PlanTransport as PlanTransportAction
from tray_transport.msg import ObjectState, TrayState
import conftest

# Timing bounds (conftest.timing), from the distributions over 15 suite runs on this
# 2-core VM (2026-12-15, load average 1-13; tools/e2e_series.sh + tools/timing_report.py):
# cancel -> result of a running dp goal: median 9 ms, max 14 ms; the node checks
# for cancellation between DP layers, so the bound is ~70x the largest measured and still fails
# a cancel that waits for the search to end (seconds).
CANCEL_BOUND = 1.0
# a sampling request answered while a dp goal runs: median 26 ms, max 59 ms; a
# request queued behind the dp search would take its 1-10 s.
BESIDE_DP_BOUND = 0.5

PHASES = {"planning", "kinematics", "verifying", "previewing"}
DISTANCE = 0.4


@pytest.fixture(scope="module")
def action_client(ros, tray_node):
    return make_action_client(ros.node, tray_node)


def goal_from(pl, **fields):
    req = pl.request(**{k: v for k, v in fields.items() if k != "preview"})
    goal = PlanTransportAction.Goal()
    for name in req.get_fields_and_field_types():
        setattr(goal, name, getattr(req, name))
    goal.preview = bool(fields.get("preview", False))
    return goal


class Run:
    def __init__(self, client, goal):
        self.feedback = []
        self.lock = threading.Lock()
        self.sent = time.monotonic()
        fut = client.send_goal_async(goal, feedback_callback=self._fb)
        self.handle = wait_future(fut, 30, "goal response")
        assert self.handle.accepted, "goal rejected"
        self.result_future = self.handle.get_result_async()

    def _fb(self, msg):
        with self.lock:
            self.feedback.append((time.monotonic(), msg.feedback))

    def result(self, timeout=60):
        return wait_future(self.result_future, timeout, "action result")


def test_result_equals_service_and_feedback_arrives(planner, action_client, cfg, start_q):
    fields = dict(object_id="obj2", distance=DISTANCE, planner="sampling", start_joint_positions=start_q)
    run = Run(action_client, goal_from(planner, **fields))
    res = run.result()
    assert res.status == GoalStatus.STATUS_SUCCEEDED
    r = res.result
    check_plan(r, cfg, start=start_q, distance=DISTANCE, object_id="obj2")
    srv = planner.call(**fields)
    assert srv.success
    for f in ("success", "duration", "planner", "trajectory_case", "min_margin", "min_tipping_margin", "max_tilt"):
        assert getattr(r, f) == getattr(srv, f), f
    assert list(r.trajectory.joint_names) == list(srv.trajectory.joint_names)
    for a, b in zip(arrays(r.trajectory), arrays(srv.trajectory)):
        np.testing.assert_array_equal(a, b)
    # Feedback travels on its own topic: give it a moment after the result.
    deadline = time.monotonic() + 2.0
    while not run.feedback and time.monotonic() < deadline:
        time.sleep(0.01)
    assert run.feedback, "no feedback"
    last_elapsed = -1.0
    last_candidates = 0
    for _, fb in run.feedback:
        assert fb.phase in PHASES, fb.phase
        assert 0.0 <= fb.progress <= 1.0
        assert fb.elapsed >= last_elapsed - 1e-9
        last_elapsed = fb.elapsed
        if fb.phase == "kinematics":
            # The joint-limit fit's candidate plans tried so far (action/PlanTransport.action):
            # counted up, at most the fit's 200 (src/pipeline/fit.rs, MAX_FIT_CANDIDATES). A
            # feedback from inside the fit gets through the node's 20-per-second throttle only
            # when the fit takes over 50 ms, as on a loaded machine: seen with a CPU hog.
            assert last_candidates <= fb.steps_expanded <= 200, fb
            last_candidates = fb.steps_expanded
        else:
            assert fb.steps_expanded == 0, fb  # sampling expands no time steps


def test_failed_goal_reports_the_problem(planner, action_client, start_q):
    run = Run(action_client, goal_from(planner, object_id="obj99", distance=DISTANCE, start_joint_positions=start_q))
    res = run.result()
    assert res.result.success is False
    assert "obj99" in res.result.message or "object" in res.result.message.lower()
    assert res.status in (GoalStatus.STATUS_ABORTED, GoalStatus.STATUS_SUCCEEDED)


def _dp_goal(planner, action_client, start_q):
    fields = dict(object_id="obj1", distance=DISTANCE, planner="dp", start_joint_positions=start_q)
    run = Run(action_client, goal_from(planner, **fields))
    return run


def _skip_if_dp_unavailable(run):
    if run.result_future.done():
        skip_if_planner_unavailable("dp", run.result_future.result().result)


def test_cancel_running_dp_goal_is_prompt(planner, action_client, start_q):
    run = _dp_goal(planner, action_client, start_q)
    # Cancel once the goal is running: at its first feedback, or after 0.2 s.
    deadline = time.monotonic() + 0.2
    while not run.feedback and time.monotonic() < deadline and not run.result_future.done():
        time.sleep(0.005)
    _skip_if_dp_unavailable(run)
    if run.result_future.done():
        pytest.fail(f"the dp goal finished within {time.monotonic() - run.sent:.3f} s, before it could be cancelled")
    t_cancel = time.monotonic()
    cancel = wait_future(run.handle.cancel_goal_async(), 10, "cancel response")
    _skip_if_dp_unavailable(run)
    assert cancel.return_code == 0, f"cancel refused (code {cancel.return_code})"
    assert len(cancel.goals_canceling) == 1
    res = run.result(timeout=10)
    took = time.monotonic() - t_cancel
    assert res.status == GoalStatus.STATUS_CANCELED, res.status
    conftest.timing("cancel of a running dp goal -> its result", took, CANCEL_BOUND)
    assert res.result.success is False
    assert len(res.result.trajectory.points) == 0


def test_dp_goal_does_not_block_other_requests(planner, action_client, cfg, start_q):
    run = _dp_goal(planner, action_client, start_q)
    t0 = time.monotonic()
    other = planner.call(object_id="obj2", distance=0.3, planner="sampling", start_joint_positions=start_q)
    other_latency = time.monotonic() - t0
    res = run.result(timeout=150)
    skip_if_planner_unavailable("dp", res.result)
    dp_time = time.monotonic() - run.sent
    assert other.success, other.message
    conftest.timing(f"sampling request while a dp goal runs ({dp_time:.2f} s)", other_latency, BESIDE_DP_BOUND)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    check_plan(res.result, cfg, start=start_q, distance=DISTANCE, planner="dp", object_id="obj1", fk_step=10)
    with run.lock:
        fbs = [fb for _, fb in run.feedback]
    deadline = time.monotonic() + 2.0
    while not fbs and time.monotonic() < deadline:
        time.sleep(0.01)
        with run.lock:
            fbs = [fb for _, fb in run.feedback]
    assert fbs, "no feedback from a dp goal"
    assert all(fb.phase in PHASES for fb in fbs)
    assert all(0.0 <= fb.progress <= 1.0 for fb in fbs)
    # A dp goal reports its expansion progress.
    assert max(fb.steps_expanded for fb in fbs) > 0


def _collect(ros, msg_type, topic, store):
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                     history=HistoryPolicy.KEEP_LAST)
    return ros.node.create_subscription(msg_type, topic, lambda m: store.append((time.monotonic(), m)), qos)


def test_preview_streams_the_plan(ros, planner, action_client, cfg, start_q):
    trays, objs = [], []
    s1 = _collect(ros, TrayState, "/tray_state", trays)
    s2 = _collect(ros, ObjectState, "/object_state", objs)
    try:
        time.sleep(1.0)  # match the subscriptions
        trays.clear(), objs.clear()
        fields = dict(object_id="obj2", distance=DISTANCE, planner="sampling", start_joint_positions=start_q,
                      preview=True)
        run = Run(action_client, goal_from(planner, **fields))
        res = run.result(timeout=60)
        time.sleep(0.3)
    finally:
        ros.node.destroy_subscription(s1)
        ros.node.destroy_subscription(s2)
    assert res.status == GoalStatus.STATUS_SUCCEEDED
    r = res.result
    out = check_plan(r, cfg, start=start_q, distance=DISTANCE, object_id="obj2")
    assert any(fb.phase == "previewing" for _, fb in run.feedback), "no previewing feedback"

    prev = [m for _, m in trays if m.source == "preview"]
    assert prev, f"no preview TrayState (got {len(trays)} TrayState in total)"
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in prev])
    assert np.all(np.diff(stamps) > 0)
    rate = cfg.state_rate
    n_expected = r.duration * rate if rate else None
    if rate:
        med = float(np.median(np.diff(stamps)))
        assert med == pytest.approx(1.0 / rate, rel=0.2), f"preview period {med} s, configured rate {rate} Hz"
        assert len(prev) >= 0.8 * n_expected, (len(prev), n_expected)
    else:
        assert len(prev) >= 10
    # Played in real time: the stamps span the plan's duration.
    assert stamps[-1] - stamps[0] == pytest.approx(r.duration, abs=max(0.1, 3.0 / (rate or 10)))

    # Values match the plan: each previewed pose lies on the FK of the planned trajectory.
    _, q, _, _ = arrays(r.trajectory)
    fk = [cfg.tray_pose(qi) for qi in q]
    fk_pos = np.array([p[:3, 3] for p in fk])
    fk_tilt = np.array([franka_fk.tilt(p) for p in fk])
    u = np.array([1.0, 0.0, 0.0])
    for m in prev:
        p = np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
        k = int(np.argmin(np.linalg.norm(fk_pos - p, axis=1) + np.abs(fk_tilt - m.tilt)))
        assert np.linalg.norm(fk_pos[k] - p) < 1e-3, "previewed position off the plan"
        assert abs(fk_tilt[k] - m.tilt) < 2e-3, "previewed tilt off the plan"
        rm = franka_fk.quat_to_matrix(m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w)
        assert franka_fk.rotation_angle(rm, fk[k][:3, :3]) < 2e-3, "previewed orientation off the plan"
        assert m.progress == pytest.approx(float((p - fk_pos[0]) @ u), abs=1e-3)
    assert prev[-1].progress == pytest.approx(DISTANCE, abs=1e-3)
    v_last = prev[-1].twist.linear
    assert math.hypot(v_last.x, v_last.y, v_last.z) < 1e-3, "the preview does not end at rest"
    v_max = max(math.hypot(m.twist.linear.x, m.twist.linear.y, m.twist.linear.z) for m in prev)
    assert 0.1 < v_max <= cfg.limits["velocity_max"] * 1.01 + 1e-3

    oprev = [m for _, m in objs if m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 >= stamps[0] - 1e-9
             and m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 <= stamps[-1] + 1e-9]
    assert len(oprev) >= 0.8 * len(prev), (len(oprev), len(prev))
    r0 = cfg.objects["obj2"]["pressure_center_offset"]
    for m in oprev:
        assert m.object_id == "obj2"
        assert m.pressure_center_limit == pytest.approx(r0, abs=1e-12)
        assert m.tipping_margin == pytest.approx(r0 - abs(m.pressure_center_offset), abs=1e-9)
        assert m.tipping_margin >= -1e-9
        assert 0.0 <= m.friction_use < 1.0
        assert m.normal_force > 0.0
        assert m.stable is True
    # Sampled at the state rate, the preview cannot be worse than the plan's worst instant.
    assert min(m.tipping_margin for m in oprev) >= r.min_tipping_margin - 1e-9
    # The object rides on the tray: above the tray centre at rest.
    m0 = oprev[0]
    assert m0.pose.position.z > prev[0].pose.position.z


def test_state_from_joint_states(ros, planner, cfg, start_q):
    """Without a preview the state topics are the FK of the latest /joint_states; an empty
    start then means that configuration."""
    from sensor_msgs.msg import JointState
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = ros.node.create_publisher(JointState, "/joint_states", qos)
    trays = []
    sub = _collect(ros, TrayState, "/tray_state", trays)
    q = list(start_q)
    q[0] += 0.2  # joint 1 turns about the vertical: the tray stays level
    try:
        time.sleep(1.0)
        deadline = time.monotonic() + 10
        got = None
        while time.monotonic() < deadline and got is None:
            js = JointState()
            js.header.stamp = ros.node.get_clock().now().to_msg()
            js.name = list(cfg.joint_names)
            js.position = q
            pub.publish(js)
            time.sleep(0.1)
            for _, m in list(trays):
                if m.source == "joint_states":
                    p = np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
                    if np.linalg.norm(p - cfg.tray_pose(q)[:3, 3]) < 1e-6:
                        got = m
        assert got is not None, f"no /tray_state from /joint_states matching our FK ({len(trays)} TrayState seen)"
        assert got.tilt == pytest.approx(franka_fk.tilt(cfg.tray_pose(q)), abs=1e-6)
        resp = planner.call(object_id="obj2", distance=0.3)
        check_plan(resp, cfg, start=q, distance=0.3, object_id="obj2", fk_step=10)
    finally:
        # Put the measured state back to the default start for the other tests.
        js = JointState()
        js.name = list(cfg.joint_names)
        js.position = list(start_q)
        for _ in range(5):
            pub.publish(js)
            time.sleep(0.05)
        ros.node.destroy_subscription(sub)
        ros.node.destroy_publisher(pub)
