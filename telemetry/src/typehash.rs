//! RIHS01 type hashes (ROS 2 REP-2011), the last segment of rmw_zenoh's key expressions: a
//! SHA-256 of the type's description (its fields and those of every type it uses, default values
//! left out) written as the JSON that `rosidl_generator_type_description` hashes. A ROS 2 (Jazzy
//! or later) subscriber matches its key only when the hash is the one its own build computes.

use crate::schema::{self, Field, Repeat};
use sha2::{Digest, Sha256};
use std::fmt::Write as _;

/// `type_description_interfaces/msg/FieldType` id of a primitive, before any array offset.
fn primitive_id(element: &str, string_bound: u32) -> Option<u32> {
    Some(match element {
        "int8" => 2,
        "uint8" | "char" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        "string" if string_bound > 0 => 21,
        "string" => 17,
        "wstring" if string_bound > 0 => 22,
        "wstring" => 18,
        _ => return None,
    })
}

/// `(type_id, capacity, nested_type_name)` of a field, as `FieldType.msg` numbers them.
fn field_type<'f>(f: &'f Field<'_>) -> (u32, u32, &'f str) {
    let (base, nested) = match primitive_id(&f.element, f.string_bound) {
        Some(id) => (id, ""),
        None => (1, f.element.as_str()),
    };
    match f.repeat {
        Repeat::One => (base, 0, nested),
        Repeat::Array(n) => (base + 48, n, nested),
        Repeat::BoundedSequence(n) => (base + 96, n, nested),
        Repeat::Sequence => (base + 144, 0, nested),
    }
}

/// One `IndividualTypeDescription` as Python's `json.dumps(..., separators=(', ', ': '))` writes it.
fn individual(out: &mut String, ros_type: &str) -> Option<()> {
    write!(out, "{{\"type_name\": \"{ros_type}\", \"fields\": [").ok()?;
    for (i, f) in schema::fields(ros_type)?.iter().enumerate() {
        let (type_id, capacity, nested) = field_type(f);
        let sep = if i == 0 { "" } else { ", " };
        write!(
            out,
            "{sep}{{\"name\": \"{}\", \"type\": {{\"type_id\": {type_id}, \"capacity\": {capacity}, \
             \"string_capacity\": {}, \"nested_type_name\": \"{nested}\"}}}}",
            f.name, f.string_bound
        )
        .ok()?;
    }
    out.push_str("]}");
    Some(())
}

/// The JSON text that is hashed: the type, then the types it uses sorted by name.
fn hashable(ros_type: &str) -> Option<String> {
    let mut referenced = schema::dependencies(ros_type)?;
    referenced.sort_unstable();
    let mut out = String::from("{\"type_description\": ");
    individual(&mut out, ros_type)?;
    out.push_str(", \"referenced_type_descriptions\": [");
    for (i, r) in referenced.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        individual(&mut out, r)?;
    }
    out.push_str("]}");
    Some(out)
}

/// `RIHS01_<sha256 hex>` of `ros_type`; `None` for a type without a known definition.
pub fn rihs01(ros_type: &str) -> Option<String> {
    let digest = Sha256::digest(hashable(ros_type)?.as_bytes());
    Some(format!("RIHS01_{}", hex::encode(digest)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hashes that ROS 2 Jazzy's generated code carries for the standard types (its
    /// `*__description.c` files, `*__EXPECTED_HASH`).
    const ROS_HASHES: [(&str, &str); 11] = [
        ("builtin_interfaces/msg/Time", "b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197"),
        ("std_msgs/msg/Header", "f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01"),
        ("geometry_msgs/msg/Point", "6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881"),
        ("geometry_msgs/msg/Quaternion", "8a765f66778c8ff7c8ab94afcc590a2ed5325a1d9a076ffff38fbce36f458684"),
        ("geometry_msgs/msg/Pose", "d501954e9476cea2996984e812054b68026ae0bfae789d9a10b23daf35cc90fa"),
        ("geometry_msgs/msg/PoseStamped", "10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"),
        ("geometry_msgs/msg/Vector3", "cc12fe83e4c02719f1ce8070bfd14aecd40f75a96696a67a2a1f37f7dbb0765d"),
        ("geometry_msgs/msg/Vector3Stamped", "d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a"),
        ("geometry_msgs/msg/Twist", "9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"),
        ("geometry_msgs/msg/TwistStamped", "5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64"),
        ("sensor_msgs/msg/Imu", "7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b"),
    ];

    #[test]
    fn standard_types_hash_as_ros2_computes_them() {
        for (ros_type, want) in ROS_HASHES {
            assert_eq!(rihs01(ros_type).as_deref(), Some(format!("RIHS01_{want}").as_str()), "{ros_type}");
        }
    }

    #[test]
    fn the_hashed_text_is_pythons_json_layout() {
        assert_eq!(
            hashable("builtin_interfaces/msg/Time").unwrap(),
            "{\"type_description\": {\"type_name\": \"builtin_interfaces/msg/Time\", \"fields\": [\
             {\"name\": \"sec\", \"type\": {\"type_id\": 6, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}, \
             {\"name\": \"nanosec\", \"type\": {\"type_id\": 7, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}]}, \
             \"referenced_type_descriptions\": []}"
        );
    }

    #[test]
    fn arrays_take_the_array_ids_and_every_topic_has_a_hash() {
        let rotor = hashable("quadexec_msgs/msg/RotorCommand").unwrap();
        assert!(rotor.contains("{\"name\": \"rotor_speeds\", \"type\": {\"type_id\": 59, \"capacity\": 4,"), "{rotor}");
        for t in schema::TOPICS {
            assert!(rihs01(t.ros_type).is_some_and(|h| h.len() == 7 + 64), "{}", t.ros_type);
        }
        assert_eq!(rihs01("nope/msg/Nope"), None);
    }
}
