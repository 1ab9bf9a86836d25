//! `compare` and `report`: the paper's comparison from the project's own code
//! (figures, a results table, a distance sweep, the Fig. 4 acceleration-phase comparison).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use tray_transport::Config;
use tray_transport::physics::ObjectModel;
use tray_transport::{Error, Plan, PlanOptions, PlannerKind, Problem, Task, plan_with_progress};
use tray_transport::planning::{dp, sampling};
use tray_transport::TraySample;
use tray_transport::contact_along;

use crate::plot::{self, Limit, Panel, Series};

/// Plans with a progress bar on stderr (shown for planners that report progress).
pub fn plan_with_bar(kind: PlannerKind, problem: &Problem, quiet: bool) -> Result<Plan, Error> {
    let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new(1000) };
    bar.set_style(ProgressStyle::with_template("{msg:>10} [{bar:40}] {percent:>3}% {elapsed}").unwrap().progress_chars("=> "));
    bar.set_message(kind.name());
    let result = plan_with_progress(kind, problem, &mut |p| {
        bar.set_position((p.fraction * 1000.0) as u64);
        true
    });
    bar.finish_and_clear();
    result
}

pub fn color(kind: PlannerKind) -> plotters::style::RGBColor {
    match kind {
        PlannerKind::Sampling => plot::SAMPLING,
        PlannerKind::Dp => plot::DP,
        PlannerKind::Scurve => plot::SCURVE,
        PlannerKind::Mpc => plot::MPC,
        PlannerKind::Optimal => plot::OPTIMAL,
    }
}

fn series(label: &str, kind: PlannerKind, samples: &[TraySample], f: impl Fn(&TraySample) -> f64) -> Series {
    Series { label: label.to_string(), color: color(kind), points: samples.iter().map(|s| (s.t, f(s))).collect() }
}

fn panel(title: &str, y_label: &str, series: Vec<Series>, limits: Vec<Limit>) -> Panel {
    Panel { title: title.into(), x_label: "time t [s]".into(), y_label: y_label.into(), series, limits, markers: false }
}

fn symmetric(label: &str, value: f64, color: plotters::style::RGBColor) -> Vec<Limit> {
    vec![Limit { label: format!("+/-{label}"), value, color }, Limit { label: String::new(), value: -value, color }]
}

/// The figure of one task: translation, rotation and centre of pressure of each plan.
pub fn trajectory_figure(path: &Path, title: &str, plans: &[&Plan], object: &ObjectModel, problem: &Problem) -> Result<(), String> {
    let per = |f: &dyn Fn(&TraySample) -> f64| -> Vec<Series> {
        plans.iter().map(|p| series(p.planner.name(), p.planner, &p.trajectory.samples, f)).collect()
    };
    let l = &problem.limits;
    let cop: Vec<Series> = plans
        .iter()
        .map(|p| {
            let c = contact_along(&p.trajectory, object);
            Series {
                label: p.planner.name().into(),
                color: color(p.planner),
                points: p.trajectory.samples.iter().zip(c).map(|(s, c)| (s.t, c.pressure_center_offset * 1000.0)).collect(),
            }
        })
        .collect();
    let mut cop_limits = symmetric(&format!("r0 = {} mm", object.pressure_center_offset * 1000.0), object.pressure_center_offset * 1000.0, plot::LIMIT);
    cop_limits.extend(symmetric(&format!("r = {} mm (edge)", object.radius * 1000.0), object.radius * 1000.0, plot::EDGE));
    let panels = vec![
        panel("position p along the direction", "p [m]", per(&|s| s.p), vec![Limit { label: format!("target {} m", problem.task.distance), value: problem.task.distance, color: plot::LIMIT }]),
        panel("tilt theta (leaning into the motion > 0)", "theta [rad]", per(&|s| s.theta), symmetric(&format!("theta_max = {} rad", l.tilt_max), l.tilt_max, plot::LIMIT)),
        panel("velocity v", "v [m/s]", per(&|s| s.v), symmetric(&format!("v_max = {} m/s", l.velocity_max), l.velocity_max, plot::LIMIT)),
        panel("tilt rate omega", "omega [rad/s]", per(&|s| s.omega), Vec::new()),
        panel("acceleration a", "a [m/s^2]", per(&|s| s.a), Vec::new()),
        panel("tilt acceleration alpha", "alpha [rad/s^2]", per(&|s| s.alpha), symmetric(&format!("alpha_rm = {} rad/s^2", l.rotation_acceleration_max), l.rotation_acceleration_max, plot::LIMIT)),
        panel("centre-of-pressure offset s", "s [mm]", cop, cop_limits),
    ];
    plot::render(path, title, &panels, 2)
}

/// One row of the results table.
pub struct Row {
    pub object: String,
    pub planner: PlannerKind,
    pub outcome: Result<Plan, Error>,
}

fn fmt_row(row: &Row, baseline: Option<f64>) -> String {
    match &row.outcome {
        Ok(p) => {
            let speedup = match (row.planner, baseline) {
                (PlannerKind::Scurve, _) | (_, None) => "-".to_string(),
                (_, Some(b)) => format!("{:.1} %", 100.0 * (1.0 - p.transport_time() / b)),
            };
            format!(
                "| {} | {} | {:.3} | {} | {:.6} | {:.4} | {:.4} | {} |",
                row.object,
                row.planner,
                p.transport_time(),
                speedup,
                p.planning_time,
                no_negative_zero(p.report.min_margin),
                p.trajectory.max_tilt(),
                p.case.map_or("-".into(), |c| c.to_string())
            )
        }
        Err(e) => format!("| {} | {} | n/a | - | - | - | - | {} |", row.object, row.planner, e.to_string().replace('|', "/")),
    }
}

/// Rounding noise at the stability boundary (|margin| < 1e-9) printed as 0.
fn no_negative_zero(x: f64) -> f64 {
    if x.abs() < 1e-9 {
        0.0
    } else {
        x
    }
}

/// Markdown table: duration, speed-up over the level S-curve, planning time, margin, tilt, case.
pub fn results_table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| object | planner | transport time [s] | speed-up vs scurve | planning time [s] | min margin | max tilt [rad] | case |\n|---|---|---|---|---|---|---|---|\n",
    );
    for row in rows {
        let baseline = rows
            .iter()
            .find(|r| r.object == row.object && r.planner == PlannerKind::Scurve)
            .and_then(|r| r.outcome.as_ref().ok().map(|p| p.transport_time()));
        out.push_str(&fmt_row(row, baseline));
        out.push('\n');
    }
    out
}

/// The paper's ratios (Sec. V, Fig. 7, obj2 on its robot) beside ours.
const PAPER_VS_MPC: f64 = 59.0;
const PAPER_VS_SCURVE: f64 = 20.7;

/// The MPC comparison of paper Fig. 7: transport times, the sampling planner's advantage over
/// the MPC and the level S-curve next to the paper's, and the MPC's arrival, landing and solve times.
pub fn mpc_comparison(rows: &[Row]) -> String {
    let find = |object: &str, kind: PlannerKind| {
        rows.iter().find(|r| r.object == object && r.planner == kind).and_then(|r| r.outcome.as_ref().ok())
    };
    let mut objects: Vec<&str> = Vec::new();
    for r in rows {
        if !objects.contains(&r.object.as_str()) {
            objects.push(&r.object);
        }
    }
    let load = std::fs::read_to_string("/proc/loadavg").map_or("unknown".into(), |l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "));
    let mut out = format!(
        "## The paper's comparison (Fig. 7): sampling vs MPC and vs level S-curve\n\n\
         Transport times; `faster` = 1 - sampling / other, the paper's measure (its numbers are for obj2 on its robot). \
         The MPC is upright's balancing controller run in closed loop on the tray model (translation and tilt, not a whole arm; \
         upright's cost weights, a 2 s horizon of 0.1 s intervals after a first 10 ms one, one QP every 10 ms): its transport time is the arrival, \
         the moment it enters for good the set within 1 mm and 1 mm/s of the goal, |a| <= 0.01 m/s^2, level within 1 mrad; \
         its plan then goes on to land exactly on the goal (`plan end`). Solve time = building and solving the step's QP \
         (Clarabel), per control step, wall clock and CPU time of the planning thread; the budget is the 10 ms control period. \
         The wall clock includes the time other processes held the core: load average {load} when this was written.\n\n\
         | object | sampling [s] | mpc [s] | level S-curve [s] | sampling vs MPC | paper | sampling vs S-curve | paper | mpc plan end [s] | mpc solve p50 / p99 [ms] | CPU p50 / p99 [ms] |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let pct = |a: f64, b: f64| format!("{:.1} %", 100.0 * (1.0 - a / b));
    let ms = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{:.2}", x * 1e3));
    for object in objects {
        let (s, m, c) = (find(object, PlannerKind::Sampling), find(object, PlannerKind::Mpc), find(object, PlannerKind::Scurve));
        let time = |p: Option<&Plan>| p.map_or("n/a".to_string(), |p| format!("{:.3}", p.transport_time()));
        let ratio = |other: Option<&Plan>| match (s, other) {
            (Some(s), Some(o)) => pct(s.transport_time(), o.transport_time()),
            _ => "-".into(),
        };
        let paper = |x: f64| if object == "obj2" { format!("{x:.1} %") } else { "-".into() };
        let stats = m.and_then(|p| p.mpc.as_ref());
        let _ = writeln!(
            out,
            "| {object} | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} | {} / {} |",
            time(s),
            time(m),
            time(c),
            ratio(m),
            paper(PAPER_VS_MPC),
            ratio(c),
            paper(PAPER_VS_SCURVE),
            m.map_or("-".into(), |p| format!("{:.3}", p.duration())),
            ms(stats.map(|x| x.solve_time_p50)),
            ms(stats.map(|x| x.solve_time_p99)),
            ms(stats.and_then(|x| x.solve_cpu_time_p50)),
            ms(stats.and_then(|x| x.solve_cpu_time_p99)),
        );
    }
    out
}

/// Options of `report`.
pub struct ReportOptions {
    pub config: Config,
    pub out_dir: PathBuf,
    pub objects: Vec<String>,
    pub distance: f64,
    pub sweep: Vec<f64>,
    pub sweep_object: String,
    pub v_target: f64,
    pub planners: Vec<PlannerKind>,
    pub quiet: bool,
}

fn problem_for(config: &Config, object: &ObjectModel, distance: f64) -> Problem {
    Problem {
        object: *object,
        limits: config.limits,
        task: Task::horizontal(distance),
        sample_time: config.sample_time,
        options: PlanOptions { dp_grid: config.dp, ..PlanOptions::default() },
    }
}

/// Writes `results.md` and the figures into `out_dir`; returns the Markdown.
pub fn report(opts: &ReportOptions) -> Result<String, String> {
    let fig_dir = opts.out_dir.join("figures");
    std::fs::create_dir_all(&fig_dir).map_err(|e| format!("cannot create {}: {e}", fig_dir.display()))?;
    let mut md = String::new();
    let _ = writeln!(md, "# Results: tilting tray vs level tray\n");
    let _ = writeln!(
        md,
        "Written by `tray-transport report` from the shipped config (limits of paper Sec. V-A, objects of Table II with the r0 of Fig. 6), task {} m along +x, sample time {} s. Durations are whole samples. `min margin` = min over samples of min((r0-|s|)/r0, 1 - friction use): 0 means the centre of pressure touches r0, as a time-optimal plan should. Planning time is one run on the machine that wrote this file.\n",
        opts.distance, opts.config.sample_time
    );
    let mut rows = Vec::new();
    for id in &opts.objects {
        let object = opts.config.object(id).ok_or_else(|| format!("unknown object `{id}`"))?;
        let problem = problem_for(&opts.config, object, opts.distance);
        let mut plans = Vec::new();
        for &kind in &opts.planners {
            let outcome = plan_with_bar(kind, &problem, opts.quiet);
            if let Ok(p) = &outcome {
                plans.push(p.clone());
            }
            rows.push(Row { object: id.clone(), planner: kind, outcome });
        }
        let refs: Vec<&Plan> = plans.iter().collect();
        let path = fig_dir.join(format!("compare_{id}.png"));
        trajectory_figure(&path, &format!("{id}: {} m, r0 = {} mm", opts.distance, object.pressure_center_offset * 1000.0), &refs, object, &problem)?;
        let _ = writeln!(md, "![{id}](figures/compare_{id}.png)\n");
    }
    let _ = writeln!(md, "## Paper task\n\n{}", results_table(&rows));
    if opts.planners.contains(&PlannerKind::Mpc) {
        let _ = writeln!(md, "{}", mpc_comparison(&rows));
    }
    // Distance sweep.
    if !opts.sweep.is_empty() {
        let object = opts.config.object(&opts.sweep_object).ok_or_else(|| format!("unknown object `{}`", opts.sweep_object))?;
        let mut table = String::from("| distance [m] |");
        for k in &opts.planners {
            let _ = write!(table, " {k} [s] |");
        }
        table.push_str(" sampling case |\n|---|");
        for _ in &opts.planners {
            table.push_str("---|");
        }
        table.push_str("---|\n");
        let mut curves: Vec<Series> = opts.planners.iter().map(|k| Series { label: k.name().into(), color: color(*k), points: Vec::new() }).collect();
        let mut case_points: Vec<Series> = ["A", "B", "C", "D"]
            .iter()
            .zip(plot::CASES)
            .map(|(c, color)| Series { label: format!("sampling case {c}"), color, points: Vec::new() })
            .collect();
        for &d in &opts.sweep {
            let problem = problem_for(&opts.config, object, d);
            let _ = write!(table, "| {d:.3} |");
            let mut case = String::from("-");
            for (i, &kind) in opts.planners.iter().enumerate() {
                match plan_with_bar(kind, &problem, opts.quiet) {
                    Ok(p) => {
                        let _ = write!(table, " {:.3} |", p.transport_time());
                        curves[i].points.push((d, p.transport_time()));
                        if let Some(c) = p.case {
                            case = c.to_string();
                            let idx = (c as usize).min(3);
                            case_points[idx].points.push((d, p.transport_time()));
                        }
                    }
                    Err(_) => table.push_str(" n/a |"),
                }
            }
            let _ = writeln!(table, " {case} |");
        }
        let sweep_panels = vec![
            Panel { title: format!("duration vs distance, {}", opts.sweep_object), x_label: "distance p_t [m]".into(), y_label: "duration [s]".into(), series: curves, limits: vec![], markers: false },
            Panel { title: "sampling planner: case taken".into(), x_label: "distance p_t [m]".into(), y_label: "duration [s]".into(), series: case_points.into_iter().filter(|s| !s.points.is_empty()).collect(), limits: vec![], markers: true },
        ];
        plot::render(&fig_dir.join("sweep.png"), &format!("Distance sweep, {}", opts.sweep_object), &sweep_panels, 2)?;
        let _ = writeln!(md, "## Distance sweep ({})\n\n![sweep](figures/sweep.png)\n\n{table}", opts.sweep_object);
    }
    // Fig. 4: acceleration phase to v_target.
    let object = opts.config.object(&opts.sweep_object).ok_or("unknown object")?;
    let problem = problem_for(&opts.config, object, opts.distance);
    let phases = acceleration_phases(&problem, opts.v_target);
    let mut fig4 = String::from("| planner | acceleration phase [s] | peak speed [m/s] | end speed [m/s] |\n|---|---|---|---|\n");
    let mut th = Vec::new();
    let mut v = Vec::new();
    for (kind, phase) in &phases {
        match phase {
            Ok(samples) => {
                let dur = samples.last().map_or(0.0, |s| s.t);
                let peak = samples.iter().fold(0.0f64, |m, s| m.max(s.v));
                let _ = writeln!(fig4, "| {kind} | {dur:.3} | {peak:.4} | {:.4} |", samples.last().map_or(0.0, |s| s.v));
                th.push(series(kind.name(), *kind, samples, |s| s.theta));
                v.push(series(kind.name(), *kind, samples, |s| s.v));
            }
            Err(e) => {
                let _ = writeln!(fig4, "| {kind} | n/a ({}) | - | - |", e.to_string().replace('|', "/"));
            }
        }
    }
    plot::render(
        &fig_dir.join("fig4_acceleration_phase.png"),
        &format!("Acceleration phase to v_target = {} m/s ({})", opts.v_target, opts.sweep_object),
        &[panel("(a) rotation angle", "theta [rad]", th, vec![]), panel("(b) translation velocity", "v [m/s]", v, vec![Limit { label: format!("v_target = {} m/s", opts.v_target), value: opts.v_target, color: plot::LIMIT }])],
        2,
    )?;
    let _ = writeln!(md, "## Acceleration phase to v_target = {} m/s (paper Fig. 4, {})\n\n![fig4](figures/fig4_acceleration_phase.png)\n\n{fig4}", opts.v_target, opts.sweep_object);
    md.push_str(&crate::paths_report::paths_section(&opts.config, &opts.objects, &fig_dir)?);
    std::fs::write(opts.out_dir.join("results.md"), &md).map_err(|e| format!("cannot write results.md: {e}"))?;
    Ok(md)
}

/// The acceleration phases to `v_target` of the planners that have one (paper Fig. 4).
pub fn acceleration_phases(problem: &Problem, v_target: f64) -> Vec<(PlannerKind, Result<Vec<TraySample>, Error>)> {
    let grid = problem.options.dp_grid;
    vec![
        (PlannerKind::Sampling, sampling::acceleration_phase(problem, v_target).map(|p| p.samples)),
        (PlannerKind::Dp, dp::acceleration_phase(problem, &grid, v_target, &mut |_| true).map(|p| p.samples)),
    ]
}
