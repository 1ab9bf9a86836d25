//! What stops the tray-only plans on the FR3 (issue 16, item 2): for obj1-obj3, 0.4 m along
//! +x from the default start, the plan made with the tray's limits alone (`optimal` and
//! `sampling`), converted to joints without checks, and every joint limit's peak use
//! (velocity, acceleration, jerk, position-based velocity, torque, torque rate): joint,
//! time, use / limit. Then where the node's time goes for the sampling plan (planner +
//! verifier, IK conversion with the kinematic checks, the torque conditions, the whole
//! `Pipeline::plan`).
//!
//! `cargo run --release --example fr3_binding [-- optimal,sampling]`

use std::time::Instant;

use tray_transport::{plan, Config, LimitKind, Pipeline, PlannerKind, TransportRequest};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median wall time of `f` over `runs` calls, ms.
fn time_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..runs)
            .map(|_| {
                let t0 = Instant::now();
                f();
                t0.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    )
}

fn main() {
    let planners: Vec<PlannerKind> = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "optimal,sampling".into())
        .split(',')
        .map(|p| p.parse().unwrap_or_else(|e| panic!("{e}")))
        .collect();
    let pipeline = Pipeline::new(Config::default()).expect("shipped config");
    let robot = pipeline.robot();
    let start = robot.start_configuration();
    println!("| object | planner | tray-only duration [s] | limit | peak use / limit | joint | t [s] |");
    println!("|---|---|---|---|---|---|---|");
    for id in ["obj1", "obj2", "obj3"] {
        let resolved = pipeline.resolve(&TransportRequest::new(0.4).with_object_id(id)).expect("request");
        let problem = resolved.problem;
        let conditions = pipeline.joint_conditions(&problem.object).expect("fr3 has dynamics");
        for kind in &planners {
            let p = plan(*kind, &problem).expect("tray plan");
            let jt = robot.joint_trajectory_unchecked(&start, &p.trajectory).expect("path");
            let mut usage: Vec<_> = robot.limit_usage(&jt).into_iter().filter(|u| u.kind != LimitKind::Position).collect();
            usage.extend(conditions.usage(&jt));
            usage.sort_by(|a, b| b.ratio.total_cmp(&a.ratio));
            for u in &usage {
                println!(
                    "| {id} | {kind} | {:.4} | {} | {:.3} | {} | {:.3} |",
                    p.duration(),
                    u.kind.name(),
                    u.ratio,
                    u.joint_number,
                    u.time
                );
            }
        }
    }
    println!("\nPipeline::plan (the fit), 0.4 m from the default start:");
    for kind in &planners {
        for id in ["obj1", "obj2", "obj3"] {
            let request = TransportRequest::new(0.4).with_object_id(id).with_planner(*kind);
            match pipeline.plan(&request) {
                Ok(t) => println!("  {kind} {id}: {:.4} s; {}", t.plan.duration(), t.fit_summary().unwrap_or_default()),
                Err(e) => println!("  {kind} {id}: failed: {e}"),
            }
        }
    }
    if std::env::var("SKIP_TIMING").is_ok() {
        return;
    }
    let runs: usize = std::env::var("RUNS").ok().and_then(|s| s.parse().ok()).unwrap_or(50);
    println!("\nmedian wall time over {runs} runs, ms (sampling):");
    println!("| object | plan + verify | IK conversion, kinematic checks | torque conditions | Pipeline::plan | candidates |");
    println!("|---|---|---|---|---|---|");
    for id in ["obj1", "obj2", "obj3"] {
        let request = TransportRequest::new(0.4).with_object_id(id).with_planner(PlannerKind::Sampling);
        let problem = pipeline.resolve(&request).expect("request").problem;
        let conditions = pipeline.joint_conditions(&problem.object).expect("fr3 has dynamics");
        // The conversion and the conditions timed on the plan the pipeline returns (it passes
        // every check, so nothing stops early).
        let fitted = pipeline.plan(&request).expect("plan");
        let (p, jt) = (&fitted.plan, &fitted.joint_trajectory);
        let t_plan = time_ms(runs, || drop(plan(PlannerKind::Sampling, &problem).expect("plan")));
        let t_ik = time_ms(runs, || drop(robot.joint_trajectory(&start, &p.trajectory)));
        let t_tau = time_ms(runs, || drop(conditions.check(jt)));
        let mut candidates = 0;
        let t_all = time_ms(runs, || candidates = pipeline.plan(&request).expect("plan").limit_scale.map_or(0, |l| l.candidates));
        println!("| {id} | {t_plan:.3} | {t_ik:.3} | {t_tau:.3} | {t_all:.3} | {candidates} |");
        println!("  {}", fitted.summary());
    }
}
