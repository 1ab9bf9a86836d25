//! The `tray-transport` command line: JSON, CSV, report files, errors.

use std::process::Command;

fn cli() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tray-transport"))
}

fn run_ok(args: &[&str]) -> String {
    let out = cli().args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

fn plan_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["plan", "--json"];
    all.extend_from_slice(args);
    serde_json::from_str(run_ok(&all).trim()).unwrap()
}

#[test]
fn plan_json_reports_the_paper_task() {
    let v = plan_json(&["--object", "obj2", "--distance", "0.4"]);
    assert_eq!(v["planner"], "sampling");
    assert_eq!(v["case"], "C");
    let d = v["duration_s"].as_f64().unwrap();
    assert!((d - 1.164).abs() < 0.0015, "{d}");
    assert!(v["max_tilt_rad"].as_f64().unwrap() <= 0.2);
    assert!(v["min_margin"].as_f64().unwrap() >= -1e-6);
    assert!(v["planning_time_s"].as_f64().unwrap() > 0.0);
    let b = plan_json(&["--object", "obj2", "--planner", "scurve"]);
    assert_eq!(b["case"], serde_json::Value::Null);
    assert_eq!(b["max_tilt_rad"].as_f64().unwrap(), 0.0);
}

#[test]
fn csv_has_the_documented_columns_at_full_precision() {
    let dir = std::env::temp_dir().join(format!("tt_cli_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.csv");
    run_ok(&["plan", "--object", "obj1", "--distance", "0.3", "--csv", path.to_str().unwrap()]);
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..4], &["t", "x", "z", "theta"]);
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    let last = rows.last().unwrap();
    assert_eq!(last[1], 0.3); // x ends exactly at the target
    assert_eq!((last[2], last[3]), (0.0, 0.0));
    assert!((rows[1][0] - 0.001).abs() < 1e-15);
    // Leaning into forward acceleration is positive theta.
    let max_theta = rows.iter().map(|r| r[3]).fold(f64::MIN, f64::max);
    let first_big = rows.iter().find(|r| r[3].abs() > 0.01).unwrap();
    assert!(first_big[3] > 0.0 && max_theta > 0.05);
}

/// Parses the "Paper task" table of results.md into (object, planner) -> columns.
fn table_rows(md: &str) -> Vec<Vec<String>> {
    section_table(md, "## Paper task")
}

/// The body rows (cells trimmed) of the first table with an `object` column after `heading`.
fn section_table(md: &str, heading: &str) -> Vec<Vec<String>> {
    let start = md.find(heading).unwrap();
    md[start..]
        .lines()
        .skip_while(|l| !l.starts_with("| object"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect()
}

#[test]
fn report_writes_figures_and_a_table_matching_plan_json() {
    let dir = std::env::temp_dir().join(format!("tt_report_{}", std::process::id()));
    run_ok(&[
        "report", "--out-dir", dir.to_str().unwrap(), "--distance", "0.1", "--objects", "obj1,obj3",
        "--planners", "sampling,scurve", "--sweep", "0.05,0.2,3", "--quiet",
    ]);
    for f in [
        "results.md",
        "figures/compare_obj1.png",
        "figures/compare_obj3.png",
        "figures/sweep.png",
        "figures/fig4_acceleration_phase.png",
        "figures/paths_top.png",
        "figures/paths_cop.png",
        "figures/paths_durations.png",
    ] {
        let meta = std::fs::metadata(dir.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(meta.len() > if f.ends_with(".png") { 10_000 } else { 500 }, "{f} is only {} bytes", meta.len());
    }
    let png = std::fs::read(dir.join("figures/sweep.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let md = std::fs::read_to_string(dir.join("results.md")).unwrap();
    let rows = table_rows(&md);
    assert_eq!(rows.len(), 4);
    for row in &rows {
        let v = plan_json(&["--object", &row[0], "--distance", "0.1", "--planner", &row[1]]);
        let duration: f64 = row[2].parse().unwrap();
        assert!((duration - v["duration_s"].as_f64().unwrap()).abs() < 5e-4, "{row:?} vs {v}");
        let margin: f64 = row[5].parse().unwrap();
        assert!((margin - v["min_margin"].as_f64().unwrap()).abs() < 5e-5);
        let tilt: f64 = row[6].parse().unwrap();
        assert!((tilt - v["max_tilt_rad"].as_f64().unwrap()).abs() < 5e-5);
        assert_eq!(row[7], v["case"].as_str().unwrap_or("-"));
    }
    // Speed-up column = 1 - sampling / scurve.
    let s: f64 = rows[0][2].parse().unwrap();
    let b: f64 = rows[1][2].parse().unwrap();
    let speedup: f64 = rows[0][3].trim_end_matches(" %").parse().unwrap();
    assert!((speedup - 100.0 * (1.0 - s / b)).abs() < 0.1);
    // The paths section: the four paths for each object, through the corners faster than
    // stopping, the centre of pressure within r0 (docs/paths.md has the numbers).
    let paths = path_rows(&md);
    assert_eq!(paths.len(), 8, "{paths:?}");
    for row in &paths {
        let (stop, through): (f64, f64) = (row[2].parse().unwrap(), row[3].parse().unwrap());
        assert!(through < 0.9 * stop, "{row:?}");
        let (p, r0) = row[6].split_once(" / ").unwrap();
        assert!(p.parse::<f64>().unwrap() <= r0.parse::<f64>().unwrap() + 1e-3, "{row:?}");
    }
    // --paths-only rewrites only that section.
    run_ok(&["report", "--out-dir", dir.to_str().unwrap(), "--objects", "obj3", "--paths-only", "--quiet"]);
    let md2 = std::fs::read_to_string(dir.join("results.md")).unwrap();
    assert_eq!(table_rows(&md2), rows);
    let paths2 = path_rows(&md2);
    assert_eq!(paths2.len(), 4);
    // Everything but the planning time (the last column) is the same.
    let cut = |r: &[Vec<String>]| r.iter().map(|x| x[..7].to_vec()).collect::<Vec<_>>();
    assert_eq!(cut(&paths2), cut(&paths[4..]));
    assert_eq!(md2.matches("## Paths").count(), 1);
}

/// The rows of the paths table of results.md.
fn path_rows(md: &str) -> Vec<Vec<String>> {
    section_table(md, "## Paths")
}

#[test]
fn bad_input_fails_with_a_message_naming_the_field() {
    for (args, needle) in [
        (vec!["plan", "--distance", "-1"], "distance"),
        (vec!["plan", "--distance", "0.4", "--direction", "0,0,0"], "direction"),
        (vec!["plan", "--object", "nope"], "unknown object"),
        (vec!["plan", "--planner", "fast"], "planner"),
        (vec!["plan", "--sample-time", "0"], "sample_time"),
    ] {
        let out = cli().args(&args).output().unwrap();
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// `--config` merges a partial parameters file over the shipped one, as the node's
/// `--params-file` does: a file that sets only `limits.velocity_max` slows the plan down and
/// keeps every other value; a file without the node's section is refused, naming it.
#[test]
fn a_partial_config_file_changes_only_what_it_sets() {
    let dir = std::env::temp_dir().join(format!("tt_cli_partial_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let partial = dir.join("slow.yaml");
    std::fs::write(&partial, "tray_transport_node:\n  ros__parameters:\n    limits:\n      velocity_max: 0.3\n").unwrap();
    let fast = plan_json(&["--object", "obj2", "--distance", "0.4"]);
    let slow = plan_json(&["--object", "obj2", "--distance", "0.4", "--config", partial.to_str().unwrap()]);
    let (d_fast, d_slow) = (fast["duration_s"].as_f64().unwrap(), slow["duration_s"].as_f64().unwrap());
    // At most 0.3 m/s over 0.4 m: at least 1.33 s, against 1.164 s at 0.6 m/s.
    assert!(d_slow > 1.33 && d_slow > d_fast + 0.1, "{d_slow} vs {d_fast}");
    let csv = dir.join("slow.csv");
    run_ok(&["plan", "--object", "obj2", "--distance", "0.4", "--config", partial.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<f64>> = text.lines().skip(1).map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    let v_peak = rows.windows(2).map(|w| (w[1][1] - w[0][1]) / (w[1][0] - w[0][0])).fold(0.0f64, f64::max);
    assert!(v_peak <= 0.3 + 1e-6 && v_peak > 0.29, "peak speed {v_peak}");
    let wrong = dir.join("wrong.yaml");
    std::fs::write(&wrong, "other_node:\n  ros__parameters:\n    sample_time: 0.002\n").unwrap();
    let out = cli().args(["plan", "--config", wrong.to_str().unwrap()]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("tray_transport_node") && err.contains("wrong.yaml"), "{err}");
}

#[test]
fn plan_waypoints_through_corners_beats_stopping_and_writes_the_3d_csv() {
    let through = plan_json(&["--object", "obj2", "--waypoints", "0.3,0,0;0.3,0.3,0", "--blend-radius", "0.15"]);
    let stop = plan_json(&["--object", "obj2", "--waypoints", "0.3,0,0;0.3,0.3,0"]);
    assert_eq!(through["blended"], true);
    assert_eq!(stop["blended"], false);
    let (t, s) = (through["duration_s"].as_f64().unwrap(), stop["duration_s"].as_f64().unwrap());
    assert!(t <= 0.8 * s, "{t} vs {s}");
    assert!(through["max_pressure_center_distance_m"].as_f64().unwrap() <= 0.006 + 1e-9);
    let dir = std::env::temp_dir().join(format!("tt_cli_path_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("p.csv");
    run_ok(&["plan", "--object", "obj2", "--waypoints", "0.3,0,0;0.3,0.3,0", "--blend-radius", "0.15", "--csv", path.to_str().unwrap()]);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..4], &["t", "x", "y", "z"]);
    assert_eq!(&header[10..12], &["tilt_x", "tilt_y"]);
    assert_eq!(header.last(), Some(&"cop_y"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), through["samples"].as_u64().unwrap() as usize);
    let last = rows.last().unwrap();
    assert!((last[1] - 0.3).abs() < 1e-9 && (last[2] - 0.3).abs() < 1e-9 && last[3].abs() < 1e-12);
    // Both tilt components are used, and the centre of pressure stays in the disc.
    assert!(rows.iter().any(|r| r[10].abs() > 0.02) && rows.iter().any(|r| r[11].abs() > 0.02));
    assert!(rows.iter().all(|r| (r[16] * r[16] + r[17] * r[17]).sqrt() <= 0.006 + 1e-9));
    // Bad input names the field.
    let out = cli().args(["plan", "--waypoints", "0.3,0,0;0.3,0,0", "--blend-radius", "0.1"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("waypoints[1]"), "{}", String::from_utf8_lossy(&out.stderr));
}
