//! `cargo bench --bench paths`: medians of the path planners (issue #15) on a 10-waypoint
//! zigzag (0.1 m steps in x, 0.05 m side to side) for obj2, and on the L (0.3 m + 0.3 m).
//! Every planner verifies every sample (the through-corners planner verifies every candidate
//! time law it tries, and the result), so each planning figure is "with verification"; the
//! verifier alone on the result is timed too. The through-corners planner runs with the
//! TOPP-style speed law and with the first law (one cruise speed per stretch) in the same run,
//! side by side, and with both (what `plan_through_corners`, and so the node, runs); the CPU
//! time of the planning thread is printed next to the wall time (the machine is shared).

use std::hint::black_box;
use std::time::Instant;

use nalgebra::Vector3;
use tray_transport::planning::path::{plan_stop_at_waypoints, plan_through_corners, plan_through_corners_with, SpeedLaw};
use tray_transport::{verify_path, Config, MotionLimits, PathProblem, PathTask, PlannerKind};

/// CPU time of this thread, s (the machine is shared: wall time includes other processes').
fn thread_cpu_time() -> f64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    if rc != 0 {
        return f64::NAN;
    }
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

fn bench<T>(name: &str, runs: usize, mut f: impl FnMut() -> T) -> f64 {
    for _ in 0..runs.div_ceil(10) {
        black_box(f());
    }
    let (mut times, mut cpu): (Vec<f64>, Vec<f64>) = (0..runs)
        .map(|_| {
            let (t0, c0) = (Instant::now(), thread_cpu_time());
            black_box(f());
            (t0.elapsed().as_secs_f64(), thread_cpu_time() - c0)
        })
        .unzip();
    times.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    let q = |v: &[f64], x: f64| v[((v.len() - 1) as f64 * x) as usize];
    let median = q(&times, 0.5);
    println!(
        "{name:<62} median {:>8.2} ms   p10 {:>8.2} ms   p90 {:>8.2} ms   CPU median {:>8.2} ms   ({runs} runs)",
        median * 1e3,
        q(&times, 0.1) * 1e3,
        q(&times, 0.9) * 1e3,
        q(&cpu, 0.5) * 1e3
    );
    median
}

fn main() {
    let object = *Config::default().object("obj2").unwrap();
    let problem = |waypoints: Vec<Vector3<f64>>, blend_radius: f64| PathProblem {
        object,
        limits: MotionLimits::default(),
        path: PathTask { start: Vector3::zeros(), waypoints, blend_radius },
        sample_time: 0.001,
    };
    let zigzag: Vec<Vector3<f64>> = (1..=10).map(|k| Vector3::new(0.1 * k as f64, if k % 2 == 1 { 0.05 } else { 0.0 }, 0.0)).collect();
    let l = vec![Vector3::new(0.3, 0.0, 0.0), Vector3::new(0.3, 0.3, 0.0)];
    let z = problem(zigzag, 0.05);
    bench("stop at every waypoint, 10-waypoint zigzag, obj2", 50, || plan_stop_at_waypoints(PlannerKind::Sampling, &z).unwrap());
    bench("through corners (both laws, as the node plans), same, blend 0.05 m", 30, || plan_through_corners(&z).unwrap());
    bench("through corners (TOPP), 10-waypoint zigzag, blend 0.05 m, obj2", 50, || plan_through_corners_with(SpeedLaw::Topp, &z).unwrap());
    bench("through corners (cruise scan), same", 10, || plan_through_corners_with(SpeedLaw::CruiseScan, &z).unwrap());
    let result = plan_through_corners_with(SpeedLaw::Topp, &z).unwrap();
    bench("verify_path alone on the TOPP plan, same", 50, || verify_path(&result.trajectory, &z));
    let lp = problem(l, 0.15);
    bench("through corners (both laws, as the node plans), L 0.3+0.3 m, blend 0.15 m", 50, || plan_through_corners(&lp).unwrap());
    bench("through corners (TOPP), L 0.3+0.3 m, blend 0.15 m, obj2", 50, || plan_through_corners_with(SpeedLaw::Topp, &lp).unwrap());
    bench("through corners (cruise scan), same", 20, || plan_through_corners_with(SpeedLaw::CruiseScan, &lp).unwrap());
    let old = plan_through_corners_with(SpeedLaw::CruiseScan, &z).unwrap();
    let old_l = plan_through_corners_with(SpeedLaw::CruiseScan, &lp).unwrap();
    let new_l = plan_through_corners_with(SpeedLaw::Topp, &lp).unwrap();
    println!(
        "durations: zigzag TOPP {:.3} s, cruise scan {:.3} s; L TOPP {:.3} s, cruise scan {:.3} s",
        result.duration(),
        old.duration(),
        new_l.duration(),
        old_l.duration()
    );
}
