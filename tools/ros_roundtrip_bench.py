#!/usr/bin/env python3
"""rclpy -> tray_transport_node round trip and /tray_trajectory delivery, over real DDS.

Start the node first (same ROS_DOMAIN_ID), then run this with a Python that has rclpy and
the tray_transport interfaces (tests/e2e/setup.sh builds such a venv), e.g.:

    ROS_DOMAIN_ID=77 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST target/release/tray_transport_node &
    ROS_DOMAIN_ID=77 FASTDDS_DEFAULT_PROFILES_FILE=config/fastdds_large_messages.xml \\
        python tools/ros_roundtrip_bench.py --object obj2 --distance 0.4 --calls 50

Prints median / p90 / max of: the service round trip after a first call, the same request's
/tray_trajectory delivery to a subscriber that was already there (from the call), and a late
joiner's delivery (subscribe -> first message), the node's planning_time, and what rclpy alone
needs to deserialise the same reply (the floor of any rclpy round trip). No assertions: it measures.
"""
import argparse
import statistics
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory
from tray_transport.srv import PlanTransport


def summary(name, xs):
    if not xs:
        print(f"{name}: no samples")
        return
    xs = sorted(xs)
    p90 = xs[max(0, int(round(0.9 * len(xs))) - 1)]
    print(f"{name}: n={len(xs)} median {statistics.median(xs) * 1e3:.2f} ms, p90 {p90 * 1e3:.2f} ms, max {xs[-1] * 1e3:.2f} ms")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--object", default="obj2")
    ap.add_argument("--distance", type=float, default=0.4)
    ap.add_argument("--planner", default="sampling")
    ap.add_argument("--calls", type=int, default=50)
    ap.add_argument("--late-joiners", type=int, default=5)
    ap.add_argument("--no-live-subscriber", action="store_true",
                    help="measure the service alone (rclpy deserialises every message it receives)")
    args = ap.parse_args()

    rclpy.init()
    node = Node("tray_transport_roundtrip_bench")
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    arrivals = []
    if not args.no_live_subscriber:
        node.create_subscription(JointTrajectory, "/tray_trajectory", lambda m: arrivals.append(time.perf_counter()), latched)
    client = node.create_client(PlanTransport, "/plan_transport")
    if not client.wait_for_service(timeout_sec=30):
        raise SystemExit("/plan_transport not found: is the node running on this ROS_DOMAIN_ID?")
    end = time.time() + 0.3  # let discovery settle (see docs/node.md, first-call latency)
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.005)

    request = PlanTransport.Request(object_id=args.object, distance=args.distance, planner=args.planner)

    def call():
        t0 = time.perf_counter()
        future = client.call_async(request)
        while not future.done():
            rclpy.spin_once(node, timeout_sec=0.001)
        return t0, time.perf_counter() - t0, future.result()

    _, first, response = call()
    if not response.success:
        raise SystemExit(f"the node refused the request: {response.message}")
    print(f"{args.planner} planner, {args.object}, {args.distance} m: {len(response.trajectory.points)} points, "
          f"duration {response.duration:.4f} s, planning time {response.planning_time * 1e3:.2f} ms; first call {first * 1e3:.2f} ms")
    round_trips, deliveries, planning_times = [], [], []
    for _ in range(args.calls):
        seen = len(arrivals)
        t0, dt, r = call()
        round_trips.append(dt)
        planning_times.append(r.planning_time)
        if not args.no_live_subscriber:
            end = time.time() + 5
            while len(arrivals) == seen and time.time() < end:
                rclpy.spin_once(node, timeout_sec=0.001)
            if len(arrivals) > seen:
                deliveries.append(arrivals[-1] - t0)
    summary("service round trip", round_trips)
    summary("node planning_time (plan + kinematics + checks, as the reply reports it)", planning_times)
    # What rclpy alone spends turning this reply's CDR bytes into Python objects (the same
    # conversion the client's take does), with no DDS and no node involved.
    raw = serialize_message(response)
    floor = []
    for _ in range(max(5, min(args.calls, 30))):
        t0 = time.perf_counter()
        deserialize_message(raw, PlanTransport.Response)
        floor.append(time.perf_counter() - t0)
    summary(f"rclpy deserialisation alone of the {len(raw)}-byte reply", floor)
    if deliveries:
        summary("/tray_trajectory to a live subscriber (from the call)", deliveries)
    late = []
    for _ in range(args.late_joiners):
        got = []
        t0 = time.perf_counter()
        sub = node.create_subscription(JointTrajectory, "/tray_trajectory", lambda m: got.append(time.perf_counter()), latched)
        while not got and time.perf_counter() - t0 < 10:
            rclpy.spin_once(node, timeout_sec=0.001)
        if got:
            late.append(got[0] - t0)
        node.destroy_subscription(sub)
    summary("/tray_trajectory late joiner (subscribe -> first message)", late)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
