"""The rclpy side of the cross-host tests (test_cross_host.py), run as its own process inside a
network namespace: `ip netns exec <ns> python cross_host_client.py`.

It reads one JSON command per line on stdin and answers each with one JSON line on stdout, so
the test (outside the namespace) drives it step by step and times nothing itself:

  {"cmd": "discover", "timeout": 30}
      -> {"ok": true, "discovery_s": <create_node -> wait_for_service() true>}
  {"cmd": "call", "fields": {...PlanTransport.Request fields...}, "timeout": 30, "out": PATH}
      -> {"ok": true, "round_trip_s": ...}; the response is pickled to PATH
  {"cmd": "late_subscriber", "timeout": 10, "out": PATH}
      -> {"ok": true, "latency_s": <subscribe -> first /tray_trajectory>}; the message pickled
  {"cmd": "quit"}

A command that fails answers {"ok": false, "error": "..."}; the process keeps serving. The DDS
set-up comes from the environment the test gives it (ROS_DOMAIN_ID,
FASTDDS_DEFAULT_PROFILES_FILE, ROS_LOG_DIR).
"""
from __future__ import annotations

import json
import pickle
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from tray_transport.srv import PlanTransport

from spinning import Spinner

SERVICE = "/plan_transport"
TOPIC = "/tray_trajectory"


def reply(**fields) -> None:
    sys.stdout.write(json.dumps(fields) + "\n")
    sys.stdout.flush()


def request(fields: dict) -> PlanTransport.Request:
    req = PlanTransport.Request()
    for k, v in fields.items():
        if k == "direction":
            req.direction.x, req.direction.y, req.direction.z = (float(c) for c in v)
        elif k == "start_joint_positions":
            req.start_joint_positions = [float(c) for c in v]
        else:
            setattr(req, k, v)
    return req


def wait_done(fut, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while not fut.done():
        if time.monotonic() > deadline:
            raise TimeoutError(f"no {what} within {timeout} s")
        time.sleep(0.0005)
    exc = fut.exception()
    if exc is not None:
        raise exc
    return fut.result()


class Client:
    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.node = None
        self.client = None
        self.spinner = Spinner(self.executor, self.context, "cross-host client")
        self._late = 0

    def discover(self, timeout: float) -> dict:
        t0 = time.monotonic()
        self.node = rclpy.create_node("tray_transport_cross_host", context=self.context)
        self.executor.add_node(self.node)
        self.client = self.node.create_client(PlanTransport, SERVICE)
        deadline = t0 + timeout
        while not self.client.wait_for_service(timeout_sec=0.01):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{SERVICE} not discovered within {timeout} s")
        return {"discovery_s": time.monotonic() - t0}

    def call(self, fields: dict, timeout: float, out: str) -> dict:
        req = request(fields)
        t0 = time.monotonic()
        fut = self.client.call_async(req)
        resp = wait_done(fut, timeout, f"reply to {fields}")
        dt = time.monotonic() - t0
        with open(out, "wb") as f:
            pickle.dump(resp, f)
        return {"round_trip_s": dt, "points": len(resp.trajectory.points), "success": resp.success}

    def late_subscriber(self, timeout: float, out: str) -> dict:
        self._late += 1
        node = rclpy.create_node(f"late_subscriber_{self._late}", context=self.context)
        got = []
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
        self.executor.add_node(node)
        t0 = time.monotonic()
        sub = node.create_subscription(JointTrajectory, TOPIC, lambda m: got.append((time.monotonic(), m)), qos)
        try:
            deadline = t0 + timeout
            while not got:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"no {TOPIC} within {timeout} s of subscribing")
                time.sleep(0.0005)
            t_msg, msg = got[0]
            with open(out, "wb") as f:
                pickle.dump(msg, f)
            return {"latency_s": t_msg - t0, "points": len(msg.points)}
        finally:
            node.destroy_subscription(sub)
            self.executor.remove_node(node)
            node.destroy_node()

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        rclpy.shutdown(context=self.context)  # ends spin() in the executor thread
        self._thread.join(timeout=5.0)
        if self.node is not None:
            self.node.destroy_node()


def main() -> int:
    client = Client()
    reply(ok=True, ready=True)
    try:
        for line in sys.stdin:
            line = line.strip()
            if not line:
                continue
            try:
                cmd = json.loads(line)
                name = cmd.get("cmd")
                if name == "quit":
                    reply(ok=True)
                    break
                if name == "discover":
                    reply(ok=True, **client.discover(float(cmd.get("timeout", 30))))
                elif name == "call":
                    reply(ok=True, **client.call(cmd["fields"], float(cmd.get("timeout", 30)), cmd["out"]))
                elif name == "late_subscriber":
                    reply(ok=True, **client.late_subscriber(float(cmd.get("timeout", 10)), cmd["out"]))
                else:
                    reply(ok=False, error=f"unknown command {name!r}")
            except Exception as e:  # report and keep serving
                reply(ok=False, error=f"{type(e).__name__}: {e}")
    finally:
        client.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
