//! Forward kinematics, the geometric Jacobian and its time derivative, with Franka's
//! modified (Craig) Denavit-Hartenberg parameters, shared by FR3 and Panda.
//!
//! Joint `i`'s frame is `T_{i-1,i} = Rx(alpha) * Tx(a) * Rz(q_i) * Tz(d)`, with `(a, d, alpha)`
//! from [`DH`]; the flange is `Tz(FLANGE_D)` after frame 7. Joint `i` turns about the z axis of
//! frame `i` through its origin.

use nalgebra::{Isometry3, Matrix3, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6};

use super::JOINTS;

/// One row of the modified DH table. `cos_alpha`/`sin_alpha` are stored exactly (0, +-1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dh {
    /// Link length a_{i-1}, m.
    pub a: f64,
    /// Link offset d_i, m.
    pub d: f64,
    /// Cosine of the twist alpha_{i-1}.
    pub cos_alpha: f64,
    /// Sine of the twist alpha_{i-1}.
    pub sin_alpha: f64,
}

const fn dh(a: f64, d: f64, cos_alpha: f64, sin_alpha: f64) -> Dh {
    Dh { a, d, cos_alpha, sin_alpha }
}

/// Franka's modified DH table, joints 1-7: (a, d, alpha) = (0, 0.333, 0), (0, 0, -pi/2),
/// (0, 0.316, pi/2), (0.0825, 0, pi/2), (-0.0825, 0.384, -pi/2), (0, 0, pi/2), (0.088, 0, pi/2).
pub const DH: [Dh; JOINTS] = [
    dh(0.0, 0.333, 1.0, 0.0),
    dh(0.0, 0.0, 0.0, -1.0),
    dh(0.0, 0.316, 0.0, 1.0),
    dh(0.0825, 0.0, 0.0, 1.0),
    dh(-0.0825, 0.384, 0.0, -1.0),
    dh(0.0, 0.0, 0.0, 1.0),
    dh(0.088, 0.0, 0.0, 1.0),
];

/// Distance from frame 7 to the flange along z7, m.
pub const FLANGE_D: f64 = 0.107;

/// `Rx(alpha) * Rz(q)` of one DH row, given `cos q`, `sin q`.
#[inline]
pub(super) fn joint_rotation(row: &Dh, c: f64, s: f64) -> Matrix3<f64> {
    let (ca, sa) = (row.cos_alpha, row.sin_alpha);
    Matrix3::new(c, -s, 0.0, s * ca, c * ca, -sa, s * sa, c * sa, ca)
}

/// Translation of one DH row in its parent frame: `(a, -d sin alpha, d cos alpha)`.
#[inline]
pub(super) fn joint_translation(row: &Dh) -> Vector3<f64> {
    Vector3::new(row.a, -row.d * row.sin_alpha, row.d * row.cos_alpha)
}

/// The joint frames of one configuration in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frames {
    /// Origin of frame i (joint i+1's axis passes through it), m.
    pub origins: [Vector3<f64>; JOINTS],
    /// Rotation axis (z of frame i) of joint i+1, unit.
    pub axes: [Vector3<f64>; JOINTS],
    /// Flange orientation.
    pub flange_rotation: Matrix3<f64>,
    /// Flange position, m.
    pub flange_position: Vector3<f64>,
}

impl Frames {
    /// The flange pose.
    pub fn flange(&self) -> Isometry3<f64> {
        isometry(&self.flange_rotation, &self.flange_position)
    }
}

/// Builds an isometry from a rotation matrix (assumed orthonormal) and a translation.
pub fn isometry(r: &Matrix3<f64>, p: &Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(*p),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)),
    )
}

/// All joint frames and the flange for joint positions `q`.
pub fn frames(q: &[f64; JOINTS]) -> Frames {
    let mut origins = [Vector3::zeros(); JOINTS];
    let mut axes = [Vector3::zeros(); JOINTS];
    let mut r = Matrix3::identity();
    let mut p = Vector3::zeros();
    for (i, row) in DH.iter().enumerate() {
        let (s, c) = q[i].sin_cos();
        p += r * joint_translation(row);
        r *= joint_rotation(row, c, s);
        origins[i] = p;
        axes[i] = r.column(2).into_owned();
    }
    let flange_position = p + r.column(2) * FLANGE_D;
    Frames { origins, axes, flange_rotation: r, flange_position }
}

/// Flange pose in the base frame.
pub fn flange_pose(q: &[f64; JOINTS]) -> Isometry3<f64> {
    frames(q).flange()
}

/// The geometric Jacobian at `point` (base frame): rows 0-2 the linear velocity of the point,
/// rows 3-5 the angular velocity, columns the joints 1-7.
pub fn jacobian(frames: &Frames, point: &Vector3<f64>) -> nalgebra::SMatrix<f64, 6, 7> {
    let mut j = nalgebra::SMatrix::<f64, 6, 7>::zeros();
    for i in 0..JOINTS {
        let z = frames.axes[i];
        let lin = z.cross(&(point - frames.origins[i]));
        j.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
    }
    j
}

/// The first six columns of [`jacobian`] (joint 7 held).
pub fn jacobian6(frames: &Frames, point: &Vector3<f64>) -> Matrix6<f64> {
    let mut j = Matrix6::zeros();
    for i in 0..6 {
        let z = frames.axes[i];
        let lin = z.cross(&(point - frames.origins[i]));
        j.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
    }
    j
}

/// `dJ/dt * dq` at `point` (rows as in [`jacobian`]): the acceleration of the point and of the
/// flange orientation when the joints move with rates `dq` and no joint accelerates.
///
/// Derivation: axis `z_i` is fixed in link `i-1`, so `dz_i/dt = w_{i-1} x z_i` with
/// `w_{i-1} = sum_{k<i} z_k dq_k`; origin `O_i` is fixed in link `i-1` too, so
/// `v_{O_i} = v_{O_{i-1}} + w_{i-1} x (O_i - O_{i-1})`. Differentiating
/// `v = sum_i z_i x (p - O_i) dq_i` and `w = sum_i z_i dq_i` at constant `dq` gives
/// `sum_i dq_i [dz_i x (p - O_i) + z_i x (v_p - v_{O_i})]` and `sum_i dq_i dz_i`.
pub fn jacobian_derivative_times_rate(frames: &Frames, point: &Vector3<f64>, dq: &[f64; JOINTS]) -> Vector6<f64> {
    // Velocity of the point itself.
    let mut v_point = Vector3::zeros();
    for ((z, o), rate) in frames.axes.iter().zip(&frames.origins).zip(dq) {
        v_point += z.cross(&(point - o)) * *rate;
    }
    let mut w = Vector3::zeros(); // angular velocity of link i-1
    let mut v_origin = Vector3::zeros(); // velocity of O_{i-1}
    let mut prev_origin = Vector3::zeros();
    let mut lin = Vector3::zeros();
    let mut ang = Vector3::zeros();
    for ((z, o), &rate) in frames.axes.iter().zip(&frames.origins).zip(dq) {
        v_origin += w.cross(&(o - prev_origin));
        let dz = w.cross(z);
        lin += (dz.cross(&(point - o)) + z.cross(&(v_point - v_origin))) * rate;
        ang += dz * rate;
        w += z * rate;
        prev_origin = *o;
    }
    Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    #[test]
    fn flange_matches_franka_test_vector() {
        let q = [0.0, -FRAC_PI_4, 0.0, -3.0 * FRAC_PI_4, 0.0, FRAC_PI_2, FRAC_PI_4];
        let t = flange_pose(&q);
        let p = t.translation.vector;
        assert!((p - Vector3::new(0.30689, 0.0, 0.59028)).amax() < 1e-5, "flange at {p}");
        let r = t.rotation.to_rotation_matrix().into_inner();
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let expected = Matrix3::new(h, -h, 0.0, -h, -h, 0.0, 0.0, 0.0, -1.0);
        assert!((r - expected).amax() < 1e-9, "rotation {r}");
    }

    #[test]
    fn zero_configuration_stacks_the_links() {
        // All joints at zero: arm straight up with the a-offsets, flange pointing down.
        let t = flange_pose(&[0.0; JOINTS]);
        let p = t.translation.vector;
        assert!((p - Vector3::new(0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107)).amax() < 1e-12, "{p}");
        let z = t.rotation * Vector3::z();
        assert!((z + Vector3::z()).amax() < 1e-12);
    }

    /// Pose of the point and orientation for the numerical derivatives below.
    fn point_and_rotation(q: &[f64; JOINTS], offset: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
        let f = frames(q);
        (f.flange_position + f.flange_rotation * offset, f.flange_rotation)
    }

    fn config(k: f64) -> [f64; JOINTS] {
        [0.3 * k.sin(), -0.5 + 0.2 * k, 0.4, -2.0 + 0.1 * k, -0.3, 1.8, 0.2 * k]
    }

    #[test]
    fn jacobian_matches_numerical_derivative() {
        let offset = Vector3::new(0.05, -0.02, 0.12);
        for k in 0..5 {
            let q = config(k as f64);
            let f = frames(&q);
            let p = f.flange_position + f.flange_rotation * offset;
            let j = jacobian(&f, &p);
            let h = 1e-6;
            for i in 0..JOINTS {
                let (mut qp, mut qm) = (q, q);
                qp[i] += h;
                qm[i] -= h;
                let (pp, rp) = point_and_rotation(&qp, &offset);
                let (pm, rm) = point_and_rotation(&qm, &offset);
                let v = (pp - pm) / (2.0 * h);
                // angular velocity from dR R^T (skew part)
                let w_hat = (rp - rm) / (2.0 * h) * f.flange_rotation.transpose();
                let w = Vector3::new(w_hat[(2, 1)], w_hat[(0, 2)], w_hat[(1, 0)]);
                let col = j.column(i);
                assert!((col.fixed_rows::<3>(0) - v).amax() < 1e-8, "linear column {i}");
                assert!((col.fixed_rows::<3>(3) - w).amax() < 1e-8, "angular column {i}");
            }
            let j6 = jacobian6(&f, &p);
            assert_eq!(j6, j.fixed_columns::<6>(0).into_owned());
        }
    }

    #[test]
    fn jacobian_derivative_matches_numerical_derivative() {
        let offset = Vector3::new(0.0, 0.03, 0.15);
        let dq = [0.7, -1.1, 0.4, 1.5, -0.9, 2.0, -0.6];
        for k in 0..5 {
            let q = config(k as f64 + 0.5);
            let h = 1e-6;
            let at = |s: f64| {
                let qs: [f64; JOINTS] = std::array::from_fn(|i| q[i] + s * dq[i]);
                let f = frames(&qs);
                let p = f.flange_position + f.flange_rotation * offset;
                jacobian(&f, &p) * nalgebra::SVector::<f64, 7>::from_column_slice(&dq)
            };
            let numerical = (at(h) - at(-h)) / (2.0 * h);
            let f = frames(&q);
            let p = f.flange_position + f.flange_rotation * offset;
            let analytical = jacobian_derivative_times_rate(&f, &p, &dq);
            assert!((numerical - analytical).amax() < 1e-6, "{numerical} vs {analytical}");
        }
        // Sanity: a pure joint-1 rotation gives the centripetal acceleration of the point.
        let q = config(1.0);
        let f = frames(&q);
        let p = f.flange_position;
        let mut dq1 = [0.0; JOINTS];
        dq1[0] = 2.0;
        let a = jacobian_derivative_times_rate(&f, &p, &dq1);
        let radial = Vector3::new(p.x, p.y, 0.0);
        assert!((a.fixed_rows::<3>(0) + radial * 4.0).amax() < 1e-12);
        let _ = PI;
    }
}
