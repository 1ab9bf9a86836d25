//! Which speed law wins through blended corners, on random paths (docs/paths.md, "Speed
//! laws"): 150 random polylines from the task frame's origin (2-9 segments of 0.05-0.55 m,
//! heading changes of up to +-150 deg, up to +-2.75 cm of rise or fall per segment, blend
//! radius 0.02-0.22 m), obj1-obj3 in turn, default limits. For each, both laws
//! (`plan_through_corners_with`; each returns the stop plan where that is faster), and both
//! as the node plans (`plan_through_corners`: per stretch the faster, the cruise scan only
//! looking for stretches shorter than the TOPP law's), with the planning time of each; then
//! a summary.
//!
//!     cargo run --release --no-default-features --example speed_laws

use nalgebra::Vector3;
use tray_transport::planning::path::{plan_through_corners, plan_through_corners_with, SpeedLaw};
use tray_transport::{Config, MotionLimits, PathProblem, PathTask};

fn main() {
    // Knuth's MMIX linear congruential generator, uniform in [0, 1).
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut uniform = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let config = Config::default();
    let (mut topp_wins, mut scan_wins, mut ties, mut ties_stopping, mut refused, mut both_better) = (0, 0, 0, 0, 0, 0);
    let mut gains = Vec::new();
    let (mut t_scan, mut t_topp, mut t_both) = (Vec::new(), Vec::new(), Vec::new());
    println!("| # | object | segments | blend (m) | cruise scan (s) | TOPP (s) | faster | both (s) | scan / TOPP / both planning (ms) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for k in 0..150 {
        let id = ["obj1", "obj2", "obj3"][k % 3];
        let (mut p, mut heading) = (Vector3::zeros(), 0.0f64);
        let segments = 2 + (uniform() * 8.0) as usize;
        let waypoints: Vec<Vector3<f64>> = (0..segments)
            .map(|_| {
                heading += (uniform() - 0.5) * 300f64.to_radians();
                p += Vector3::new(heading.cos(), heading.sin(), (uniform() - 0.5) * 0.1) * (0.05 + 0.5 * uniform());
                p
            })
            .collect();
        let blend = 0.02 + 0.2 * uniform();
        let problem = PathProblem {
            object: *config.object(id).unwrap(),
            limits: MotionLimits::default(),
            path: PathTask { start: Vector3::zeros(), waypoints, blend_radius: blend },
            sample_time: 0.001,
        };
        let (scan, topp) = (plan_through_corners_with(SpeedLaw::CruiseScan, &problem), plan_through_corners_with(SpeedLaw::Topp, &problem));
        let both = plan_through_corners(&problem);
        match (scan, topp, both) {
            (Ok(s), Ok(t), Ok(b)) => {
                t_scan.push(s.planning_time);
                t_topp.push(t.planning_time);
                t_both.push(b.planning_time);
                assert!(b.duration() <= s.duration().min(t.duration()), "path {k}: both laws {} s", b.duration());
                let winner = if t.duration() < s.duration() {
                    topp_wins += 1;
                    gains.push(1.0 - t.duration() / s.duration());
                    "TOPP"
                } else if s.duration() < t.duration() {
                    scan_wins += 1;
                    "scan"
                } else {
                    ties += 1;
                    ties_stopping += usize::from(!s.blended && !t.blended);
                    "same"
                };
                both_better += usize::from(b.duration() < s.duration().min(t.duration()));
                println!(
                    "| {k} | {id} | {segments} | {blend:.3} | {:.3} | {:.3} | {winner} | {:.3} | {:.1} / {:.1} / {:.1} |",
                    s.duration(),
                    t.duration(),
                    b.duration(),
                    s.planning_time * 1e3,
                    t.planning_time * 1e3,
                    b.planning_time * 1e3
                );
            }
            (s, t, b) => {
                refused += 1;
                println!("| {k} | {id} | {segments} | {blend:.3} | {:?} | {:?} | refused ({:?}) | |", s.err(), t.err(), b.err());
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
    };
    println!(
        "\nTOPP faster on {topp_wins}, cruise scan on {scan_wins}, equal on {ties} (both stopping at every corner on {ties_stopping}), refused {refused}; both as the node plans (per stretch) shorter than either alone on {both_better}; \
         TOPP's gain where it wins: median {:.1} %, largest {:.1} %; planning median cruise scan {:.1} ms, TOPP {:.1} ms, both as the node plans {:.1} ms",
        100.0 * median(&mut gains.clone()),
        100.0 * gains.iter().fold(0.0f64, |m, g| m.max(*g)),
        1e3 * median(&mut t_scan),
        1e3 * median(&mut t_topp),
        1e3 * median(&mut t_both)
    );
}
