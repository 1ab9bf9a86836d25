#!/usr/bin/env python3
"""Soak test of tray_transport_node over DDS: many random requests from several rclpy clients
against one node; checks every reply, samples the node's resident memory, reports latency.

    TRAY_TRANSPORT_VENV=/work/main/.venv   # or the venv of tests/e2e/setup.sh
    $TRAY_TRANSPORT_VENV/bin/python tools/soak.py --requests 10000 --clients 3 --domain 16

It starts its own node (target/release/tray_transport_node, --node to pick another binary;
--attach-pid to use a running one on --domain instead) and K client processes, each its own
rclpy context and node: client 0 (and the first --action-clients) send action goals, the
others service requests. The requests are a seeded random mix (same --seed and --requests =
same requests, client by client; the printed request hash says so): objects obj1-obj3 and
custom `object` overrides, distances 0.02-0.6 m, directions in a horizontal sector, planners
sampling / scurve and ~2 % dp, sometimes custom limits, an explicit start or a 2 ms sample
time; one in ten invalid, cycling through every kind of bad field.

Every reply is checked: nothing lost (each call answered within --timeout, --dp-timeout for
dp), and the right reply for its request (valid: success, planner echoed, duration > 0, first
point = the start, the last point puts the tray at start + distance * direction within 1e-4 m
by the independent FK of tests/e2e/franka_fk.py, level; invalid: success false, no
trajectory, the message names the offending field).

Memory: every --rss-every replies the clients pause, and --rss-settle (0.2 s) after the last
reply, with no request in flight, each client sends --flush (10) small invalid requests (so the
last replies before a sample are small ones, not plans), and then the node's VmRSS (/proc/PID/status) is read: the memory the
node keeps between requests, not the working memory of requests in flight (the node gives
freed memory back when it goes idle, src/ros/memory.rs). The run fails if, after the first
--rss-warmup replies, the median of any --rss-window (3) consecutive samples exceeds the median
of the first 3 by more than --rss-growth (default 10 %); a single high sample (kept replies and
results vary in size) is printed, not failed.

Exit status 0 only if every check held. Refused valid requests are failures, except path
refusals (the pose leaves the IK's reach, a joint position limit or a singularity on the way:
no timing fixes those), which are counted and listed. Until the
joint-limit fit is fixed, --allow-fit-refusals tolerates (and counts) exactly those refusals
whose message starts with "kinematics:" and names a broken velocity/acceleration/jerk limit.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import multiprocessing as mp
import os
import statistics
import queue
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
E2E = REPO / "tests" / "e2e"
PROFILE = REPO / "config" / "fastdds_loopback.xml"

# Request mix.
OBJECTS = ("obj1", "obj2", "obj3")
DISTANCE_RANGE = (0.02, 0.6)  # m
# Horizontal directions, degrees from +x towards +y. From the default FR3 start the tray is in
# front-right of the robot with joint 4 close to its lower limit: beyond about +85 deg (towards
# the robot and past it) most long moves break joint 4's or joint 2's position limit. Inside the
# sector most requests are reachable, but not all: far moves (from about 0.35 m) can leave the
# reach of the IK with q7 held at its start value (2.47 rad) or break a position limit. Those
# refusals are real impossibilities for the product's IK (no timing fixes a path); the soak
# counts them as path refusals. That no other kind of refusal exists is asserted by the
# property test tests/pipeline.rs::every_request_fits_the_joint_limits_or_is_refused_for_its_path.
SECTOR_DEG = (-90.0, 80.0)
FIT_REFUSAL = re.compile(r"^kinematics: .*violates its (velocity|acceleration|jerk) limit")
# A refusal for the path itself (its message as src/kinematics/error.rs writes it).
PATH_REFUSAL = re.compile(r"^kinematics: (inverse kinematics fails at t = |the arm is singular at t = |joint \d \(\w+\) violates its position limit)")

# Reply checks (independent FK of the Franka DH table).
POSITION_TOL = 1e-4  # m, last point vs start + distance * direction
ORIENTATION_TOL = 1e-4  # rad, end orientation vs start orientation
START_TOL = 1e-9  # rad, first point vs the start configuration


# ---------------------------------------------------------------------------------------------
# Requests
# ---------------------------------------------------------------------------------------------

def _invalid_kinds():
    """(kind, offending field regex, mutation(spec, rng)) for every kind of bad field."""
    nan = float("nan")

    def set_(**kv):
        def f(s, rng):
            s.update(kv)
        return f

    def bad_object(s, rng):
        base = dict(BASE_OBJECTS.get(s["object_id"], BASE_OBJECTS["obj2"]))
        fld, val = rng.choice([("radius", -0.01), ("height", 0.0), ("mass", nan), ("friction", -0.5),
                               ("pressure_center_offset", base["radius"] * 1.5)])
        base[fld] = val
        s.update(use_object=True, object=base)
        s["expect"] = re.escape(fld)

    def bad_limits(s, rng):
        lim = dict(BASE_LIMITS)
        fld, val = rng.choice([("jerk_max", 0.0), ("acceleration_max", -1.0), ("velocity_max", nan),
                               ("rotation_jerk_max", float("inf")), ("rotation_acceleration_max", 0.0),
                               ("rotation_velocity_max", -2.5), ("tilt_max", 1.5)])
        lim[fld] = val
        s.update(use_limits=True, limits=lim)
        s["expect"] = re.escape(fld)

    def wrong_joint_count(s, rng):
        n = rng.choice([3, 6, 8])
        s["start_joint_positions"] = [0.1 * i for i in range(n)]

    def nan_joint(s, rng):
        q = list(BASE_START)
        q[rng.randrange(7)] = rng.choice([nan, float("inf")])
        s["start_joint_positions"] = q

    return [
        ("unknown object", r"object_id", lambda s, rng: s.update(object_id=rng.choice(["obj4", "obj0", "cup", "OBJ1"]))),
        ("negative distance", r"distance", lambda s, rng: s.update(distance=-rng.uniform(0.01, 0.6))),
        ("NaN distance", r"distance", set_(distance=nan)),
        ("zero distance", r"distance", set_(distance=0.0)),
        ("distance over 100 m", r"distance", set_(distance=250.0)),
        ("NaN direction", r"direction", lambda s, rng: s.update(direction=[nan, rng.random(), 0.0])),
        ("wrong joint count", r"start_joint_positions", wrong_joint_count),
        ("NaN joint", r"start_joint_positions", nan_joint),
        ("bad planner", r"planner", lambda s, rng: s.update(planner=rng.choice(["teleport", "rrt", "dp2", "s-curve"]))),
        ("bad limits", None, bad_limits),
        ("bad object", None, bad_object),
        ("bad sample_time", r"sample_time", lambda s, rng: s.update(sample_time=rng.choice([-0.001, 0.5, nan]))),
    ]


# Filled from the config by load_config() (the invalid mutations start from real values).
BASE_OBJECTS: dict = {}
BASE_LIMITS: dict = {}
BASE_START: list = []


def load_config():
    sys.path.insert(0, str(E2E))
    import tray_config  # noqa: E402

    cfg = tray_config.TrayConfig()
    BASE_OBJECTS.clear()
    BASE_OBJECTS.update({k: {kk: float(vv) for kk, vv in v.items()} for k, v in cfg.objects.items()})
    BASE_LIMITS.clear()
    BASE_LIMITS.update({k: float(v) for k, v in cfg.limits.items()})
    BASE_START[:] = list(cfg.start)
    return cfg


def make_requests(n: int, seed: int, *, invalid_every: int = 10, dp_fraction: float = 0.02,
                  planners=("sampling", "scurve"), sector=SECTOR_DEG, only_invalid: bool = False) -> list[dict]:
    """The seeded request list: one dict per request (plain data, picklable, JSON-able)."""
    rng = random.Random(seed)
    kinds = _invalid_kinds()
    out = []
    n_invalid = 0
    for i in range(n):
        invalid = only_invalid or (invalid_every > 0 and rng.randrange(invalid_every) == 0)
        angle = math.radians(rng.uniform(*sector))
        s = dict(
            index=i,
            object_id=rng.choice(OBJECTS),
            distance=round(rng.uniform(*DISTANCE_RANGE), 6),
            direction=[math.cos(angle), math.sin(angle), 0.0],
            planner="dp" if rng.random() < dp_fraction else rng.choice(planners),
            start_joint_positions=[],
            use_object=False,
            object=None,
            use_limits=False,
            limits=None,
            sample_time=0.0,
            forbid_backward_motion=False,
            valid=not invalid,
            kind="valid",
            expect=None,
        )
        r = rng.random()
        if r < 0.12:  # a custom object near a configured one
            base = BASE_OBJECTS[s["object_id"]]
            k_r = rng.uniform(0.9, 1.1)
            s["object"] = dict(height=base["height"] * rng.uniform(0.9, 1.1), radius=base["radius"] * k_r,
                               mass=base["mass"] * rng.uniform(0.8, 1.2), friction=rng.uniform(0.4, 0.8),
                               pressure_center_offset=base["pressure_center_offset"] * k_r * rng.uniform(0.85, 1.0))
            s["use_object"] = True
            s["object_id"] = "custom"
        elif r < 0.17:  # lower custom limits
            lim = dict(BASE_LIMITS)
            f = rng.uniform(0.5, 0.9)
            for k in ("jerk_max", "acceleration_max", "velocity_max"):
                lim[k] *= f
            s["use_limits"], s["limits"] = True, lim
        elif r < 0.22:
            s["start_joint_positions"] = list(BASE_START)
        elif r < 0.26:
            s["sample_time"] = 0.002
        elif r < 0.30:
            s["forbid_backward_motion"] = True
        if invalid:
            kind, expect, mutate = kinds[n_invalid % len(kinds)]
            n_invalid += 1
            if s["use_object"] and kind != "bad object":
                s["use_object"], s["object"], s["object_id"] = False, None, rng.choice(OBJECTS)
            s["kind"] = kind
            s["expect"] = expect
            mutate(s, rng)
            if s["planner"] == "dp" and kind != "bad planner":
                s["planner"] = "sampling"  # the bad field is found before planning anyway
        out.append(s)
    return out


def flush_requests(n: int, first_index: int) -> list[dict]:
    """`n` invalid requests (an unknown object: refused before planning, with a reply of a few
    hundred bytes), numbered down from `first_index` (< 0, apart from the real ones). Before
    every RSS sample each client sends them (--flush), so that the last replies before a sample
    are small: without it single idle samples moved by +-3 MiB with the sizes of the last plans
    (0.02-0.6 MB each), with it by about +-1 MiB (docs/reliability.md). Which buffers hold the
    last replies that long is not established (a reliable writer keeps a reply until every
    reader has acknowledged it; buffers freed after the idle trim stay resident)."""
    return [dict(index=first_index - k, object_id="flush", distance=0.1, direction=[1.0, 0.0, 0.0], planner="sampling",
                 start_joint_positions=[], use_object=False, object=None, use_limits=False, limits=None,
                 sample_time=0.0, forbid_backward_motion=False, valid=False, kind="flush", expect=r"object_id")
            for k in range(n)]


def prime_dp(reqs: list[dict], n: int, seed: int) -> list[dict]:
    """`n` valid dp requests of 0.05-0.2 m (own random stream, so the main list stays the same) put before
    `reqs`, which are renumbered after them: one per client when n equals the client count."""
    if n <= 0:
        return reqs
    first = make_requests(4 * n, seed + 1_000_003, invalid_every=0, dp_fraction=1.0)
    first = [r for r in first if not r["use_object"] and not r["use_limits"]][:n]
    out = []
    # Short moves (0.05-0.2 m): a dp plan of 0.5 m with the joint-limit fit took up to 2 min
    # with three at once on a loaded 2-core machine.
    first = [dict(r, distance=round(0.05 + 0.15 * (r["distance"] - DISTANCE_RANGE[0]) /
                                    (DISTANCE_RANGE[1] - DISTANCE_RANGE[0]), 6)) for r in first]
    for i, r in enumerate(first + reqs):
        r = dict(r, index=i)
        out.append(r)
    return out


def request_hash(reqs: list[dict]) -> str:
    text = json.dumps(reqs, sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------------------------
# Client processes
# ---------------------------------------------------------------------------------------------

def _fill(msg, spec):
    msg.object_id = spec["object_id"] if not spec["use_object"] else ""
    msg.distance = float(spec["distance"])
    msg.direction.x, msg.direction.y, msg.direction.z = (float(c) for c in spec["direction"])
    msg.planner = spec["planner"]
    msg.start_joint_positions = [float(c) for c in spec["start_joint_positions"]]
    msg.use_object = bool(spec["use_object"])
    if spec["object"]:
        for k, v in spec["object"].items():
            setattr(msg.object, k, float(v))
    msg.use_limits = bool(spec["use_limits"])
    if spec["limits"]:
        for k, v in spec["limits"].items():
            setattr(msg.limits, k, float(v))
    msg.sample_time = float(spec["sample_time"])
    msg.forbid_backward_motion = bool(spec["forbid_backward_motion"])
    return msg


def check_reply(spec, resp, cfg, np, franka_fk) -> tuple[str, str]:
    """('ok' | 'fit' | 'path' | 'wrong', detail) for one reply."""
    points = resp.trajectory.points
    if not spec["valid"]:
        problems = []
        if resp.success:
            problems.append("accepted")
        if len(points):
            problems.append(f"{len(points)} points")
        if not re.search(spec["expect"], resp.message, re.IGNORECASE):
            problems.append(f"message does not name `{spec['expect']}`")
        if problems:
            return "wrong", f"invalid ({spec['kind']}): {', '.join(problems)}; message {resp.message!r}"
        return "ok", ""
    if not resp.success:
        if FIT_REFUSAL.search(resp.message):
            return "fit", resp.message
        if PATH_REFUSAL.search(resp.message):
            return "path", resp.message
        return "wrong", f"refused: {resp.message!r}"
    problems = []
    if resp.planner != spec["planner"]:
        problems.append(f"planner {resp.planner!r}")
    if not (math.isfinite(resp.duration) and resp.duration > 0):
        problems.append(f"duration {resp.duration}")
    if len(points) < 2:
        return "wrong", f"only {len(points)} points"
    if list(resp.trajectory.joint_names) != cfg.joint_names:
        problems.append(f"joint names {list(resp.trajectory.joint_names)}")
    last_t = points[-1].time_from_start.sec + points[-1].time_from_start.nanosec * 1e-9
    dt = spec["sample_time"] or cfg.sample_time
    if abs(last_t - resp.duration) > dt + 1e-6:
        problems.append(f"last point at {last_t} s, duration {resp.duration} s")
    q0 = np.array(points[0].positions, dtype=float)
    q1 = np.array(points[-1].positions, dtype=float)
    if q0.shape != (7,) or q1.shape != (7,):
        return "wrong", f"points with {q0.shape} / {q1.shape} positions"
    start = np.array(spec["start_joint_positions"] or cfg.start, dtype=float)
    if np.max(np.abs(q0 - start)) > START_TOL:
        problems.append(f"first point {q0.tolist()} is not the start")
    p0, p1 = cfg.tray_pose(q0), cfg.tray_pose(q1)
    d = np.array(spec["direction"], dtype=float)
    target = p0[:3, 3] + spec["distance"] * d / np.linalg.norm(d)
    err = float(np.linalg.norm(p1[:3, 3] - target))
    if err > POSITION_TOL:
        problems.append(f"tray ends {err:.3g} m from start + distance * direction")
    rot = franka_fk.rotation_angle(p0[:3, :3], p1[:3, :3])
    if rot > ORIENTATION_TOL:
        problems.append(f"tray orientation at the end {rot:.3g} rad off the start")
    if problems:
        return "wrong", "; ".join(problems)
    return "ok", ""


def _worker(wid: int, use_action: bool, domain: int, log_dir: str, inbox, outbox, ready, timeout: float,
            dp_timeout: float, depth: int):
    os.environ.update(
        ROS_DOMAIN_ID=str(domain),
        RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
        FASTDDS_DEFAULT_PROFILES_FILE=str(PROFILE),
        ROS_LOG_DIR=log_dir,
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
    )
    os.environ.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the coordinator ends us
    sys.path.insert(0, str(E2E))
    import numpy as np
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    import franka_fk
    import tray_config
    from tray_transport.action import PlanTransport as PlanAction
    from tray_transport.srv import PlanTransport
    from unique_identifier_msgs.msg import UUID

    cfg = tray_config.TrayConfig()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node(f"soak_client_{wid}", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    # Reply history of the clients (see --client-depth).
    reply_qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    if use_action:
        client = ActionClient(node, PlanAction, "/plan_transport", goal_service_qos_profile=reply_qos,
                              result_service_qos_profile=reply_qos)
        found = client.wait_for_server(timeout_sec=30.0)
    else:
        client = node.create_client(PlanTransport, "/plan_transport", qos_profile=reply_qos)
        found = client.wait_for_service(timeout_sec=30.0)
    if not found:
        outbox.put(("dead", wid, "the node's /plan_transport was not discovered within 30 s"))
        return
    # Let the node match our endpoints before the first request (docs/node.md).
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    ready.put(wid)

    def wait(fut, deadline):
        while not fut.done():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            ex.spin_once(timeout_sec=min(left, 0.05))
        return True

    while True:
        spec = inbox.get()
        if spec is None:
            break
        limit = dp_timeout if spec["planner"] == "dp" else timeout
        t0 = time.perf_counter()
        deadline = time.monotonic() + limit
        status = None
        if use_action:
            goal = _fill(PlanAction.Goal(), spec)
            goal_id = os.urandom(16)
            fut = client.send_goal_async(goal, goal_uuid=UUID(uuid=list(goal_id)))
            if not wait(fut, deadline):
                outbox.put(("result", wid, spec["index"], "lost", f"no goal response within {limit} s (goal {goal_id.hex()})",
                            None, None, 0))
                continue
            handle = fut.result()
            if not handle.accepted:
                outbox.put(("result", wid, spec["index"], "wrong", "goal rejected", time.perf_counter() - t0, None, 0))
                continue
            rfut = handle.get_result_async()
            if not wait(rfut, deadline):
                outbox.put(("result", wid, spec["index"], "lost", f"no action result within {limit} s (goal {goal_id.hex()})",
                            None, None, 0))
                continue
            res = rfut.result()
            status, resp = res.status, res.result
        else:
            fut = client.call_async(_fill(PlanTransport.Request(), spec))
            if not wait(fut, deadline):
                client.remove_pending_request(fut)
                outbox.put(("result", wid, spec["index"], "lost", f"no reply within {limit} s", None, None, 0))
                continue
            resp = fut.result()
        latency = time.perf_counter() - t0
        verdict, detail = check_reply(spec, resp, cfg, np, franka_fk)
        if verdict == "ok" and status is not None:
            want = 4 if resp.success else 6  # GoalStatus SUCCEEDED / ABORTED
            if status != want:
                verdict, detail = "wrong", f"goal status {status}, expected {want}"
        outbox.put(("result", wid, spec["index"], verdict, detail, latency, resp.planning_time,
                    len(resp.trajectory.points)))
    ex.shutdown(timeout_sec=1.0)
    node.destroy_node()
    rclpy.shutdown(context=ctx)


# ---------------------------------------------------------------------------------------------
# Coordinator
# ---------------------------------------------------------------------------------------------

def read_status(pid: int) -> dict[str, int]:
    """VmRSS, VmHWM, RssAnon (kB) and Threads of a process."""
    out = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            k, _, v = line.partition(":")
            if k in ("VmRSS", "VmHWM", "RssAnon", "RssFile", "Threads"):
                out[k] = int(v.split()[0])
    return out


def percentile(xs: list[float], p: float) -> float:
    """Nearest-rank percentile (p in 0..100) of a non-empty list."""
    s = sorted(xs)
    k = max(0, min(len(s) - 1, math.ceil(p / 100.0 * len(s)) - 1))
    return s[k]


@dataclass
class SoakResult:
    requests: int
    answered: int = 0
    lost: list = field(default_factory=list)
    wrong: list = field(default_factory=list)
    fit_refusals: list = field(default_factory=list)
    path_refusals: list = field(default_factory=list)
    latencies: dict = field(default_factory=lambda: defaultdict(list))  # group -> [s]
    rss: list = field(default_factory=list)  # (replies, kB VmRSS, threads, seconds)
    peak_rss_kb: int = 0
    growth: float | None = None
    spike: float | None = None
    rss_at_warmup_kb: int | None = None
    wall_s: float = 0.0
    node_warnings: list = field(default_factory=list)
    node_alive: bool = True
    trace: list = field(default_factory=list)  # (index, client, seconds since start, latency s or None, verdict)
    failures: list = field(default_factory=list)  # human-readable reasons the run failed

    @property
    def passed(self) -> bool:
        return not self.failures


def start_node(binary: Path, config: Path, domain: int, log_path: Path, extra_env: dict[str, str]):
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain),
        ROS_LOG_DIR=str(log_path.parent / "ros_log_node"),
        RUST_LOG=os.environ.get("TRAY_TRANSPORT_RUST_LOG", "info,rustdds=error"),
        RUST_BACKTRACE="1",
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
    )
    env.update(extra_env)
    log = open(log_path, "wb")
    proc = subprocess.Popen([str(binary), "--params-file", str(config)], cwd=REPO, env=env,
                            stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
    return proc, log


def run_soak(args, out=print) -> SoakResult:
    cfg = load_config()
    del cfg
    reqs = make_requests(args.requests, args.seed, invalid_every=args.invalid_every, dp_fraction=args.dp_fraction,
                         planners=tuple(args.planners.split(",")), sector=tuple(args.sector),
                         only_invalid=args.only_invalid)
    reqs = prime_dp(reqs, args.prime_dp, args.seed)
    n_action = min(args.action_clients, args.clients)
    out(f"soak: {len(reqs)} requests (seed {args.seed}, hash {request_hash(reqs)}), {args.clients} clients "
        f"({n_action} action, {args.clients - n_action} service), domain {args.domain}")
    kinds = defaultdict(int)
    for r in reqs:
        kinds[r["kind"] if not r["valid"] else f"valid {r['planner']}"] += 1
    out("  mix: " + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())))

    tmp = Path(tempfile.mkdtemp(prefix="tray_soak_"))
    node_proc = node_log = None
    if args.attach_pid:
        pid = args.attach_pid
        log_path = None
    else:
        log_path = Path(args.node_log) if args.node_log else tmp / "node.log"
        extra = dict(kv.split("=", 1) for kv in args.node_env)
        node_proc, node_log = start_node(Path(args.node), Path(args.config), args.domain, log_path, extra)
        pid = node_proc.pid
        out(f"  node: pid {pid}, log {log_path}" + (f", env {extra}" if extra else ""))

    res = SoakResult(requests=len(reqs))
    sctx = mp.get_context("spawn")
    outbox = sctx.Queue()
    ready = sctx.Queue()
    inboxes = [sctx.Queue() for _ in range(args.clients)]
    workers = [
        sctx.Process(target=_worker, args=(w, w < n_action, args.domain, str(tmp / f"ros_log_client{w}"), inboxes[w],
                                           outbox, ready, args.timeout, args.dp_timeout, args.client_depth),
                    daemon=True)
        for w in range(args.clients)
    ]
    per_client = [[r for r in reqs if r["index"] % args.clients == w] for w in range(args.clients)]
    by_index = {r["index"]: r for r in reqs}
    try:
        for p in workers:
            p.start()
        t_ready = time.monotonic() + 60
        n_ready = 0
        while n_ready < args.clients:
            try:
                ready.get(timeout=0.5)
                n_ready += 1
            except queue.Empty:
                pass
            try:
                msg = outbox.get_nowait()
                if msg[0] == "dead":
                    raise RuntimeError(f"client {msg[1]}: {msg[2]}")
            except queue.Empty:
                pass
            if node_proc is not None and node_proc.poll() is not None:
                raise RuntimeError(f"the node exited with {node_proc.returncode} before the clients were ready")
            if time.monotonic() > t_ready:
                raise RuntimeError("the clients were not ready within 60 s")

        t_start = time.monotonic()
        cursor = [0] * args.clients
        busy = [False] * args.clients
        done = 0
        next_sample = 0
        pausing = False

        def dispatch(w):
            if cursor[w] < len(per_client[w]):
                inboxes[w].put(per_client[w][cursor[w]])
                cursor[w] += 1
                busy[w] = True

        flush_pending = 0
        flush_left = [0] * args.clients
        flushed = False
        next_flush_index = -1
        while True:
            if done >= next_sample and not pausing:
                pausing = True
                flushed = args.flush <= 0
            if pausing and not any(busy) and not flushed:
                # Every client pushes the big replies out of the node's reply histories first.
                for w in range(args.clients):
                    for spec in flush_requests(args.flush, next_flush_index):
                        inboxes[w].put(spec)
                        by_index[spec["index"]] = spec
                        flush_pending += 1
                        flush_left[w] += 1
                    next_flush_index -= args.flush
                    busy[w] = True
                flushed = True
            if pausing and not any(busy) and flush_pending == 0:
                time.sleep(args.rss_settle)  # the node trims its allocator when it goes idle
                st = read_status(pid)
                res.rss.append((done, st["VmRSS"], st["Threads"], time.monotonic() - t_start))
                if args.smaps:
                    shutil.copyfile(f"/proc/{pid}/smaps", Path(args.smaps) / f"smaps_{done:06d}.txt")
                pausing = False
                next_sample = (done // args.rss_every + 1) * args.rss_every
                if done >= len(reqs):
                    break
            if not pausing:
                for w in range(args.clients):
                    if not busy[w]:
                        dispatch(w)
                if not any(busy) and done >= len(reqs):
                    next_sample = done  # final sample
                    continue
            try:
                msg = outbox.get(timeout=1.0)
            except queue.Empty:
                if node_proc is not None and node_proc.poll() is not None:
                    raise RuntimeError(f"the node exited with {node_proc.returncode} after {done} replies")
                for w, p in enumerate(workers):
                    if not p.is_alive():
                        raise RuntimeError(f"client {w} died (exit {p.exitcode}) after {done} replies")
                continue
            if msg[0] == "dead":
                raise RuntimeError(f"client {msg[1]}: {msg[2]}")
            _, w, index, verdict, detail, latency, planning_time, points = msg
            spec = by_index[index]
            if index < 0:  # a flush request: checked like any invalid one, not counted
                flush_pending -= 1
                flush_left[w] -= 1
                busy[w] = flush_left[w] > 0
                if verdict != "ok":
                    res.wrong.append(f"flush #{index} client {w}: {verdict}: {detail}")
                continue
            busy[w] = False
            done += 1
            res.trace.append((index, w, round(time.monotonic() - t_start, 4), latency, verdict))
            tag = f"#{index} client {w} ({'action' if w < n_action else 'service'}, {spec['kind']}, " \
                  f"{spec['planner']}, {spec['object_id']}, {spec['distance']} m)"
            if verdict == "lost":
                res.lost.append(f"{tag}: {detail}")
                continue
            res.answered += 1
            if verdict == "wrong":
                res.wrong.append(f"{tag}: {detail}")
            elif verdict == "fit":
                res.fit_refusals.append(f"{tag}: {detail}")
            elif verdict == "path":
                res.path_refusals.append(f"{tag}: {detail}")
            group = spec["planner"] if spec["valid"] and verdict == "ok" else ("invalid" if not spec["valid"] else "refused")
            res.latencies[group].append(latency)
            res.latencies["service" if w >= n_action else "action"].append(latency)
        res.wall_s = time.monotonic() - t_start
    finally:
        for q in inboxes:
            q.put(None)
        for p in workers:
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
        if node_proc is not None:
            try:
                res.peak_rss_kb = read_status(pid)["VmHWM"]
            except OSError:
                pass
            res.node_alive = node_proc.poll() is None
            if res.node_alive:
                node_proc.send_signal(signal.SIGINT)
                try:
                    node_proc.wait(10)
                except subprocess.TimeoutExpired:
                    node_proc.kill()
                    node_proc.wait()
                    res.failures.append("the node did not exit within 10 s of SIGINT")
            node_log.close()
            text = log_path.read_text(errors="replace")
            res.node_warnings = [ln for ln in text.splitlines() if re.search(r"\b(WARN|ERROR)\b|panicked", ln)]

    evaluate(res, args)
    report(res, args, out)
    return res


def evaluate(res: SoakResult, args) -> None:
    if res.lost:
        res.failures.append(f"{len(res.lost)} requests lost (no answer within the timeout)")
    if res.wrong:
        res.failures.append(f"{len(res.wrong)} wrong replies")
    if res.fit_refusals and not args.allow_fit_refusals:
        res.failures.append(f"{len(res.fit_refusals)} valid requests refused by the joint-limit fit")
    if res.answered + len(res.lost) != res.requests:
        res.failures.append(f"{res.answered + len(res.lost)} of {res.requests} requests accounted for")
    if not res.node_alive:
        res.failures.append("the node died")
    # Growth: the idle RSS moves from sample to sample with the size of the replies and
    # results the node keeps, so one sample is a noisy baseline and a single high sample is
    # not growth. Baseline: the median of the first --rss-window samples from the warm-up
    # on; growth: the highest median of --rss-window consecutive samples after that, over it.
    after = [(n, kb) for n, kb, _, _ in res.rss if n >= args.rss_warmup]
    w = max(1, args.rss_window)
    if len(after) >= w + 1:
        base_kb = statistics.median(kb for _, kb in after[:w])
        res.rss_at_warmup_kb = base_kb
        windows = [statistics.median(kb for _, kb in after[i:i + w]) for i in range(len(after) - w + 1)]
        res.growth = max(windows) / base_kb - 1.0
        res.spike = max(kb for _, kb in after) / base_kb - 1.0
        if res.growth > args.rss_growth:
            res.failures.append(f"RSS grew {res.growth * 100:.1f} % after {after[0][0]} replies "
                                f"(median of {w} samples; bound {args.rss_growth * 100:.0f} %)")
    elif args.rss_warmup < res.requests:
        res.failures.append("no RSS sample at the warm-up point")


def report(res: SoakResult, args, out=print) -> None:
    out(f"\nsoak: {res.answered} of {res.requests} answered in {res.wall_s:.1f} s, {len(res.lost)} lost, "
        f"{len(res.wrong)} wrong, {len(res.fit_refusals)} fit refusals, "
        f"{len(res.path_refusals)} path refusals (unreachable / position limit / singular)"
        + (" (allowed)" if args.allow_fit_refusals and res.fit_refusals else ""))
    out("latency (request sent -> reply checked in the client, ms):")
    out(f"  {'group':10s} {'n':>6s} {'p50':>8s} {'p99':>8s} {'max':>8s}")
    order = ["sampling", "scurve", "dp", "invalid", "refused", "service", "action"]
    for g in order + sorted(set(res.latencies) - set(order)):
        xs = res.latencies.get(g)
        if xs:
            out(f"  {g:10s} {len(xs):6d} {percentile(xs, 50) * 1e3:8.1f} {percentile(xs, 99) * 1e3:8.1f} "
                f"{max(xs) * 1e3:8.1f}")
    out("node RSS between requests (VmRSS, no request in flight):")
    base = res.rss_at_warmup_kb
    top = max((kb for _, kb, _, _ in res.rss), default=1)
    for n, kb, threads, t in res.rss:
        rel = f"{(kb / base - 1) * 100:+6.1f} %" if base else ""
        bar = "#" * max(1, round(40 * kb / top))
        out(f"  {n:6d} replies {t:7.1f} s {kb / 1024:7.1f} MiB {rel:>8s} {threads:3d} threads {bar}")
    if res.peak_rss_kb:
        out(f"  peak (VmHWM) {res.peak_rss_kb / 1024:.1f} MiB")
    if res.growth is not None:
        out(f"  growth after {args.rss_warmup} replies: {res.growth * 100:+.1f} % (medians of {args.rss_window} samples; "
            f"bound {args.rss_growth * 100:.0f} %), highest single sample {res.spike * 100:+.1f} %")
    for title, items in (("lost", res.lost), ("wrong", res.wrong), ("fit refusals", res.fit_refusals),
                         ("path refusals", res.path_refusals)):
        if items:
            out(f"{title} ({len(items)}; first 10):")
            for it in items[:10]:
                out(f"  {it}")
    if res.node_warnings:
        out(f"node log warnings/errors ({len(res.node_warnings)}; first 5):")
        for ln in res.node_warnings[:5]:
            out(f"  {ln}")
    out("PASS" if res.passed else "FAIL: " + "; ".join(res.failures))
    if args.json:
        data = dict(requests=res.requests, answered=res.answered, lost=res.lost, wrong=res.wrong,
                    fit_refusals=res.fit_refusals, path_refusals=res.path_refusals, rss=res.rss, peak_rss_kb=res.peak_rss_kb, growth=res.growth, rss_spike=res.spike,
                    latency_ms={g: dict(n=len(xs), p50=percentile(xs, 50) * 1e3, p99=percentile(xs, 99) * 1e3,
                                        max=max(xs) * 1e3) for g, xs in res.latencies.items() if xs},
                    wall_s=res.wall_s, failures=res.failures, seed=args.seed)
        Path(args.json).write_text(json.dumps(data, indent=1))
    if args.trace:
        with open(args.trace, "w") as f:
            f.write("index,client,t_s,latency_s,verdict\n")
            for row in res.trace:
                f.write(",".join("" if v is None else str(v) for v in row) + "\n")


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--requests", type=int, default=10000)
    ap.add_argument("--clients", type=int, default=3, help="client processes (default 3)")
    ap.add_argument("--action-clients", type=int, default=1, help="of which use the action (default 1)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")),
                    help="ROS domain id of the node and the clients (default $ROS_DOMAIN_ID or 0)")
    ap.add_argument("--node", default=str(REPO / "target" / "release" / "tray_transport_node"))
    ap.add_argument("--config", default=str(REPO / "config" / "tray_transport.yaml"))
    ap.add_argument("--node-env", action="append", default=[], metavar="KEY=VALUE",
                    help="extra environment of the node (experiments, e.g. MALLOC_ARENA_MAX=2)")
    ap.add_argument("--node-log", help="where the node's log goes (default a temp folder)")
    ap.add_argument("--attach-pid", type=int, help="use a running node with this pid instead of starting one")
    ap.add_argument("--timeout", type=float, default=30.0, help="s per sampling/scurve/invalid request (default 30)")
    ap.add_argument("--dp-timeout", type=float, default=120.0, help="s per dp request (default 120)")
    ap.add_argument("--client-depth", type=int, default=10,
                    help="KeepLast depth of the clients' service/action reply readers (default 10, ROS's default "
                         "service QoS; the node sends each reply only to the client that asked, see "
                         "docs/reliability.md)")
    ap.add_argument("--invalid-every", type=int, default=10, help="one request in N is invalid (default 10; 0 none)")
    ap.add_argument("--only-invalid", action="store_true", help="every request invalid (memory experiments)")
    ap.add_argument("--dp-fraction", type=float, default=0.02)
    ap.add_argument("--prime-dp", type=int, default=0,
                    help="start with N extra dp requests (short runs: so the warm-up contains the planning "
                         "threads' memory high-water mark; default 0)")
    ap.add_argument("--planners", default="sampling,scurve", help="planners of the non-dp valid requests")
    ap.add_argument("--sector", type=float, nargs=2, default=list(SECTOR_DEG), metavar=("FROM", "TO"),
                    help="horizontal direction sector, deg from +x towards +y (default -90 80)")
    ap.add_argument("--rss-every", type=int, default=100, help="sample the node's RSS every N replies")
    ap.add_argument("--rss-settle", type=float, default=0.2,
                    help="s to wait after the last reply before reading RSS (default 0.2)")
    ap.add_argument("--rss-warmup", type=int, default=500, help="RSS growth is measured from this reply on")
    ap.add_argument("--rss-growth", type=float, default=0.10, help="largest allowed RSS growth after warm-up")
    ap.add_argument("--rss-window", type=int, default=3,
                    help="RSS growth compares medians of this many consecutive samples (default 3)")
    ap.add_argument("--allow-fit-refusals", action="store_true",
                    help="tolerate valid requests refused by the joint-limit fit (counted, not failed)")
    ap.add_argument("--flush", type=int, default=10,
                    help="before every RSS sample each client sends this many small invalid requests, so the last "
                         "replies before a sample are small ones (default 10; 0 = off)")
    ap.add_argument("--smaps", help="copy the node's /proc/PID/smaps into this folder at every RSS sample "
                    "(which mappings the resident memory is in)")
    ap.add_argument("--json", help="also write the results as JSON to this file")
    ap.add_argument("--trace", help="write one CSV line per request (index, client, time, latency, verdict)")
    return ap


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        res = run_soak(args)
    except RuntimeError as e:
        print(f"soak: FAIL: {e}", file=sys.stderr)
        return 2
    return 0 if res.passed else 1


if __name__ == "__main__":
    sys.exit(main())
