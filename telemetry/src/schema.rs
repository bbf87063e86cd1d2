//! The telemetry topics: names (below `<domain>/<namespace>/`), ROS 2 types, rates, and the
//! `.msg` definitions that recordings embed (`ros2msg` schemas, dependencies appended the way
//! ROS 2 bags do).

/// One published topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicInfo {
    pub name: &'static str,
    pub ros_type: &'static str,
    pub rate: &'static str,
    pub what: &'static str,
}

/// Every topic the bridge publishes.
pub const TOPICS: [TopicInfo; 12] = [
    TopicInfo { name: "plant/pose", ros_type: "geometry_msgs/msg/PoseStamped", rate: "1 kHz", what: "plant position (NED, m) and attitude (body FRD → NED)" },
    TopicInfo { name: "plant/twist", ros_type: "geometry_msgs/msg/TwistStamped", rate: "1 kHz", what: "linear: velocity (NED, m/s); angular: body rates p, q, r (FRD, rad/s)" },
    TopicInfo { name: "sensors/imu", ros_type: "sensor_msgs/msg/Imu", rate: "1 kHz, with [sensors]", what: "the IMU sample of each tick (body FRD): gyro (rad/s), accelerometer (m/s²), no orientation" },
    TopicInfo { name: "estimate/pose", ros_type: "geometry_msgs/msg/PoseStamped", rate: "1 kHz, with [estimator]", what: "the estimators' position (NED, m) and attitude (body FRD → NED)" },
    TopicInfo { name: "estimate/twist", ros_type: "geometry_msgs/msg/TwistStamped", rate: "1 kHz, with [estimator]", what: "linear: estimated velocity (NED, m/s); angular: body rates less the estimated gyro bias (FRD, rad/s)" },
    TopicInfo { name: "reference/pose", ros_type: "geometry_msgs/msg/PoseStamped", rate: "200 Hz", what: "the reference the position task flew (NED), yaw as orientation" },
    TopicInfo { name: "control/attitude_setpoint", ros_type: "quadexec_msgs/msg/AttitudeSetpoint", rate: "200 Hz", what: "thrust, roll, pitch, yaw commands, sliding variables, commanded acceleration" },
    TopicInfo { name: "control/rotor_command", ros_type: "quadexec_msgs/msg/RotorCommand", rate: "1 kHz", what: "rotor speed commands (rad/s), mixer saturation" },
    TopicInfo { name: "disturbance", ros_type: "geometry_msgs/msg/Vector3Stamped", rate: "10 Hz", what: "disturbance acceleration (NED, m/s²)" },
    TopicInfo { name: "timing/task", ros_type: "quadexec_msgs/msg/TaskTiming", rate: "1.2 kHz (one per release)", what: "release, start, end, deadline, latencies, flags" },
    TopicInfo { name: "timing/summary", ros_type: "quadexec_msgs/msg/TimingSummary", rate: "1 Hz per task", what: "rate, last, p99, max latency, misses over the last second" },
    TopicInfo { name: "events", ros_type: "quadexec_msgs/msg/RunEvent", rate: "on change", what: "started, joined, lost, fault, stopped (with the final report)" },
];

/// The topic named `name`.
pub fn topic(name: &str) -> Option<&'static TopicInfo> {
    TOPICS.iter().find(|t| t.name == name)
}

/// The DDS-mangled type name rmw_zenoh puts in key expressions:
/// `geometry_msgs/msg/PoseStamped` → `geometry_msgs::msg::dds_::PoseStamped_`.
pub fn dds_type(ros_type: &str) -> String {
    let mut parts: Vec<&str> = ros_type.split('/').collect();
    let name = parts.pop().unwrap_or_default();
    format!("{}::dds_::{name}_", parts.join("::"))
}

/// Every message definition the topics use, by full ROS 2 type name: the standard ones as their
/// packages define them (comments dropped), the project's from `telemetry/msg/`.
const DEFINITIONS: [(&str, &str); 16] = [
    ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec\n"),
    ("std_msgs/msg/Header", "builtin_interfaces/Time stamp\nstring frame_id\n"),
    ("geometry_msgs/msg/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
    ("geometry_msgs/msg/Quaternion", "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"),
    ("geometry_msgs/msg/Pose", "Point position\nQuaternion orientation\n"),
    ("geometry_msgs/msg/PoseStamped", "std_msgs/Header header\nPose pose\n"),
    ("geometry_msgs/msg/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
    ("geometry_msgs/msg/Vector3Stamped", "std_msgs/Header header\nVector3 vector\n"),
    ("geometry_msgs/msg/Twist", "Vector3 linear\nVector3 angular\n"),
    ("geometry_msgs/msg/TwistStamped", "std_msgs/Header header\nTwist twist\n"),
    (
        "sensor_msgs/msg/Imu",
        "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n\
         geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n\
         geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
    ),
    ("quadexec_msgs/msg/AttitudeSetpoint", include_str!("../msg/AttitudeSetpoint.msg")),
    ("quadexec_msgs/msg/RotorCommand", include_str!("../msg/RotorCommand.msg")),
    ("quadexec_msgs/msg/TaskTiming", include_str!("../msg/TaskTiming.msg")),
    ("quadexec_msgs/msg/TimingSummary", include_str!("../msg/TimingSummary.msg")),
    ("quadexec_msgs/msg/RunEvent", include_str!("../msg/RunEvent.msg")),
];

/// The `.msg` text of `ros_type` (`package/msg/Name`).
fn definition(ros_type: &str) -> Option<&'static str> {
    DEFINITIONS.iter().find(|(name, _)| *name == ros_type).map(|(_, body)| *body)
}

/// How a field repeats its element type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Repeat {
    One,
    Array(u32),
    BoundedSequence(u32),
    Sequence,
}

/// One field (not a constant) of a message definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field<'d> {
    pub name: &'d str,
    /// A primitive (`float64`, `string`, …) or a full nested type name (`std_msgs/msg/Header`).
    pub element: String,
    /// The bound of a `string<=N` element; 0 when unbounded.
    pub string_bound: u32,
    pub repeat: Repeat,
}

/// The primitive types of ROS 2 `.msg` files.
const PRIMITIVES: [&str; 15] = [
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
    "string", "wstring",
];

/// The fields of `ros_type`'s definition, in order, nested types resolved to full names (a bare
/// `Pose` is of the same package, `std_msgs/Header` is `std_msgs/msg/Header`).
pub fn fields(ros_type: &str) -> Option<Vec<Field<'static>>> {
    let package = ros_type.split('/').next()?;
    let mut out = Vec::new();
    for line in definition(ros_type)?.lines() {
        let line = line.split('#').next().unwrap_or_default().trim();
        let mut words = line.split_whitespace();
        let (Some(ty), Some(name)) = (words.next(), words.next()) else { continue };
        if name.contains('=') || words.next().is_some_and(|w| w.starts_with('=')) {
            continue; // a constant, not a member
        }
        let (element, repeat) = match ty.split_once('[') {
            None => (ty, Repeat::One),
            Some((e, rest)) => {
                let inside = rest.strip_suffix(']')?;
                let repeat = match inside.strip_prefix("<=") {
                    _ if inside.is_empty() => Repeat::Sequence,
                    Some(n) => Repeat::BoundedSequence(n.parse().ok()?),
                    None => Repeat::Array(inside.parse().ok()?),
                };
                (e, repeat)
            }
        };
        let (element, string_bound) = match element.split_once("<=") {
            Some((e, n)) => (e, n.parse().ok()?),
            None => (element, 0),
        };
        let element = if PRIMITIVES.contains(&element) {
            element.to_owned()
        } else {
            match element.split_once('/') {
                Some((p, n)) => format!("{p}/msg/{n}"),
                None => format!("{package}/msg/{element}"),
            }
        };
        out.push(Field { name, element, string_bound, repeat });
    }
    Some(out)
}

/// Every type `ros_type` uses, directly or not, depth first in the order of first use.
pub fn dependencies(ros_type: &str) -> Option<Vec<&'static str>> {
    fn visit(ros_type: &str, out: &mut Vec<&'static str>) -> Option<()> {
        for f in fields(ros_type)? {
            if PRIMITIVES.contains(&f.element.as_str()) || out.contains(&f.element.as_str()) {
                continue;
            }
            let (name, _) = DEFINITIONS.iter().find(|(n, _)| *n == f.element)?;
            out.push(name);
            visit(name, out)?;
        }
        Some(())
    }
    let mut out = Vec::new();
    visit(ros_type, &mut out)?;
    Some(out)
}

/// The full `ros2msg` schema text of `ros_type`, as MCAP recordings of ROS 2 carry it: its own
/// definition, then each dependency's after a separator line and `MSG: package/Name`.
pub fn msg_schema(ros_type: &str) -> Option<String> {
    let mut text = definition(ros_type)?.to_owned();
    for name in dependencies(ros_type)? {
        text.push_str("================================================================================\n");
        text.push_str(&format!("MSG: {}\n{}", name.replacen("/msg/", "/", 1), definition(name)?));
    }
    Some(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_names_follow_rmw_zenoh() {
        assert_eq!(dds_type("geometry_msgs/msg/PoseStamped"), "geometry_msgs::msg::dds_::PoseStamped_");
        assert_eq!(dds_type("quadexec_msgs/msg/TaskTiming"), "quadexec_msgs::msg::dds_::TaskTiming_");
    }

    #[test]
    fn every_topic_has_a_schema_with_its_dependencies() {
        for t in TOPICS {
            let s = msg_schema(t.ros_type).unwrap_or_else(|| panic!("{}", t.ros_type));
            assert!(s.contains("MSG: std_msgs/Header") && s.contains("MSG: builtin_interfaces/Time"), "{}", t.ros_type);
        }
        assert!(msg_schema("geometry_msgs/msg/PoseStamped").unwrap().contains("MSG: geometry_msgs/Quaternion"));
        assert_eq!(msg_schema("nope/msg/Nope"), None);
    }

    #[test]
    fn fields_resolve_nested_types_and_repeats() {
        let f = fields("quadexec_msgs/msg/RotorCommand").unwrap();
        let names: Vec<_> = f.iter().map(|f| (f.name, f.element.as_str(), f.repeat)).collect();
        assert_eq!(
            names,
            [
                ("header", "std_msgs/msg/Header", Repeat::One),
                ("cycle", "uint64", Repeat::One),
                ("rotor_speeds", "float64", Repeat::Array(4)),
                ("saturated", "bool", Repeat::One),
            ]
        );
        assert_eq!(fields("geometry_msgs/msg/Pose").unwrap()[0].element, "geometry_msgs/msg/Point");
        assert_eq!(
            dependencies("geometry_msgs/msg/PoseStamped").unwrap(),
            [
                "std_msgs/msg/Header",
                "builtin_interfaces/msg/Time",
                "geometry_msgs/msg/Pose",
                "geometry_msgs/msg/Point",
                "geometry_msgs/msg/Quaternion"
            ]
        );
    }
}
