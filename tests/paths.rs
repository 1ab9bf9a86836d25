//! Path planning (issue #15): stop at every waypoint vs through blended corners, the 3-D
//! verifier, and straight-line equivalence with today's planners.

use nalgebra::{Vector2, Vector3};
use tray_transport::planning::path::{plan_stop_at_waypoints, plan_through_corners, plan_through_corners_with, SpeedLaw};
use tray_transport::{plan, verify_path, Config, Error, MotionLimits, ObjectModel, PathProblem, PathTask, PlannerKind, Problem, Task};

fn object(id: &str) -> ObjectModel {
    *Config::default().object(id).unwrap()
}

fn problem(id: &str, waypoints: &[[f64; 3]], blend_radius: f64) -> PathProblem {
    PathProblem {
        object: object(id),
        limits: MotionLimits::default(),
        path: PathTask {
            start: Vector3::zeros(),
            waypoints: waypoints.iter().map(|w| Vector3::new(w[0], w[1], w[2])).collect(),
            blend_radius,
        },
        sample_time: 0.001,
    }
}

const L_PATH: [[f64; 3]; 2] = [[0.3, 0.0, 0.0], [0.3, 0.3, 0.0]];

#[test]
fn on_the_l_path_with_obj2_through_corners_is_at_least_20_percent_faster_and_verified() {
    let p = problem("obj2", &L_PATH, 0.15);
    let stop = plan_stop_at_waypoints(PlannerKind::Sampling, &p).unwrap();
    let through = plan_through_corners(&p).unwrap();
    let speedup = 1.0 - through.duration() / stop.duration();
    assert!(speedup >= 0.20, "through {} s vs stop {} s: {:.1} %", through.duration(), stop.duration(), 100.0 * speedup);
    for plan in [&stop, &through] {
        let r = verify_path(&plan.trajectory, &p);
        assert!(r.passed(), "{:?}", r.violations);
        assert!(r.max_pressure_center_distance <= p.object.pressure_center_offset + 1e-9);
        assert!(r.min_normal_force > 0.0 && r.max_friction_use < 1.0);
    }
    // It leans on both axes: in the corner the tilt vector has a part along the path too.
    let s = through.trajectory.samples.iter().max_by(|a, b| a.tilt.x.abs().total_cmp(&b.tilt.x.abs())).unwrap();
    assert!(s.tilt.x.abs() > 0.02 && s.position.x > 0.1, "{s:?}");
    // The corner is cut within the blend radius; the stop plan passes through it.
    let corner = Vector3::new(0.3, 0.0, 0.0);
    let miss = through.trajectory.samples.iter().map(|s| (s.position - corner).norm()).fold(f64::INFINITY, f64::min);
    assert!(miss > 0.01 && miss <= 0.15, "{miss}");
    let miss_stop = stop.trajectory.samples.iter().map(|s| (s.position - corner).norm()).fold(f64::INFINITY, f64::min);
    assert!(miss_stop < 1e-9);
}

#[test]
fn straight_paths_are_todays_plans_exactly() {
    let o = object("obj2");
    let d = Vector3::new(0.25, -0.1, 0.05);
    let mut line = Problem::paper(o);
    line.task = Task { distance: d.norm(), direction: d };
    let today = plan(PlannerKind::Sampling, &line).unwrap();
    let p = problem("obj2", &[[d.x, d.y, d.z]], 0.1);
    // A collinear waypoint in the middle changes nothing when blending.
    let mid = d * 0.4;
    let p_mid = problem("obj2", &[[mid.x, mid.y, mid.z], [d.x, d.y, d.z]], 0.1);
    for plan in [plan_through_corners(&p).unwrap(), plan_stop_at_waypoints(PlannerKind::Sampling, &p).unwrap(), plan_through_corners(&p_mid).unwrap()] {
        assert_eq!(plan.trajectory.samples.len(), today.trajectory.samples.len());
        assert_eq!(plan.duration(), today.duration());
        let u = d.normalize();
        let axis = Vector2::new(-u.y, u.x).normalize();
        for (a, b) in plan.trajectory.samples.iter().zip(&today.trajectory.samples) {
            assert!((a.position - u * b.p).norm() < 1e-12);
            assert!((a.tilt - axis * b.theta).norm() < 1e-15);
        }
    }
    // Every planner chains: stop-at-waypoints durations are the sums of today's.
    let p2 = problem("obj2", &L_PATH, 0.0);
    for kind in [PlannerKind::Sampling, PlannerKind::Scurve] {
        let chained = plan_stop_at_waypoints(kind, &p2).unwrap();
        let mut leg = Problem::paper(o);
        leg.task = Task { distance: 0.3, direction: Vector3::x() };
        let one = plan(kind, &leg).unwrap().duration();
        assert!((chained.duration() - 2.0 * one).abs() < 1e-9, "{kind:?}");
        // Blend radius 0 stops at the corner: through-corners is the chained sampling plan.
        if kind == PlannerKind::Sampling {
            assert_eq!(plan_through_corners(&p2).unwrap().duration(), chained.duration());
        }
    }
}

/// The report's path set, all three objects, blend radius 0.15 m: every plan verified, the
/// centre of pressure inside the r0 disc, through the corners faster than stopping (by 17 % to
/// 56 % when this was written, see docs/paths.md).
#[test]
fn the_report_paths_plan_and_verify_for_every_object() {
    let arc: Vec<[f64; 3]> = (1..=6)
        .map(|k| {
            let a = (120.0f64).to_radians() * k as f64 / 6.0;
            let r = 0.25;
            [r * a.sin(), r * (1.0 - a.cos()), 0.0]
        })
        .collect();
    let paths: [(&str, Vec<[f64; 3]>); 4] = [
        ("L", L_PATH.to_vec()),
        ("U-turn", vec![[0.3, 0.0, 0.0], [0.3, 0.15, 0.0], [0.0, 0.15, 0.0]]),
        ("zigzag", vec![[0.1, 0.08, 0.0], [0.2, 0.0, 0.0], [0.3, 0.08, 0.0], [0.4, 0.0, 0.0], [0.5, 0.08, 0.0]]),
        ("arc", arc),
    ];
    for id in ["obj1", "obj2", "obj3"] {
        for (name, wps) in &paths {
            let p = problem(id, wps, 0.15);
            let stop = plan_stop_at_waypoints(PlannerKind::Sampling, &p).unwrap();
            let through = plan_through_corners(&p).unwrap_or_else(|e| panic!("{id} {name}: {e}"));
            let r = verify_path(&through.trajectory, &p);
            assert!(r.passed(), "{id} {name}: {:?}", r.violations);
            assert!(r.max_pressure_center_distance <= p.object.pressure_center_offset * (1.0 + 1e-9));
            assert!(through.blended, "{id} {name}");
            assert!(through.duration() < 0.9 * stop.duration(), "{id} {name}: {} vs {}", through.duration(), stop.duration());
        }
    }
}

/// The TOPP-style speed law on its own (docs/paths.md, "Speed laws"): where it blends, every
/// sample verifies and the centre of pressure stays in the disc; it is never faster than what
/// `plan_through_corners` returns (the faster of both laws); on the 120 deg arc with obj2 it
/// is more than 40 % faster than stopping (50.2 % when this was written) and on the
/// 5-waypoint zigzag with obj1 more than 10 % (17.4 %).
#[test]
fn the_topp_speed_law_verifies_where_it_blends() {
    let arc: Vec<[f64; 3]> = (1..=6)
        .map(|k| {
            let a = (120.0f64).to_radians() * k as f64 / 6.0;
            [0.25 * a.sin(), 0.25 * (1.0 - a.cos()), 0.0]
        })
        .collect();
    let zigzag = vec![[0.1, 0.08, 0.0], [0.2, 0.0, 0.0], [0.3, 0.08, 0.0], [0.4, 0.0, 0.0], [0.5, 0.08, 0.0]];
    let mut blended = 0;
    for id in ["obj1", "obj2", "obj3"] {
        for wps in [&L_PATH.to_vec(), &arc, &zigzag] {
            let p = problem(id, wps, 0.15);
            let topp = plan_through_corners_with(SpeedLaw::Topp, &p).unwrap();
            let best = plan_through_corners(&p).unwrap();
            assert!(best.duration() <= topp.duration());
            let r = verify_path(&topp.trajectory, &p);
            assert!(r.passed(), "{id}: {:?}", r.violations);
            assert!(r.max_pressure_center_distance <= p.object.pressure_center_offset * (1.0 + 1e-9));
            if topp.blended {
                blended += 1;
                assert!(topp.trajectory.max_speed() <= p.limits.velocity_max * (1.0 + 1e-9));
            }
        }
    }
    assert!(blended >= 4, "{blended}");
    let stop_and_topp = |id: &str, wps: &[[f64; 3]]| {
        let p = problem(id, wps, 0.15);
        (plan_stop_at_waypoints(PlannerKind::Sampling, &p).unwrap().duration(), plan_through_corners_with(SpeedLaw::Topp, &p).unwrap())
    };
    let (stop, topp) = stop_and_topp("obj2", &arc);
    assert!(topp.blended && topp.duration() < 0.6 * stop, "{} vs {stop}", topp.duration());
    let (stop, topp) = stop_and_topp("obj1", &zigzag);
    assert!(topp.blended && topp.duration() < 0.9 * stop, "{} vs {stop}", topp.duration());
}

#[test]
fn a_small_blend_radius_that_would_be_slower_stops_at_the_corners() {
    // obj1 on the L with 5 cm blends: the corner speed costs more than stopping (docs/paths.md),
    // so the planner returns the stop plan.
    let p = problem("obj1", &L_PATH, 0.05);
    let stop = plan_stop_at_waypoints(PlannerKind::Sampling, &p).unwrap();
    let through = plan_through_corners(&p).unwrap();
    assert!(!through.blended);
    assert_eq!(through.trajectory, stop.trajectory);
}

#[test]
fn the_path_verifier_finds_what_is_broken() {
    let p = problem("obj2", &L_PATH, 0.15);
    let good = plan_through_corners(&p).unwrap().trajectory;
    let first = |t: &tray_transport::PathTrajectory| verify_path(t, &p).violations.first().map(|v| v.quantity);
    assert_eq!(first(&good), None);
    // Too much lean at one sample: the centre of pressure leaves the disc (and the tilt jumps).
    let mut bad = good.clone();
    let k = bad.samples.len() / 2;
    bad.samples[k].tilt_acceleration += Vector2::new(0.0, 8.0);
    let r = verify_path(&bad, &p);
    assert!(r.violations.iter().any(|v| v.quantity == "pressure_center_distance" && v.index == k), "{:?}", r.violations);
    assert!(r.violations.iter().any(|v| v.quantity == "rotation_jerk"));
    // A sideways lean alone, within every rotation limit, on a sample at rest: still tips.
    let mut bad = good.clone();
    bad.samples[0].tilt = Vector2::new(0.15, 0.0);
    assert!(verify_path(&bad, &p).violations.iter().any(|v| v.quantity == "pressure_center_distance" && v.index == 0));
    // Speed over the limit (norm of the 3-D velocity).
    let mut bad = good.clone();
    bad.samples[k].velocity = Vector3::new(0.5, 0.5, 0.0);
    assert!(verify_path(&bad, &p).violations.iter().any(|v| v.quantity == "velocity"));
    // A goal that is not reached.
    let mut far = p.clone();
    far.path.waypoints[1].y += 0.01;
    assert!(verify_path(&good, &far).violations.iter().any(|v| v.quantity == "end_state"));
    // A waypoint missed by more than the blend radius.
    let mut tight = p.clone();
    tight.path.blend_radius = 0.01;
    assert!(verify_path(&good, &tight).violations.iter().any(|v| v.quantity == "waypoint"));
}

#[test]
fn bad_paths_name_the_field() {
    let field = |p: &PathProblem| match plan_through_corners(p) {
        Err(Error::InvalidInput(f)) => f.field,
        other => panic!("{other:?}"),
    };
    assert_eq!(field(&problem("obj2", &[], 0.1)), "waypoints");
    assert_eq!(field(&problem("obj2", &[[0.1, 0.0, 0.0], [0.1, 0.0, 0.0]], 0.1)), "waypoints[1]");
    assert_eq!(field(&problem("obj2", &[[0.1, 0.0, 0.0], [0.1, 0.0, 1.0]], 0.1)), "waypoints[1]");
    assert_eq!(field(&problem("obj2", &[[f64::NAN, 0.0, 0.0]], 0.1)), "waypoints[0]");
    assert_eq!(field(&problem("obj2", &L_PATH, -0.1)), "blend_radius");
    assert_eq!(field(&problem("obj2", &L_PATH, f64::NAN)), "blend_radius");
    let mut p = problem("obj2", &L_PATH, 0.1);
    p.limits.velocity_max = 0.0;
    assert_eq!(field(&p), "limits.velocity_max");
}

/// A path that later crosses its own cut corner: after turning at A = (0.3, 0, 0) it comes
/// back from C through A exactly. The blend passes A at a few centimetres; the later straight
/// passes it at zero. The verifier matches each waypoint to its first pass in order (found
/// 2026-12-15 on random paths: it took the closest pass anywhere after the previous waypoint,
/// here the crossing, and then reported B and C as missed by 0.2 m, so the planner refused
/// a valid path).
#[test]
fn a_path_that_crosses_its_own_corner_verifies_and_keeps_the_order() {
    let wps = [[0.3, 0.0, 0.0], [0.3, 0.2, 0.0], [0.5, 0.1, 0.0], [0.2, -0.05, 0.0]];
    let p = problem("obj2", &wps, 0.1);
    let through = plan_through_corners(&p).unwrap();
    assert!(through.blended);
    let r = verify_path(&through.trajectory, &p);
    assert!(r.passed(), "{:?}", r.violations);
    // The corner at A is cut (by the blend, not matched on the crossing at zero distance).
    assert_eq!(r.waypoint_misses.len(), 4);
    assert!(r.waypoint_misses[0] > 0.005 && r.waypoint_misses[0] <= 0.1, "{:?}", r.waypoint_misses);
    assert!(r.waypoint_misses.iter().all(|m| *m <= 0.1 + 1e-9), "{:?}", r.waypoint_misses);
    // A waypoint the path never comes near is still missed: B moved 0.15 m beyond the corner
    // the blend cuts (0.19 m from the path).
    let mut off = p.clone();
    off.path.waypoints[1] = Vector3::new(0.3, 0.35, 0.0);
    let r = verify_path(&through.trajectory, &off);
    assert!(r.violations.iter().any(|v| v.quantity == "waypoint" && v.value > 0.15 && v.value < 0.25), "{:?}", r.violations);
    // And the order is kept: checked in the order A, C, B (C is passed after B), B is missed.
    let mut reordered = p.clone();
    reordered.path.waypoints.swap(1, 2);
    let r = verify_path(&through.trajectory, &reordered);
    assert!(r.violations.iter().any(|v| v.quantity == "waypoint"), "{:?}", r.violations);
    // The stop plan passes every waypoint exactly.
    let stop = plan_stop_at_waypoints(PlannerKind::Sampling, &p).unwrap();
    assert!(verify_path(&stop.trajectory, &p).waypoint_misses.iter().all(|m| *m < 1e-9));
}
