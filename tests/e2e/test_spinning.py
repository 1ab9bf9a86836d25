"""The suite's background spinners survive a callback that raises (tests/e2e/spinning.py)."""
import threading
import time

import rclpy
from rclpy.executors import MultiThreadedExecutor
from std_msgs.msg import String

from conftest import DOMAIN_ID, wait_until
from spinning import Spinner


def test_spinner_spins_on_after_a_callback_raises():
    """A callback's exception ends `executor.spin()` for good (rclpy re-raises it from
    spin_once); rclpy's InvalidHandle after a destroy during a wait is one such exception.
    The Spinner records it and keeps delivering messages."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID + 100 + 7)
    node = rclpy.create_node("spinner_probe", context=ctx)
    ex = MultiThreadedExecutor(num_threads=2, context=ctx)
    ex.add_node(node)
    spinner = Spinner(ex, ctx, "probe")
    got, lock = [], threading.Lock()

    def on_msg(m):
        with lock:
            got.append(m.data)
        if m.data == "raise":
            raise RuntimeError("a callback failed")

    try:
        pub = node.create_publisher(String, "/spinner_probe", 10)
        node.create_subscription(String, "/spinner_probe", on_msg, 10)
        pub.publish(String(data="raise"))
        wait_until(lambda: spinner.errors, 10, "the callback's exception to reach the spinner")
        assert "a callback failed" in spinner.errors[0]
        for i in range(5):
            pub.publish(String(data=f"after {i}"))
            time.sleep(0.02)
        wait_until(lambda: sum(d.startswith("after") for d in got) == 5, 10, "the messages after the exception")
        assert spinner.alive(), spinner.describe()
    finally:
        spinner.stop()
        ex.shutdown(timeout_sec=2.0)
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    spinner.thread.join(timeout=2.0)
    assert not spinner.alive(), "stop() did not end the spinner"
