//! `tray-transport`: the command-line interface, a thin layer over the library.
//!
//! ```text
//! tray-transport plan --object obj2 --distance 0.4 [--planner sampling|scurve|dp] [--config FILE] [--csv FILE] [--json]
//! ```

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use nalgebra::Vector3;
use tray_transport::config::Config;
use tray_transport::planning::{plan, Plan, PlanOptions, PlannerKind, Problem, Task};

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
}

#[derive(clap::Args)]
struct PlanArgs {
    /// Object id from the config (obj1, obj2, obj3, ...).
    #[arg(long, default_value = "")]
    object: String,
    /// Distance to travel, m.
    #[arg(long, default_value_t = 0.4)]
    distance: f64,
    /// Direction of travel in the base frame, "x,y,z" (any length).
    #[arg(long, default_value = "1,0,0", value_parser = parse_vector)]
    direction: Vector3<f64>,
    /// Planner: sampling, scurve or dp.
    #[arg(long, default_value = "sampling")]
    planner: PlannerKind,
    /// ROS 2 parameters file (default: the shipped config/tray_transport.yaml).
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
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn load_config(path: &Option<PathBuf>) -> Result<Config, String> {
    match path {
        Some(p) => Config::from_file(p).map_err(|e| e.to_string()),
        None => Ok(Config::default()),
    }
}

fn run_plan(args: PlanArgs) -> Result<(), String> {
    let config = load_config(&args.config)?;
    let object = *config
        .object(&args.object)
        .ok_or_else(|| format!("unknown object `{}` (configured: {})", args.object, config.objects.keys().cloned().collect::<Vec<_>>().join(", ")))?;
    let problem = Problem {
        object,
        limits: config.limits,
        task: Task { distance: args.distance, direction: args.direction },
        sample_time: args.sample_time.unwrap_or(config.sample_time),
        options: PlanOptions { forbid_backward_motion: args.forbid_backward_motion },
    };
    let plan = plan(args.planner, &problem).map_err(|e| e.to_string())?;
    if let Some(path) = &args.csv {
        write_csv(path, &plan).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    let summary = summary_json(&plan);
    if args.json {
        println!("{summary}");
    } else {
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

/// The JSON summary: planner, case, duration_s, planning_time_s, max_tilt_rad, min_margin.
fn summary_json(plan: &Plan) -> serde_json::Value {
    serde_json::json!({
        "planner": plan.planner.name(),
        "case": plan.case.map(|c| c.to_string()),
        "duration_s": plan.duration(),
        "planning_time_s": plan.planning_time,
        "max_tilt_rad": plan.trajectory.max_tilt(),
        "min_margin": plan.report.min_margin,
        "min_tipping_margin_m": plan.report.min_tipping_margin,
        "max_friction_use": plan.report.max_friction_use,
        "samples": plan.trajectory.samples.len(),
    })
}

/// CSV with t, x, z (horizontal along travel and up, m), theta (rad), then p, v, a, omega, alpha.
fn write_csv(path: &PathBuf, plan: &Plan) -> std::io::Result<()> {
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    let phi = plan.trajectory.elevation();
    let (sp, cp) = phi.sin_cos();
    writeln!(out, "t,x,z,theta,p,v,a,jerk,omega,alpha,rotation_jerk")?;
    for s in &plan.trajectory.samples {
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{}",
            s.t, s.p * cp, s.p * sp, s.theta, s.p, s.v, s.a, s.jerk, s.omega, s.alpha, s.rotation_jerk
        )?;
    }
    out.flush()
}
