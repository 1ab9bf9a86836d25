//! The node's work per request without DDS: `Pipeline::plan_transport` (plan, verify, IK,
//! joint-limit checks and, when the tray limits exceed the robot's, fitting them).
//!
//! `cargo bench --no-default-features --bench pipeline`
//!
//! Prints, for the paper task (0.4 m along +x from the configured FR3 start) and a short one,
//! the median wall time of the whole request, the mean CPU time of this process per request
//! (user + system over all runs, 100 Hz ticks: what the request costs when the cores are
//! shared), the duration and the fitted scale.
//! `PIPELINE_BENCH_TORQUE_LIMITS=ignore` fits the plans to the kinematic limits only.

use std::hint::black_box;
use std::time::Instant;

use tray_transport::Config;
use tray_transport::PlannerKind::{Sampling, Scurve};
use tray_transport::{Pipeline, TransportRequest};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// User + system CPU time of this process, s (from /proc/self/stat, 100 Hz ticks).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which is in parentheses): utime is the 12th, stime the 13th.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest.split_whitespace().map(|x| x.parse().unwrap_or(0.0)).collect();
    if f.len() > 12 { (f[11] + f[12]) / 100.0 } else { 0.0 }
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg").unwrap_or_default().split_whitespace().take(3).collect::<Vec<_>>().join(" ")
}

fn main() {
    let mut config = Config::default();
    if std::env::var("PIPELINE_BENCH_TORQUE_LIMITS").as_deref() == Ok("ignore") {
        config.kinematics.torque_limits = tray_transport::dynamics::TorqueLimitPolicy::Ignore;
    }
    println!("kinematics.torque_limits: {:?}", config.kinematics.torque_limits);
    let pipeline = Pipeline::new(config).expect("shipped config");
    let runs: usize = std::env::var("PIPELINE_BENCH_RUNS").ok().and_then(|s| s.parse().ok()).unwrap_or(200);
    println!("load average before: {}", load_average());
    for (id, distance, planner) in
        [("obj1", 0.4, Sampling), ("obj2", 0.4, Sampling), ("obj3", 0.4, Sampling), ("obj2", 0.05, Sampling), ("obj2", 0.4, Scurve)]
    {
        let request = TransportRequest::new(distance).with_object_id(id).with_planner(planner);
        let mut times = Vec::with_capacity(runs);
        let mut last = None;
        let pause = std::env::var("PIPELINE_BENCH_PAUSE_MS").ok().and_then(|s| s.parse().ok()).unwrap_or(0u64);
        let cpu0 = cpu_seconds();
        for _ in 0..runs {
            std::thread::sleep(std::time::Duration::from_millis(pause));
            let t0 = Instant::now();
            let plan = pipeline.plan(black_box(&request)).expect("plan");
            times.push(t0.elapsed().as_secs_f64());
            last = Some(plan);
        }
        let cpu = (cpu_seconds() - cpu0) / runs as f64;
        let plan = last.unwrap();
        println!(
            "{id} {distance} m {planner}: median {:.3} ms, cpu {:.3} ms | {} points, duration {:.5} s, limit scale {}",
            median(times) * 1e3,
            cpu * 1e3,
            plan.joint_trajectory.points.len(),
            plan.plan.duration(),
            plan.limit_scale.as_ref().map_or("none".to_string(), |l| format!(
                "jerk {:.2}/{:.2}, acceleration {:.2}/{:.2}, velocity {:.2}/{:.2} (translation/rotation) after {} candidates ({})",
                l.jerk, l.rotation_jerk, l.acceleration, l.rotation_acceleration, l.velocity, l.rotation_velocity, l.candidates, l.binding
            )),
        );
    }
    println!("load average now: {}", load_average());
}
