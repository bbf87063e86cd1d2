//! rmw_zenoh's wire conventions: key expressions `<domain>/<namespace>/<topic>/<type>/<hash>`
//! and the attachment every sample carries (sequence number, source time stamp, publisher id),
//! encoded as rmw_zenoh encodes it with Zenoh's serializer: each key a length-prefixed string,
//! the two numbers little-endian `int64`, the id a length-prefixed 16-byte buffer.
//!
//! The hash segment is the type's RIHS01 hash ([`crate::typehash`]), as rmw_zenoh on Jazzy
//! writes it; `TypeHashNotSupported` (what rmw_zenoh writes when it has none) for a type without
//! a known definition.

/// Where a run's telemetry lives on Zenoh: the first two segments of every key. Every tool takes
/// it as `--domain N --namespace NAME`; a subscriber's namespace `*` is every vehicle of the
/// domain (one segment each: `quad0`, `quad1`, ...).
#[derive(Debug, Clone, clap::Args)]
pub struct Scope {
    /// ROS domain id: the first segment of every key.
    #[arg(long, default_value_t = 0)]
    pub domain: u32,
    /// Namespace: the second segment of every key (`*`: every vehicle of the domain).
    #[arg(long, default_value = "quad0")]
    pub namespace: String,
}

/// A key of [`key`]'s layout, taken apart.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParsedKey<'k> {
    /// The vehicle's namespace, without slashes (empty for none).
    pub namespace: &'k str,
    pub topic: &'k str,
    pub ros_type: String,
}

/// The namespace that stands for every vehicle of a domain.
pub const EVERY_VEHICLE: &str = "*";

impl Scope {
    /// The key expression `<domain>/<namespace>/<below>` (e.g. `**`, `events/**`).
    pub fn selector(&self, below: &str) -> String {
        let ns = self.namespace.trim_matches('/');
        if ns.is_empty() { format!("{}/{below}", self.domain) } else { format!("{}/{ns}/{below}", self.domain) }
    }

    /// [`key`] in this scope.
    pub fn key(&self, topic: &str, ros_type: &str) -> String {
        key(self.domain, &self.namespace, topic, ros_type)
    }

    /// [`parse_key`] in this scope.
    pub fn parse_key<'k>(&self, k: &'k str) -> Option<ParsedKey<'k>> {
        parse_key(k, self.domain, &self.namespace)
    }

    /// Whether this scope spans every vehicle of its domain.
    pub fn is_fleet(&self) -> bool {
        self.namespace.trim_matches('/') == EVERY_VEHICLE
    }
}

/// The ROS 2 topic name of `topic` in namespace `ns`, as recordings and the Foxglove view name
/// their channels: `/quad0/plant/pose`.
pub fn ros_topic(ns: &str, topic: &str) -> String {
    let ns = ns.trim_matches('/');
    if ns.is_empty() { format!("/{topic}") } else { format!("/{ns}/{topic}") }
}

/// The hash segment for a type without a known definition.
pub const NO_TYPE_HASH: &str = "TypeHashNotSupported";

/// The key expression of `topic` (e.g. `plant/pose`) of ROS type `ros_type`.
pub fn key(domain: u32, namespace: &str, topic: &str, ros_type: &str) -> String {
    let ns = namespace.trim_matches('/');
    let prefix = if ns.is_empty() { format!("{domain}") } else { format!("{domain}/{ns}") };
    let hash = crate::typehash::rihs01(ros_type).unwrap_or_else(|| NO_TYPE_HASH.to_owned());
    format!("{prefix}/{topic}/{}/{hash}", crate::schema::dds_type(ros_type))
}

/// Takes a key of [`key`]'s layout apart, whatever its hash segment; `None` for keys of other
/// layouts or outside `domain`/`namespace` ([`EVERY_VEHICLE`]: any one segment).
pub fn parse_key<'k>(k: &'k str, domain: u32, namespace: &str) -> Option<ParsedKey<'k>> {
    let rest = k.strip_prefix(&format!("{domain}/"))?;
    let ns = namespace.trim_matches('/');
    let (namespace, rest) = match ns {
        "" => ("", rest),
        EVERY_VEHICLE => rest.split_once('/')?,
        _ => {
            let after = rest.strip_prefix(ns)?.strip_prefix('/')?;
            (&rest[..ns.len()], after)
        }
    };
    let (rest, _hash) = rest.rsplit_once('/')?;
    let (topic, dds) = rest.rsplit_once('/')?;
    let (package, name) = dds.split_once("::msg::dds_::")?;
    Some(ParsedKey { namespace, topic, ros_type: format!("{package}/msg/{}", name.strip_suffix('_')?) })
}

fn leb128(out: &mut Vec<u8>, mut n: usize) {
    loop {
        let byte = (n & 0x7f) as u8;
        n >>= 7;
        if n == 0 {
            out.push(byte);
            return;
        }
        out.push(byte | 0x80);
    }
}

fn string(out: &mut Vec<u8>, s: &str) {
    leb128(out, s.len());
    out.extend_from_slice(s.as_bytes());
}

/// The attachment of one sample, written into `out` (cleared first; reuse it across samples).
pub fn attachment(out: &mut Vec<u8>, sequence_number: i64, source_timestamp: i64, source_gid: &[u8; 16]) {
    out.clear();
    string(out, "sequence_number");
    out.extend_from_slice(&sequence_number.to_le_bytes());
    string(out, "source_timestamp");
    out.extend_from_slice(&source_timestamp.to_le_bytes());
    string(out, "source_gid");
    leb128(out, source_gid.len());
    out.extend_from_slice(source_gid);
}

/// Reads an attachment made by [`attachment`] (or by rmw_zenoh): (sequence number, time stamp).
pub fn parse_attachment(b: &[u8]) -> Option<(i64, i64)> {
    let mut pos = 0;
    let mut key = |name: &str| -> Option<i64> {
        let n = *b.get(pos)? as usize;
        let found = b.get(pos + 1..pos + 1 + n)? == name.as_bytes();
        let value = b.get(pos + 1 + n..pos + 9 + n)?;
        pos += 9 + n;
        found.then(|| i64::from_le_bytes(value.try_into().expect("8 bytes")))
    };
    Some((key("sequence_number")?, key("source_timestamp")?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_rmw_zenoh_layout_and_parse_back() {
        let k = key(0, "quad0", "plant/pose", "geometry_msgs/msg/PoseStamped");
        assert_eq!(
            k,
            "0/quad0/plant/pose/geometry_msgs::msg::dds_::PoseStamped_/\
             RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
        );
        let pose = ParsedKey { namespace: "quad0", topic: "plant/pose", ros_type: "geometry_msgs/msg/PoseStamped".to_owned() };
        assert_eq!(parse_key(&k, 0, "quad0"), Some(pose.clone()));
        assert_eq!(parse_key(&k, 0, "*"), Some(pose.clone()), "the fleet's namespace takes any vehicle");
        assert_eq!(parse_key(&k, 1, "quad0"), None);
        assert_eq!(parse_key(&k, 0, "quad"), None, "a namespace is whole segments");
        assert_eq!(parse_key(&key(0, "quad1", "plant/pose", "geometry_msgs/msg/PoseStamped"), 0, "*").map(|p| p.namespace), Some("quad1"));
        let events = key(3, "/", "events", "quadexec_msgs/msg/RunEvent");
        assert!(events.starts_with("3/events/quadexec_msgs::msg::dds_::RunEvent_/RIHS01_"), "{events}");
        assert_eq!(key(0, "q", "x", "nope/msg/Nope"), "0/q/x/nope::msg::dds_::Nope_/TypeHashNotSupported");
        let scope = Scope { domain: 2, namespace: "/".into() };
        assert_eq!(scope.selector("**"), "2/**");
        assert_eq!(Scope { domain: 0, namespace: "quad0".into() }.selector("events/**"), "0/quad0/events/**");
        let unhashed = "0/quad0/events/quadexec_msgs::msg::dds_::RunEvent_/TypeHashNotSupported";
        assert_eq!(parse_key(unhashed, 0, "quad0").map(|p| (p.topic, p.ros_type)), Some(("events", "quadexec_msgs/msg/RunEvent".to_owned())));
        assert_eq!(parse_key("2/events/quadexec_msgs::msg::dds_::RunEvent_/x", 2, "/").map(|p| (p.namespace, p.topic)), Some(("", "events")));
        assert!(Scope { domain: 0, namespace: "*".into() }.is_fleet());
        assert_eq!(Scope { domain: 0, namespace: "*".into() }.selector("plant/pose/**"), "0/*/plant/pose/**");
        assert_eq!(ros_topic("quad1", "plant/pose"), "/quad1/plant/pose");
    }

    #[test]
    fn attachment_bytes_are_zenoh_serializer_layout() {
        let mut out = Vec::new();
        attachment(&mut out, 5, 7, &[9; 16]);
        let mut want = vec![15];
        want.extend(b"sequence_number");
        want.extend(5i64.to_le_bytes());
        want.push(16);
        want.extend(b"source_timestamp");
        want.extend(7i64.to_le_bytes());
        want.push(10);
        want.extend(b"source_gid");
        want.push(16);
        want.extend([9; 16]);
        assert_eq!(out, want);
        assert_eq!(parse_attachment(&out), Some((5, 7)));
        assert_eq!(parse_attachment(&out[..10]), None);
    }
}
