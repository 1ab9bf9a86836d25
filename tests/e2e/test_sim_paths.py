"""A simulated FR3 carries the object along path plans (issue #15): the node's joint trajectory
for a path through blended corners, replayed in MuJoCo (position interface, the arm following
it exactly), with the object standing on the tray under MuJoCo's contact. The object stays
on, upright and in place, and the 2-D centre of pressure from MuJoCo's contact forces follows
an independent Newton-Euler balance of the object on the planned tray motion (rotation
matrices from the tilt vector, angular rates by differences; not the library's model), and
stays inside r0.

The paths are not the ones of test_paths.py or the Rust tests: an S with a rise, and a loop
that ends beside its start. With the configured limits (the plan a user gets, fitted to the
FR3) the object must stand; under slow limits, where MuJoCo's soft contact (2 ms time
constant) must agree with the balance (docs/simulation.md, "Validation"), the centre of
pressure must follow it.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import Point

import franka_fk
import sim_support
from tools.fr3_sim.config import GRAVITY
from tools.fr3_sim.sim import CONTROL_PERIOD, Sim

# Slow limits, where MuJoCo's soft contact must follow the balance: test_sim_contact.py's for
# lines, but with 3x its translational jerk and 4x its rotational jerk and 1.5x the tilt
# acceleration: with its own (10 rad/s^3) every path here stops at its corners, the lean across
# the path needing more.
SLOW_LIMITS = dict(jerk_max=60.0, acceleration_max=1.0, velocity_max=0.15, rotation_jerk_max=40.0,
                   rotation_acceleration_max=1.5, rotation_velocity_max=0.3, tilt_max=0.1)
# Offsets of the waypoints from R at the start, m, and blend radii, m.
PATHS = {
    "S with a rise": ([(0.12, 0.06, 0.02), (0.22, -0.04, 0.04), (0.3, 0.04, 0.04)], 0.06),
    "loop": ([(0.15, 0.0, 0.0), (0.15, 0.12, 0.0), (0.02, 0.1, 0.0)], 0.05),
}


@pytest.fixture(scope="module")
def scfg():
    return sim_support.load_config()


def balance_cop(samples, obj) -> tuple[np.ndarray, np.ndarray]:
    """The centre of pressure (world vector from R, m) and the normal force per unit mass at
    every tray sample, from Newton-Euler on the object. The tray's rotation is exp([phi]x); its
    angular velocity and acceleration come from the rotation matrices alone, differentiated
    along the planned tilt-vector rates (omega^ = R' R^T, alpha^ = R'' R^T + R' R'^T with
    R' = D R[dphi], R'' = D^2 R[dphi, dphi] + D R[d2phi] by central differences in phi), not
    from the library's closed-form Jacobian."""
    h_phi = 1e-5
    h, r = obj.height, obj.radius
    i_perp, i_axial = r * r / 4 + h * h / 12, r * r / 2
    n = len(samples)
    cop = np.zeros((n, 3))
    fn = np.zeros(n)
    for k, s in enumerate(samples):
        phi = np.array([s.tilt_vector.x, s.tilt_vector.y, 0.0])
        dphi = np.array([s.tilt_vector_rate.x, s.tilt_vector_rate.y, 0.0])
        ddphi = np.array([s.tilt_vector_acceleration.x, s.tilt_vector_acceleration.y, 0.0])
        rot = franka_fk.rotvec_matrix(phi)
        rp, rm = franka_fk.rotvec_matrix(phi + h_phi * dphi), franka_fk.rotvec_matrix(phi - h_phi * dphi)
        d1 = (rp - rm) / (2 * h_phi)
        d2 = (rp - 2 * rot + rm) / h_phi**2 + (franka_fk.rotvec_matrix(phi + h_phi * ddphi) - franka_fk.rotvec_matrix(phi - h_phi * ddphi)) / (2 * h_phi)
        w = d1 @ rot.T
        wd = d2 @ rot.T + d1 @ d1.T
        omega = np.array([w[2, 1], w[0, 2], w[1, 0]])
        alpha = np.array([wd[2, 1], wd[0, 2], wd[1, 0]])
        nrm = rot[:, 2]
        lever = nrm * (h / 2)
        acc = np.array([s.center_acceleration.x, s.center_acceleration.y, s.center_acceleration.z])
        a_c = acc + np.cross(alpha, lever) + np.cross(omega, np.cross(omega, lever))
        f = a_c + np.array([0.0, 0.0, GRAVITY])
        inertia = lambda v: i_perp * v + (i_axial - i_perp) * float(nrm @ v) * nrm  # noqa: E731
        m = inertia(alpha) + np.cross(omega, inertia(omega)) + np.cross(lever, f)
        fn[k] = float(f @ nrm)
        cop[k] = np.cross(nrm, m) / fn[k]
    return cop, fn


def carry(planner, cfg, start_q, scfg, name, object_id, limits=None):
    """Plans path `name` from the start for `object_id`, replays it in MuJoCo and returns the
    plan and what the simulation measured against the balance on the plan."""
    offsets, blend = PATHS[name]
    start_r = cfg.tray_pose(start_q)[:3, 3]
    waypoints = [Point(x=float(start_r[0] + o[0]), y=float(start_r[1] + o[1]), z=float(start_r[2] + o[2])) for o in offsets]
    extra = dict(use_limits=True, limits=limits) if limits else {}
    resp = planner.call(timeout=60.0, object_id=object_id, waypoints=waypoints, blend_radius=blend,
                        start_joint_positions=start_q, include_tray_samples=True, **extra)
    assert resp.success, resp.message
    assert "through corners" in resp.message, resp.message
    traj = sim_support.JointTrajectory.from_msg(resp.trajectory)
    samples = list(resp.tray_samples)
    assert len(samples) == len(traj.t)
    obj = scfg.object(object_id)
    model, model_fn = balance_cop(samples, obj)
    assert np.all(model_fn > 0)
    # The balance on the plan keeps the centre of pressure in the disc (the verifier's verdict,
    # recomputed independently; differences of 1 ms samples cost about 1e-7 m).
    assert np.max(np.linalg.norm(model, axis=1)) <= obj.r0 + 1e-6
    # The plan leans on both axes: the centre of pressure moves across the first direction of
    # travel too (else this would test a line).
    first = np.asarray(offsets[0], dtype=float)
    across = np.cross([0.0, 0.0, 1.0], first / np.linalg.norm(first))
    assert np.max(np.abs(model @ across)) > 0.2 * obj.r0
    sim = Sim(scfg, object_id, "position")
    t_traj = traj.reordered(scfg.joint_names) if traj.joint_names != scfg.joint_names else traj
    sim.reset(t_traj.q[0])
    sim.follow(t_traj)
    steps = int(round((t_traj.duration + 0.3) / CONTROL_PERIOD))
    cop, expected, tilt, slip, fn = [], [], [], [], []
    ts = samples[1].time_from_start - samples[0].time_from_start
    for _ in range(steps):
        sim.step()
        tr = sim.truth()
        tilt.append(tr.tilt)
        slip.append(float(np.linalg.norm(tr.slip)))
        fn.append(tr.normal_force)
        cop.append(tr.tray_rot[:, :2] @ tr.cop if tr.normal_force > 0 else np.full(3, math.nan))
        k = int(round((sim.t - sim.trajectory_start) / ts))
        expected.append(model[min(max(k, 0), len(model) - 1)])
    cop, expected, fn = np.array(cop), np.array(expected), np.array(fn)
    d = np.linalg.norm(cop - expected, axis=1)
    r = np.linalg.norm(cop, axis=1)
    # Steps at which MuJoCo reports no contact force at all.
    dropouts = np.flatnonzero(fn <= 0)
    out = dict(duration=traj.duration, fn_min=float(fn.min()), dropouts=dropouts, fn_min_contact=float(fn[fn > 0].min()),
               cop_max=float(np.nanmax(r)), d=d, tilt_max=max(tilt), slip_max=max(slip), r0=obj.r0,
               balance_max=float(np.max(np.linalg.norm(model, axis=1))))
    print(f"\n[sim paths] {name}, {object_id}, {'slow limits' if limits else 'configured limits'}: {traj.duration:.3f} s "
          f"({resp.message.split(';')[0]}); |p| max {out['cop_max'] * 1e3:.3f} mm of r0 {obj.r0 * 1e3:.1f} mm (balance on "
          f"the plan {out['balance_max'] * 1e3:.3f}); |p_mujoco - p_balance| median {np.nanmedian(d) * 1e3:.4f}, "
          f"p99 {np.nanpercentile(d, 99) * 1e3:.3f}, max {np.nanmax(d) * 1e3:.3f} mm; object tilt max "
          f"{math.degrees(out['tilt_max']):.4f} deg, slip max {out['slip_max'] * 1e3:.4f} mm; steps without contact "
          f"force {len(dropouts)} of {len(fn)}, else at least {out['fn_min_contact']:.3f} N")
    return out


@pytest.mark.parametrize("object_id", ["obj2", "obj3"])
@pytest.mark.parametrize("name", list(PATHS))
def test_a_simulated_fr3_carries_the_object_along_a_path(planner, cfg, start_q, scfg, name, object_id):
    """The node's plan as a user gets it (configured limits, fitted to the FR3): the object stays
    on the tray, upright and in place (the project's bounds for full-speed plans are 1 deg and
    1 mm, test_sim_execute.py; measured here 0.0006-0.0012 deg and 0.07-0.10 mm). MuJoCo reports
    no contact force at isolated single steps on the loop with obj2 (4 of 1,976, at least 1.45 N
    either side of each, the object not moving): a read-out gap, not a lift-off, which would
    last longer than a step and tilt or move the object; so no two steps in a row."""
    m = carry(planner, cfg, start_q, scfg, name, object_id)
    gaps = m["dropouts"]
    assert not np.any(np.diff(gaps) == 1), f"no contact force at consecutive steps {gaps}"
    assert len(gaps) <= 10 and m["fn_min_contact"] > 0.5 * scfg.object(object_id).mass * GRAVITY, (gaps, m["fn_min_contact"])
    assert m["tilt_max"] < math.radians(0.05)
    assert m["slip_max"] < 1e-3


@pytest.mark.parametrize("object_id", ["obj2", "obj3"])
@pytest.mark.parametrize("name", list(PATHS))
def test_on_slow_paths_the_centre_of_pressure_follows_the_balance(planner, cfg, start_q, scfg, name, object_id):
    """Under slow limits the 2-D centre of pressure from MuJoCo's contact forces follows the
    independent balance on the plan. Bounds from the measurement (2026-12-15, 4 cases): median
    0.047-0.048 mm, p99 0.82-1.13 mm; MuJoCo lags the plan's fast changes of the centre of
    pressure by its contact's time constant (single samples at the starts differ by up to
    7.5 mm, so the maximum is not bounded, as in test_sim_contact.py's plan comparison). With
    the balance's centre of pressure mirrored in base y (tried once) all four cases fail: p99
    3.4-7.4 mm, median 0.07-0.61 mm."""
    m = carry(planner, cfg, start_q, scfg, name, object_id, limits=SLOW_LIMITS)
    d = m["d"]
    assert m["fn_min"] > 0, "the object lost contact"
    assert np.median(d) < 0.06e-3
    assert np.percentile(d, 99) < 1.5e-3
    assert m["tilt_max"] < math.radians(0.01) and m["slip_max"] < 0.1e-3
