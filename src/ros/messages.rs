//! Serde mirrors of every ROS 2 message the node sends or receives, in IDL field order.
//!
//! CDR (the DDS wire format) has no field names: a struct is its fields in declaration order,
//! so a mirror whose fields drift from the `.msg`/`.srv`/`.action` files silently corrupts
//! every message. Each mirror is declared through `ros_message!`, which generates the struct
//! *and* its field list ([`RosMessage::fields`]) from the same tokens; the test
//! `tests/interface_mirrors.rs` parses the interface files and compares.

use serde::{Deserialize, Serialize};

/// The ROS type of a message field, as written in a `.msg` file (`float64`, `string`,
/// `geometry_msgs/Pose`, `float64[]`, ...).
pub trait RosField {
    /// The field type as written in IDL (`pkg/Name` for messages of another package).
    fn ros_type() -> String;
}

macro_rules! primitive {
    ($($t:ty => $n:literal),* $(,)?) => {
        $(impl RosField for $t { fn ros_type() -> String { $n.to_string() } })*
    };
}
primitive!(f64 => "float64", f32 => "float32", bool => "bool", u8 => "uint8", i8 => "int8",
    u16 => "uint16", i16 => "int16", u32 => "uint32", i32 => "int32", u64 => "uint64", i64 => "int64", String => "string");

impl<T: RosField> RosField for Vec<T> {
    fn ros_type() -> String {
        format!("{}[]", T::ros_type())
    }
}

/// A message mirror: its full ROS name and its fields in order.
pub trait RosMessage {
    /// Package, e.g. `geometry_msgs`.
    const PACKAGE: &'static str;
    /// Type name, e.g. `Pose` (for service and action parts: `PlanTransport_Request` etc.).
    const NAME: &'static str;
    /// `(field name, IDL type)` in declaration order.
    fn fields() -> Vec<(&'static str, String)>;
}

/// Declares a message mirror: the serde struct (fields in the given order), `Message`,
/// [`RosField`] (so other mirrors can contain it) and [`RosMessage`].
macro_rules! ros_message {
    (
        $(#[$meta:meta])*
        $pkg:literal / $rosname:literal
        pub struct $name:ident { $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty ),* $(,)? }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
        pub struct $name { $( $(#[$fmeta])* pub $field: $ty ),* }

        impl ros2_client::Message for $name {}

        impl RosField for $name {
            fn ros_type() -> String {
                format!("{}/{}", $pkg, $rosname)
            }
        }

        impl RosMessage for $name {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $rosname;
            fn fields() -> Vec<(&'static str, String)> {
                vec![ $( (stringify!($field), <$ty as RosField>::ros_type()) ),* ]
            }
        }
    };
}

// ----- builtin_interfaces ------------------------------------------------------------------

ros_message! {
    /// `builtin_interfaces/Time`.
    "builtin_interfaces" / "Time"
    pub struct Time { pub sec: i32, pub nanosec: u32 }
}

ros_message! {
    /// `builtin_interfaces/Duration`.
    "builtin_interfaces" / "Duration"
    pub struct Duration { pub sec: i32, pub nanosec: u32 }
}

impl Time {
    /// Wall-clock time now.
    pub fn now() -> Time {
        let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        Time { sec: d.as_secs() as i32, nanosec: d.subsec_nanos() }
    }

    /// Seconds since the epoch as f64.
    pub fn as_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

impl Duration {
    /// From seconds (non-negative, rounded to the nanosecond).
    pub fn from_secs_f64(s: f64) -> Duration {
        let total = (s.max(0.0) * 1e9).round() as i64;
        Duration { sec: (total / 1_000_000_000) as i32, nanosec: (total % 1_000_000_000) as u32 }
    }

    /// Seconds as f64.
    pub fn as_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

// ----- std_msgs ----------------------------------------------------------------------------

ros_message! {
    /// `std_msgs/Header`.
    "std_msgs" / "Header"
    pub struct Header { pub stamp: Time, pub frame_id: String }
}

// ----- geometry_msgs -----------------------------------------------------------------------

ros_message! {
    /// `geometry_msgs/Vector3`.
    "geometry_msgs" / "Vector3"
    pub struct Vector3 { pub x: f64, pub y: f64, pub z: f64 }
}

ros_message! {
    /// `geometry_msgs/Point`.
    "geometry_msgs" / "Point"
    pub struct Point { pub x: f64, pub y: f64, pub z: f64 }
}

ros_message! {
    /// `geometry_msgs/Quaternion` (note: the IDL default is w = 1; `Default` here gives 0).
    "geometry_msgs" / "Quaternion"
    pub struct Quaternion { pub x: f64, pub y: f64, pub z: f64, pub w: f64 }
}

ros_message! {
    /// `geometry_msgs/Pose`.
    "geometry_msgs" / "Pose"
    pub struct Pose { pub position: Point, pub orientation: Quaternion }
}

ros_message! {
    /// `geometry_msgs/Twist`.
    "geometry_msgs" / "Twist"
    pub struct Twist { pub linear: Vector3, pub angular: Vector3 }
}

ros_message! {
    /// `geometry_msgs/Accel`.
    "geometry_msgs" / "Accel"
    pub struct Accel { pub linear: Vector3, pub angular: Vector3 }
}

// ----- trajectory_msgs / sensor_msgs -------------------------------------------------------

ros_message! {
    /// `trajectory_msgs/JointTrajectoryPoint`.
    "trajectory_msgs" / "JointTrajectoryPoint"
    pub struct JointTrajectoryPoint {
        pub positions: Vec<f64>,
        pub velocities: Vec<f64>,
        pub accelerations: Vec<f64>,
        pub effort: Vec<f64>,
        pub time_from_start: Duration,
    }
}

ros_message! {
    /// `trajectory_msgs/JointTrajectory`.
    "trajectory_msgs" / "JointTrajectory"
    pub struct JointTrajectory {
        pub header: Header,
        pub joint_names: Vec<String>,
        pub points: Vec<JointTrajectoryPoint>,
    }
}

ros_message! {
    /// `sensor_msgs/JointState`.
    "sensor_msgs" / "JointState"
    pub struct JointState {
        pub header: Header,
        pub name: Vec<String>,
        pub position: Vec<f64>,
        pub velocity: Vec<f64>,
        pub effort: Vec<f64>,
    }
}

// ----- tray_transport/msg ------------------------------------------------------------------

ros_message! {
    /// `tray_transport/MotionLimits`.
    "tray_transport" / "MotionLimits"
    pub struct MotionLimits {
        pub jerk_max: f64,
        pub acceleration_max: f64,
        pub velocity_max: f64,
        pub rotation_jerk_max: f64,
        pub rotation_acceleration_max: f64,
        pub rotation_velocity_max: f64,
        pub tilt_max: f64,
    }
}

ros_message! {
    /// `tray_transport/ObjectModel`.
    "tray_transport" / "ObjectModel"
    pub struct ObjectModel {
        pub height: f64,
        pub radius: f64,
        pub mass: f64,
        pub friction: f64,
        pub pressure_center_offset: f64,
    }
}

ros_message! {
    /// `tray_transport/TraySample`.
    "tray_transport" / "TraySample"
    pub struct TraySample {
        pub time_from_start: f64,
        pub position: f64,
        pub velocity: f64,
        pub acceleration: f64,
        pub jerk: f64,
        pub tilt: f64,
        pub tilt_rate: f64,
        pub tilt_acceleration: f64,
        pub rotation_jerk: f64,
        pub center_position: Point,
        pub center_velocity: Vector3,
        pub center_acceleration: Vector3,
        pub tilt_vector: Vector3,
        pub tilt_vector_rate: Vector3,
        pub tilt_vector_acceleration: Vector3,
    }
}

ros_message! {
    /// `tray_transport/TrayState`.
    "tray_transport" / "TrayState"
    pub struct TrayState {
        pub header: Header,
        pub pose: Pose,
        pub twist: Twist,
        pub accel: Accel,
        pub tilt: f64,
        pub progress: f64,
        pub source: String,
        pub pressure_center_x: f64,
        pub pressure_center_y: f64,
    }
}

ros_message! {
    /// `tray_transport/ObjectState`.
    "tray_transport" / "ObjectState"
    pub struct ObjectState {
        pub header: Header,
        pub object_id: String,
        pub pose: Pose,
        pub pressure_center_offset: f64,
        pub pressure_center_limit: f64,
        pub tipping_margin: f64,
        pub friction_use: f64,
        pub normal_force: f64,
        pub stable: bool,
        pub pressure_center_x: f64,
        pub pressure_center_y: f64,
    }
}

// ----- tray_transport/srv/PlanTransport ----------------------------------------------------

ros_message! {
    /// `tray_transport/srv/PlanTransport` request.
    "tray_transport" / "PlanTransport_Request"
    pub struct PlanTransportRequest {
        pub object_id: String,
        pub distance: f64,
        pub direction: Vector3,
        pub planner: String,
        pub start_joint_positions: Vec<f64>,
        pub use_object: bool,
        pub object: ObjectModel,
        pub use_limits: bool,
        pub limits: MotionLimits,
        pub sample_time: f64,
        pub forbid_backward_motion: bool,
        pub include_tray_samples: bool,
        pub waypoints: Vec<Point>,
        pub blend_radius: f64,
    }
}

ros_message! {
    /// `tray_transport/srv/PlanTransport` response.
    "tray_transport" / "PlanTransport_Response"
    pub struct PlanTransportResponse {
        pub success: bool,
        pub message: String,
        pub trajectory: JointTrajectory,
        pub duration: f64,
        pub planning_time: f64,
        pub planner: String,
        pub trajectory_case: String,
        pub min_margin: f64,
        pub min_tipping_margin: f64,
        pub max_tilt: f64,
        pub tray_samples: Vec<TraySample>,
    }
}

// ----- tray_transport/action/PlanTransport -------------------------------------------------

ros_message! {
    /// `tray_transport/action/PlanTransport` goal.
    "tray_transport" / "PlanTransport_Goal"
    pub struct PlanTransportGoal {
        pub object_id: String,
        pub distance: f64,
        pub direction: Vector3,
        pub planner: String,
        pub start_joint_positions: Vec<f64>,
        pub use_object: bool,
        pub object: ObjectModel,
        pub use_limits: bool,
        pub limits: MotionLimits,
        pub sample_time: f64,
        pub forbid_backward_motion: bool,
        pub include_tray_samples: bool,
        pub preview: bool,
        pub execute: bool,
        pub controller: String,
        pub waypoints: Vec<Point>,
        pub blend_radius: f64,
    }
}

ros_message! {
    /// `tray_transport/action/PlanTransport` result.
    "tray_transport" / "PlanTransport_Result"
    pub struct PlanTransportResult {
        pub success: bool,
        pub message: String,
        pub trajectory: JointTrajectory,
        pub duration: f64,
        pub planning_time: f64,
        pub planner: String,
        pub trajectory_case: String,
        pub min_margin: f64,
        pub min_tipping_margin: f64,
        pub max_tilt: f64,
        pub tray_samples: Vec<TraySample>,
        pub executed: bool,
        pub controller_error_code: i32,
        pub controller_error_string: String,
        pub min_measured_margin: f64,
    }
}

ros_message! {
    /// `tray_transport/action/PlanTransport` feedback.
    "tray_transport" / "PlanTransport_Feedback"
    pub struct PlanTransportFeedback {
        pub phase: String,
        pub progress: f64,
        pub steps_expanded: u64,
        pub elapsed: f64,
        pub margin: f64,
        pub worst_margin: f64,
    }
}

impl PlanTransportGoal {
    /// The goal without `preview`, as the service request (same fields, same order).
    pub fn to_request(&self) -> PlanTransportRequest {
        PlanTransportRequest {
            object_id: self.object_id.clone(),
            distance: self.distance,
            direction: self.direction.clone(),
            planner: self.planner.clone(),
            start_joint_positions: self.start_joint_positions.clone(),
            use_object: self.use_object,
            object: self.object.clone(),
            use_limits: self.use_limits,
            limits: self.limits.clone(),
            sample_time: self.sample_time,
            forbid_backward_motion: self.forbid_backward_motion,
            include_tray_samples: self.include_tray_samples,
            waypoints: self.waypoints.clone(),
            blend_radius: self.blend_radius,
        }
    }
}

impl From<PlanTransportResponse> for PlanTransportResult {
    fn from(r: PlanTransportResponse) -> Self {
        PlanTransportResult {
            success: r.success,
            message: r.message,
            trajectory: r.trajectory,
            duration: r.duration,
            planning_time: r.planning_time,
            planner: r.planner,
            trajectory_case: r.trajectory_case,
            min_margin: r.min_margin,
            min_tipping_margin: r.min_tipping_margin,
            max_tilt: r.max_tilt,
            tray_samples: r.tray_samples,
            ..Default::default()
        }
    }
}

// ----- geometry_msgs / trajectory_msgs multi-DOF (for FollowJointTrajectory) -------------

ros_message! {
    /// `geometry_msgs/Transform`.
    "geometry_msgs" / "Transform"
    pub struct Transform { pub translation: Vector3, pub rotation: Quaternion }
}

ros_message! {
    /// `trajectory_msgs/MultiDOFJointTrajectoryPoint`.
    "trajectory_msgs" / "MultiDOFJointTrajectoryPoint"
    pub struct MultiDofJointTrajectoryPoint {
        pub transforms: Vec<Transform>,
        pub velocities: Vec<Twist>,
        pub accelerations: Vec<Twist>,
        pub time_from_start: Duration,
    }
}

ros_message! {
    /// `trajectory_msgs/MultiDOFJointTrajectory`.
    "trajectory_msgs" / "MultiDOFJointTrajectory"
    pub struct MultiDofJointTrajectory {
        pub header: Header,
        pub joint_names: Vec<String>,
        pub points: Vec<MultiDofJointTrajectoryPoint>,
    }
}

// ----- control_msgs/action/FollowJointTrajectory (jazzy / kilted layout) ------------------
//
// control_msgs 5.x (Jazzy) and 6.x (Kilted): the goal has the component tolerances, the
// feedback has the multi-DOF fields and no `index` fields (newer Rolling adds those, which
// changes the wire layout: not supported).

ros_message! {
    /// `control_msgs/JointTolerance`.
    "control_msgs" / "JointTolerance"
    pub struct JointTolerance { pub name: String, pub position: f64, pub velocity: f64, pub acceleration: f64 }
}

ros_message! {
    /// `control_msgs/JointComponentTolerance`.
    "control_msgs" / "JointComponentTolerance"
    pub struct JointComponentTolerance {
        pub joint_name: String,
        pub component: u16,
        pub position: f64,
        pub velocity: f64,
        pub acceleration: f64,
    }
}

ros_message! {
    /// `control_msgs/action/FollowJointTrajectory` goal.
    "control_msgs" / "FollowJointTrajectory_Goal"
    pub struct FollowJointTrajectoryGoal {
        pub trajectory: JointTrajectory,
        pub multi_dof_trajectory: MultiDofJointTrajectory,
        pub path_tolerance: Vec<JointTolerance>,
        pub component_path_tolerance: Vec<JointComponentTolerance>,
        pub goal_tolerance: Vec<JointTolerance>,
        pub component_goal_tolerance: Vec<JointComponentTolerance>,
        pub goal_time_tolerance: Duration,
    }
}

ros_message! {
    /// `control_msgs/action/FollowJointTrajectory` result.
    "control_msgs" / "FollowJointTrajectory_Result"
    pub struct FollowJointTrajectoryResult { pub error_code: i32, pub error_string: String }
}

ros_message! {
    /// `control_msgs/action/FollowJointTrajectory` feedback.
    "control_msgs" / "FollowJointTrajectory_Feedback"
    pub struct FollowJointTrajectoryFeedback {
        pub header: Header,
        pub joint_names: Vec<String>,
        pub desired: JointTrajectoryPoint,
        pub actual: JointTrajectoryPoint,
        pub error: JointTrajectoryPoint,
        pub multi_dof_joint_names: Vec<String>,
        pub multi_dof_desired: MultiDofJointTrajectoryPoint,
        pub multi_dof_actual: MultiDofJointTrajectoryPoint,
        pub multi_dof_error: MultiDofJointTrajectoryPoint,
    }
}

impl FollowJointTrajectoryResult {
    /// `SUCCESSFUL`.
    pub const SUCCESSFUL: i32 = 0;
    /// `INVALID_GOAL`.
    pub const INVALID_GOAL: i32 = -1;
    /// `INVALID_JOINTS`.
    pub const INVALID_JOINTS: i32 = -2;
    /// `OLD_HEADER_TIMESTAMP`.
    pub const OLD_HEADER_TIMESTAMP: i32 = -3;
    /// `PATH_TOLERANCE_VIOLATED`.
    pub const PATH_TOLERANCE_VIOLATED: i32 = -4;
    /// `GOAL_TOLERANCE_VIOLATED`.
    pub const GOAL_TOLERANCE_VIOLATED: i32 = -5;
}

/// One mirror: `(package, interface kind, name, fields)`. The kind is `msg`, or
/// `srv`/`action` for the parts of a service or an action.
pub type MirrorInfo = (&'static str, &'static str, &'static str, Vec<(&'static str, String)>);

/// Every mirror, for the drift test and tools.
pub fn all_mirrors() -> Vec<MirrorInfo> {
    fn m<T: RosMessage>(kind: &'static str) -> MirrorInfo {
        (T::PACKAGE, kind, T::NAME, T::fields())
    }
    vec![
        m::<Time>("msg"),
        m::<Duration>("msg"),
        m::<Header>("msg"),
        m::<Vector3>("msg"),
        m::<Point>("msg"),
        m::<Quaternion>("msg"),
        m::<Pose>("msg"),
        m::<Twist>("msg"),
        m::<Accel>("msg"),
        m::<JointTrajectoryPoint>("msg"),
        m::<JointTrajectory>("msg"),
        m::<JointState>("msg"),
        m::<MotionLimits>("msg"),
        m::<ObjectModel>("msg"),
        m::<TraySample>("msg"),
        m::<TrayState>("msg"),
        m::<ObjectState>("msg"),
        m::<PlanTransportRequest>("srv"),
        m::<PlanTransportResponse>("srv"),
        m::<PlanTransportGoal>("action"),
        m::<PlanTransportResult>("action"),
        m::<PlanTransportFeedback>("action"),
        m::<Transform>("msg"),
        m::<MultiDofJointTrajectoryPoint>("msg"),
        m::<MultiDofJointTrajectory>("msg"),
        m::<JointTolerance>("msg"),
        m::<JointComponentTolerance>("msg"),
        m::<FollowJointTrajectoryGoal>("action"),
        m::<FollowJointTrajectoryResult>("action"),
        m::<FollowJointTrajectoryFeedback>("action"),
    ]
}
