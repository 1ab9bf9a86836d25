//! The Rust message mirrors (`tray_transport::ros::messages`) must match the interface files
//! field for field, in order: CDR has no field names, so a swapped or renamed field would
//! silently corrupt every message on the wire. This test parses `msg/`, `srv/`, `action/`
//! (and the standard ROS 2 definitions the node uses, copied below from ROS 2 Kilted) and
//! compares them with the mirrors' field lists, which the `ros_message!` macro generates from
//! the same tokens as the structs.
#![cfg(feature = "node")]

use std::collections::BTreeMap;
use std::path::Path;

use tray_transport::ros::messages::all_mirrors;

type Fields = Vec<(String, String)>;

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "string", "wstring",
];

/// Parses one message body (one part of a .srv/.action): `(name, normalised type)` in order.
/// Constants (`TYPE NAME=VALUE`) are skipped; default values are ignored.
fn parse_fields(text: &str, package: &str) -> Fields {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut parts = line.split_whitespace();
        let (Some(ty), Some(name)) = (parts.next(), parts.next()) else {
            panic!("cannot parse field line `{line}`");
        };
        if name.contains('=') || parts.clone().next().is_some_and(|p| p.starts_with('=')) {
            continue; // constant
        }
        out.push((name.to_string(), normalise(ty, package)));
    }
    out
}

/// `geometry_msgs/msg/Pose` -> `geometry_msgs/Pose`; `Pose` (same package) -> `pkg/Pose`.
fn normalise(ty: &str, package: &str) -> String {
    let (base, array) = match ty.find('[') {
        Some(i) => (&ty[..i], &ty[i..]),
        None => (ty, ""),
    };
    let base = base.replace("/msg/", "/");
    let base = if base.contains('/') || PRIMITIVES.contains(&base.as_str()) { base } else { format!("{package}/{base}") };
    format!("{base}{array}")
}

/// Splits a .srv / .action file into its parts at `---` lines.
fn parts(text: &str) -> Vec<String> {
    let mut parts = vec![String::new()];
    for line in text.lines() {
        if line.trim() == "---" {
            parts.push(String::new());
        } else {
            let last = parts.last_mut().unwrap();
            last.push_str(line);
            last.push('\n');
        }
    }
    parts
}

/// Standard definitions used by the node (comments stripped), as in ROS 2 Kilted.
const STANDARD: &[(&str, &str, &str)] = &[
    ("builtin_interfaces", "Time", "int32 sec\nuint32 nanosec"),
    ("builtin_interfaces", "Duration", "int32 sec\nuint32 nanosec"),
    ("std_msgs", "Header", "builtin_interfaces/Time stamp\nstring frame_id"),
    ("geometry_msgs", "Vector3", "float64 x\nfloat64 y\nfloat64 z"),
    ("geometry_msgs", "Point", "float64 x\nfloat64 y\nfloat64 z"),
    ("geometry_msgs", "Quaternion", "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1"),
    ("geometry_msgs", "Pose", "Point position\nQuaternion orientation"),
    ("geometry_msgs", "Twist", "Vector3  linear\nVector3  angular"),
    ("geometry_msgs", "Accel", "Vector3  linear\nVector3  angular"),
    (
        "trajectory_msgs",
        "JointTrajectoryPoint",
        "float64[] positions\nfloat64[] velocities\nfloat64[] accelerations\nfloat64[] effort\nbuiltin_interfaces/Duration time_from_start",
    ),
    ("trajectory_msgs", "JointTrajectory", "std_msgs/Header header\nstring[] joint_names\nJointTrajectoryPoint[] points"),
    (
        "sensor_msgs",
        "JointState",
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort",
    ),
    ("geometry_msgs", "Transform", "Vector3 translation\nQuaternion rotation"),
    (
        "trajectory_msgs",
        "MultiDOFJointTrajectoryPoint",
        "geometry_msgs/Transform[] transforms\ngeometry_msgs/Twist[] velocities\ngeometry_msgs/Twist[] accelerations\nbuiltin_interfaces/Duration time_from_start",
    ),
    (
        "trajectory_msgs",
        "MultiDOFJointTrajectory",
        "std_msgs/Header header\nstring[] joint_names\nMultiDOFJointTrajectoryPoint[] points",
    ),
];

/// Every interface definition: `(package, name) -> fields`, for our files and the standard ones.
fn definitions() -> BTreeMap<(String, String), Fields> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut defs = BTreeMap::new();
    for (pkg, name, text) in STANDARD {
        defs.insert((pkg.to_string(), name.to_string()), parse_fields(text, pkg));
    }
    // Our interfaces at the root, and the control_msgs subset the e2e suite builds (the
    // Jazzy/Kilted FollowJointTrajectory the node sends to the controller).
    read_package(&mut defs, root, "tray_transport");
    read_package(&mut defs, &root.join("tests/e2e/control_msgs"), "control_msgs");
    defs
}

/// Reads `msg/`, `srv/`, `action/` of one interface package into `defs`.
fn read_package(defs: &mut BTreeMap<(String, String), Fields>, root: &Path, package: &str) {
    for (dir, suffixes) in [
        ("msg", vec![""]),
        ("srv", vec!["_Request", "_Response"]),
        ("action", vec!["_Goal", "_Result", "_Feedback"]),
    ] {
        let Ok(listing) = std::fs::read_dir(root.join(dir)) else { continue };
        let mut entries: Vec<_> = listing.map(|e| e.unwrap().path()).collect();
        entries.sort();
        for path in entries {
            let stem = path.file_stem().unwrap().to_str().unwrap().to_string();
            let text = std::fs::read_to_string(&path).unwrap();
            let ps = parts(&text);
            assert_eq!(ps.len(), suffixes.len(), "{} has {} parts, expected {}", path.display(), ps.len(), suffixes.len());
            for (part, suffix) in ps.iter().zip(&suffixes) {
                defs.insert((package.into(), format!("{stem}{suffix}")), parse_fields(part, package));
            }
        }
    }
}

/// The differences between a mirror and its definition, as readable lines (empty = equal).
fn diff(mirror: &Fields, def: &Fields) -> Vec<String> {
    let mut out = Vec::new();
    for i in 0..mirror.len().max(def.len()) {
        match (mirror.get(i), def.get(i)) {
            (Some(m), Some(d)) if m == d => {}
            (m, d) => out.push(format!("field {i}: mirror {m:?}, definition {d:?}")),
        }
    }
    out
}

#[test]
fn every_mirror_matches_its_definition_field_for_field() {
    let defs = definitions();
    let mut problems = Vec::new();
    for (pkg, _kind, name, fields) in all_mirrors() {
        let mirror: Fields = fields.into_iter().map(|(n, t)| (n.to_string(), t)).collect();
        match defs.get(&(pkg.to_string(), name.to_string())) {
            None => problems.push(format!("{pkg}/{name}: mirror without a definition")),
            Some(def) => {
                for d in diff(&mirror, def) {
                    problems.push(format!("{pkg}/{name}: {d}"));
                }
            }
        }
    }
    assert!(problems.is_empty(), "mirrors drifted from the interface files:\n{}", problems.join("\n"));
}

#[test]
fn every_interface_file_has_a_mirror() {
    let mirrored: Vec<(String, String)> =
        all_mirrors().into_iter().map(|(p, _, n, _)| (p.to_string(), n.to_string())).collect();
    let missing: Vec<_> = definitions().into_keys().filter(|k| !mirrored.contains(k)).collect();
    assert!(missing.is_empty(), "interfaces without a Rust mirror: {missing:?}");
}

#[test]
fn the_comparison_catches_swapped_renamed_and_retyped_fields() {
    let def = parse_fields("float64 tilt   # rad\nfloat64 progress\nstring source\nint32 A=1", "p");
    assert_eq!(def.len(), 3, "constants are not fields");
    let ok: Fields =
        vec![("tilt".into(), "float64".into()), ("progress".into(), "float64".into()), ("source".into(), "string".into())];
    assert!(diff(&ok, &def).is_empty());
    let mut swapped = ok.clone();
    swapped.swap(0, 1);
    assert_eq!(diff(&swapped, &def).len(), 2);
    let mut retyped = ok.clone();
    retyped[2].1 = "float64".into();
    assert_eq!(diff(&retyped, &def).len(), 1);
    assert_eq!(diff(&ok[..2].to_vec(), &def).len(), 1, "a missing field is caught");
    assert_eq!(normalise("Pose", "geometry_msgs"), "geometry_msgs/Pose");
    assert_eq!(normalise("geometry_msgs/msg/Pose[]", "x"), "geometry_msgs/Pose[]");
    assert_eq!(normalise("float64[]", "x"), "float64[]");
}
