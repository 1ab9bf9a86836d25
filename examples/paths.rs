//! The report's path set (issue #15) for obj1-obj3: stop at every corner vs through blended
//! corners, durations and the verifier's margins. `cargo run --release --example paths [BLEND_RADIUS]`
//! (default 0.15 m); the table in docs/paths.md comes from it.

use nalgebra::Vector3;
use tray_transport::planning::path::{plan_stop_at_waypoints, plan_through_corners_with, SpeedLaw};
use tray_transport::{Config, MotionLimits, PathProblem, PathTask, PlannerKind};

fn main() {
    let blend: f64 = std::env::args().nth(1).map_or(0.15, |a| a.parse().expect("blend radius, m"));
    let arc: Vec<[f64; 3]> = (1..=6)
        .map(|k| {
            let a = 120f64.to_radians() * k as f64 / 6.0;
            [0.25 * a.sin(), 0.25 * (1.0 - a.cos()), 0.0]
        })
        .collect();
    let paths: [(&str, Vec<[f64; 3]>); 5] = [
        ("L 0.3+0.3 m", vec![[0.3, 0.0, 0.0], [0.3, 0.3, 0.0]]),
        ("U-turn", vec![[0.3, 0.0, 0.0], [0.3, 0.15, 0.0], [0.0, 0.15, 0.0]]),
        ("zigzag 5", vec![[0.1, 0.08, 0.0], [0.2, 0.0, 0.0], [0.3, 0.08, 0.0], [0.4, 0.0, 0.0], [0.5, 0.08, 0.0]]),
        ("arc 120 deg r 0.25", arc),
        // Not in the report's set: long straights around a short jog (one tight pair of corners).
        ("jog 0.6+0.1+0.6 m", vec![[0.6, 0.0, 0.0], [0.6, 0.1, 0.0], [1.2, 0.1, 0.0]]),
    ];
    println!("blend radius {blend} m, default limits, t_s = 1 ms, start at the origin");
    println!("| object | path | stop at corners (s) | through, cruise scan (s) | through, TOPP (s) | faster (TOPP) | top speed (m/s) | max |p| (mm) / r0 (mm) | planning, scan / TOPP (ms) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let config = Config::default();
    for id in ["obj1", "obj2", "obj3"] {
        let object = *config.object(id).unwrap();
        for (name, wps) in &paths {
            let p = PathProblem {
                object,
                limits: MotionLimits::default(),
                path: PathTask { start: Vector3::zeros(), waypoints: wps.iter().map(|w| Vector3::new(w[0], w[1], w[2])).collect(), blend_radius: blend },
                sample_time: 0.001,
            };
            let stop = plan_stop_at_waypoints(PlannerKind::Sampling, &p).unwrap();
            let scan = plan_through_corners_with(SpeedLaw::CruiseScan, &p).unwrap();
            let through = plan_through_corners_with(SpeedLaw::Topp, &p).unwrap();
            let stops = |b: bool| if b { "" } else { " (stops)" };
            println!(
                "| {id} | {name} | {:.3} | {:.3}{} | {:.3}{} | {:.1} % | {:.3} | {:.3} / {:.1} | {:.1} / {:.1} |",
                stop.duration(),
                scan.duration(),
                stops(scan.blended),
                through.duration(),
                stops(through.blended),
                100.0 * (1.0 - through.duration() / stop.duration()),
                through.cruise_speeds.iter().fold(0.0f64, |m, v| m.max(*v)),
                1e3 * through.report.max_pressure_center_distance,
                1e3 * object.pressure_center_offset,
                1e3 * scan.planning_time,
                1e3 * through.planning_time,
            );
        }
    }
}
