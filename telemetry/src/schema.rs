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
pub const TOPICS: [TopicInfo; 9] = [
    TopicInfo { name: "plant/pose", ros_type: "geometry_msgs/msg/PoseStamped", rate: "1 kHz", what: "plant position (NED, m) and attitude (body FRD → NED)" },
    TopicInfo { name: "plant/twist", ros_type: "geometry_msgs/msg/TwistStamped", rate: "1 kHz", what: "linear: velocity (NED, m/s); angular: body rates p, q, r (FRD, rad/s)" },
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

const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const POINT: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const POSE: &str = "Point position\nQuaternion orientation\n";
const VECTOR3: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const TWIST: &str = "Vector3 linear\nVector3 angular\n";

/// `(type, definition)` of `ros_type` and of every type it uses, depth first.
fn definitions(ros_type: &str) -> Vec<(&'static str, &'static str)> {
    let header = [("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME)];
    let mut d = match ros_type {
        "geometry_msgs/msg/PoseStamped" => vec![("geometry_msgs/PoseStamped", "std_msgs/Header header\nPose pose\n")],
        "geometry_msgs/msg/TwistStamped" => vec![("geometry_msgs/TwistStamped", "std_msgs/Header header\nTwist twist\n")],
        "geometry_msgs/msg/Vector3Stamped" => vec![("geometry_msgs/Vector3Stamped", "std_msgs/Header header\nVector3 vector\n")],
        "quadexec_msgs/msg/AttitudeSetpoint" => vec![("quadexec_msgs/AttitudeSetpoint", include_str!("../msg/AttitudeSetpoint.msg"))],
        "quadexec_msgs/msg/RotorCommand" => vec![("quadexec_msgs/RotorCommand", include_str!("../msg/RotorCommand.msg"))],
        "quadexec_msgs/msg/TaskTiming" => vec![("quadexec_msgs/TaskTiming", include_str!("../msg/TaskTiming.msg"))],
        "quadexec_msgs/msg/TimingSummary" => vec![("quadexec_msgs/TimingSummary", include_str!("../msg/TimingSummary.msg"))],
        "quadexec_msgs/msg/RunEvent" => vec![("quadexec_msgs/RunEvent", include_str!("../msg/RunEvent.msg"))],
        _ => return Vec::new(),
    };
    d.extend(header);
    match ros_type {
        "geometry_msgs/msg/PoseStamped" => {
            d.extend([("geometry_msgs/Pose", POSE), ("geometry_msgs/Point", POINT), ("geometry_msgs/Quaternion", QUATERNION)]);
        }
        "geometry_msgs/msg/TwistStamped" => d.extend([("geometry_msgs/Twist", TWIST), ("geometry_msgs/Vector3", VECTOR3)]),
        "geometry_msgs/msg/Vector3Stamped" => d.push(("geometry_msgs/Vector3", VECTOR3)),
        _ => {}
    }
    d
}

/// The full `ros2msg` schema text of `ros_type`, as MCAP recordings of ROS 2 carry it.
pub fn msg_schema(ros_type: &str) -> Option<String> {
    let d = definitions(ros_type);
    let (_, main) = d.first()?;
    let mut text = (*main).to_owned();
    for (name, body) in &d[1..] {
        text.push_str("================================================================================\n");
        text.push_str(&format!("MSG: {name}\n{body}"));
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
}
