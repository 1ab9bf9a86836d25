//! The level-tray baseline is time-optimal: its duration equals Ruckig's for the same limits.

mod support;

use rsruckig::prelude::*;
use support::rng::Lcg;
use tray_transport::planning::scurve::ScurveProfile;

fn ruckig_duration(distance: f64, v: f64, a: f64, j: f64) -> f64 {
    let mut otg = Ruckig::<1, ThrowErrorHandler>::new(None, 0.001);
    let mut input = InputParameter::new(None);
    let mut output = OutputParameter::new(None);
    input.current_position[0] = 0.0;
    input.target_position[0] = distance;
    input.max_velocity[0] = v;
    input.max_acceleration[0] = a;
    input.max_jerk[0] = j;
    otg.update(&input, &mut output).unwrap();
    output.trajectory.get_duration()
}

#[test]
fn baseline_durations_equal_ruckig() {
    // The paper's task for obj1-obj3 (level-tray bound 2 r0 g / h), then random limits covering
    // every profile shape (jerk-limited, acceleration-limited, velocity-limited).
    let mut cases = vec![(0.4, 0.6, 0.2942, 6500.0), (0.4, 0.6, 0.6538, 6500.0), (0.4, 0.6, 0.9193, 6500.0)];
    let mut rng = Lcg(99);
    for _ in 0..500 {
        cases.push((rng.log_range(1e-3, 3.0), rng.log_range(0.05, 2.0), rng.log_range(0.1, 15.0), rng.log_range(1.0, 10_000.0)));
    }
    for (d, v, a, j) in cases {
        let ours = ScurveProfile::time_optimal(d, v, a, j).duration();
        let theirs = ruckig_duration(d, v, a, j);
        assert!((ours - theirs).abs() <= 1e-6 * theirs.max(1.0), "d {d} v {v} a {a} j {j}: ours {ours} ruckig {theirs}");
    }
}
