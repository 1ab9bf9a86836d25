//! Analytical inverse kinematics for the Franka arm with q7 as the redundancy parameter,
//! after He & Liu 2021 ("Analytical Inverse Kinematics for Franka Emika Panda - a
//! Geometrical Solver for 7-DOF Manipulators with Unconventional Design"), derived afresh.
//!
//! ## Geometry
//! Joints 1-3 form a spherical shoulder at `S = (0, 0, d1)`. Fixing q7 fixes frame 6 (its
//! orientation is the flange's rotated back by q7, its origin `W = O6` sits `d_F` behind the
//! flange along z7 and `a7` back along x6). `S`, `O4` and `W` lie in the plane normal to
//! joint 4's axis, so `|W - S|` fixes q4 (law of cosines) - on two branches: the usual
//! elbow (`q4 < K - pi`, `K = atan(d5/a4) + atan(d3/a4)`) and the nearly stretched one
//! (`K - pi < q4`, reachable on the FR3/Panda for q4 in about (-0.47, -0.07)). He & Liu's
//! solver only returns the first; this one returns both.
//!
//! With q4 known, the vector `W -> S` is a constant `s4` in frame 4 and a known `s6` in
//! frame 6, related by `s4 = Rx(-pi/2) Rz(q5) Rx(pi/2) Rz(q6) s6`. Its z-component gives
//! `s6x sin q6 + s6y cos q6 = s4y` (two wrist branches), the xy-components then give q5.
//! Then `R03 = R6 (R34 R46)^T = Rz(q1) Ry(q2) Rz(q3)` is a ZYZ Euler decomposition (two
//! shoulder branches, `q2 >= 0` and `q2 < 0`). In all: 2 x 2 x 2 = 8 branches.
//!
//! ## Singularities
//! - wrist: `S` on joint 6's axis (`hypot(s6x, s6y) = 0`): q6 undetermined -> [`IkError::Singular`];
//! - shoulder: `q2 = 0` (joints 1 and 3 aligned): only q1 + q3 is determined; q1 is taken
//!   from the reference configuration (the solution is exact, the Jacobian is singular);
//! - elbow stretched / wrist branch boundary: the two branches meet; solutions stay exact.

// Checks are written `!(x <= limit)` on purpose: NaN fails them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{Isometry3, Matrix3, Vector3};

use super::fk::{self, DH, FLANGE_D};
use super::JOINTS;

const D1: f64 = 0.333;
const D3: f64 = 0.316;
const D5: f64 = 0.384;
const A4: f64 = 0.0825;
const A7: f64 = 0.088;

/// How far a cosine/sine may exceed 1 through rounding before the pose counts as unreachable.
const ROUNDING: f64 = 1e-12;
/// Below this distance (m) of the shoulder centre from joint 6's axis the wrist is singular.
const WRIST_SINGULAR: f64 = 1e-9;
/// Below this |sin q2| the shoulder is singular (q1 taken from the reference).
const SHOULDER_SINGULAR: f64 = 1e-12;

/// One of the eight analytical branches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Branch {
    /// The nearly stretched elbow (`q4 > K - pi`, about -0.467 rad) instead of the usual one.
    pub elbow_stretched: bool,
    /// The second wrist solution (`q6 = pi - asin(..) - phi` instead of `asin(..) - phi`).
    pub wrist_flipped: bool,
    /// `q2 < 0` (shoulder leaning the other way; q1 and q3 turned by pi).
    pub shoulder_negative: bool,
}

impl Branch {
    /// All eight branches.
    pub const ALL: [Branch; 8] = {
        let mut all = [Branch { elbow_stretched: false, wrist_flipped: false, shoulder_negative: false }; 8];
        let mut i = 0;
        while i < 8 {
            all[i] = Branch { elbow_stretched: i & 4 != 0, wrist_flipped: i & 2 != 0, shoulder_negative: i & 1 != 0 };
            i += 1;
        }
        all
    };

    /// 0..8, the position in [`Branch::ALL`].
    pub fn index(self) -> usize {
        (self.elbow_stretched as usize) << 2 | (self.wrist_flipped as usize) << 1 | self.shoulder_negative as usize
    }
}

impl std::fmt::Display for Branch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "elbow {}, wrist {}, shoulder {}",
            if self.elbow_stretched { "stretched" } else { "bent" },
            if self.wrist_flipped { "flipped" } else { "normal" },
            if self.shoulder_negative { "q2<0" } else { "q2>=0" }
        )
    }
}

/// An inverse kinematics solution with its branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Which of the eight analytical branches.
    pub branch: Branch,
    /// Joint positions, rad (`q7` as given).
    pub q: [f64; JOINTS],
}

/// Why a pose has no IK solution (independent of joint limits).
#[derive(Debug, Clone, PartialEq)]
pub enum IkError {
    /// Input not finite.
    NonFinite,
    /// The wrist centre is farther from (or closer to) the shoulder than the arm can reach.
    WristOutOfReach {
        /// Shoulder-wrist distance, m.
        distance: f64,
        /// Reachable interval, m.
        min: f64,
        /// Reachable interval, m.
        max: f64,
    },
    /// With this q7 the wrist cannot be oriented (the requested branch or all branches).
    WristUnreachable {
        /// The q7 used, rad.
        q7: f64,
    },
    /// The shoulder centre lies on joint 6's axis: q6 is undetermined.
    Singular {
        /// Which singularity.
        what: &'static str,
    },
}

impl std::fmt::Display for IkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IkError::NonFinite => write!(f, "the pose or q7 is not finite"),
            IkError::WristOutOfReach { distance, min, max } => write!(
                f,
                "unreachable: the wrist centre is {distance:.4} m from the shoulder, the arm reaches [{min:.4}, {max:.4}] m"
            ),
            IkError::WristUnreachable { q7 } => {
                write!(f, "unreachable: no wrist orientation reaches the pose with q7 = {q7:.4} rad")
            }
            IkError::Singular { what } => write!(f, "singular pose: {what}"),
        }
    }
}

impl std::error::Error for IkError {}

/// Lengths and angles of the shoulder-elbow-wrist triangle.
struct Triangle;
impl Triangle {
    /// |S - O4| = sqrt(a4^2 + d3^2).
    const L24: f64 = 0.326_591_870_688_784_9;
    /// |O4 - W| = sqrt(a4^2 + d5^2).
    const L46: f64 = 0.392_762_332_715_345_83;
}

/// `K = atan(d5/a4) + atan(d3/a4)`: `q4 = K - 2 pi + gamma` (bent) or `K - gamma` (stretched),
/// gamma the interior angle at the elbow.
const ELBOW_K: f64 = 2.674_590_229_936_782;

/// `v` shifted by a multiple of 2 pi to lie within pi of `reference`.
#[inline]
fn near(v: f64, reference: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    v - ((v - reference) / tau).round() * tau
}

/// The parts of the solution shared by all branches with the same elbow.
struct WristFrame {
    r6: Matrix3<f64>,
    /// W -> S in frame 6.
    s6: Vector3<f64>,
}

/// Frame 6 (rotation, and the shoulder direction in it) from the flange pose and q7.
fn wrist_frame(flange: &Isometry3<f64>, q7: f64) -> (WristFrame, f64) {
    let rf = flange.rotation.to_rotation_matrix().into_inner();
    let pf = flange.translation.vector;
    let (s7, c7) = q7.sin_cos();
    let r67 = fk::joint_rotation(&DH[6], c7, s7);
    let r6 = rf * r67.transpose();
    let w = pf - rf.column(2) * FLANGE_D - r6.column(0) * A7;
    let shoulder = Vector3::new(0.0, 0.0, D1);
    let sw = shoulder - w;
    (WristFrame { r6, s6: r6.transpose() * sw }, sw.norm())
}

/// The two q4 values for shoulder-wrist distance `dist` (bent, stretched).
fn elbow_angles(dist: f64) -> Result<[f64; 2], IkError> {
    let (l24, l46) = (Triangle::L24, Triangle::L46);
    let c = (l24 * l24 + l46 * l46 - dist * dist) / (2.0 * l24 * l46);
    if !(-1.0 - ROUNDING..=1.0 + ROUNDING).contains(&c) {
        return Err(IkError::WristOutOfReach { distance: dist, min: l46 - l24, max: l24 + l46 });
    }
    let gamma = c.clamp(-1.0, 1.0).acos();
    let k = ELBOW_K;
    Ok([k - std::f64::consts::TAU + gamma, k - gamma])
}

/// `W -> S` in frame 4 for a given q4.
#[inline]
fn shoulder_in_frame4(q4: f64) -> (f64, f64) {
    let (s4, c4) = q4.sin_cos();
    (A4 - A4 * c4 - D3 * s4, A4 * s4 - D3 * c4 - D5)
}

/// Solves one branch for the flange pose. Revolute angles are shifted by 2 pi to lie nearest
/// `reference`; joint limits are not checked here.
pub fn solve(
    flange: &Isometry3<f64>,
    q7: f64,
    branch: Branch,
    reference: &[f64; JOINTS],
) -> Result<[f64; JOINTS], IkError> {
    if !(q7.is_finite()
        && flange.translation.vector.iter().all(|v| v.is_finite())
        && flange.rotation.coords.iter().all(|v| v.is_finite()))
    {
        return Err(IkError::NonFinite);
    }
    let (wf, dist) = wrist_frame(flange, q7);
    let q4 = elbow_angles(dist)?[branch.elbow_stretched as usize];
    let pair = solve_with_elbow(&wf, q4, q7, branch.wrist_flipped, reference)?;
    Ok(pair[branch.shoulder_negative as usize])
}

/// Both shoulder solutions (q2 >= 0, q2 < 0) for one elbow and wrist branch.
fn solve_with_elbow(
    wf: &WristFrame,
    q4: f64,
    q7: f64,
    wrist_flipped: bool,
    reference: &[f64; JOINTS],
) -> Result<[[f64; JOINTS]; 2], IkError> {
    let (s4x, s4y) = shoulder_in_frame4(q4);
    let s6 = wf.s6;
    // q6: s6x sin q6 + s6y cos q6 = s4y  <=>  sin(q6 + psi) = s4y / r.
    let r = s6.x.hypot(s6.y);
    if r < WRIST_SINGULAR {
        return Err(IkError::Singular { what: "the shoulder centre is on joint 6's axis (q6 undetermined)" });
    }
    let ratio = s4y / r;
    if !(ratio.abs() <= 1.0 + ROUNDING) {
        return Err(IkError::WristUnreachable { q7 });
    }
    let beta = ratio.clamp(-1.0, 1.0).asin();
    let psi = s6.y.atan2(s6.x);
    let q6 = if wrist_flipped { std::f64::consts::PI - beta - psi } else { beta - psi };
    let q6 = near(q6, reference[5]);
    // q5: Rz(q5) b = a with a = (s4x, 0, s4y), b = (c6 s6x - s6 s6y, -s6z, s4y); s4x > 0.
    let (s6s, c6) = q6.sin_cos();
    let bx = c6 * s6.x - s6s * s6.y;
    let q5 = near(0.0f64.atan2(s4x) - (-s6.z).atan2(bx), reference[4]);
    // Shoulder: R03 = R6 * (R34 R45 R56)^T = Rz(q1) Ry(q2) Rz(q3).
    let (s4, c4) = q4.sin_cos();
    let (s5, c5) = q5.sin_cos();
    let r36 =
        fk::joint_rotation(&DH[3], c4, s4) * fk::joint_rotation(&DH[4], c5, s5) * fk::joint_rotation(&DH[5], c6, s6s);
    let m = wf.r6 * r36.transpose();
    let sin2 = m[(0, 2)].hypot(m[(1, 2)]);
    if sin2 < SHOULDER_SINGULAR {
        // Joints 1 and 3 aligned: keep q1 from the reference; both shoulder branches coincide.
        let q1 = reference[0];
        let q3 = near(m[(1, 0)].atan2(m[(0, 0)]) - q1, reference[2]);
        let q = [q1, 0.0, q3, q4, q5, q6, q7];
        return Ok([q, q]);
    }
    let (a1, a2, a3) = (m[(1, 2)].atan2(m[(0, 2)]), sin2.atan2(m[(2, 2)]), m[(2, 1)].atan2(-m[(2, 0)]));
    let pi = std::f64::consts::PI;
    Ok([
        [near(a1, reference[0]), a2, near(a3, reference[2]), q4, q5, q6, q7],
        [near(a1 + pi, reference[0]), -a2, near(a3 + pi, reference[2]), q4, q5, q6, q7],
    ])
}

/// Every branch that reaches the flange pose with this q7 (joint limits not checked), in
/// [`Branch::ALL`] order. An error only if no branch reaches it.
pub fn solve_all(flange: &Isometry3<f64>, q7: f64, reference: &[f64; JOINTS]) -> Result<Vec<IkSolution>, IkError> {
    if !(q7.is_finite()
        && flange.translation.vector.iter().all(|v| v.is_finite())
        && flange.rotation.coords.iter().all(|v| v.is_finite()))
    {
        return Err(IkError::NonFinite);
    }
    let (wf, dist) = wrist_frame(flange, q7);
    let q4s = elbow_angles(dist)?;
    let mut out = Vec::with_capacity(8);
    let mut last_err = None;
    for elbow_stretched in [false, true] {
        for wrist_flipped in [false, true] {
            match solve_with_elbow(&wf, q4s[elbow_stretched as usize], q7, wrist_flipped, reference) {
                Ok(pair) => {
                    for (shoulder_negative, q) in [(false, pair[0]), (true, pair[1])] {
                        let branch = Branch { elbow_stretched, wrist_flipped, shoulder_negative };
                        out.push(IkSolution { branch, q });
                    }
                }
                Err(e) => last_err = Some(e),
            }
        }
    }
    match (out.is_empty(), last_err) {
        (true, Some(e)) => Err(e),
        _ => Ok(out),
    }
}

/// The branch configuration `q` lies on: the branch whose solution for `q`'s own flange pose
/// (with `q`'s q7) is `q`.
pub fn branch_of(q: &[f64; JOINTS]) -> Result<Branch, IkError> {
    let flange = fk::flange_pose(q);
    let solutions = solve_all(&flange, q[6], q)?;
    solutions
        .iter()
        .min_by(|a, b| super::distance(&a.q, q).total_cmp(&super::distance(&b.q, q)))
        .map(|s| s.branch)
        .ok_or(IkError::WristUnreachable { q7: q[6] })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_constants() {
        assert!((ELBOW_K - ((D5 / A4).atan() + (D3 / A4).atan())).abs() < 1e-15);
        assert!((Triangle::L24 - (A4 * A4 + D3 * D3).sqrt()).abs() < 1e-15);
        assert!((Triangle::L46 - (A4 * A4 + D5 * D5).sqrt()).abs() < 1e-15);
        for q4 in [-3.0, -2.0, -1.0, -0.3, -0.1] {
            let (x, y) = shoulder_in_frame4(q4);
            let d = x.hypot(y);
            let [bent, stretched] = elbow_angles(d).unwrap();
            let err = (bent - q4).abs().min((stretched - q4).abs());
            assert!(err < 1e-7, "q4 {q4}: {bent} {stretched}");
        }
    }

    #[test]
    fn branch_indices_are_distinct() {
        for (i, b) in Branch::ALL.iter().enumerate() {
            assert_eq!(b.index(), i);
        }
    }

    #[test]
    fn out_of_reach_and_non_finite() {
        let far = Isometry3::translation(2.0, 0.0, 0.5);
        assert!(matches!(solve(&far, 0.0, Branch::ALL[0], &[0.0; JOINTS]), Err(IkError::WristOutOfReach { .. })));
        assert!(matches!(solve_all(&far, 0.0, &[0.0; JOINTS]), Err(IkError::WristOutOfReach { .. })));
        assert_eq!(solve(&far, f64::NAN, Branch::ALL[0], &[0.0; JOINTS]), Err(IkError::NonFinite));
    }
}
