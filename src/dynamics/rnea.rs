//! Rigid-body inverse dynamics of the arm and what it carries: recursive Newton-Euler over
//! the chain of link frames given by `robots.<model>.dynamics.links` (Franka's modified DH
//! frames: link `i`'s joint frame sits at `pos`, turned by `quat`, in link `i-1`'s frame, and
//! the joint turns about its local z), with link 7 carrying the payload (tray plate and
//! bracket, `tray_mount.payload`, flange frame) and, from the request, the object.
//!
//! ## What the torques are
//! [`ArmModel::inverse_dynamics`] gives the **link-side joint torques** of the rigid bodies:
//! what the FR3's joint torque sensors measure (`tau_J`) and what its torque and torque-rate
//! limits apply to. The joint-side terms of `dynamics.links` are kept apart
//! ([`ArmModel::joint_terms`]): `armature` (reflected rotor inertia) times the joint
//! acceleration, viscous `damping` times the joint velocity and Coulomb `frictionloss` act
//! between motor and torque sensor, so the motor supplies them on top of `tau_J`; the sensors
//! and the limits do not see them. The simulation (`tools/fr3_sim`, MuJoCo) puts all of them
//! on the joint, so MuJoCo's inverse dynamics equals `inverse_dynamics + joint_terms`
//! (frictionloss aside, which MuJoCo solves as a constraint).
//!
//! ## The object
//! A uniform rigid cylinder (mass m, height h, radius r) standing with its bottom centre on
//! R, its axis along the tray normal: centre of mass h/2 above R, inertia about it
//! `m (3 r^2 + h^2) / 12` about the tray's x and y and `m r^2 / 2` about the normal. While
//! the plan keeps it upright it moves with the tray like a part of link 7.
//!
//! The recursion runs in the link frames (Craig's formulation): outwards the angular
//! velocity, angular acceleration and origin acceleration of every link (gravity as an
//! upward acceleration of the base), inwards the forces and moments; the joint torque is the
//! moment's z component.

use nalgebra::{Isometry3, Matrix3, Quaternion, SMatrix, Translation3, UnitQuaternion, Vector3};

use super::{LinkDynamics, Payload, RigidBodyInertia, RobotDynamics};
use crate::kinematics::JOINTS;
use crate::physics::{ObjectModel, GRAVITY};

/// A rigid body: mass, centre of mass and inertia about the centre of mass, in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass, m.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, kg m^2.
    pub inertia: Matrix3<f64>,
}

impl Body {
    /// No body (mass 0).
    pub fn none() -> Body {
        Body { mass: 0.0, com: Vector3::zeros(), inertia: Matrix3::zeros() }
    }

    /// A link's inertial data (principal moments along the axes `iquat`).
    pub fn of_link(link: &LinkDynamics) -> Body {
        let r = unit_quaternion(&link.iquat).to_rotation_matrix().into_inner();
        let d = Matrix3::from_diagonal(&Vector3::from(link.inertia));
        Body { mass: link.mass, com: Vector3::from(link.com), inertia: r * d * r.transpose() }
    }

    /// A body given in the flange frame (`tray_mount.payload`).
    pub fn of_rigid_body(b: &RigidBodyInertia) -> Body {
        let [xx, yy, zz, xy, xz, yz] = b.inertia;
        Body { mass: b.mass, com: Vector3::from(b.com), inertia: Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz) }
    }

    /// The object as a uniform cylinder standing on R, in R's frame (z = tray normal).
    pub fn standing_cylinder(object: &ObjectModel) -> Body {
        let (m, r, h) = (object.mass, object.radius, object.height);
        let side = m * (3.0 * r * r + h * h) / 12.0;
        Body {
            mass: m,
            com: Vector3::new(0.0, 0.0, h / 2.0),
            inertia: Matrix3::from_diagonal(&Vector3::new(side, side, m * r * r / 2.0)),
        }
    }

    /// The same body in the frame in which `pose` places this body's frame.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Body {
        let r = pose.rotation.to_rotation_matrix().into_inner();
        Body { mass: self.mass, com: (pose * nalgebra::Point3::from(self.com)).coords, inertia: r * self.inertia * r.transpose() }
    }

    /// The union of two rigidly joined bodies given in the same frame (parallel axes).
    pub fn combined(&self, other: &Body) -> Body {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Body::none();
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shifted = |b: &Body| {
            let d = b.com - com;
            b.inertia + b.mass * (Matrix3::identity() * d.dot(&d) - d * d.transpose())
        };
        Body { mass, com, inertia: shifted(self) + shifted(other) }
    }
}

fn unit_quaternion(q: &[f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// The arm's rigid-body model with what link 7 carries, and its joint-side terms.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmModel {
    /// Joint frame origin of link i in link i-1's frame, m.
    translation: [Vector3<f64>; JOINTS],
    /// Joint frame orientation of link i in link i-1's frame (before the joint's own turn).
    rotation: [Matrix3<f64>; JOINTS],
    /// Link i's body (link 7: with everything it carries), link frame.
    bodies: [Body; JOINTS],
    /// Link 7 frame -> flange.
    flange: Isometry3<f64>,
    /// Flange -> R (the tray mount).
    mount: Isometry3<f64>,
    /// Reflected rotor inertia per joint, kg m^2.
    pub armature: [f64; JOINTS],
    /// Viscous damping per joint, N m s/rad.
    pub damping: [f64; JOINTS],
    /// Coulomb friction per joint, N m.
    pub frictionloss: [f64; JOINTS],
}

impl ArmModel {
    /// The bare arm (links 1-7) of `dynamics`, with the tray mount `mount` (flange -> R) for
    /// placing the object later.
    pub fn new(dynamics: &RobotDynamics, mount: &Isometry3<f64>) -> ArmModel {
        let l = &dynamics.links;
        ArmModel {
            translation: std::array::from_fn(|i| Vector3::from(l[i].pos)),
            rotation: std::array::from_fn(|i| unit_quaternion(&l[i].quat).to_rotation_matrix().into_inner()),
            bodies: std::array::from_fn(|i| Body::of_link(&l[i])),
            flange: Isometry3::from_parts(Translation3::new(0.0, 0.0, dynamics.flange_offset), UnitQuaternion::identity()),
            mount: *mount,
            armature: std::array::from_fn(|i| l[i].armature),
            damping: std::array::from_fn(|i| l[i].damping),
            frictionloss: std::array::from_fn(|i| l[i].frictionloss),
        }
    }

    /// With the tray plate and the bracket welded to the flange.
    pub fn with_payload(&self, payload: &Payload) -> ArmModel {
        let plate = Body::of_rigid_body(&payload.tray_plate);
        let bracket = Body::of_rigid_body(&payload.bracket);
        self.with_flange_body(&plate.combined(&bracket))
    }

    /// With a body given in the flange frame welded to the flange.
    pub fn with_flange_body(&self, body: &Body) -> ArmModel {
        let mut out = self.clone();
        out.bodies[6] = out.bodies[6].combined(&body_in(&self.flange, body));
        out
    }

    /// With the object standing upright on R (a rigid part of link 7, see the module docs).
    pub fn with_object(&self, object: &ObjectModel) -> ArmModel {
        let at_flange = body_in(&self.mount, &Body::standing_cylinder(object));
        self.with_flange_body(&at_flange)
    }

    /// Link 7's body with everything it carries, in link 7's frame.
    pub fn last_body(&self) -> &Body {
        &self.bodies[6]
    }

    /// Total mass of the links and what they carry, kg.
    pub fn mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }

    /// Orientation and origin of every link frame in the base frame.
    pub fn link_frames(&self, q: &[f64; JOINTS]) -> [(Matrix3<f64>, Vector3<f64>); JOINTS] {
        let mut r = Matrix3::identity();
        let mut p = Vector3::zeros();
        std::array::from_fn(|i| {
            p += r * self.translation[i];
            r = r * self.rotation[i] * rot_z(q[i]);
            (r, p)
        })
    }

    /// The flange pose in the base frame.
    pub fn flange_pose(&self, q: &[f64; JOINTS]) -> Isometry3<f64> {
        let (r, p) = self.link_frames(q)[JOINTS - 1];
        let link7 = Isometry3::from_parts(
            Translation3::from(p),
            UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r)),
        );
        link7 * self.flange
    }

    /// Link-side joint torques of the rigid bodies for joint positions `q`, velocities `dq`
    /// and accelerations `ddq` under gravity `gravity` (m/s^2 along -z; 0 = none), N m.
    pub fn inverse_dynamics(&self, q: &[f64; JOINTS], dq: &[f64; JOINTS], ddq: &[f64; JOINTS], gravity: f64) -> [f64; JOINTS] {
        let z = Vector3::z();
        let mut rot = [Matrix3::identity(); JOINTS];
        let mut w = Vector3::zeros();
        let mut wd = Vector3::zeros();
        // Gravity as an upward acceleration of the base.
        let mut a = Vector3::new(0.0, 0.0, gravity);
        let mut force = [Vector3::zeros(); JOINTS];
        let mut moment = [Vector3::zeros(); JOINTS];
        for i in 0..JOINTS {
            let r = self.rotation[i] * rot_z(q[i]);
            let rt = r.transpose();
            let p = self.translation[i];
            let a_origin = a + wd.cross(&p) + w.cross(&w.cross(&p));
            let w_in = rt * w;
            let spin = z * dq[i];
            w = w_in + spin;
            wd = rt * wd + z * ddq[i] + w_in.cross(&spin);
            a = rt * a_origin;
            rot[i] = r;
            let b = &self.bodies[i];
            let a_com = a + wd.cross(&b.com) + w.cross(&w.cross(&b.com));
            force[i] = b.mass * a_com;
            moment[i] = b.inertia * wd + w.cross(&(b.inertia * w));
        }
        let mut tau = [0.0; JOINTS];
        let mut f_child = Vector3::zeros();
        let mut n_child = Vector3::zeros();
        for i in (0..JOINTS).rev() {
            let (f_next, n_next, p_next) = if i + 1 < JOINTS {
                let r = rot[i + 1];
                (r * f_child, r * n_child, self.translation[i + 1])
            } else {
                (Vector3::zeros(), Vector3::zeros(), Vector3::zeros())
            };
            let f = force[i] + f_next;
            let n = moment[i] + self.bodies[i].com.cross(&force[i]) + n_next + p_next.cross(&f_next);
            tau[i] = n.z;
            f_child = f;
            n_child = n;
        }
        tau
    }

    /// Link-side gravity torques at `q` (the torques that hold the arm still), N m.
    pub fn gravity_torques(&self, q: &[f64; JOINTS]) -> [f64; JOINTS] {
        self.inverse_dynamics(q, &[0.0; JOINTS], &[0.0; JOINTS], GRAVITY)
    }

    /// The joint-side terms the motors add on top of the link-side torques: `armature * ddq`
    /// and `damping * dq` (Coulomb friction: [`Self::frictionloss`]), N m.
    pub fn joint_terms(&self, dq: &[f64; JOINTS], ddq: &[f64; JOINTS]) -> [f64; JOINTS] {
        std::array::from_fn(|j| self.armature[j] * ddq[j] + self.damping[j] * dq[j])
    }

    /// The rigid bodies' joint-space inertia matrix M(q) (no armature), kg m^2: column k is
    /// the torque for a unit acceleration of joint k at rest without gravity.
    pub fn mass_matrix(&self, q: &[f64; JOINTS]) -> SMatrix<f64, JOINTS, JOINTS> {
        let mut m = SMatrix::<f64, JOINTS, JOINTS>::zeros();
        for k in 0..JOINTS {
            let mut e = [0.0; JOINTS];
            e[k] = 1.0;
            let col = self.inverse_dynamics(q, &[0.0; JOINTS], &e, 0.0);
            for j in 0..JOINTS {
                m[(j, k)] = col[j];
            }
        }
        m
    }

    /// Potential energy of the bodies in gravity (zero at the base's height), J.
    pub fn potential_energy(&self, q: &[f64; JOINTS]) -> f64 {
        self.link_frames(q)
            .iter()
            .zip(&self.bodies)
            .map(|((r, p), b)| b.mass * GRAVITY * (p + r * b.com).z)
            .sum()
    }
}

/// `body` (given in a frame that `pose` places in the target frame) in the target frame.
fn body_in(pose: &Isometry3<f64>, body: &Body) -> Body {
    body.transformed(pose)
}

fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::kinematics::fk;

    fn models() -> Vec<(String, ArmModel, Config)> {
        let c = Config::default();
        let mount = c.tray_mount.isometry();
        let payload = c.tray_mount.payload.expect("payload");
        ["fr3", "panda"]
            .iter()
            .map(|m| {
                let d = c.robots[*m].dynamics.as_ref().expect("dynamics");
                let obj = c.objects["obj2"];
                (m.to_string(), ArmModel::new(d, &mount).with_payload(&payload).with_object(&obj), c.clone())
            })
            .collect()
    }

    /// A deterministic spread of states: positions inside the limits, rates of either sign.
    fn states(limits: &crate::kinematics::JointLimits, n: usize) -> Vec<([f64; JOINTS], [f64; JOINTS], [f64; JOINTS])> {
        let mut next = crate::testing::uniform(0x2545_f491_4f6c_dd1d);
        (0..n)
            .map(|_| {
                let q = std::array::from_fn(|j| limits.position_min[j] + 0.05 + next() * (limits.position_max[j] - limits.position_min[j] - 0.1));
                let dq = std::array::from_fn(|_| 4.0 * next() - 2.0);
                let ddq = std::array::from_fn(|_| 20.0 * next() - 10.0);
                (q, dq, ddq)
            })
            .collect()
    }

    #[test]
    fn link_frames_are_the_modified_dh_frames() {
        for (name, model, c) in models() {
            for (q, _, _) in states(&c.robots[&name].limits, 20) {
                let dh = fk::frames(&q);
                let frames = model.link_frames(&q);
                for i in 0..JOINTS {
                    assert!((frames[i].1 - dh.origins[i]).norm() < 1e-12, "{name} origin {i}");
                    assert!((frames[i].0.column(2) - dh.axes[i]).norm() < 1e-12, "{name} axis {i}");
                }
                let a = model.flange_pose(&q);
                let b = fk::flange_pose(&q);
                assert!((a.translation.vector - b.translation.vector).norm() < 1e-12, "{name}");
                assert!(a.rotation.angle_to(&b.rotation) < 1e-12, "{name}");
            }
        }
    }

    /// Independent of the recursion: M(q) from it, but the velocity terms from M's own
    /// derivatives (Christoffel form, central differences) and gravity from the gradient of
    /// the potential energy (forward kinematics of the centres of mass): Lagrange's equations
    /// `tau = M ddq + (sum_k dM/dq_k dq_k) dq - 1/2 [dq' dM/dq_i dq]_i + dV/dq`.
    #[test]
    fn recursion_satisfies_lagranges_equations() {
        let h = 1e-5;
        for (name, model, c) in models() {
            let mut worst = 0.0f64;
            for (q, dq, ddq) in states(&c.robots[&name].limits, 25) {
                let m = model.mass_matrix(&q);
                assert!((m - m.transpose()).norm() <= 1e-12 * m.norm(), "{name}: M not symmetric");
                assert!(m.symmetric_eigen().eigenvalues.min() > 0.0, "{name}: M not positive definite");
                let shifted = |k: usize, s: f64| {
                    let mut p = q;
                    p[k] += s;
                    p
                };
                let dm: Vec<_> = (0..JOINTS).map(|k| (model.mass_matrix(&shifted(k, h)) - model.mass_matrix(&shifted(k, -h))) / (2.0 * h)).collect();
                let v = nalgebra::SVector::<f64, JOINTS>::from(dq);
                let mut expected = m * nalgebra::SVector::<f64, JOINTS>::from(ddq);
                for k in 0..JOINTS {
                    expected += dm[k] * v * dq[k];
                }
                for i in 0..JOINTS {
                    expected[i] -= 0.5 * (v.transpose() * dm[i] * v)[(0, 0)];
                    expected[i] += (model.potential_energy(&shifted(i, h)) - model.potential_energy(&shifted(i, -h))) / (2.0 * h);
                }
                let tau = model.inverse_dynamics(&q, &dq, &ddq, GRAVITY);
                let scale = tau.iter().fold(0.0f64, |a, t| a.max(t.abs()));
                let err = (0..JOINTS).fold(0.0f64, |a, j| a.max((tau[j] - expected[j]).abs()));
                worst = worst.max(err / scale);
                assert!(err <= 1e-6 * scale, "{name}: {tau:?} vs {expected:?}");
            }
            println!("{name}: recursion vs Lagrange, worst relative difference {worst:.1e}");
        }
    }

    /// The payload and the object sit where the kinematics puts the tray: their gravity
    /// torques equal the gradient of m g z of their centres of mass placed by the robot's
    /// own forward kinematics (`Robot::tray_pose`), not by this model's frames.
    #[test]
    fn payload_and_object_sit_on_the_tray() {
        let c = Config::default();
        let robot = c.robot().unwrap();
        let d = c.robots["fr3"].dynamics.as_ref().unwrap();
        let payload = c.tray_mount.payload.unwrap();
        let bare = ArmModel::new(d, &c.tray_mount.isometry());
        let loaded = bare.with_payload(&payload).with_object(&c.objects["obj1"]);
        let o = c.objects["obj1"];
        assert!((loaded.mass() - bare.mass() - payload.mass() - o.mass).abs() < 1e-12);
        let potential = |q: &[f64; JOINTS]| {
            let flange = fk::flange_pose(q);
            let tray = robot.tray_pose(q);
            let on_flange = |b: &RigidBodyInertia| b.mass * GRAVITY * (flange * nalgebra::Point3::from(b.com)).z;
            on_flange(&payload.tray_plate)
                + on_flange(&payload.bracket)
                + o.mass * GRAVITY * (tray * nalgebra::Point3::new(0.0, 0.0, o.height / 2.0)).z
        };
        for (q, _, _) in states(&c.robots["fr3"].limits, 10) {
            let g = loaded.gravity_torques(&q);
            let g0 = bare.gravity_torques(&q);
            for j in 0..JOINTS {
                let mut a = q;
                let mut b = q;
                a[j] += 1e-6;
                b[j] -= 1e-6;
                let expected = (potential(&a) - potential(&b)) / 2e-6;
                assert!((g[j] - g0[j] - expected).abs() < 1e-7, "joint {}: {} vs {expected}", j + 1, g[j] - g0[j]);
            }
        }
    }

    #[test]
    fn combining_bodies_keeps_mass_centre_and_inertia_about_any_point() {
        let a = Body { mass: 2.0, com: Vector3::new(0.1, 0.0, 0.0), inertia: Matrix3::from_diagonal(&Vector3::new(0.01, 0.02, 0.03)) };
        let b = Body { mass: 1.0, com: Vector3::new(-0.2, 0.3, 0.0), inertia: Matrix3::from_diagonal(&Vector3::new(0.005, 0.004, 0.006)) };
        let c = a.combined(&b);
        assert_eq!(c.mass, 3.0);
        assert!((c.com - Vector3::new(0.0, 0.1, 0.0)).norm() < 1e-15);
        // About the origin, inertias add.
        let about_origin = |x: &Body| x.inertia + x.mass * (Matrix3::identity() * x.com.dot(&x.com) - x.com * x.com.transpose());
        assert!((about_origin(&c) - about_origin(&a) - about_origin(&b)).norm() < 1e-15);
    }
}
