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
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    n = rclpy.create_node("lifecycle_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(n)
    try:
        cli = n.create_client(PlanTransport, "/plan_transport")
        deadline = time.monotonic() + 30
        while not cli.wait_for_service(timeout_sec=0.2):
            node.assert_alive()
            assert time.monotonic() < deadline, "service not discovered on the node's own domain"
        time.sleep(0.05)
        fut = cli.call_async(PlanTransport.Request(object_id="obj2", distance=0.3))
        deadline = time.monotonic() + 30
        while not fut.done():
            ex.spin_once(timeout_sec=0.05)
            assert time.monotonic() < deadline, "no reply"
        assert fut.result().success, fut.result().message
    finally:
        ex.shutdown()
        n.destroy_node()
        rclpy.shutdown(context=ctx)
        t0 = time.monotonic()
        rc = node.stop(sig, timeout=10)
    assert rc == 0, f"exit {rc} after {sig!r}:\n{node.log_text()[-3000:]}"
    conftest.timing(f"shutdown on {sig!r}", time.monotonic() - t0, SHUTDOWN_BOUND)
    log = node.log_text()
    # One log line per request with planner, duration and planning time (issue 5).
    assert "sampling" in log, log[-2000:]


def _call_plan(cli, ex, node, distance: float) -> PlanTransport.Response:
    fut = cli.call_async(PlanTransport.Request(object_id="obj2", distance=distance))
    deadline = time.monotonic() + 30
    while not fut.done():
        ex.spin_once(timeout_sec=0.05)
        node.assert_alive()
        assert time.monotonic() < deadline, f"no reply to the {distance} m request within 30 s"
    return fut.result()


def test_keeps_serving_after_being_stopped_and_continued(node_binary):
    """Ctrl-Z and `fg` (SIGSTOP, SIGCONT), or a debugger attaching, interrupt the DDS event
    loops' epoll_wait with EINTR even without a signal handler (signal(7), "Interruption of
    system calls ... by stop signals"). The node must carry on serving, not lose its DDS
    event loop: a request after SIGCONT is answered, and the log holds no poll failure."""
    domain = DOMAIN_ID + 100 + int(signal.SIGSTOP)
    node = NodeProcess(node_binary, domain, "lifecycle_stop_continue")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    n = rclpy.create_node("lifecycle_stop_probe", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(n)
    try:
        cli = n.create_client(PlanTransport, "/plan_transport")
        deadline = time.monotonic() + 30
        while not cli.wait_for_service(timeout_sec=0.2):
            node.assert_alive()
            assert time.monotonic() < deadline, "service not discovered on the node's own domain"
        time.sleep(0.05)
        first = _call_plan(cli, ex, node, 0.3)
        assert first.success, first.message
        for _ in range(3):
            node.proc.send_signal(signal.SIGSTOP)
            time.sleep(0.3)
            node.proc.send_signal(signal.SIGCONT)
            time.sleep(0.2)
        again = _call_plan(cli, ex, node, 0.3)
        assert again.success, again.message
        # The same request plans the same trajectory after the stops.
        assert again.duration == pytest.approx(first.duration, abs=1e-12)
        assert len(again.trajectory.points) == len(first.trajectory.points)
    finally:
        ex.shutdown()
        n.destroy_node()
        rclpy.shutdown(context=ctx)
        rc = node.stop(signal.SIGINT, timeout=10)
    log = node.log_text()
    assert "poll failed" not in log and "Failed in waiting of poll" not in log, log[-3000:]
    assert rc == 0, f"exit {rc} after SIGINT:\n{log[-3000:]}"
