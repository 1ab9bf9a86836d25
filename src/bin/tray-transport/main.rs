//! `tray-transport`: the command-line interface, a thin layer over the library.
//!
//! ```text
//! tray-transport plan --object obj2 --distance 0.4 [--planner sampling|scurve|dp|mpc|optimal] [--config FILE] [--csv FILE] [--json] [--plot FILE.png]
//! tray-transport plan --object obj2 --waypoints "0.3,0,0;0.3,0.3,0" [--blend-radius 0.15] [--csv FILE] [--json]
//! tray-transport compare --object obj2 [--distance 0.4] [--v-target 0.1] [--plot FILE.png] [--csv-dir DIR]
//! tray-transport report [--out-dir docs]
//! ```

mod paths_report;
mod plot;
mod report;

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use nalgebra::Vector3;
use tray_transport::Config;
use tray_transport::{Plan, PlanOptions, PlannerKind, Problem, Task};

#[derive(Parser)]
#[command(name = "tray-transport", version, about = "Plan fast, stable tray transports of an unstable object")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Plan one transport and print a summary (or JSON) and optionally write CSV.
    Plan(PlanArgs),
    /// Plan one task with every planner and compare them side by side.
    Compare(CompareArgs),
    /// Write the results table and figures (paper task for obj1-obj3, distance sweep, Fig. 4).
    Report(ReportArgs),
}

#[derive(clap::Args)]
struct CompareArgs {
    /// Object id from the config.
    #[arg(long, default_value = "")]
    object: String,
    /// Distance to travel (horizontal, +x), m.
    #[arg(long, default_value_t = 0.4)]
    distance: f64,
    /// Also compare the acceleration phases to this speed, m/s (paper Fig. 4 uses 0.1).
    #[arg(long)]
    v_target: Option<f64>,
    /// Planners to compare, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "sampling,dp,optimal,scurve,mpc")]
    planners: Vec<PlannerKind>,
    /// ROS 2 parameters file merged over the shipped config (a partial file is fine).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Write a PNG figure of all trajectories.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Write each planner's trajectory (and acceleration phase) as CSV into this folder.
    #[arg(long)]
    csv_dir: Option<PathBuf>,
}

#[derive(clap::Args)]
struct ReportArgs {
    /// Output folder for results.md and figures/.
    #[arg(long, default_value = "docs")]
    out_dir: PathBuf,
    /// Objects of the results table, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "obj1,obj2,obj3")]
    objects: Vec<String>,
    /// Task distance, m.
    #[arg(long, default_value_t = 0.4)]
    distance: f64,
    /// Sweep distances "from,to,count" (m); count 0 = no sweep.
    #[arg(long, default_value = "0.05,1.5,30", value_parser = parse_vector)]
    sweep: Vector3<f64>,
    /// Object of the sweep and of the Fig. 4 comparison.
    #[arg(long, default_value = "obj2")]
    sweep_object: String,
    /// Target speed of the Fig. 4 comparison, m/s.
    #[arg(long, default_value_t = 0.1)]
    v_target: f64,
    /// Planners, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "sampling,dp,optimal,scurve,mpc")]
    planners: Vec<PlannerKind>,
    /// ROS 2 parameters file merged over the shipped config (a partial file is fine).
    #[arg(long)]
    config: Option<PathBuf>,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    /// Only (re)write the paths section (the last one) of an existing results.md, with its
    /// figures; the other sections stay as they are.
    #[arg(long)]
    paths_only: bool,
}

#[derive(clap::Args)]
struct PlanArgs {
    /// Object id from the config (obj1, obj2, obj3, ...).
    #[arg(long, default_value = "")]
    object: String,
    /// Distance to travel, m.
    #[arg(long, default_value_t = 0.4, allow_hyphen_values = true)]
    distance: f64,
    /// Direction of travel in the base frame, "x,y,z" (any length).
    #[arg(long, default_value = "1,0,0", value_parser = parse_vector, allow_hyphen_values = true)]
    direction: Vector3<f64>,
    /// Planner: sampling, scurve, dp, mpc or optimal.
    #[arg(long, default_value = "sampling")]
    planner: PlannerKind,
    /// ROS 2 parameters file merged over the shipped config (a partial file is fine).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output sample time, s (default: from the config).
    #[arg(long)]
    sample_time: Option<f64>,
    /// Never move the tray backwards (slower start).
    #[arg(long)]
    forbid_backward_motion: bool,
    /// Write the tray trajectory as CSV to this file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Print one JSON object instead of the text summary.
    #[arg(long)]
    json: bool,
    /// Write a PNG figure (translation, rotation, centre of pressure).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// A path instead of --distance/--direction: positions of R from the task frame's origin,
    /// "x,y,z;x,y,z;..." (m); the last is the goal.
    #[arg(long, allow_hyphen_values = true)]
    waypoints: Option<String>,
    /// With --waypoints: how far from a corner the path may turn it, m (0 = stop at every
    /// waypoint with --planner; > 0 = through the corners, sampling law).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    blend_radius: f64,
}

fn parse_waypoints(s: &str) -> Result<Vec<Vector3<f64>>, String> {
    s.split(';').filter(|p| !p.trim().is_empty()).enumerate().map(|(i, p)| parse_vector(p).map_err(|e| format!("--waypoints point {i}: {e}"))).collect()
}

/// `plan --waypoints`: a path plan, summary (text or JSON) and CSV of R's 3-D position and the
/// tilt vector.
fn run_path_plan(args: &PlanArgs, config: &Config, object: tray_transport::ObjectModel, waypoints: &str) -> Result<(), String> {
    use tray_transport::planning::path::{plan_stop_at_waypoints, plan_through_corners};
    let problem = tray_transport::PathProblem {
        object,
        limits: config.limits,
        path: tray_transport::PathTask { start: Vector3::zeros(), waypoints: parse_waypoints(waypoints)?, blend_radius: args.blend_radius },
        sample_time: args.sample_time.unwrap_or(config.sample_time),
    };
    let plan = if args.blend_radius > 0.0 { plan_through_corners(&problem) } else { plan_stop_at_waypoints(args.planner, &problem) }
        .map_err(|e| e.to_string())?;
    if let Some(path) = &args.csv {
        write_path_csv(path, &plan.trajectory, &object).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    let r = &plan.report;
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "planner": if plan.blended { "through_corners" } else { args.planner.name() },
                "blended": plan.blended,
                "duration_s": plan.duration(),
                "planning_time_s": plan.planning_time,
                "cruise_speeds_mps": plan.cruise_speeds,
                "max_tilt_rad": plan.trajectory.max_tilt(),
                "max_speed_mps": plan.trajectory.max_speed(),
                "min_margin": r.min_margin,
                "max_pressure_center_distance_m": r.max_pressure_center_distance,
                "max_friction_use": r.max_friction_use,
                "waypoint_misses_m": r.waypoint_misses,
                "samples": plan.trajectory.samples.len(),
            })
        );
    } else {
        println!(
            "path {}  duration {:.3} s  planning {:.1} ms  max tilt {:.4} rad  max |p| {:.6} m  min margin {:.4}",
            if plan.blended { "through corners" } else { "stop at every waypoint" },
            plan.duration(),
            plan.planning_time * 1e3,
            plan.trajectory.max_tilt(),
            r.max_pressure_center_distance,
            r.min_margin
        );
    }
    Ok(())
}

/// Columns: t, R's position, velocity and acceleration (base frame), the tilt vector and its
/// rate and acceleration, the centre of pressure in the tray's axes.
fn write_path_csv(path: &std::path::Path, tr: &tray_transport::PathTrajectory, object: &tray_transport::ObjectModel) -> std::io::Result<()> {
    let contacts = tray_transport::spatial_contact_along(tr, object);
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "t,x,y,z,vx,vy,vz,ax,ay,az,tilt_x,tilt_y,tilt_rate_x,tilt_rate_y,tilt_acc_x,tilt_acc_y,cop_x,cop_y")?;
    for (s, c) in tr.samples.iter().zip(&contacts) {
        let cols = [
            s.t, s.position.x, s.position.y, s.position.z, s.velocity.x, s.velocity.y, s.velocity.z, s.acceleration.x, s.acceleration.y,
            s.acceleration.z, s.tilt.x, s.tilt.y, s.tilt_rate.x, s.tilt_rate.y, s.tilt_acceleration.x, s.tilt_acceleration.y,
            c.pressure_center.x, c.pressure_center.y,
        ];
        writeln!(f, "{}", cols.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(","))?;
    }
    f.flush()
}

fn parse_vector(s: &str) -> Result<Vector3<f64>, String> {
    let v: Vec<f64> = s.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|e| e.to_string())?;
    match v.as_slice() {
        [x, y, z] => Ok(Vector3::new(*x, *y, *z)),
        _ => Err(format!("expected three comma-separated numbers, got `{s}`")),
    }
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Plan(args) => run_plan(args),
        Command::Compare(args) => run_compare(args),
        Command::Report(args) => run_report(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The shipped configuration, with `--config` merged over it as the node merges a
/// `--params-file` (a partial file changes only what it sets).
fn load_config(path: &Option<PathBuf>) -> Result<Config, String> {
    match path {
        Some(p) => Config::from_params_files(&[p.as_path()]).map_err(|e| e.to_string()),
        None => Ok(Config::default()),
    }
}

fn run_plan(args: PlanArgs) -> Result<(), String> {
    let config = load_config(&args.config)?;
    let object = *config
        .object(&args.object)
        .ok_or_else(|| format!("unknown object `{}` (configured: {})", args.object, config.objects.keys().cloned().collect::<Vec<_>>().join(", ")))?;
    if let Some(w) = &args.waypoints {
        return run_path_plan(&args, &config, object, w);
    }
    let problem = Problem {
        object,
        limits: config.limits,
        task: Task { distance: args.distance, direction: args.direction },
        sample_time: args.sample_time.unwrap_or(config.sample_time),
        options: PlanOptions { forbid_backward_motion: args.forbid_backward_motion, dp_grid: config.dp },
    };
    let plan = report::plan_with_bar(args.planner, &problem, args.json).map_err(|e| e.to_string())?;
    if let Some(path) = &args.csv {
        write_csv(path, &plan.trajectory.samples, plan.trajectory.elevation()).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    if let Some(path) = &args.plot {
        report::trajectory_figure(path, &format!("{} planner, {} m", plan.planner, args.distance), &[&plan], &object, &problem)?;
    }
    let summary = summary_json(&plan);
    if args.json {
        println!("{summary}");
    } else {
        if let Some(m) = &plan.mpc {
            println!(
                "mpc: arrival (transport time) {:.3} s, landing from {:.3} s, {} control steps, per-step solve p50 {:.2} ms p99 {:.2} ms (CPU p50 {} p99 {})",
                m.arrival_time,
                m.landing_start,
                m.control_steps,
                m.solve_time_p50 * 1e3,
                m.solve_time_p99 * 1e3,
                m.solve_cpu_time_p50.map_or("-".into(), |x| format!("{:.2} ms", x * 1e3)),
                m.solve_cpu_time_p99.map_or("-".into(), |x| format!("{:.2} ms", x * 1e3)),
            );
        }
        println!(
            "planner {}  case {}  duration {:.3} s  planning {:.1} us  max tilt {:.4} rad  min margin {:.4} (tipping {:.6} m)",
            plan.planner,
            plan.case.map_or("-".to_string(), |c| c.to_string()),
            plan.duration(),
            plan.planning_time * 1e6,
            plan.trajectory.max_tilt(),
            plan.report.min_margin,
            plan.report.min_tipping_margin
        );
    }
    Ok(())
}

/// The JSON summary: planner, case, duration_s, transport_time_s, planning_time_s,
/// max_tilt_rad, min_margin, ...; for mpc also `mpc` (its [`MpcStats`](tray_transport::planning::mpc::MpcStats)).
fn summary_json(plan: &Plan) -> serde_json::Value {
    serde_json::json!({
        "planner": plan.planner.name(),
        "case": plan.case.map(|c| c.to_string()),
        "duration_s": plan.duration(),
        "transport_time_s": plan.transport_time(),
        "mpc": plan.mpc,
        "planning_time_s": plan.planning_time,
        "max_tilt_rad": plan.trajectory.max_tilt(),
        "min_margin": plan.report.min_margin,
        "min_tipping_margin_m": plan.report.min_tipping_margin,
        "max_friction_use": plan.report.max_friction_use,
        "samples": plan.trajectory.samples.len(),
    })
}

fn run_compare(args: CompareArgs) -> Result<(), String> {
    let config = load_config(&args.config)?;
    let object = *config.object(&args.object).ok_or_else(|| format!("unknown object `{}`", args.object))?;
    let problem = Problem {
        object,
        limits: config.limits,
        task: Task::horizontal(args.distance),
        sample_time: config.sample_time,
        options: PlanOptions { dp_grid: config.dp, ..PlanOptions::default() },
    };
    println!("{:<10} {:>6} {:>13} {:>14} {:>18} {:>11} {:>15}", "planner", "case", "duration [s]", "transport [s]", "planning time [s]", "min margin", "max tilt [rad]");
    let mut plans = Vec::new();
    for kind in &args.planners {
        match report::plan_with_bar(*kind, &problem, false) {
            Ok(p) => {
                println!(
                    "{:<10} {:>6} {:>13.3} {:>14.3} {:>18.6} {:>11.4} {:>15.4}",
                    p.planner.name(),
                    p.case.map_or("-".into(), |c| c.to_string()),
                    p.duration(),
                    p.transport_time(),
                    p.planning_time,
                    p.report.min_margin,
                    p.trajectory.max_tilt()
                );
                if let Some(dir) = &args.csv_dir {
                    std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
                    let path = dir.join(format!("{}.csv", p.planner.name()));
                    write_csv(&path, &p.trajectory.samples, 0.0).map_err(|e| e.to_string())?;
                }
                plans.push(p);
            }
            Err(e) => println!("{:<10} failed: {e}", kind.name()),
        }
    }
    if let Some(v_target) = args.v_target {
        println!("\nacceleration phase to v_target = {v_target} m/s:");
        for (kind, phase) in report::acceleration_phases(&problem, v_target) {
            match phase {
                Ok(samples) => {
                    println!("{:<10} {:>8.3} s", kind.name(), samples.last().map_or(0.0, |s| s.t));
                    if let Some(dir) = &args.csv_dir {
                        std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
                        write_csv(&dir.join(format!("{}_acceleration_phase.csv", kind.name())), &samples, 0.0).map_err(|e| e.to_string())?;
                    }
                }
                Err(e) => println!("{:<10} failed: {e}", kind.name()),
            }
        }
    }
    if let Some(path) = &args.plot {
        let refs: Vec<&Plan> = plans.iter().collect();
        report::trajectory_figure(path, &format!("{} m, {}", args.distance, if args.object.is_empty() { &config.default_object } else { &args.object }), &refs, &object, &problem)?;
    }
    Ok(())
}

fn run_report(args: ReportArgs) -> Result<(), String> {
    let config = load_config(&args.config)?;
    if args.paths_only {
        let fig_dir = args.out_dir.join("figures");
        std::fs::create_dir_all(&fig_dir).map_err(|e| format!("cannot create {}: {e}", fig_dir.display()))?;
        let section = paths_report::paths_section(&config, &args.objects, &fig_dir)?;
        let file = args.out_dir.join("results.md");
        let old = std::fs::read_to_string(&file).unwrap_or_default();
        let kept = old.find(paths_report::SECTION_TITLE).map_or(old.as_str(), |i| &old[..i]);
        std::fs::write(&file, format!("{kept}{section}")).map_err(|e| format!("cannot write {}: {e}", file.display()))?;
        println!("{section}");
        eprintln!("wrote the paths section of {}", file.display());
        return Ok(());
    }
    let (from, to, count) = (args.sweep.x, args.sweep.y, args.sweep.z.max(0.0) as usize);
    let sweep = (0..count).map(|i| if count == 1 { from } else { from + (to - from) * i as f64 / (count - 1) as f64 }).collect();
    let md = report::report(&report::ReportOptions {
        config,
        out_dir: args.out_dir.clone(),
        objects: args.objects,
        distance: args.distance,
        sweep,
        sweep_object: args.sweep_object,
        v_target: args.v_target,
        planners: args.planners,
        quiet: args.quiet,
    })?;
    println!("{md}");
    eprintln!("wrote {}", args.out_dir.join("results.md").display());
    Ok(())
}

/// CSV with t, x, z (horizontal along travel and up, m), theta (rad), then p, v, a, omega, alpha.
fn write_csv(path: &std::path::Path, samples: &[tray_transport::TraySample], elevation: f64) -> std::io::Result<()> {
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    let (sp, cp) = elevation.sin_cos();
    writeln!(out, "t,x,z,theta,p,v,a,jerk,omega,alpha,rotation_jerk")?;
    for s in samples {
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{}",
            s.t, s.p * cp, s.p * sp, s.theta, s.p, s.v, s.a, s.jerk, s.omega, s.alpha, s.rotation_jerk
        )?;
    }
    out.flush()
}
