"""The node starts with the shipped defaults, honours ROS_DOMAIN_ID and shuts down cleanly."""
import signal
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

import tray_config
from conftest import DOMAIN_ID, NodeProcess, make_client, wait_future
from tray_transport.srv import PlanTransport
import conftest

# Timing bound (conftest.timing), from 15 suite runs on this 2-core VM (2026-12-15,
# load average 1-13; tools/e2e_series.sh + tools/timing_report.py): SIGINT -> exit median
# 4 ms, max 11 ms; SIGTERM median 4 ms, max 18 ms. 5 s is what ros2 launch
# waits after SIGINT before it escalates (its sigterm_timeout).
SHUTDOWN_BOUND = 5.0


class Probe:
    """An rclpy client of one node on its own domain, spun by hand (single-threaded)."""

    def __init__(self, node: NodeProcess, domain: int, name: str):
        self.node = node
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.n = rclpy.create_node(name, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.n)
        self.cli = self.n.create_client(PlanTransport, "/plan_transport")
        deadline = time.monotonic() + 30
        while not self.cli.wait_for_service(timeout_sec=0.2):
            node.assert_alive()
            assert time.monotonic() < deadline, "service not discovered on the node's own domain"
        time.sleep(0.05)

    def plan(self, distance: float) -> PlanTransport.Response:
        fut = self.cli.call_async(PlanTransport.Request(object_id="obj2", distance=distance))
        deadline = time.monotonic() + 30
        while not fut.done():
            self.ex.spin_once(timeout_sec=0.05)
            self.node.assert_alive()
            assert time.monotonic() < deadline, f"no reply to the {distance} m request within 30 s"
        return fut.result()

    def close(self) -> None:
        self.ex.shutdown()
        self.n.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.mark.parametrize(
    "sig,args",
    [
        (signal.SIGINT, "ros_args"),
        (signal.SIGTERM, "no_args"),
    ],
    ids=["ros-args-params-file-SIGINT", "shipped-defaults-SIGTERM"],
)
def test_start_and_clean_shutdown_on_a_separate_domain(node_binary, sig, args):
    """`--ros-args --params-file FILE` and no arguments at all (the shipped defaults) both
    start a node that serves on ROS_DOMAIN_ID only, and SIGINT/SIGTERM end it with exit 0."""
    domain = DOMAIN_ID + 100 + int(sig)
    argv = ["--ros-args", "--params-file", str(tray_config.config_path())] if args == "ros_args" else []
    node = NodeProcess(node_binary, domain, f"lifecycle_{args}", args=argv)
    probe = None
    try:
        probe = Probe(node, domain, "lifecycle_probe")
        resp = probe.plan(0.3)
        assert resp.success, resp.message
    finally:
        if probe is not None:
            probe.close()
        t0 = time.monotonic()
        rc = node.stop(sig, timeout=10)
    assert rc == 0, f"exit {rc} after {sig!r}:\n{node.log_text()[-3000:]}"
    conftest.timing(f"shutdown on {sig!r}", time.monotonic() - t0, SHUTDOWN_BOUND)
    log = node.log_text()
    # One log line per request with planner, duration and planning time (issue 5).
    assert "sampling" in log, log[-2000:]


def test_keeps_serving_after_being_stopped_and_continued(node_binary):
    """Ctrl-Z and `fg` (SIGSTOP, SIGCONT), or a debugger attaching, interrupt the DDS event
    loops' epoll_wait with EINTR even without a signal handler (signal(7), "Interruption of
    system calls ... by stop signals"). The node must carry on serving, not lose its DDS
    event loop: a request after SIGCONT is answered, and the log holds no poll failure."""
    domain = DOMAIN_ID + 100 + int(signal.SIGSTOP)
    node = NodeProcess(node_binary, domain, "lifecycle_stop_continue")
    probe = None
    try:
        probe = Probe(node, domain, "lifecycle_stop_probe")
        first = probe.plan(0.3)
        assert first.success, first.message
        for _ in range(3):
            node.proc.send_signal(signal.SIGSTOP)
            time.sleep(0.3)
            node.proc.send_signal(signal.SIGCONT)
            time.sleep(0.2)
        again = probe.plan(0.3)
        assert again.success, again.message
        # The same request plans the same trajectory after the stops.
        assert again.duration == pytest.approx(first.duration, abs=1e-12)
        assert len(again.trajectory.points) == len(first.trajectory.points)
    finally:
        if probe is not None:
            probe.close()
        rc = node.stop(signal.SIGINT, timeout=10)
    log = node.log_text()
    assert "poll failed" not in log and "Failed in waiting of poll" not in log, log[-3000:]
    assert rc == 0, f"exit {rc} after SIGINT:\n{log[-3000:]}"
