//! The object on a tray that moves in 3-D and tilts about any horizontal axis: the vector
//! model of [`super::contact_state`] without the transport plane.
//!
//! ## The tilt vector
//! The tray's orientation relative to level is the rotation `Q = exp([phi]x)` by the **tilt
//! vector** `phi = (phi_x, phi_y, 0)`: a rotation about the horizontal axis `phi / |phi|` by
//! `|phi|`. It is the smallest rotation that turns the vertical into the tray normal
//! `n = Q e_z` (the *swing* of a swing-twist decomposition, with no twist about the vertical),
//! so `|phi|` is the angle between the tray normal and the vertical, and the tray never turns
//! about the vertical. Why a tilt vector and not two Euler angles: it has no order to choose
//! (roll-then-pitch and pitch-then-roll differ), both components play the same role whatever
//! the direction of travel, `|phi| <= theta_max` is the physical tilt cone, and on a straight
//! line it is exactly today's lean angle on today's axis: `phi = theta (e_z x d_h)`.
//!
//! The tray's angular velocity is *not* `dphi/dt` when the axis turns: with the left Jacobian
//! of SO(3), `omega = J_l(phi) dphi/dt`, and `alpha = J_l(phi) d2phi/dt2 + (dJ_l/dt) dphi/dt`
//! ([`angular_motion`]). Both are exact; `omega` has a small vertical part when the tilt axis
//! turns (`|omega| <= |dphi/dt|` always).
//!
//! ## The contact wrench
//! The object (mass m, height h, radius r) stands at R, its axis along `n`, and moves with the
//! tray. Per unit mass, with `c = R + (h/2) n` its centre of mass:
//!
//! - Newton: `f = a_c + g e_z`, `a_c = a_R + alpha x (h/2) n + omega x (omega x (h/2) n)`
//!   (`f` = contact force of the tray on the object);
//! - Euler about c, moved to R: `M_R = I_c alpha + omega x (I_c omega) + (h/2) n x f`, with the
//!   inertia of the cylinder about its centre `I_c = I_perp (1 - n n^T) + I_axial n n^T`
//!   (`I_perp = r^2/4 + h^2/12`, `I_axial = r^2/2`). The gyroscopic term `omega x I_c omega` is
//!   `(I_axial - I_perp) (omega.n) (omega x n)`: it vanishes on straight lines (omega
//!   perpendicular to n) and not when the tilt axis turns.
//!
//! The centre of pressure is the point `R + p` of the tray plane about which the contact
//! moment has no tangential part: `p = n x M_R / F_n`, `F_n = f.n`. It is a 2-D point of the
//! tray, given in the tray's own axes `Q e_x`, `Q e_y` (base x and y when level). What is left
//! of `M_R` is the torsion `tau = M_R.n` about the normal, which friction must supply too.
//!
//! ## Stability
//! `F_n > 0` (no lift-off), `|p| <= r0` (no tipping), and no sliding:
//! `|F_t| / (mu F_n) + |tau| / (mu F_n rho) <= 1`. The second term is the torsion: it takes the
//! pressure as spread over the largest disc about the centre of pressure inside the base
//! (radius `r - |p|`), whose torsional friction about its centre is `mu F_n rho` with
//! `rho = (2/3)(r - |p|)`; combining the two linearly is conservative (the friction limit
//! surface is convex). On straight lines `tau = 0` and this is today's friction use. The
//! torsion is tiny in practice (a few 1e-5 of the friction capacity on the report's paths).

use nalgebra::{Matrix3, UnitQuaternion, Vector2, Vector3};

use super::{ContactState, ObjectModel, GRAVITY};

/// Torsion below this (m^2/s^2, N m per kg) is rounding and does not count.
const TORSION_ROUNDING: f64 = 1e-12;

/// The tilt vector as a 3-D rotation vector `(phi_x, phi_y, 0)`.
pub fn tilt3(phi: &Vector2<f64>) -> Vector3<f64> {
    Vector3::new(phi.x, phi.y, 0.0)
}

/// The tray's rotation relative to level for tilt vector `phi` (rad): `exp([phi]x)`.
pub fn tilt_rotation(phi: &Vector2<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(tilt3(phi))
}

/// The tray normal for tilt vector `phi`: `Q(phi) e_z`.
pub fn tilt_normal(phi: &Vector2<f64>) -> Vector3<f64> {
    let t = phi.norm();
    if t < 1e-300 {
        return Vector3::z();
    }
    // exp([phi]) e_z = cos t e_z + sin t (u x e_z) (u = phi / t horizontal, u . e_z = 0).
    let u = tilt3(phi) / t;
    Vector3::z() * t.cos() + u.cross(&Vector3::z()) * t.sin()
}

/// The tilt vector whose normal is `n` (the swing from the vertical to `n`), rad.
pub fn tilt_of_normal(n: &Vector3<f64>) -> Vector2<f64> {
    let n = n.normalize();
    let axis = Vector3::z().cross(&n); // horizontal, |axis| = sin t
    let s = axis.norm();
    let t = s.atan2(n.z);
    if s < 1e-300 {
        return Vector2::zeros();
    }
    Vector2::new(axis.x, axis.y) * (t / s)
}

/// `A(t) = (1 - cos t) / t^2`, `B(t) = (t - sin t) / t^3` and `A'(t) / t`, `B'(t) / t`
/// (series below 0.2 rad, where the closed forms cancel).
fn jacobian_coefficients(t: f64) -> (f64, f64, f64, f64) {
    if t < 0.2 {
        let t2 = t * t;
        let a = 1.0 / 2.0 - t2 / 24.0 + t2 * t2 / 720.0 - t2 * t2 * t2 / 40320.0 + t2 * t2 * t2 * t2 / 3_628_800.0;
        let b = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2 * t2 * t2 / 362_880.0 + t2 * t2 * t2 * t2 / 39_916_800.0;
        let da = -2.0 / 24.0 + 4.0 * t2 / 720.0 - 6.0 * t2 * t2 / 40320.0 + 8.0 * t2 * t2 * t2 / 3_628_800.0
            - 10.0 * t2 * t2 * t2 * t2 / 479_001_600.0;
        let db = -2.0 / 120.0 + 4.0 * t2 / 5040.0 - 6.0 * t2 * t2 / 362_880.0 + 8.0 * t2 * t2 * t2 / 39_916_800.0
            - 10.0 * t2 * t2 * t2 * t2 / 6_227_020_800.0;
        (a, b, da, db)
    } else {
        let (s, c) = t.sin_cos();
        let a = (1.0 - c) / (t * t);
        let b = (t - s) / (t * t * t);
        let da = s / (t * t * t) - 2.0 * (1.0 - c) / (t * t * t * t);
        let db = (1.0 - c) / (t * t * t * t) - 3.0 * (t - s) / (t * t * t * t * t);
        (a, b, da, db)
    }
}

/// The angular velocity and acceleration (base frame, rad/s, rad/s^2) of the tray whose tilt
/// vector moves as `phi`, `dphi`, `ddphi`: `omega = J_l(phi) dphi`,
/// `alpha = J_l(phi) ddphi + (dJ_l/dt) dphi`. The same with derivatives along a path
/// parameter instead of time gives the path's angular velocity and acceleration per unit
/// parameter rate.
pub fn angular_motion(phi: &Vector2<f64>, dphi: &Vector2<f64>, ddphi: &Vector2<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let p = tilt3(phi);
    let dp = tilt3(dphi);
    let ddp = tilt3(ddphi);
    let t = p.norm();
    let (a, b, da, db) = jacobian_coefficients(t);
    // J_l v = v + A p x v + B p x (p x v)
    let jl = |v: &Vector3<f64>| v + p.cross(v) * a + p.cross(&p.cross(v)) * b;
    let omega = jl(&dp);
    // d/dt J_l: A' t' [p] + A [dp] + B' t' [p]^2 + B ([dp][p] + [p][dp]), with t' = p.dp / t.
    let pdp = p.dot(&dp); // = t t'
    let djl_dp = p.cross(&dp) * (da * pdp) + dp.cross(&dp) * a + p.cross(&p.cross(&dp)) * (db * pdp)
        + (dp.cross(&p.cross(&dp)) + p.cross(&dp.cross(&dp))) * b;
    let alpha = jl(&ddp) + djl_dp;
    (omega, alpha)
}

/// The tray's 3-D motion at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpatialMotion {
    /// Acceleration of R (the tray's top-surface centre), base frame, m/s^2.
    pub acceleration: Vector3<f64>,
    /// Tilt vector phi (horizontal rotation vector, base x and y), rad.
    pub tilt: Vector2<f64>,
    /// d phi / dt, rad/s.
    pub tilt_rate: Vector2<f64>,
    /// d2 phi / dt2, rad/s^2.
    pub tilt_acceleration: Vector2<f64>,
}

/// What the tray does to the object in 3-D, per unit object mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialContact {
    /// Contact force on the object, base frame, m/s^2.
    pub force: Vector3<f64>,
    /// Its component along the tray normal, m/s^2. Must be positive (no lift-off).
    pub normal_force: f64,
    /// Its tangential part in the tray's axes (`Q e_x`, `Q e_y`), m/s^2.
    pub tangential_force: Vector2<f64>,
    /// Centre of pressure relative to R in the tray's axes, m (`NaN` if F_n = 0).
    pub pressure_center: Vector2<f64>,
    /// Torsion about the tray normal the contact must supply, m^2/s^2 (N m per kg).
    pub torsion: f64,
}

impl SpatialContact {
    /// Distance of the centre of pressure from R, m.
    pub fn pressure_center_distance(&self) -> f64 {
        self.pressure_center.norm()
    }

    /// Tipping margin `r0 - |p|`, m.
    pub fn tipping_margin(&self, object: &ObjectModel) -> f64 {
        object.pressure_center_offset - self.pressure_center_distance()
    }

    /// Friction use `|F_t| / (mu F_n) + |tau| / (mu F_n (2/3)(r - |p|))` (see the module
    /// docs): below 1 the object neither slides nor spins. Infinite once `|p| >= r`.
    pub fn friction_use(&self, object: &ObjectModel) -> f64 {
        let capacity = object.friction * self.normal_force;
        let sliding = self.tangential_force.norm() / capacity;
        // Torsion at rounding level (straight lines: exactly 0 in exact arithmetic) adds nothing.
        if self.torsion.abs() <= TORSION_ROUNDING {
            return sliding;
        }
        let rho = 2.0 / 3.0 * (object.radius - self.pressure_center_distance());
        if !(rho > 0.0) {
            return f64::INFINITY;
        }
        sliding + self.torsion.abs() / (capacity * rho)
    }

    /// The stability margin `min((r0 - |p|) / r0, 1 - friction use)`, -1 on lift-off: as
    /// [`ContactState::margin`].
    pub fn margin(&self, object: &ObjectModel) -> f64 {
        #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must count as lift-off
        if !(self.normal_force > 0.0) {
            return -1.0;
        }
        (self.tipping_margin(object) / object.pressure_center_offset).min(1.0 - self.friction_use(object))
    }

    /// `F_n > 0`, `|p| <= r0 + tol`, friction use `<= 1 + tol`.
    pub fn is_stable(&self, object: &ObjectModel, tolerance: f64) -> bool {
        self.normal_force > 0.0 && self.tipping_margin(object) >= -tolerance && self.friction_use(object) <= 1.0 + tolerance
    }

    /// The same contact seen in the vertical plane through the horizontal direction `d`
    /// (a straight line's transport plane): offset and tangential force along the tray
    /// tangent `Q d`.
    pub fn along(&self, d: &Vector2<f64>) -> ContactState {
        let d = d.normalize();
        ContactState {
            tangential_force: self.tangential_force.dot(&d),
            normal_force: self.normal_force,
            pressure_center_offset: self.pressure_center.dot(&d),
        }
    }
}

/// The wrench the tray exerts on the object at R (per unit mass): contact force `f` (m/s^2)
/// and moment about R `M_R` (m^2/s^2), for tray normal `n`, acceleration of R `a`, angular
/// velocity `omega` and angular acceleration `alpha` (base frame).
pub fn contact_wrench(
    object: &ObjectModel,
    n: &Vector3<f64>,
    a: &Vector3<f64>,
    omega: &Vector3<f64>,
    alpha: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let half_h = object.half_height();
    let r2 = object.radius * object.radius;
    let i_perp = r2 / 4.0 + object.height * object.height / 12.0;
    let i_axial = r2 / 2.0;
    let inertia = |v: &Vector3<f64>| v * i_perp + n * ((i_axial - i_perp) * n.dot(v));
    let lever = n * half_h;
    let a_com = a + alpha.cross(&lever) + omega.cross(&omega.cross(&lever));
    let f = a_com + Vector3::z() * GRAVITY;
    let m = inertia(alpha) + omega.cross(&inertia(omega)) + lever.cross(&f);
    (f, m)
}

/// The contact for a wrench `(f, M_R)` on a tray with normal `n`, the centre of pressure in
/// the tray's axes (the swing of the vertical to `n` applied to base x and y).
pub fn contact_of_wrench(n: &Vector3<f64>, f: &Vector3<f64>, m: &Vector3<f64>) -> SpatialContact {
    let q = tilt_rotation(&tilt_of_normal(n));
    contact_in_axes(&(q * Vector3::x()), &(q * Vector3::y()), n, f, m)
}

/// The tray's axes `Q e_x`, `Q e_y` and normal `Q e_z` for tilt vector `phi`
/// (Rodrigues' formula with one sine and cosine).
pub fn tilt_axes(phi: &Vector2<f64>) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let t = phi.norm();
    if t < 1e-300 {
        return (Vector3::x(), Vector3::y(), Vector3::z());
    }
    let u = tilt3(phi) / t;
    let (s, c) = t.sin_cos();
    // Q v = c v + s (u x v) + (1 - c) (u . v) u, for v = e_x, e_y, e_z (u . e_z = 0).
    let ex = Vector3::new(c, 0.0, 0.0) + Vector3::new(0.0, u.z, -u.y) * s + u * ((1.0 - c) * u.x);
    let ey = Vector3::new(0.0, c, 0.0) + Vector3::new(-u.z, 0.0, u.x) * s + u * ((1.0 - c) * u.y);
    let n = Vector3::new(u.y * s, -u.x * s, c);
    (ex, ey, n)
}

/// The contact for the wrench `(f, M_R)` on a tray with axes `ex`, `ey` and normal `n`.
fn contact_in_axes(ex: &Vector3<f64>, ey: &Vector3<f64>, n: &Vector3<f64>, f: &Vector3<f64>, m: &Vector3<f64>) -> SpatialContact {
    let normal_force = f.dot(n);
    let p = n.cross(m) / normal_force;
    SpatialContact {
        force: *f,
        normal_force,
        tangential_force: Vector2::new(f.dot(ex), f.dot(ey)),
        pressure_center: if normal_force != 0.0 { Vector2::new(p.dot(ex), p.dot(ey)) } else { Vector2::repeat(f64::NAN) },
        torsion: m.dot(n),
    }
}

/// Contact force, centre of pressure and torsion for the object on a tray with normal `n`
/// whose centre R accelerates by `a` while the tray turns with `omega`, `alpha` (base frame).
/// What the live monitor uses with measured motion.
pub fn contact_state_3d(
    object: &ObjectModel,
    n: &Vector3<f64>,
    a: &Vector3<f64>,
    omega: &Vector3<f64>,
    alpha: &Vector3<f64>,
) -> SpatialContact {
    let n = n.normalize();
    let (f, m) = contact_wrench(object, &n, a, omega, alpha);
    contact_of_wrench(&n, &f, &m)
}

/// Contact state for a tray moving as `motion` (tilt vector and its derivatives).
pub fn spatial_contact_state(object: &ObjectModel, motion: &SpatialMotion) -> SpatialContact {
    let (ex, ey, n) = tilt_axes(&motion.tilt);
    let (omega, alpha) = angular_motion(&motion.tilt, &motion.tilt_rate, &motion.tilt_acceleration);
    let (f, m) = contact_wrench(object, &n, &motion.acceleration, &omega, &alpha);
    contact_in_axes(&ex, &ey, &n, &f, &m)
}

/// The 3x3 rotation matrix of a tilt vector (for tests and plots).
pub fn tilt_matrix(phi: &Vector2<f64>) -> Matrix3<f64> {
    tilt_rotation(phi).to_rotation_matrix().into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::{contact_state, TrayMotion};

    fn obj2() -> ObjectModel {
        ObjectModel { height: 0.18, radius: 0.01, mass: 0.1527, friction: 0.5, pressure_center_offset: 0.006 }
    }

    #[test]
    fn the_tilt_axes_are_the_rotations_columns() {
        for phi in [Vector2::new(0.0, 0.0), Vector2::new(0.1, -0.05), Vector2::new(-0.3, 0.7), Vector2::new(1e-9, 0.0), Vector2::new(0.0, -0.9)] {
            let q = tilt_matrix(&phi);
            let (ex, ey, n) = tilt_axes(&phi);
            for (v, k) in [(ex, 0), (ey, 1), (n, 2)] {
                assert!((v - q.column(k)).norm() < 1e-15, "{phi:?} column {k}: {v:?}");
            }
            assert!((n - tilt_normal(&phi)).norm() < 1e-15);
        }
    }

    #[test]
    fn normal_and_rotation_agree_and_invert() {
        for phi in [Vector2::new(0.0, 0.0), Vector2::new(0.1, -0.05), Vector2::new(-0.3, 0.7), Vector2::new(1e-9, 0.0)] {
            let n = tilt_normal(&phi);
            assert!((n - tilt_rotation(&phi) * Vector3::z()).norm() < 1e-15);
            assert!((tilt_of_normal(&n) - phi).norm() < 1e-14, "{phi:?}");
            assert!((n.z.acos() - phi.norm()).abs() < 1e-7);
        }
        // A positive tilt about +y leans the normal towards +x (leading edge down for +x travel).
        assert!(tilt_normal(&Vector2::new(0.0, 0.1)).x > 0.0);
    }

    #[test]
    fn jacobian_coefficients_are_continuous_at_the_series_switch() {
        let below = jacobian_coefficients(0.2 - 1e-12);
        let above = jacobian_coefficients(0.2 + 1e-12);
        for (x, y) in [(below.0, above.0), (below.1, above.1), (below.2, above.2), (below.3, above.3)] {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
    }

    /// The angular velocity and acceleration from the tilt vector agree with finite
    /// differences of the rotation matrices (`dQ/dt Q^T = [omega]x`).
    #[test]
    fn angular_motion_is_the_derivative_of_the_rotation() {
        let phi_of = |t: f64| Vector2::new(0.15 * (3.0 * t).sin() + 0.02, 0.1 * (2.0 * t).cos() - 0.05 * t);
        let omega_of = |t: f64| {
            let h = 1e-6;
            let dq = (tilt_matrix(&phi_of(t + h)) - tilt_matrix(&phi_of(t - h))) / (2.0 * h);
            let w = dq * tilt_matrix(&phi_of(t)).transpose();
            Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)])
        };
        for &t in &[0.0, 0.3, 1.1, 2.0] {
            let h = 1e-5;
            let d1 = (phi_of(t + h) - phi_of(t - h)) / (2.0 * h);
            let d2 = (phi_of(t + h) - 2.0 * phi_of(t) + phi_of(t - h)) / (h * h);
            let (w, al) = angular_motion(&phi_of(t), &d1, &d2);
            assert!((w - omega_of(t)).norm() < 1e-7, "omega at {t}: {w:?} vs {:?}", omega_of(t));
            let k = 1e-4;
            let al_fd = (omega_of(t + k) - omega_of(t - k)) / (2.0 * k);
            assert!((al - al_fd).norm() < 1e-4, "alpha at {t}: {al:?} vs {al_fd:?}");
            assert!(w.norm() <= d1.norm() * (1.0 + 1e-12));
        }
    }

    #[test]
    fn reduces_to_the_transport_plane_model_on_straight_lines() {
        let o = obj2();
        for &(heading, elevation, a, th, w, al) in &[
            (0.0, 0.0, 1.3, 0.12, 0.8, 5.0),
            (0.7, 0.2, -2.0, -0.15, -1.9, -8.0),
            (2.5, -0.4, 0.3, 0.05, 2.0, 9.0),
            (-1.2, 0.0, 0.0, 0.0, 0.0, 0.0),
        ] {
            let dh = Vector2::new(f64::cos(heading), f64::sin(heading));
            let axis = Vector2::new(-dh.y, dh.x); // e_z x d_h
            let (se, ce) = f64::sin_cos(elevation);
            let plane = contact_state(&o, &TrayMotion::along(elevation, a, th, w, al));
            let motion = SpatialMotion {
                acceleration: Vector3::new(dh.x * ce, dh.y * ce, se) * a,
                tilt: axis * th,
                tilt_rate: axis * w,
                tilt_acceleration: axis * al,
            };
            let c = spatial_contact_state(&o, &motion);
            let along = c.along(&dh);
            assert!((along.pressure_center_offset - plane.pressure_center_offset).abs() < 1e-15);
            assert!((along.tangential_force - plane.tangential_force).abs() < 1e-13);
            assert!((along.normal_force - plane.normal_force).abs() < 1e-13);
            // Nothing sideways, no torsion: the same margins.
            assert!(c.pressure_center.dot(&axis).abs() < 1e-16 && c.tangential_force.dot(&axis).abs() < 1e-13);
            assert!(c.torsion.abs() < 1e-15);
            assert!((c.margin(&o) - plane.margin(&o)).abs() < 1e-12, "{} vs {}", c.margin(&o), plane.margin(&o));
        }
    }

    #[test]
    fn quasi_static_lean_into_any_acceleration_centres_the_pressure() {
        // Tray normal along a + g e_z, no rotation: p = 0, no tangential force.
        let o = obj2();
        let a = Vector3::new(1.2, -0.7, 0.3);
        let n = (a + Vector3::z() * GRAVITY).normalize();
        let c = spatial_contact_state(&o, &SpatialMotion { acceleration: a, tilt: tilt_of_normal(&n), ..Default::default() });
        assert!(c.pressure_center.norm() < 1e-15 && c.tangential_force.norm() < 1e-13);
        assert!((c.normal_force - (a + Vector3::z() * GRAVITY).norm()).abs() < 1e-13);
    }
}
