"""Independent forward kinematics of the Franka arms (FR3 / Panda) and the tray mount.

Written from Franka's published modified (Craig) DH table, not from the Rust code, so the
end-to-end tests can check the node's joint trajectories against the tray motion they must
produce. Pure Python + numpy; no ROS.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

# (a_{i-1}, d_i, alpha_{i-1}) per joint, modified DH; the flange adds d = 0.107 with theta = 0.
DH = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
)
FLANGE_D = 0.107

# Joint limits from Franka's control parameters (issue 4): position min/max (rad), velocity
# (rad/s), acceleration (rad/s^2), jerk (rad/s^3).
LIMITS = {
    "fr3": {
        "q_min": [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159],
        "q_max": [2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159],
        "dq_max": [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26],
        "ddq_max": [10.0] * 7,
        "dddq_max": [5000.0] * 7,
    },
    "panda": {
        "q_min": [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
        "q_max": [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
        "dq_max": [2.175] * 4 + [2.61] * 3,
        "ddq_max": [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0],
        "dddq_max": [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0],
    },
}


def _mdh(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    """Craig's modified DH link transform: RotX(alpha) TransX(a) RotZ(theta) TransZ(d)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    ct, st = math.cos(theta), math.sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def flange_pose(q: Sequence[float]) -> np.ndarray:
    """4x4 pose of the flange in the base frame (link0) for the 7 joint positions `q`."""
    if len(q) != 7:
        raise ValueError(f"expected 7 joint positions, got {len(q)}")
    t = np.eye(4)
    for (a, d, alpha), qi in zip(DH, q):
        t = t @ _mdh(a, d, alpha, float(qi))
    return t @ _mdh(0.0, FLANGE_D, 0.0, 0.0)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation for ROS/URDF fixed-axis roll-pitch-yaw: Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def transform(translation: Sequence[float], rpy: Sequence[float]) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rpy_matrix(*rpy)
    t[:3, 3] = np.asarray(translation, dtype=float)
    return t


def tray_pose(q: Sequence[float], mount: np.ndarray) -> np.ndarray:
    """4x4 pose of the tray centre R in the base frame: flange pose times the mount."""
    return flange_pose(q) @ mount


def tilt(pose: np.ndarray) -> float:
    """Angle (rad) between the tray normal (local z) and the vertical."""
    return math.acos(max(-1.0, min(1.0, float(pose[2, 2]))))


def quat_to_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotation_angle(r1: np.ndarray, r2: np.ndarray) -> float:
    """Angle (rad) of the rotation taking r1 to r2."""
    c = (float(np.trace(r1.T @ r2)) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, c)))


def rotvec_matrix(phi) -> np.ndarray:
    """Rodrigues: the rotation matrix of rotation vector phi (3-vector, rad)."""
    phi = np.asarray(phi, dtype=float)
    t = float(np.linalg.norm(phi))
    if t < 1e-300:
        return np.eye(3)
    k = phi / t
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(t) * kx + (1 - math.cos(t)) * kx @ kx
