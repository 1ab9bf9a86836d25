"""Reads config/tray_transport.yaml (a ROS 2 parameters file) the way the tests need it.

Independent of the Rust loader: only the keys the tests check against are read.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import franka_fk

REPO = Path(__file__).resolve().parents[2]
DEFAULT_CONFIG = REPO / "config" / "tray_transport.yaml"
NODE_NAME = "tray_transport_node"

# Keys under which a default start configuration may be given (first that exists wins).
START_KEYS = ("start_joint_positions", "start_configuration", "default_start", "start")


def config_path() -> Path:
    return Path(os.environ.get("TRAY_TRANSPORT_CONFIG", DEFAULT_CONFIG))


def load_params(path: Path | None = None) -> dict[str, Any]:
    doc = yaml.safe_load(Path(path or config_path()).read_text())
    for section in (NODE_NAME, "/" + NODE_NAME, "/**"):
        if isinstance(doc.get(section), dict) and "ros__parameters" in doc[section]:
            return doc[section]["ros__parameters"]
    raise KeyError(f"no {NODE_NAME}: ros__parameters section in {path or config_path()}")


def _vec(value: Any, n: int, what: str) -> list[float]:
    if isinstance(value, dict):
        keys = ("x", "y", "z") if n == 3 and "x" in value else ("roll", "pitch", "yaw")
        value = [value[k] for k in keys]
    vals = [float(v) for v in value]
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{what}: expected {n} finite numbers, got {value!r}")
    return vals


def parse_mount(mount: dict[str, Any]) -> np.ndarray:
    """A `tray_mount` entry -> 4x4 flange->R transform.

    Accepted: {translation: [x, y, z], rotation_rpy: [r, p, y]} (m, rad; URDF fixed-axis
    roll-pitch-yaw), with `rotation` / `rpy` and `xyz` as synonyms, or a
    `quaternion: [x, y, z, w]`.
    """
    if not isinstance(mount, dict):
        raise ValueError(f"tray_mount must be a mapping, got {mount!r}")
    t = _vec(mount.get("translation", mount.get("xyz", [0.0, 0.0, 0.0])), 3, "tray_mount.translation")
    out = np.eye(4)
    out[:3, 3] = t
    if "quaternion" in mount:
        out[:3, :3] = franka_fk.quat_to_matrix(*_vec(mount["quaternion"], 4, "tray_mount.quaternion"))
    else:
        key = next((k for k in ("rotation_rpy", "rotation", "rpy") if k in mount), None)
        rpy = _vec(mount[key], 3, f"tray_mount.{key}") if key else [0.0, 0.0, 0.0]
        out[:3, :3] = franka_fk.rpy_matrix(*rpy)
    return out


class TrayConfig:
    def __init__(self, path: Path | None = None):
        self.path = Path(path or config_path())
        p = load_params(self.path)
        self.params = p
        self.robot_model: str = p["robot_model"]
        robot = (p.get("robots") or {}).get(self.robot_model) or {}
        prefix = p.get("joint_prefix") or robot.get("joint_prefix") or f"{self.robot_model}_"
        self.joint_names = [f"{prefix}joint{i}" for i in range(1, 8)]
        self.objects: dict[str, dict[str, float]] = p["objects"]
        self.default_object: str = p["default_object"]
        self.limits: dict[str, float] = p["limits"]
        self.sample_time: float = float(p["sample_time"])
        rate_key = next((k for k in ("state_rate", "state_rate_hz", "state_publish_rate", "preview_rate") if k in p), None)
        self.state_rate: float | None = float(p[rate_key]) if rate_key else None
        self._mount = p.get("tray_mount", robot.get("tray_mount"))
        start = None
        for src in (p, robot):
            for k in START_KEYS:
                if k in src:
                    start = _vec(src[k], 7, k)
                    break
            if start is not None:
                break
        self.start: list[float] | None = start
        # Joint limits: the configured ones (what the node enforces) when the config has them,
        # else Franka's published values.
        self.published_joint_limits = franka_fk.LIMITS[self.robot_model]
        lim = dict(self.published_joint_limits)
        cl = robot.get("limits") or {}
        for ours, theirs in (("q_min", "position_min"), ("q_max", "position_max"), ("dq_max", "velocity"),
                             ("ddq_max", "acceleration"), ("dddq_max", "jerk")):
            if theirs in cl:
                lim[ours] = _vec(cl[theirs], 7, f"robots.{self.robot_model}.limits.{theirs}")
        self.joint_limits = lim
        kin = p.get("kinematics") or {}
        self.level_tolerance = float(kin.get("level_tolerance", 0.01))

    @property
    def mount(self) -> np.ndarray:
        if self._mount is None:
            raise KeyError(
                f"{self.path}: no tray_mount (flange -> tray centre R) in the config; the tests "
                "need it to check the tray motion"
            )
        return parse_mount(self._mount)

    def tray_pose(self, q) -> np.ndarray:
        return franka_fk.tray_pose(q, self.mount)
