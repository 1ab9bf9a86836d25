"""/tray_trajectory: the last successful plan, reliable + transient local, so a subscriber that
joins after the plan still gets it."""
import time

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from checks import arrays


def test_late_subscriber_gets_the_last_plan(ros, planner, start_q):
    resp = planner.call(object_id="obj3", distance=0.35, sample_time=0.002, start_joint_positions=start_q)
    assert resp.success, resp.message
    # A failed request afterwards must not replace it.
    bad = planner.call(object_id="obj99", distance=0.35, start_joint_positions=start_q)
    assert not bad.success
    time.sleep(0.2)
    got = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
    late = ros.add_node("late_subscriber")
    t0 = time.monotonic()
    sub = late.create_subscription(JointTrajectory, "/tray_trajectory", lambda m: got.append((time.monotonic(), m)), qos)
    try:
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:
            time.sleep(0.01)
        assert got, "the late subscriber got no /tray_trajectory within 10 s"
        latency = got[0][0] - t0
        print(f"transient-local /tray_trajectory delivered {latency * 1e3:.0f} ms after subscribing")
        msg = got[-1][1]
        assert list(msg.joint_names) == list(resp.trajectory.joint_names)
        assert len(msg.points) == len(resp.trajectory.points)
        for a, b in zip(arrays(msg), arrays(resp.trajectory)):
            np.testing.assert_array_equal(a, b)
    finally:
        late.destroy_subscription(sub)
        ros.executor.remove_node(late)
        late.destroy_node()


def test_each_plan_is_published(ros, planner, start_q):
    got = []
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    sub = ros.node.create_subscription(JointTrajectory, "/tray_trajectory", lambda m: got.append(m), qos)
    try:
        time.sleep(1.0)
        got.clear()
        resp = planner.call(object_id="obj1", distance=0.25, start_joint_positions=start_q)
        assert resp.success, resp.message
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not any(len(m.points) == len(resp.trajectory.points) for m in got):
            time.sleep(0.01)
        match = [m for m in got if len(m.points) == len(resp.trajectory.points)]
        assert match, "the new plan was not published on /tray_trajectory"
        np.testing.assert_array_equal(arrays(match[-1])[1], arrays(resp.trajectory)[1])
    finally:
        ros.node.destroy_subscription(sub)
