//! Kinematics against the checks: FK test vector (in `fk`), FK -> IK -> FK round
//! trips, a paper-like tray trajectory replayed through FK, derivatives vs finite
//! differences, and the precise errors for starts that cannot carry the task.

use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};
use tray_transport::config::Config;
use tray_transport::kinematics::{fk, ik, Branch, KinematicsError, LimitKind, Robot, JOINTS};
use tray_transport::trajectory::{TraySample, TrayTrajectory};

/// Small deterministic generator so the property tests need no extra crate.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let dr = a.rotation.angle_to(&b.rotation);
    (dp, dr)
}

fn max_diff(a: &[f64; JOINTS], b: &[f64; JOINTS]) -> f64 {
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

fn robot(model: &str) -> Robot {
    let mut c = Config::default();
    c.robot_model = model.into();
    Robot::from_config(&c).unwrap()
}

#[test]
fn fk_ik_fk_round_trip_over_random_in_limit_configurations() {
    for model in ["fr3", "panda"] {
        let robot = robot(model);
        let l = *robot.limits();
        let mut rng = Lcg(42);
        let (mut worst_p, mut worst_r, mut worst_q) = (0.0f64, 0.0f64, 0.0f64);
        let mut branches_seen = [0usize; 8];
        let n = 5000;
        for _ in 0..n {
            let q: [f64; JOINTS] = std::array::from_fn(|j| rng.range(l.position_min[j], l.position_max[j]));
            let tray = robot.tray_pose(&q);
            let solutions = robot.inverse_kinematics(&tray, q[6], &q).expect("reachable by construction");
            assert!(!solutions.is_empty(), "{model}: no in-limit solution for {q:?}");
            for s in &solutions {
                let (dp, dr) = pose_error(&robot.tray_pose(&s.q), &tray);
                worst_p = worst_p.max(dp);
                worst_r = worst_r.max(dr);
                assert!(dp < 1e-9 && dr < 1e-9, "{model}: branch {} of {q:?}: {dp:e} m, {dr:e} rad", s.branch);
                assert_eq!(s.q[6], q[6]);
            }
            // The configuration itself is among the solutions (completeness), nearest first.
            let d = max_diff(&solutions[0].q, &q);
            worst_q = worst_q.max(d);
            assert!(d < 1e-6, "{model}: nearest solution {:?} is {d:e} from {q:?}", solutions[0].q);
            let b = robot.branch_of(&q).unwrap();
            assert_eq!(b, solutions[0].branch);
            branches_seen[b.index()] += 1;
            // Solving only that branch gives the same answer.
            let flange = robot.flange_for_tray(&tray);
            let qb = ik::solve(&flange, q[6], b, &q).unwrap();
            assert!(max_diff(&qb, &q) < 1e-6);
        }
        println!("{model}: worst pose error {worst_p:e} m {worst_r:e} rad; joint error {worst_q:e}; branches {branches_seen:?}");
        // Random in-limit configurations populate several branches, including the stretched elbow.
        assert!(branches_seen.iter().filter(|&&c| c > 0).count() >= 4, "{branches_seen:?}");
        assert!(branches_seen[4..].iter().sum::<usize>() > 0, "no stretched-elbow sample: {branches_seen:?}");
    }
}
