"""/plan_transport with waypoints (issue #15): paths through the service and the action.

For obj2: an L (0.25 m along +x, then 0.15 m along +y) through its corner and stopping at it,
and a 3-D path (rising 5 cm while it turns), all relative to where R is at the default start
(the FR3 has room there mainly along +x). Checked with our own FK (franka_fk.py, independent
of the node): the last joint point puts R at the last waypoint, level, at rest; every joint
sample lies on the node's own planned 3-D tray samples; the duration equals the CLI's plan of
the same path (`tray-transport plan --waypoints`); the action's result equals the service's;
the preview's 2-D centre of pressure on /tray_state and /object_state stays inside r0 and
equals our own Newton-Euler evaluation of the previewed motion; invalid waypoint requests
fail naming the field, and the node keeps serving.

The requests give tray limits (`E2E_LIMITS`) under which these paths keep every joint limit
unfitted, so the CLI (which does not fit joint limits) plans the same path with the same
limits; one request with the configured limits checks the uniform-scale fit of path plans.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from geometry_msgs.msg import Point
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

import conftest
import franka_fk
from checks import arrays
from conftest import make_action_client, wait_future
from tray_transport.action import PlanTransport as PlanTransportAction
from tray_transport.msg import ObjectState, TrayState

G = 9.80665  # the library's standard gravity (src/physics/mod.rs)
OBJ = "obj2"
# Tray limits at which the paths below fit the FR3's joint limits without the fit (a third of
# the configured velocity limits, their squares and cubes for the accelerations and jerks).
E2E_LIMITS = dict(velocity_max=0.2, acceleration_max=1.4, jerk_max=230.0, rotation_velocity_max=0.8,
                  rotation_acceleration_max=1.0, rotation_jerk_max=160.0, tilt_max=0.2)
# Offsets from R at the start, m, and blend radii, m.
L_PATH = [(0.25, 0.0, 0.0), (0.25, 0.15, 0.0)]
RISING_PATH = [(0.15, 0.0, 0.05), (0.3, 0.1, 0.05)]
CASES = [("L through the corner", L_PATH, 0.1), ("L stopping at the corner", L_PATH, 0.0),
         ("rising turn", RISING_PATH, 0.05)]
# One 1 ms sample: the CLI plans the same path in the task frame's origin, the node from R at
# the start; the time law is the same, up to rounding in the discrete choices.
DURATION_TOLERANCE = 1.5e-3


@pytest.fixture(scope="module")
def start_r(cfg, start_q) -> np.ndarray:
    return cfg.tray_pose(start_q)[:3, 3]


@pytest.fixture(scope="module")
def action_client(ros, tray_node):
    return make_action_client(ros.node, tray_node)


def points(start_r, offsets):
    return [Point(x=float(start_r[0] + o[0]), y=float(start_r[1] + o[1]), z=float(start_r[2] + o[2])) for o in offsets]


def path_fields(start_q, start_r, offsets, blend, limits=True, **extra):
    fields = dict(object_id=OBJ, waypoints=points(start_r, offsets), blend_radius=float(blend),
                  start_joint_positions=start_q, include_tray_samples=True)
    if limits:
        fields.update(use_limits=True, limits=E2E_LIMITS)
    fields.update(extra)
    return fields


def goal_from(pl, preview=False, **fields):
    req = pl.request(**fields)
    goal = PlanTransportAction.Goal()
    for name in req.get_fields_and_field_types():
        setattr(goal, name, getattr(req, name))
    goal.preview = preview
    return goal


def cli_duration(node_binary: Path, offsets, blend, limits=E2E_LIMITS) -> float:
    """The CLI's plan of the same path (from the task frame's origin) with the same limits."""
    cli = Path(os.environ.get("TRAY_TRANSPORT_CLI", node_binary.parent / "tray-transport"))
    assert cli.exists(), f"{cli} not built (cargo build --release --bin tray-transport, or set TRAY_TRANSPORT_CLI)"
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        f.write("tray_transport_node:\n  ros__parameters:\n    limits:\n")
        for k, v in limits.items():
            f.write(f"      {k}: {v}\n")
        params = f.name
    try:
        wp = ";".join(",".join(repr(float(c)) for c in o) for o in offsets)
        out = subprocess.run([str(cli), "plan", "--object", OBJ, "--config", params, "--waypoints", wp,
                              "--blend-radius", repr(float(blend)), "--json"],
                             capture_output=True, text=True, timeout=120, check=True)
    finally:
        os.unlink(params)
    return float(json.loads(out.stdout)["duration_s"])


def check_path_plan(r, cfg, start_q, start_r, offsets, blend):
    """Everything a path plan must satisfy, from our own FK; returns the FK positions."""
    assert r.success, r.message
    assert "path plan" in r.message, r.message
    t, q, dq, ddq = arrays(r.trajectory)
    assert np.all(np.diff(t) > 0)
    assert abs(t[-1] - r.duration) < 1e-6
    np.testing.assert_allclose(q[0], start_q, atol=1e-9)
    np.testing.assert_allclose(dq[0], 0.0, atol=1e-6)
    np.testing.assert_allclose(dq[-1], 0.0, atol=1e-6, err_msg="does not end at rest")
    lim = cfg.joint_limits
    assert np.all(q >= np.array(lim["q_min"]) - 1e-9) and np.all(q <= np.array(lim["q_max"]) + 1e-9), "joint position limit"
    assert np.all(np.abs(dq) <= np.array(lim["dq_max"]) + 1e-9), "joint velocity limit"
    assert np.all(np.abs(ddq) <= np.array(lim["ddq_max"]) + 1e-6), "joint acceleration limit"
    goals = np.array([start_r + np.asarray(o) for o in offsets])
    poses = [cfg.tray_pose(qi) for qi in q]
    pos = np.array([p[:3, 3] for p in poses])
    p0, p1 = poses[0], poses[-1]
    # The last joint point puts R at the last waypoint, level (the start's orientation).
    assert np.linalg.norm(p1[:3, 3] - goals[-1]) < 1e-4, f"FK of the last point is {np.linalg.norm(p1[:3, 3] - goals[-1]):.3g} m from the goal"
    assert franka_fk.rotation_angle(p0[:3, :3], p1[:3, :3]) < 1e-4, "not level at the end"
    assert franka_fk.tilt(p1) <= cfg.level_tolerance + 1e-9
    # It passes every inner waypoint within the blend radius (through it when stopping).
    for w in goals[:-1]:
        miss = float(np.min(np.linalg.norm(pos - w, axis=1)))
        assert miss <= blend + 1e-4, f"passes {w} at {miss:.4f} m, blend radius {blend} m"
        if blend == 0.0:
            assert miss < 1e-4
    # Every joint sample lies on the node's own planned 3-D tray samples (R's position, and
    # the tray orientation exp([phi]x) R0 from the tilt vector).
    s = r.tray_samples
    assert len(s) == len(q), (len(s), len(q))
    planned = np.array([[x.center_position.x, x.center_position.y, x.center_position.z] for x in s])
    assert np.max(np.linalg.norm(planned - pos, axis=1)) < 1e-6, "FK off the planned path"
    r0 = p0[:3, :3]
    for k in range(0, len(s), 25):
        phi = np.array([s[k].tilt_vector.x, s[k].tilt_vector.y, 0.0])
        assert s[k].tilt_vector.z == 0.0
        rot = franka_fk.rotvec_matrix(phi) @ r0
        assert franka_fk.rotation_angle(rot, poses[k][:3, :3]) < 1e-6, f"orientation off the tilt vector at sample {k}"
        assert abs(s[k].tilt - np.linalg.norm(phi)) < 1e-12
    assert abs(s[-1].position - sum(np.linalg.norm(np.diff(planned, axis=0), axis=1))) < 1e-9, "arc length"
    # The verifier's 2-D centre of pressure stayed inside r0.
    r0_obj = cfg.objects[OBJ]["pressure_center_offset"]
    assert 0.0 <= r.min_tipping_margin <= r0_obj
    assert r.max_tilt <= E2E_LIMITS["tilt_max"] + 1e-9 or r.max_tilt <= cfg.limits["tilt_max"] + 1e-9
    return pos


@pytest.mark.parametrize("name,offsets,blend", CASES, ids=[c[0] for c in CASES])
def test_path_through_service_and_action(planner, action_client, cfg, start_q, start_r, node_binary, name, offsets, blend):
    fields = path_fields(start_q, start_r, offsets, blend)
    srv = planner.call(timeout=60.0, **fields)
    check_path_plan(srv, cfg, start_q, start_r, offsets, blend)
    expected = cli_duration(node_binary, offsets, blend)
    print(f"\n[paths] {name}: node {srv.duration:.4f} s, CLI {expected:.4f} s; {srv.message}")
    assert abs(srv.duration - expected) <= DURATION_TOLERANCE, (srv.duration, expected)
    if blend > 0:
        assert "through corners" in srv.message, srv.message
    # The action gives the same plan.
    handle = wait_future(action_client.send_goal_async(goal_from(planner, **fields)), 30, "goal response")
    assert handle.accepted
    res = wait_future(handle.get_result_async(), 60, "action result")
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    r = res.result
    for f in ("success", "duration", "planner", "min_margin", "min_tipping_margin", "max_tilt"):
        assert getattr(r, f) == getattr(srv, f), f
    for a, b in zip(arrays(r.trajectory), arrays(srv.trajectory)):
        np.testing.assert_array_equal(a, b)


def test_through_the_corner_beats_stopping_on_the_l(planner, start_q, start_r):
    through = planner.call(timeout=60.0, **path_fields(start_q, start_r, L_PATH, 0.1))
    stop = planner.call(timeout=60.0, **path_fields(start_q, start_r, L_PATH, 0.0))
    assert through.success and stop.success, (through.message, stop.message)
    assert through.duration < 0.95 * stop.duration, (through.duration, stop.duration)


def test_configured_limits_are_fitted_to_the_joints(planner, cfg, start_q, start_r):
    """Without use_limits the L breaks a joint limit at the configured tray limits: the node
    scales the tray limits and the result keeps every joint limit and still ends on the goal."""
    r = planner.call(timeout=60.0, **path_fields(start_q, start_r, L_PATH, 0.1, limits=False))
    check_path_plan(r, cfg, start_q, start_r, L_PATH, 0.1)
    assert "tray limits scaled by" in r.message and "fr3_joint" in r.message, r.message


def spatial_cop(obj, pose_r, a, w, al):
    """Our own Newton-Euler evaluation: the object's centre of pressure relative to R in the
    tray's axes (the swing of the vertical to the tray normal applied to base x and y)."""
    h, rad = obj["height"], obj["radius"]
    n = pose_r[:, 2]
    i_perp, i_ax = rad * rad / 4 + h * h / 12, rad * rad / 2

    def inertia(v):
        return v * i_perp + n * ((i_ax - i_perp) * (n @ v))

    lever = n * h / 2
    f = a + np.cross(al, lever) + np.cross(w, np.cross(w, lever)) + np.array([0.0, 0.0, G])
    m = inertia(al) + np.cross(w, inertia(w)) + np.cross(lever, f)
    p = np.cross(n, m) / (f @ n)
    axis = np.cross([0.0, 0.0, 1.0], n)
    swing = franka_fk.rotvec_matrix(axis / np.linalg.norm(axis) * math.atan2(np.linalg.norm(axis), n[2])) if np.linalg.norm(axis) > 1e-300 else np.eye(3)
    return np.array([p @ swing[:, 0], p @ swing[:, 1]])


def vec(v):
    return np.array([v.x, v.y, v.z])


def test_preview_carries_the_2d_centre_of_pressure(ros, planner, action_client, cfg, start_q, start_r):
    trays, objs = [], []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                     history=HistoryPolicy.KEEP_LAST)
    s1 = ros.node.create_subscription(TrayState, "/tray_state", trays.append, qos)
    s2 = ros.node.create_subscription(ObjectState, "/object_state", objs.append, qos)
    try:
        time.sleep(1.0)  # match the subscriptions
        trays.clear(), objs.clear()
        goal = goal_from(planner, preview=True, **path_fields(start_q, start_r, L_PATH, 0.1))
        handle = wait_future(action_client.send_goal_async(goal), 30, "goal response")
        res = wait_future(handle.get_result_async(), 60, "action result")
        # The last states may arrive after the result (another writer; a lost sample is
        # repaired on the next heartbeat): wait for the final one, at the end of the path.
        final = res.result.tray_samples[-1].position if res.result.tray_samples else None
        conftest.wait_until(lambda: any(m.source == "preview" and abs(m.progress - final) < 1e-9 for m in list(trays)),
                            5.0, "the preview's last state")
        time.sleep(0.1)
    finally:
        ros.node.destroy_subscription(s1)
        ros.node.destroy_subscription(s2)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    prev = [m for m in trays if m.source == "preview"]
    assert len(prev) >= 0.8 * res.result.duration * cfg.state_rate, len(prev)
    obj = cfg.objects[OBJ]
    r0 = obj["pressure_center_offset"]
    stamp = lambda m: (m.header.stamp.sec, m.header.stamp.nanosec)  # noqa: E731
    by_stamp = {stamp(o): o for o in objs}
    worst, lateral = 0.0, 0.0
    for m in prev:
        c = np.array([m.pressure_center_x, m.pressure_center_y])
        rot = franka_fk.quat_to_matrix(m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w)
        own = spatial_cop(obj, rot, vec(m.accel.linear), vec(m.twist.angular), vec(m.accel.angular))
        assert np.linalg.norm(own - c) < 1e-7, (own, c)
        assert np.linalg.norm(c) <= r0 + 1e-6, f"centre of pressure {np.linalg.norm(c) * 1e3:.3f} mm outside r0"
        worst = max(worst, float(np.linalg.norm(c)))
        o = by_stamp.get(stamp(m))
        if o is not None:
            assert (o.pressure_center_x, o.pressure_center_y) == (m.pressure_center_x, m.pressure_center_y)
        # Across the direction of travel (the lean answers the centripetal acceleration).
        v = vec(m.twist.linear)
        if np.linalg.norm(v[:2]) > 0.05:
            d = v[:2] / np.linalg.norm(v[:2])
            lateral = max(lateral, abs(float(c @ np.array([-d[1], d[0]]))))
    print(f"\n[paths] preview: {len(prev)} states, max |p| {worst * 1e3:.3f} mm of r0 {r0 * 1e3:.1f} mm, "
          f"max across travel {lateral * 1e3:.3f} mm")
    # The object is loaded: the centre of pressure moves well off R during the L.
    assert worst > 0.3 * r0
    # progress: the arc length travelled, at the end the planned samples' total.
    assert prev[-1].progress == pytest.approx(final, abs=1e-9)
    assert np.linalg.norm(vec(prev[-1].twist.linear)) < 1e-9, "the preview does not end at rest"
    assert all(b.progress >= a.progress - 1e-12 for a, b in zip(prev, prev[1:]))


def test_invalid_waypoint_requests_fail_naming_the_field(planner, start_q, start_r):
    good = path_fields(start_q, start_r, L_PATH, 0.1)
    nan = points(start_r, L_PATH)
    nan[1].y = float("nan")
    too_many = [Point(x=float(start_r[0] + 1e-4 * (i + 1)), y=float(start_r[1]), z=float(start_r[2])) for i in range(1001)]
    close = points(start_r, L_PATH)
    close.append(Point(x=close[1].x, y=close[1].y + 1e-5, z=close[1].z))
    cases = [
        (dict(good, waypoints=nan), "invalid waypoints[1]: must be a finite point"),
        (dict(good, waypoints=too_many), "invalid waypoints: at most 1000 points, got 1001"),
        (dict(good, waypoints=close), "invalid waypoints[2]: is 1.00e-5 m from waypoints[1]"),
        (dict(good, blend_radius=-0.1), "invalid blend_radius: must be a finite number in [0, 100] m, got -0.1"),
        (dict(good, blend_radius=float("inf")), "invalid blend_radius"),
        (dict(good, distance=0.3), "invalid distance: must be 0 with waypoints"),
        (dict(good, direction=(0.0, 1.0, 0.0)), "invalid direction: must be zero with waypoints"),
        (dict(good, planner="dp"), "invalid planner: `dp` cannot plan through corners"),
        (dict(good, waypoints=points(start_r, [(0.0, 0.0, 0.0)])), "invalid waypoints[0]"),
        (dict(good, waypoints=[], distance=0.3, blend_radius=0.1), "invalid blend_radius: needs waypoints"),
    ]
    for fields, expected in cases:
        r = planner.call(timeout=30.0, **fields)
        assert r.success is False, expected
        assert expected in r.message, (expected, r.message)
        assert len(r.trajectory.points) == 0
    # The node keeps serving: a line and a path right after.
    line = planner.call(object_id=OBJ, distance=0.2, start_joint_positions=start_q)
    assert line.success, line.message
    ok = planner.call(timeout=60.0, **good)
    assert ok.success, ok.message
