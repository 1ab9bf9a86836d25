"""Fixtures of the end-to-end suite: the node as a subprocess on its own DDS domain, an rclpy
node spinning in a background thread, and helpers to call the node.

Environment:
  TRAY_TRANSPORT_TIMINGS file to append each timing assertion's measured value to (JSON lines)
  TRAY_TRANSPORT_NODE    node binary (default: build target/release/tray_transport_node once)
  TRAY_TRANSPORT_CONFIG  parameters file given to the node and read by the tests
                         (default config/tray_transport.yaml)
  TRAY_TRANSPORT_DOMAIN  base ROS_DOMAIN_ID (default 42; + the pytest-xdist worker number)
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
# Detailed assertion messages from the shared value checks too.
pytest.register_assert_rewrite("checks")

import tray_config  # noqa: E402
from spinning import Spinner  # noqa: E402

REPO = tray_config.REPO
PROFILE = REPO / "config" / "fastdds_loopback.xml"


def _worker_index() -> int:
    w = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    digits = "".join(c for c in w if c.isdigit())
    return int(digits or 0)


DOMAIN_ID = int(os.environ.get("TRAY_TRANSPORT_DOMAIN", "42")) + _worker_index()
_TMP = Path(tempfile.mkdtemp(prefix="tray_transport_e2e_"))

# The test process's own rclpy participant: same domain, loopback-only Fast DDS profile with
# 4 MiB buffers, logs in the temp folder. Set before rclpy is initialised.
os.environ["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
os.environ["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] = str(PROFILE)
os.environ.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
os.environ["ROS_LOG_DIR"] = str(_TMP / "ros_log_tests")
os.environ.pop("ROS_LOCALHOST_ONLY", None)

import rclpy  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402

from tray_transport.action import PlanTransport as PlanTransportAction  # noqa: E402
from tray_transport.srv import PlanTransport  # noqa: E402

SERVICE = "/plan_transport"
ACTION = "/plan_transport"
DISCOVERY_TIMEOUT = 30.0
CALL_TIMEOUT = 30.0


def node_env(domain_id: int, log_dir: Path) -> dict[str, str]:
    """Environment of a node subprocess: own domain, logs in tmp, loopback only."""
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_LOG_DIR=str(log_dir),
        RUST_LOG=os.environ.get("TRAY_TRANSPORT_RUST_LOG", "info,rustdds=error"),
        RUST_BACKTRACE="1",
        # Standard ROS 2 knob for "stay on this host"; the node maps it onto RustDDS's
        # DomainParticipantBuilder::with_only_networks([127.0.0.1]).
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        FASTDDS_DEFAULT_PROFILES_FILE=str(PROFILE),
    )
    return env


@pytest.fixture(scope="session")
def cfg() -> tray_config.TrayConfig:
    return tray_config.TrayConfig()


@pytest.fixture(scope="session")
def node_binary() -> Path:
    """The release node binary, built once per session unless TRAY_TRANSPORT_NODE is set."""
    given = os.environ.get("TRAY_TRANSPORT_NODE")
    if given:
        path = Path(given)
        assert path.exists(), f"TRAY_TRANSPORT_NODE={given} does not exist"
        return path
    subprocess.run(
        ["cargo", "build", "--release", "--locked", "--bin", "tray_transport_node"],
        cwd=REPO,
        check=True,
    )
    path = REPO / "target" / "release" / "tray_transport_node"
    assert path.exists(), path
    return path


class NodeProcess:
    def __init__(self, binary: Path, domain_id: int, name: str = "node", args: list[str] | None = None):
        self.log_dir = _TMP / f"ros_log_{name}"
        self.log_path = _TMP / f"{name}.log"
        self.domain_id = domain_id
        self._log = open(self.log_path, "wb")
        if args is None:
            args = ["--params-file", str(tray_config.config_path())]
        cmd = [str(binary), *args]
        self.proc = subprocess.Popen(
            cmd,
            cwd=REPO,
            env=node_env(domain_id, self.log_dir),
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )

    def log_text(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def assert_alive(self) -> None:
        rc = self.proc.poll()
        if rc is not None:
            raise AssertionError(f"the node exited with {rc}; its log:\n{self.log_text()[-4000:]}")

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int | None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                self._log.close()
                return None
        self._log.close()
        return self.proc.returncode


@pytest.fixture(scope="session")
def tray_node(node_binary):
    """The node under test, running on DOMAIN_ID for the whole session."""
    node = NodeProcess(node_binary, DOMAIN_ID, "tray_transport_node")
    time.sleep(0.3)
    node.assert_alive()
    yield node
    rc = node.stop()
    sys.stderr.write(f"\n[e2e] node log: {node.log_path}\n")
    assert rc == 0, f"the node did not shut down cleanly on SIGINT (exit {rc}):\n{node.log_text()[-3000:]}"


class Ros:
    """An rclpy context + node on the test domain, spun by a background executor."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=DOMAIN_ID)
        self.node = rclpy.create_node("tray_transport_e2e", context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        self.executor.add_node(self.node)
        self.spinner = Spinner(self.executor, self.context, "session")

    def add_node(self, name: str):
        n = rclpy.create_node(name, context=self.context)
        self.executor.add_node(n)
        return n

    def close(self):
        self.spinner.stop()
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture(scope="session")
def ros():
    r = Ros()
    yield r
    r.close()


def wait_future(fut, timeout: float = CALL_TIMEOUT, what: str = "reply"):
    deadline = time.monotonic() + timeout
    while not fut.done():
        if time.monotonic() > deadline:
            raise AssertionError(f"no {what} within {timeout} s")
        time.sleep(0.002)
    exc = fut.exception()
    if exc is not None:
        raise exc
    return fut.result()


def wait_until(pred, timeout: float, what: str, period: float = 0.05):
    deadline = time.monotonic() + timeout
    while True:
        value = pred()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(period)


def timing(name: str, seconds: float, bound: float) -> None:
    """Asserts a measured time against its bound and records it: printed, and appended as a
    JSON line to the file named by TRAY_TRANSPORT_TIMINGS (if set), so repeated runs of the
    suite give the distributions the bounds are set from (tools/timing_report.py)."""
    import json

    print(f"[timing] {name} {seconds * 1e3:.1f} ms (bound {bound * 1e3:.0f} ms)")
    path = os.environ.get("TRAY_TRANSPORT_TIMINGS")
    if path:
        with open(path, "a") as f:
            f.write(json.dumps({"name": name, "seconds": seconds, "bound": bound}) + "\n")
    assert seconds < bound, f"{name}: {seconds * 1e3:.1f} ms, bound {bound * 1e3:.0f} ms"


def measured(name: str, value: float, bound: float, unit: str) -> None:
    """Like timing() for a measured quantity that is not a time (e.g. a margin deviation):
    asserts |value| < bound and records it for the same report."""
    import json

    print(f"[measured] {name} {value:.4f} {unit} (bound {bound} {unit})")
    path = os.environ.get("TRAY_TRANSPORT_TIMINGS")
    if path:
        with open(path, "a") as f:
            f.write(json.dumps({"name": name, "value": value, "bound": bound, "unit": unit}) + "\n")
    assert abs(value) < bound, f"{name}: {value:.4f} {unit}, bound {bound} {unit}"


def settle():
    """After discovery, let the node match our new endpoints before the first request
    (RustDDS drops requests from writers it has not matched yet; Fast DDS would resend them
    only on its next heartbeat, a 3 s stall; see issue 5)."""
    time.sleep(0.05)


def make_client(node, tray_node=None):
    cli = node.create_client(PlanTransport, SERVICE)
    deadline = time.monotonic() + DISCOVERY_TIMEOUT
    while not cli.wait_for_service(timeout_sec=0.2):
        if tray_node is not None:
            tray_node.assert_alive()
        if time.monotonic() > deadline:
            raise AssertionError(f"service {SERVICE} not discovered within {DISCOVERY_TIMEOUT} s")
    settle()
    return cli


def make_action_client(node, tray_node=None):
    ac = ActionClient(node, PlanTransportAction, ACTION)
    deadline = time.monotonic() + DISCOVERY_TIMEOUT
    while not ac.wait_for_server(timeout_sec=0.2):
        if tray_node is not None:
            tray_node.assert_alive()
        if time.monotonic() > deadline:
            raise AssertionError(f"action {ACTION} not discovered within {DISCOVERY_TIMEOUT} s")
    settle()
    return ac


class Planner:
    """Calls /plan_transport; shared by the tests."""

    def __init__(self, ros: Ros, tray_node: NodeProcess):
        self.ros = ros
        self.tray_node = tray_node
        self.client = make_client(ros.node, tray_node)

    def request(self, **fields) -> PlanTransport.Request:
        req = PlanTransport.Request()
        for k, v in fields.items():
            if k == "direction":
                req.direction.x, req.direction.y, req.direction.z = (float(c) for c in v)
            elif k in ("object", "limits"):
                for kk, vv in v.items():
                    setattr(getattr(req, k), kk, float(vv))
            elif k == "start_joint_positions":
                req.start_joint_positions = [float(c) for c in v]
            else:
                setattr(req, k, v)
        return req

    def call(self, req=None, timeout: float = CALL_TIMEOUT, client=None, **fields):
        if req is None:
            req = self.request(**fields)
        fut = (client or self.client).call_async(req)
        try:
            return wait_future(fut, timeout, f"reply to {req}")
        finally:
            self.tray_node.assert_alive()


@pytest.fixture(scope="session")
def planner(ros, tray_node) -> Planner:
    return Planner(ros, tray_node)


def skip_if_planner_unavailable(planner_name: str, resp) -> None:
    """The DP planner may not be built yet: skip only when the node itself says so."""
    if planner_name != "dp" or resp.success:
        return
    msg = resp.message.lower()
    if "dp" in msg and any(w in msg for w in ("not built", "not implemented", "not available", "unavailable", "unsupported")):
        pytest.skip(f"the node reports the dp planner unavailable: {resp.message}")


@pytest.fixture(scope="session")
def start_q(cfg, planner) -> list[float]:
    """The default start configuration: from the config when it names one, else the first point
    of a plan with an empty start (the node's configured default, no /joint_states yet)."""
    if cfg.start is not None:
        return list(cfg.start)
    resp = planner.call(object_id="obj2", distance=0.05)
    assert resp.success, resp.message
    return list(resp.trajectory.points[0].positions)
