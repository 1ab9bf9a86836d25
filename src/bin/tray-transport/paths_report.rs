//! The `paths` section of `tray-transport report` (issue #15): the fixed path set (an L of
//! 0.3 m + 0.3 m, a U-turn, a 5-waypoint zigzag, a 120 deg arc) through blended corners and
//! stopping at every corner, for each object; figures of the paths from above coloured by
//! speed, the centre-of-pressure traces inside the r0 disc, and the durations.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::Vector3;
use plotters::prelude::*;
use plotters::style::FontStyle;
use tray_transport::planning::path::{plan_stop_at_waypoints, plan_through_corners, PathPlan};
use tray_transport::{spatial_contact_along, Config, PathProblem, PathTask, PlannerKind};

use crate::plot;

/// The section's heading (`report --paths-only` replaces the file from there on).
pub const SECTION_TITLE: &str = "## Paths: through blended corners vs stopping at every corner";

/// Blend radius of the report's paths, m.
pub const BLEND_RADIUS: f64 = 0.15;

/// The report's path set: name and waypoints (from the origin of the task frame), m.
pub fn path_set() -> Vec<(&'static str, Vec<Vector3<f64>>)> {
    let arc = (1..=6)
        .map(|k| {
            let a = 120f64.to_radians() * k as f64 / 6.0;
            Vector3::new(0.25 * a.sin(), 0.25 * (1.0 - a.cos()), 0.0)
        })
        .collect();
    let v = |pts: &[[f64; 2]]| pts.iter().map(|p| Vector3::new(p[0], p[1], 0.0)).collect::<Vec<_>>();
    vec![
        ("L 0.3+0.3 m", v(&[[0.3, 0.0], [0.3, 0.3]])),
        ("U-turn", v(&[[0.3, 0.0], [0.3, 0.15], [0.0, 0.15]])),
        ("zigzag 5", v(&[[0.1, 0.08], [0.2, 0.0], [0.3, 0.08], [0.4, 0.0], [0.5, 0.08]])),
        ("arc 120 deg r 0.25", arc),
    ]
}

struct Case {
    object: String,
    path: &'static str,
    problem: PathProblem,
    stop: PathPlan,
    through: PathPlan,
}

/// Speed colour: blue (at rest) to red (`v_max`).
fn speed_color(v: f64, v_max: f64) -> RGBColor {
    let x = (v / v_max).clamp(0.0, 1.0);
    if x < 0.5 {
        let y = x * 2.0;
        let l = |a: f64, b: f64| (a + (b - a) * y).round() as u8;
        RGBColor(l(40.0, 60.0), l(60.0, 180.0), l(200.0, 80.0))
    } else {
        let y = (x - 0.5) * 2.0;
        let l = |a: f64, b: f64| (a + (b - a) * y).round() as u8;
        RGBColor(l(60.0, 220.0), l(180.0, 40.0), l(80.0, 30.0))
    }
}

fn err(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> String + '_ {
    move |e| format!("plot {}: {e}", path.display())
}

/// The paths from above (x right, y up, equal scales), coloured by speed, with the waypoints.
fn top_view(path: &Path, title: &str, cases: &[&Case], v_max: f64) -> Result<(), String> {
    plot::register_fonts();
    let e = err(path);
    let side = 520u32;
    let root = BitMapBackend::new(path, (side * cases.len() as u32, side + 140)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root.titled(title, ("sans-serif", 26).into_font().style(FontStyle::Bold)).map_err(|x| e(&x))?;
    let (body, bar) = root.split_vertically(side);
    for (case, area) in cases.iter().zip(body.split_evenly((1, cases.len())).iter()) {
        let pts: Vec<Vector3<f64>> = std::iter::once(case.problem.path.start).chain(case.problem.path.waypoints.iter().copied()).collect();
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for p in &pts {
            x0 = x0.min(p.x);
            x1 = x1.max(p.x);
            y0 = y0.min(p.y);
            y1 = y1.max(p.y);
        }
        let span = (x1 - x0).max(y1 - y0) * 1.15 + 0.02;
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{}: {:.2} s (stop {:.2} s)", case.path, case.through.duration(), case.stop.duration()), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(50)
            .build_cartesian_2d((cx - span / 2.0)..(cx + span / 2.0), (cy - span / 2.0)..(cy + span / 2.0))
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .label_style(("sans-serif", 13))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|x| e(&x))?;
        // The polyline (what stopping at every corner follows), thin grey.
        chart
            .draw_series(LineSeries::new(pts.iter().map(|p| (p.x, p.y)), RGBColor(170, 170, 170).stroke_width(1)))
            .map_err(|x| e(&x))?;
        let s = &case.through.trajectory.samples;
        let step = 5;
        let mut k = 0;
        while k + step < s.len() {
            let (a, b) = (&s[k], &s[k + step]);
            let c = speed_color(0.5 * (a.velocity.norm() + b.velocity.norm()), v_max);
            chart
                .draw_series(std::iter::once(PathElement::new(vec![(a.position.x, a.position.y), (b.position.x, b.position.y)], c.stroke_width(4))))
                .map_err(|x| e(&x))?;
            k += step;
        }
        chart.draw_series(pts.iter().map(|p| Circle::new((p.x, p.y), 4, BLACK.filled()))).map_err(|x| e(&x))?;
    }
    // Colour bar.
    let (w, _) = bar.dim_in_pixel();
    let (left, right) = (80i32, w as i32 - 80);
    let n = 60;
    for i in 0..n {
        let xa = left + (right - left) * i / n;
        let xb = left + (right - left) * (i + 1) / n;
        let c = speed_color(v_max * (i as f64 + 0.5) / n as f64, v_max);
        bar.draw(&Rectangle::new([(xa, 20), (xb, 45)], c.filled())).map_err(|x| e(&x))?;
    }
    let font = ("sans-serif", 16).into_font();
    bar.draw(&Text::new("speed 0 m/s".to_string(), (left, 52), font.clone())).map_err(|x| e(&x))?;
    bar.draw(&Text::new(format!("{v_max} m/s (v_max)"), (right - 120, 52), font.clone())).map_err(|x| e(&x))?;
    bar.draw(&Text::new("through corners; grey: the polyline (stop at every corner); dots: start and waypoints".to_string(), (left, 74), font))
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// The centre-of-pressure traces (tray axes, mm) inside the r0 disc, one panel per object.
fn cop_traces(path: &Path, title: &str, groups: &[(&str, f64, Vec<&Case>)]) -> Result<(), String> {
    plot::register_fonts();
    let e = err(path);
    let side = 520u32;
    let root = BitMapBackend::new(path, (side * groups.len() as u32, side + 50)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root.titled(title, ("sans-serif", 26).into_font().style(FontStyle::Bold)).map_err(|x| e(&x))?;
    let colors = [plot::SAMPLING, plot::DP, plot::SCURVE, plot::OPTIMAL];
    for ((object, r0, cases), area) in groups.iter().zip(root.split_evenly((1, groups.len())).iter()) {
        let r = r0 * 1e3;
        let lim = r * 1.2;
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{object}: r0 = {r} mm"), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(50)
            .build_cartesian_2d(-lim..lim, -lim..lim)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("p_x [mm] (tray x)")
            .y_desc("p_y [mm] (tray y)")
            .label_style(("sans-serif", 13))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|x| e(&x))?;
        let circle: Vec<(f64, f64)> = (0..=200).map(|i| std::f64::consts::TAU * i as f64 / 200.0).map(|a| (r * a.cos(), r * a.sin())).collect();
        chart
            .draw_series(LineSeries::new(circle, plot::EDGE.stroke_width(2)))
            .map_err(|x| e(&x))?
            .label("r0 disc")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], plot::EDGE.stroke_width(2)));
        for (case, color) in cases.iter().zip(colors) {
            let contact = spatial_contact_along(&case.through.trajectory, &case.problem.object);
            let pts: Vec<(f64, f64)> = contact.iter().map(|c| (c.pressure_center.x * 1e3, c.pressure_center.y * 1e3)).collect();
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                .map_err(|x| e(&x))?
                .label(case.path)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// Durations through corners (filled) and stopping (open) per path, one colour per object.
fn durations(path: &Path, objects: &[String], cases: &[Case]) -> Result<(), String> {
    plot::register_fonts();
    let e = err(path);
    let root = BitMapBackend::new(path, (1100, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root
        .titled("Durations: through blended corners vs stopping at every corner", ("sans-serif", 26).into_font().style(FontStyle::Bold))
        .map_err(|x| e(&x))?;
    let names: Vec<&str> = path_set().iter().map(|(n, _)| *n).collect();
    let top = cases.iter().fold(0.0f64, |m, c| m.max(c.stop.duration())) * 1.1;
    let mut chart = ChartBuilder::on(&root)
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5f64..(names.len() as f64 + 0.5), 0.0..top)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_labels(names.len() * 2 + 1)
        .x_label_formatter(&|x| {
            let k = x.round();
            if (x - k).abs() < 1e-6 && k >= 1.0 && (k as usize) <= names.len() {
                names[k as usize - 1].to_string()
            } else {
                String::new()
            }
        })
        .y_desc("duration [s]")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|x| e(&x))?;
    let palette = [plot::SAMPLING, plot::DP, plot::SCURVE, plot::OPTIMAL, plot::MPC];
    for (i, id) in objects.iter().enumerate() {
        let color = palette[i % palette.len()];
        let dx = (i as f64 - (objects.len() as f64 - 1.0) / 2.0) * 0.12;
        let mine: Vec<&Case> = cases.iter().filter(|c| &c.object == id).collect();
        chart
            .draw_series(mine.iter().enumerate().map(|(k, c)| Circle::new(((k + 1) as f64 + dx, c.through.duration()), 6, color.filled())))
            .map_err(|x| e(&x))?
            .label(format!("{id} through corners"))
            .legend(move |(x, y)| Circle::new((x + 10, y), 6, color.filled()));
        chart
            .draw_series(mine.iter().enumerate().map(|(k, c)| Circle::new(((k + 1) as f64 + dx, c.stop.duration()), 6, color.stroke_width(2))))
            .map_err(|x| e(&x))?
            .label(format!("{id} stop at corners"))
            .legend(move |(x, y)| Circle::new((x + 10, y), 6, color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// Plans the path set for `objects`, writes the figures into `fig_dir` and returns the
/// Markdown section.
pub fn paths_section(config: &Config, objects: &[String], fig_dir: &Path) -> Result<String, String> {
    let mut cases = Vec::new();
    for id in objects {
        let object = *config.object(id).ok_or_else(|| format!("unknown object `{id}`"))?;
        for (name, waypoints) in path_set() {
            let problem = PathProblem {
                object,
                limits: config.limits,
                path: PathTask { start: Vector3::zeros(), waypoints, blend_radius: BLEND_RADIUS },
                sample_time: config.sample_time,
            };
            let stop = plan_stop_at_waypoints(PlannerKind::Sampling, &problem).map_err(|e| format!("{id} {name}, stop at corners: {e}"))?;
            let through = plan_through_corners(&problem).map_err(|e| format!("{id} {name}, through corners: {e}"))?;
            cases.push(Case { object: id.clone(), path: name, problem, stop, through });
        }
    }
    let mut md = String::new();
    let _ = writeln!(
        md,
        "{SECTION_TITLE}\n\n\
         The issue-15 path set from the origin of the task frame, horizontal, blend radius {BLEND_RADIUS} m, the shipped limits \
         (on a path they bound the norms of the 3-D vectors), sampling planner for the stops. Both plans verified at every sample \
         by `verify_path`; `max |p|` is the through-corners plan's largest centre-of-pressure distance from R. Speed law: \
         docs/paths.md. Planning time: wall time of one `plan_through_corners` call (both speed laws and the stop plan) on the \
         machine that wrote this file, load average {} then.\n",
        std::fs::read_to_string("/proc/loadavg").map_or_else(|_| "unknown".to_string(), |l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
    );
    md.push_str("| object | path | stop at corners [s] | through corners [s] | faster | top speed [m/s] | max \\|p\\| / r0 [mm] | planning [ms] |\n|---|---|---|---|---|---|---|---|\n");
    for c in &cases {
        let _ = writeln!(
            md,
            "| {} | {} | {:.3} | {:.3}{} | {:.1} % | {:.3} | {:.3} / {} | {:.1} |",
            c.object,
            c.path,
            c.stop.duration(),
            c.through.duration(),
            if c.through.blended { "" } else { " (stops)" },
            100.0 * (1.0 - c.through.duration() / c.stop.duration()),
            c.through.trajectory.max_speed(),
            c.through.report.max_pressure_center_distance * 1e3,
            c.problem.object.pressure_center_offset * 1e3,
            c.through.planning_time * 1e3,
        );
    }
    md.push('\n');
    let v_max = config.limits.velocity_max;
    let show = if objects.iter().any(|o| o == "obj2") { "obj2".to_string() } else { objects.first().cloned().unwrap_or_default() };
    let shown: Vec<&Case> = cases.iter().filter(|c| c.object == show).collect();
    if !shown.is_empty() {
        top_view(&fig_dir.join("paths_top.png"), &format!("Through corners, {show}, from above, coloured by speed"), &shown, v_max)?;
        let _ = writeln!(md, "![paths from above](figures/paths_top.png)\n");
    }
    let groups: Vec<(&str, f64, Vec<&Case>)> = objects
        .iter()
        .map(|id| {
            let cs: Vec<&Case> = cases.iter().filter(|c| &c.object == id).collect();
            (id.as_str(), cs.first().map_or(0.0, |c| c.problem.object.pressure_center_offset), cs)
        })
        .collect();
    cop_traces(&fig_dir.join("paths_cop.png"), "Centre of pressure through corners (tray axes) inside the r0 disc", &groups)?;
    let _ = writeln!(md, "![centre of pressure](figures/paths_cop.png)\n");
    durations(&fig_dir.join("paths_durations.png"), objects, &cases)?;
    let _ = writeln!(md, "![durations](figures/paths_durations.png)\n");
    Ok(md)
}
