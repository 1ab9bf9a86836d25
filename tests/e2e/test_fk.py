"""Pure-Python checks of the tests' own FK and config reader (no node, no DDS)."""
import math

import numpy as np
import pytest

import franka_fk
import tray_config

Q_TEST = [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4]


def test_flange_test_vector():
    t = franka_fk.flange_pose(Q_TEST)
    np.testing.assert_allclose(t[:3, 3], [0.30689, 0.0, 0.59028], atol=5e-6)
    r = np.array([[0.7071, -0.7071, 0.0], [-0.7071, -0.7071, 0.0], [0.0, 0.0, -1.0]])
    np.testing.assert_allclose(t[:3, :3], r, atol=1e-4)


def test_zero_configuration_is_straight_up():
    # All DH offsets at q = 0: x = a4 + a5 + a7 = 0.088, z = 0.333 + 0.316 + 0.384 - 0.107.
    t = franka_fk.flange_pose([0.0] * 7)
    np.testing.assert_allclose(t[:3, 3], [0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107], atol=1e-12)


def test_joint1_rotates_about_vertical():
    a = franka_fk.flange_pose(Q_TEST)
    b = franka_fk.flange_pose([0.5] + Q_TEST[1:])
    c, s = math.cos(0.5), math.sin(0.5)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    np.testing.assert_allclose(b[:3, 3], rz @ a[:3, 3], atol=1e-12)
    np.testing.assert_allclose(b[:3, :3], rz @ a[:3, :3], atol=1e-12)


def test_rpy_convention():
    # Fixed-axis roll-pitch-yaw, R = Rz(y) Ry(p) Rx(r): yaw pi/2 maps x -> y.
    np.testing.assert_allclose(franka_fk.rpy_matrix(0, 0, math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(franka_fk.rpy_matrix(0, math.pi / 2, 0) @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    r = franka_fk.rpy_matrix(0.1, 0.2, 0.3)
    expected = franka_fk.rpy_matrix(0, 0, 0.3) @ franka_fk.rpy_matrix(0, 0.2, 0) @ franka_fk.rpy_matrix(0.1, 0, 0)
    np.testing.assert_allclose(r, expected, atol=1e-12)


def test_mount_parsing_formats():
    m = tray_config.parse_mount({"translation": [0.1, 0.0, 0.05], "rotation": [0.0, math.pi / 2, 0.0]})
    np.testing.assert_allclose(m[:3, 3], [0.1, 0.0, 0.05])
    np.testing.assert_allclose(m[:3, :3] @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    m2 = tray_config.parse_mount({"xyz": [0.1, 0.0, 0.05], "rpy": [0.0, math.pi / 2, 0.0]})
    np.testing.assert_allclose(m, m2)
    m4 = tray_config.parse_mount({"translation": [0.1, 0.0, 0.05], "rotation_rpy": [0.0, math.pi / 2, 0.0]})
    np.testing.assert_allclose(m, m4)
    s = math.sqrt(0.5)
    m3 = tray_config.parse_mount({"translation": [0.1, 0.0, 0.05], "quaternion": [0.0, s, 0.0, s]})
    np.testing.assert_allclose(m, m3, atol=1e-12)
    with pytest.raises(ValueError):
        tray_config.parse_mount({"translation": [0.1, 0.0], "rotation": [0, 0, 0]})


def test_tray_pose_composes_mount():
    mount = tray_config.parse_mount({"translation": [0.0, 0.0, 0.1], "rotation": [0.0, 0.0, 0.0]})
    t = franka_fk.tray_pose(Q_TEST, mount)
    f = franka_fk.flange_pose(Q_TEST)
    # 0.1 m along the flange z axis, which points straight down at the test vector.
    np.testing.assert_allclose(t[:3, 3], f[:3, 3] + 0.1 * f[:3, 2], atol=1e-12)
    np.testing.assert_allclose(t[:3, 3], [0.30689, 0.0, 0.49028], atol=5e-6)


def test_shipped_config_is_readable():
    cfg = tray_config.TrayConfig()
    assert cfg.robot_model in franka_fk.LIMITS
    prefix = cfg.params.get("joint_prefix") or f"{cfg.robot_model}_"  # fr3_ / panda_
    assert cfg.joint_names == [f"{prefix}joint{i}" for i in range(1, 8)]
    if cfg.robot_model == "fr3" and not cfg.params.get("joint_prefix"):
        assert cfg.joint_names[0] == "fr3_joint1" and cfg.joint_names[6] == "fr3_joint7"
    assert {"obj1", "obj2", "obj3"} <= set(cfg.objects)
    assert cfg.sample_time > 0


def test_shipped_config_has_a_tray_mount():
    cfg = tray_config.TrayConfig()
    m = cfg.mount  # KeyError with a clear message when the config lacks it
    assert np.allclose(m[:3, :3].T @ m[:3, :3], np.eye(3), atol=1e-12)
    if cfg.start is not None:
        # The default start must hold the tray level (issue 4: else the node rejects it).
        assert franka_fk.tilt(cfg.tray_pose(cfg.start)) < 1e-3
        lim = cfg.joint_limits
        assert all(lo < q < hi for lo, q, hi in zip(lim["q_min"], cfg.start, lim["q_max"]))


def test_configured_joint_limits_are_frankas():
    """The config's robot limits are Franka's published control parameters (issue 4)."""
    cfg = tray_config.TrayConfig()
    for key, want in cfg.published_joint_limits.items():
        np.testing.assert_allclose(cfg.joint_limits[key], want, rtol=0, atol=1e-12, err_msg=key)
