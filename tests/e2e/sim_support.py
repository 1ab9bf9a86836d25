"""Shared pieces of the simulation tests (test_sim_*.py): the repository on sys.path (for
tools.fr3_sim), the config, and joint-trajectory plans fetched from the node under test."""
from __future__ import annotations

import contextlib
import sys

import tray_config

if str(tray_config.REPO) not in sys.path:
    sys.path.insert(0, str(tray_config.REPO))

from tools.fr3_sim import config as sim_config  # noqa: E402
from tools.fr3_sim.reference import JointTrajectory  # noqa: E402
from spinning import Spinner  # noqa: E402

_PLANS: dict = {}


def load_config() -> sim_config.SimConfig:
    return sim_config.load(tray_config.config_path())


def plan(planner, object_id: str, distance: float = 0.4, planner_name: str = "sampling",
         limits: dict | None = None) -> JointTrajectory:
    """The node's joint trajectory for a transport from the default start (cached per session);
    `limits` replaces the configured tray limits (all seven)."""
    key = (object_id, distance, planner_name, tuple(sorted((limits or {}).items())))
    if key not in _PLANS:
        extra = dict(use_limits=True, limits=limits) if limits else {}
        # An mpc plan runs its closed loop (1-1.4 s of CPU, more if the joint-limit fit reruns
        # it); under load it has taken over 30 s, so it gets test_mpc.py's 150 s.
        timeout = 150.0 if planner_name == "mpc" else 30.0
        resp = planner.call(timeout=timeout, object_id=object_id, distance=distance, planner=planner_name, **extra)
        assert resp.success, resp.message
        _PLANS[key] = JointTrajectory.from_msg(resp.trajectory)
    return _PLANS[key]


# A simulation that has not started in 2 minutes (0.8-1.1 s quiet) is broken, not slow.
SIM_START_TIMEOUT = 120.0


class SimProcess:
    """`python -m tools.fr3_sim serve ARGS` as its own process on ROS domain `domain`, its
    output in the suite's temp folder as NAME.log."""

    def __init__(self, domain: int, name: str, *args: str):
        import subprocess

        import conftest

        self.log_path = conftest._TMP / f"{name}.log"
        self._log = open(self.log_path, "wb")
        env = conftest.node_env(domain, conftest._TMP / f"ros_log_{name}")
        env["PYTHONPATH"] = str(conftest.REPO)
        env["PYTHONUNBUFFERED"] = "1"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tools.fr3_sim", "serve", *args], cwd=conftest.REPO, env=env,
            stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT,
        )

    def log_text(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait_ready(self, timeout: float = None) -> None:
        """Waits for the simulation's "simulated FR3 ready" line (model built, ROS node up):
        its start took 0.8-1.1 s on a quiet machine (3 starts, 2026-12-15) and is the part a
        loaded machine stretches most (imports, MuJoCo's model compilation). Waiting for
        messages starts after it, so a slow start is not mistaken for a silent simulation."""
        import time

        timeout = SIM_START_TIMEOUT if timeout is None else timeout
        deadline = time.monotonic() + timeout
        while "simulated FR3 ready" not in self.log_text():
            self.assert_alive()
            assert time.monotonic() < deadline, f"the simulation did not start within {timeout} s:\n{self.log_text()[-3000:]}"
            time.sleep(0.05)

    def assert_alive(self):
        rc = self.proc.poll()
        if rc is not None:
            raise AssertionError(f"the simulation exited with {rc}:\n{self.log_text()[-3000:]}")

    def stop(self) -> int | None:
        import subprocess

        if self.proc.poll() is None:
            self.proc.send_signal(2)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


class SimSession:
    """The DDS set-up the simulation tests share: the simulated FR3 (`sim`), the node listening
    to its joint states (`node`), and an rclpy node (`ros`) in its own context, spun by a
    multithreaded executor on a thread. The test adds its subscriptions and clients to `ros`,
    waits for the node's action server with `wait_for_action_server`, and calls `close()`,
    which stops everything and asserts both processes stopped cleanly."""

    def __init__(self, sim: "SimProcess", node, ros_name: str, domain: int):

        import rclpy
        from rclpy.executors import MultiThreadedExecutor

        self.sim, self.node = sim, node
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.ros = rclpy.create_node(ros_name, context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        self.executor.add_node(self.ros)
        self.spinner = Spinner(self.executor, self.context, ros_name)

    @contextlib.contextmanager
    def setting_up(self):
        """Wraps a fixture's set-up: if it fails, the processes are stopped (not left running
        and loading the rest of the suite) and the error says whether the executor spins."""
        try:
            yield
        except BaseException:
            sys.stderr.write(f"[e2e] set-up failed: {self.spinner.describe()}; simulation "
                             f"{'running' if self.sim.proc.poll() is None else 'exited'}\n")
            self.close(check=False)
            raise

    def wait_for_action_server(self, client, timeout: float) -> None:
        import time

        deadline = time.monotonic() + timeout
        while not client.wait_for_server(timeout_sec=0.2):
            self.node.assert_alive()
            self.sim.assert_alive()
            assert time.monotonic() < deadline, "the node's action server was not discovered"

    def close(self, check: bool = True) -> None:
        """Stops the node, the simulation and the rclpy node; with `check`, asserts that both
        processes stopped cleanly (without: a set-up that failed cleans up and keeps its error)."""
        import rclpy

        self.spinner.stop()
        rc_node = self.node.stop()
        rc_sim = self.sim.stop()
        self.executor.shutdown(timeout_sec=2.0)
        self.ros.destroy_node()
        rclpy.shutdown(context=self.context)
        if not check:
            return
        assert rc_node == 0, self.node.log_text()[-2000:]
        assert rc_sim == 0, f"the simulation did not stop cleanly on SIGINT ({rc_sim}):\n{self.sim.log_text()[-2000:]}"
