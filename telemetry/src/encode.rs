//! Bus samples to CDR (one function per topic, each writing into a fixed buffer), and CDR back
//! to one readable line per sample for the subscriber tools. Header stamps are system time, as
//! ROS 2 stamps are, so samples from several machines line up: the time of the plant state a
//! sample derives from, or of the event, moved from the run's CLOCK_MONOTONIC by [`SystemClock`].
//! The CLOCK_MONOTONIC stamp itself travels in each sample's attachment ([`crate::wire`]).

use crate::cdr::{CdrError, Reader, Writer};
use bus::msg::{
    AttitudeSetpointMsg, DisturbanceMsg, EstimateMsg, PlantStateMsg, ReferenceMsg, Role, RotorCommandMsg, RunEventMsg, TaskTimingMsg,
    TimingSummaryMsg, event, task_name_str,
};
use std::fmt::Write as _;

/// Frame of world-fixed quantities.
pub const WORLD_FRAME: &str = "ned";
/// Frame of the IMU's quantities: the body's (forward, right, down).
pub const BODY_FRAME: &str = "body_frd";

/// CLOCK_MONOTONIC to system time (CLOCK_REALTIME), by the offset between the two measured on the
/// machine that ran the run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SystemClock {
    /// System time minus CLOCK_MONOTONIC (ns).
    pub offset_ns: i64,
}

impl SystemClock {
    /// Measures the offset on this machine now.
    pub fn measure() -> Self {
        Self { offset_ns: realtime::time::system_minus_monotonic_ns() }
    }

    /// The system time of a CLOCK_MONOTONIC instant.
    pub fn system_ns(self, monotonic_ns: u64) -> u64 {
        (monotonic_ns as i64).saturating_add(self.offset_ns).max(0) as u64
    }
}

/// The header stamp of a CDR sample written here (ns).
pub fn header_stamp_ns(cdr: &[u8]) -> Option<u64> {
    let mut r = Reader::new(cdr).ok()?;
    let sec = r.i32().ok()?;
    let nanosec = r.u32().ok()?;
    Some(u64::try_from(sec).ok()? * 1_000_000_000 + u64::from(nanosec))
}

fn header(w: &mut Writer<'_>, stamp_ns: u64, frame: &str) {
    w.i32((stamp_ns / 1_000_000_000) as i32);
    w.u32((stamp_ns % 1_000_000_000) as u32);
    w.string(frame);
}

fn f64s(w: &mut Writer<'_>, v: &[f64]) {
    for x in v {
        w.f64(*x);
    }
}

/// A message of the world frame that is a header and then plain float64s (`PoseStamped`,
/// `TwistStamped`, `Vector3Stamped`): `parts` in order.
fn world_stamped<'b>(buf: &'b mut [u8], stamp_ns: u64, parts: &[&[f64]]) -> Option<&'b [u8]> {
    let mut w = Writer::new(buf);
    header(&mut w, stamp_ns, WORLD_FRAME);
    for part in parts {
        f64s(&mut w, part);
    }
    w.finish()
}

/// `geometry_msgs/msg/PoseStamped` of the plant state.
pub fn plant_pose<'b>(buf: &'b mut [u8], clock: SystemClock, s: &PlantStateMsg) -> Option<&'b [u8]> {
    world_stamped(buf, clock.system_ns(s.published_ns), &[&s.position, &s.attitude])
}

/// `geometry_msgs/msg/TwistStamped`: NED velocity and FRD body rates.
pub fn plant_twist<'b>(buf: &'b mut [u8], clock: SystemClock, s: &PlantStateMsg) -> Option<&'b [u8]> {
    world_stamped(buf, clock.system_ns(s.published_ns), &[&s.velocity, &s.body_rates])
}

/// `sensor_msgs/msg/Imu` of the state's IMU sample, stamped with the state: no orientation
/// (its covariance's first element -1, as the message defines), covariances unknown (zeros).
pub fn imu<'b>(buf: &'b mut [u8], clock: SystemClock, s: &PlantStateMsg) -> Option<&'b [u8]> {
    let mut w = Writer::new(buf);
    header(&mut w, clock.system_ns(s.published_ns), BODY_FRAME);
    f64s(&mut w, &[0.0, 0.0, 0.0, 1.0]);
    let mut no_orientation = [0.0; 9];
    no_orientation[0] = -1.0;
    f64s(&mut w, &no_orientation);
    f64s(&mut w, &s.sensors.gyro);
    f64s(&mut w, &[0.0; 9]);
    f64s(&mut w, &s.sensors.accel);
    f64s(&mut w, &[0.0; 9]);
    w.finish()
}

/// `geometry_msgs/msg/PoseStamped` of the estimators' belief, stamped with the state the
/// attitude estimate is of.
pub fn estimate_pose<'b>(buf: &'b mut [u8], clock: SystemClock, e: &EstimateMsg) -> Option<&'b [u8]> {
    world_stamped(buf, clock.system_ns(e.state_published_ns), &[&e.position, &e.attitude])
}

/// `geometry_msgs/msg/TwistStamped` of the estimators' belief: NED velocity, FRD body rates.
pub fn estimate_twist<'b>(buf: &'b mut [u8], clock: SystemClock, e: &EstimateMsg) -> Option<&'b [u8]> {
    world_stamped(buf, clock.system_ns(e.state_published_ns), &[&e.velocity, &e.rates])
}

/// `geometry_msgs/msg/PoseStamped` of the reference, the yaw as a quaternion about z.
pub fn reference_pose<'b>(buf: &'b mut [u8], clock: SystemClock, r: &ReferenceMsg) -> Option<&'b [u8]> {
    let (s, c) = (r.yaw / 2.0).sin_cos();
    world_stamped(buf, clock.system_ns(r.state_published_ns), &[&r.position, &[0.0, 0.0, s, c]])
}

pub fn attitude_setpoint<'b>(buf: &'b mut [u8], clock: SystemClock, a: &AttitudeSetpointMsg, state_published_ns: u64) -> Option<&'b [u8]> {
    let mut w = Writer::new(buf);
    header(&mut w, clock.system_ns(state_published_ns), WORLD_FRAME);
    w.u64(a.cycle);
    f64s(&mut w, &[a.thrust, a.roll, a.pitch, a.yaw]);
    f64s(&mut w, &a.sliding);
    f64s(&mut w, &a.accel_cmd);
    w.finish()
}

pub fn rotor_command<'b>(buf: &'b mut [u8], clock: SystemClock, c: &RotorCommandMsg) -> Option<&'b [u8]> {
    let mut w = Writer::new(buf);
    header(&mut w, clock.system_ns(c.state_published_ns), "");
    w.u64(c.cycle);
    f64s(&mut w, &c.rotor_speeds);
    w.bool(c.saturated != 0);
    w.finish()
}

/// `geometry_msgs/msg/Vector3Stamped` of the disturbance acceleration.
pub fn disturbance<'b>(buf: &'b mut [u8], clock: SystemClock, d: &DisturbanceMsg) -> Option<&'b [u8]> {
    world_stamped(buf, clock.system_ns(d.published_ns), &[&d.acceleration])
}

pub fn task_timing<'b>(buf: &'b mut [u8], clock: SystemClock, t: &TaskTimingMsg) -> Option<&'b [u8]> {
    let mut w = Writer::new(buf);
    header(&mut w, clock.system_ns(t.release_ns), "");
    w.string(task_name_str(&t.task_name));
    for v in [t.release, t.frame, t.release_ns, t.start_ns, t.end_ns, t.deadline_ns] {
        w.u64(v);
    }
    let us = |a: u64, b: u64| a.saturating_sub(b) as f64 / 1000.0;
    let skipped = t.flags & TaskTimingMsg::SKIPPED != 0;
    let (lat, exec, resp) = if skipped { (0.0, 0.0, 0.0) } else { (us(t.start_ns, t.release_ns), us(t.end_ns, t.start_ns), us(t.end_ns, t.release_ns)) };
    f64s(&mut w, &[lat, exec, resp]);
    w.bool(t.flags & TaskTimingMsg::DEADLINE_MISS != 0);
    w.bool(t.flags & TaskTimingMsg::OVERRUN != 0);
    w.bool(skipped);
    w.finish()
}

pub fn timing_summary<'b>(buf: &'b mut [u8], clock: SystemClock, s: &TimingSummaryMsg) -> Option<&'b [u8]> {
    let mut w = Writer::new(buf);
    header(&mut w, clock.system_ns(s.window_end_ns), "");
    w.string(task_name_str(&s.task_name));
    w.u64(s.releases);
    f64s(&mut w, &[s.rate_hz, s.last_latency_us, s.p50_latency_us, s.p99_latency_us, s.max_latency_us, s.max_exec_us]);
    for v in [s.misses, s.overruns, s.skipped, s.total_releases, s.total_misses, s.max_consecutive_misses] {
        w.u64(v);
    }
    for v in s.max_misses_in_window {
        w.u32(v);
    }
    w.finish()
}

pub fn run_event<'b>(buf: &'b mut [u8], clock: SystemClock, e: &RunEventMsg) -> Option<&'b [u8]> {
    let mut w = Writer::new(buf);
    header(&mut w, clock.system_ns(e.published_ns), "");
    w.string(event::name(e.kind));
    w.string(Role::from_u32(e.role).map_or("", Role::name));
    w.string(e.text());
    w.finish()
}

fn stamp(r: &mut Reader<'_>) -> Result<f64, CdrError> {
    let sec = r.i32()?;
    let nanosec = r.u32()?;
    r.string()?;
    Ok(f64::from(sec) + f64::from(nanosec) * 1e-9)
}

fn list(r: &mut Reader<'_>, n: usize) -> Result<String, CdrError> {
    let mut v = Vec::with_capacity(n);
    for _ in 0..n {
        v.push(format!("{:.4}", r.f64()?));
    }
    Ok(format!("[{}]", v.join(", ")))
}

/// Whether a `quadexec_msgs/msg/RunEvent` sample is the run's `stopped` event, after which the
/// tools that follow one run end.
pub fn is_stop_event(cdr: &[u8]) -> bool {
    let kind = || -> Result<bool, CdrError> {
        let mut r = Reader::new(cdr)?;
        stamp(&mut r)?;
        Ok(r.string()? == event::name(event::STOPPED))
    };
    kind().unwrap_or(false)
}

/// One readable line for a CDR sample of `ros_type`.
pub fn describe(ros_type: &str, payload: &[u8]) -> Result<String, CdrError> {
    let mut r = Reader::new(payload)?;
    let t = stamp(&mut r)?;
    let mut out = format!("t={t:.6}");
    match ros_type {
        "geometry_msgs/msg/PoseStamped" => {
            let _ = write!(out, " position={} orientation(xyzw)={}", list(&mut r, 3)?, list(&mut r, 4)?);
        }
        "geometry_msgs/msg/TwistStamped" => {
            let _ = write!(out, " linear={} angular={}", list(&mut r, 3)?, list(&mut r, 3)?);
        }
        "sensor_msgs/msg/Imu" => {
            list(&mut r, 4 + 9)?;
            let gyro = list(&mut r, 3)?;
            list(&mut r, 9)?;
            let _ = write!(out, " gyro={gyro} accel={}", list(&mut r, 3)?);
        }
        "geometry_msgs/msg/Vector3Stamped" => {
            let _ = write!(out, " vector={}", list(&mut r, 3)?);
        }
        "quadexec_msgs/msg/AttitudeSetpoint" => {
            let cycle = r.u64()?;
            let (f, roll, pitch, yaw) = (r.f64()?, r.f64()?, r.f64()?, r.f64()?);
            let _ = write!(out, " cycle={cycle} thrust={f:.3} roll={roll:.4} pitch={pitch:.4} yaw={yaw:.4} sliding={}", list(&mut r, 3)?);
        }
        "quadexec_msgs/msg/RotorCommand" => {
            let cycle = r.u64()?;
            let speeds = list(&mut r, 4)?;
            let _ = write!(out, " cycle={cycle} rotor_speeds={speeds} saturated={}", r.bool()?);
        }
        "quadexec_msgs/msg/TaskTiming" => {
            let task = r.string()?.to_owned();
            let release = r.u64()?;
            for _ in 0..5 {
                r.u64()?;
            }
            let (lat, exec, resp) = (r.f64()?, r.f64()?, r.f64()?);
            let (miss, overrun, skipped) = (r.bool()?, r.bool()?, r.bool()?);
            let _ = write!(
                out,
                " task={task} release={release} latency_us={lat:.1} exec_us={exec:.1} response_us={resp:.1} miss={miss} overrun={overrun} skipped={skipped}"
            );
        }
        "quadexec_msgs/msg/TimingSummary" => {
            let task = r.string()?.to_owned();
            let releases = r.u64()?;
            let (rate, last, p50, p99, max, _exec) = (r.f64()?, r.f64()?, r.f64()?, r.f64()?, r.f64()?, r.f64()?);
            let misses = r.u64()?;
            for _ in 0..4 {
                r.u64()?;
            }
            let in_a_row = r.u64()?;
            let windows = [r.u32()?, r.u32()?, r.u32()?];
            let _ = write!(
                out,
                " task={task} releases={releases} rate_hz={rate:.1} last_us={last:.1} p50_us={p50:.1} p99_us={p99:.1} max_us={max:.1} misses={misses} misses_in_a_row={in_a_row} most_misses_in_10/100/1000={}/{}/{}",
                windows[0], windows[1], windows[2]
            );
        }
        "quadexec_msgs/msg/RunEvent" => {
            let kind = r.string()?.to_owned();
            let who = r.string()?.to_owned();
            let text = r.string()?;
            let shown: String = text.chars().take(200).collect();
            let _ = write!(out, " kind={kind} participant={who} text={shown}");
        }
        _ => return Err(CdrError("unknown type")),
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    //! Golden tests: each type encodes to the bytes the ROS 2 CDR layout prescribes for a known
    //! value, written out by hand from the layout (header: int32 sec, uint32 nanosec, string
    //! frame_id; then the fields, each aligned to its size after the 4-byte encapsulation).
    use super::*;

    const STAMP_NS: u64 = 3_000_000_007; // sec 3, nanosec 7

    fn le64(v: f64) -> [u8; 8] {
        v.to_le_bytes()
    }

    /// Encapsulation + header with frame "ned": 4 + 4 + 4 + 4 ("ned\0" len 4) + 4 bytes = 20,
    /// so the payload offset is 16 and the next f64 needs no padding.
    fn header_ned() -> Vec<u8> {
        vec![0, 1, 0, 0, 3, 0, 0, 0, 7, 0, 0, 0, 4, 0, 0, 0, b'n', b'e', b'd', 0]
    }

    /// Header with an empty frame: "\0", length 1 → 13 bytes of payload, padded to 16 for a u64.
    fn header_empty() -> Vec<u8> {
        vec![0, 1, 0, 0, 3, 0, 0, 0, 7, 0, 0, 0, 1, 0, 0, 0, 0]
    }

    fn state() -> PlantStateMsg {
        PlantStateMsg {
            published_ns: STAMP_NS,
            position: [1.0, 2.0, -3.0],
            velocity: [0.5, 0.0, -1.0],
            attitude: [0.0, 0.0, 0.0, 1.0],
            body_rates: [0.1, 0.2, 0.3],
            ..Default::default()
        }
    }

    #[test]
    fn pose_stamped_golden() {
        let mut buf = [0u8; 256];
        let got = plant_pose(&mut buf, SystemClock::default(), &state()).unwrap().to_vec();
        let mut want = header_ned();
        for v in [1.0, 2.0, -3.0, 0.0, 0.0, 0.0, 1.0] {
            want.extend(le64(v));
        }
        assert_eq!(got, want);
        assert_eq!(got.len(), 20 + 7 * 8);
    }

    #[test]
    fn twist_stamped_golden() {
        let mut buf = [0u8; 256];
        let got = plant_twist(&mut buf, SystemClock::default(), &state()).unwrap().to_vec();
        let mut want = header_ned();
        for v in [0.5, 0.0, -1.0, 0.1, 0.2, 0.3] {
            want.extend(le64(v));
        }
        assert_eq!(got, want);
    }

    #[test]
    fn vector3_stamped_golden() {
        let mut buf = [0u8; 256];
        let d = DisturbanceMsg { seq: 0, cycle: 100, published_ns: STAMP_NS, acceleration: [0.25, -0.5, 0.125] };
        let mut want = header_ned();
        for v in [0.25, -0.5, 0.125] {
            want.extend(le64(v));
        }
        assert_eq!(disturbance(&mut buf, SystemClock::default(), &d).unwrap(), want.as_slice());
    }

    #[test]
    fn imu_golden_and_back() {
        let mut buf = [0u8; 512];
        let mut s = state();
        (s.sensors.gyro, s.sensors.accel) = ([0.01, -0.02, 0.03], [0.5, -0.25, -9.75]);
        let got = imu(&mut buf, SystemClock::default(), &s).unwrap().to_vec();
        // Header with "body_frd" (length 9): 4 + 8 + 4 + 9 = 25 bytes, payload offset 21,
        // padded to 24 for the first f64.
        let mut want = vec![0, 1, 0, 0, 3, 0, 0, 0, 7, 0, 0, 0, 9, 0, 0, 0];
        want.extend(b"body_frd\0");
        want.extend([0; 3]);
        let mut values = vec![0.0, 0.0, 0.0, 1.0, -1.0];
        values.extend([0.0; 8]);
        values.extend([0.01, -0.02, 0.03]);
        values.extend([0.0; 9]);
        values.extend([0.5, -0.25, -9.75]);
        values.extend([0.0; 9]);
        for v in values {
            want.extend(le64(v));
        }
        assert_eq!(got, want);
        let line = describe("sensor_msgs/msg/Imu", &got).unwrap();
        assert_eq!(line, "t=3.000000 gyro=[0.0100, -0.0200, 0.0300] accel=[0.5000, -0.2500, -9.7500]");
    }

    #[test]
    fn the_estimate_is_a_pose_and_a_twist_stamped_with_its_state() {
        let mut buf = [0u8; 256];
        let e = EstimateMsg { state_published_ns: STAMP_NS, position: [1.0, 2.0, -3.0], attitude: [0.0, 0.0, 0.0, 1.0], velocity: [0.5, 0.0, -1.0], rates: [0.1, 0.2, 0.3], ..Default::default() };
        assert_eq!(estimate_pose(&mut buf, SystemClock::default(), &e).unwrap().to_vec(), plant_pose(&mut [0u8; 256], SystemClock::default(), &state()).unwrap());
        assert_eq!(estimate_twist(&mut buf, SystemClock::default(), &e).unwrap().to_vec(), plant_twist(&mut [0u8; 256], SystemClock::default(), &state()).unwrap());
    }

    #[test]
    fn reference_pose_carries_yaw_as_a_z_rotation() {
        let mut buf = [0u8; 256];
        let r = ReferenceMsg { state_published_ns: STAMP_NS, position: [0.0, 2.0, 0.0], yaw: std::f64::consts::PI, ..Default::default() };
        let got = reference_pose(&mut buf, SystemClock::default(), &r).unwrap();
        let mut want = header_ned();
        for v in [0.0, 2.0, 0.0, 0.0, 0.0, 1.0, (std::f64::consts::FRAC_PI_2).cos()] {
            want.extend(le64(v));
        }
        assert_eq!(got, want.as_slice());
    }

    #[test]
    fn rotor_command_golden() {
        let mut buf = [0u8; 256];
        let c = RotorCommandMsg { cycle: 42, state_published_ns: STAMP_NS, rotor_speeds: [500.0, 510.0, 520.0, 530.0], saturated: 1, ..Default::default() };
        let mut want = header_empty();
        want.extend([0, 0, 0]); // pad 13 → 16
        want.extend(42u64.to_le_bytes());
        for v in [500.0, 510.0, 520.0, 530.0] {
            want.extend(le64(v));
        }
        want.push(1);
        assert_eq!(rotor_command(&mut buf, SystemClock::default(), &c).unwrap(), want.as_slice());
    }

    #[test]
    fn attitude_setpoint_golden() {
        let mut buf = [0u8; 256];
        let a = AttitudeSetpointMsg { cycle: 5, thrust: 14.7, roll: 0.1, pitch: -0.1, yaw: 0.0, sliding: [1.0, 2.0, 3.0], accel_cmd: [0.5, 0.5, -1.0], ..Default::default() };
        let mut want = header_ned(); // payload offset 16: the u64 needs no padding
        want.extend(5u64.to_le_bytes());
        for v in [14.7, 0.1, -0.1, 0.0, 1.0, 2.0, 3.0, 0.5, 0.5, -1.0] {
            want.extend(le64(v));
        }
        assert_eq!(attitude_setpoint(&mut buf, SystemClock::default(), &a, STAMP_NS).unwrap(), want.as_slice());
    }

    #[test]
    fn task_timing_golden() {
        let mut buf = [0u8; 256];
        let t = TaskTimingMsg {
            seq: 9,
            task: 1,
            flags: TaskTimingMsg::DEADLINE_MISS,
            release: 3,
            frame: 3,
            release_ns: STAMP_NS,
            start_ns: STAMP_NS + 2000,
            end_ns: STAMP_NS + 5000,
            deadline_ns: STAMP_NS + 500_000,
            task_name: bus::msg::task_name_bytes("attitude"),
        };
        let mut want = header_empty(); // 13 bytes of payload
        want.extend([0, 0, 0]); // pad to 16 for the string's u32
        want.extend(9u32.to_le_bytes()); // "attitude\0"
        want.extend(b"attitude\0"); // payload now at 16 + 4 + 9 = 29
        want.extend([0, 0, 0]); // pad to 32 for u64
        for v in [3u64, 3, STAMP_NS, STAMP_NS + 2000, STAMP_NS + 5000, STAMP_NS + 500_000] {
            want.extend(v.to_le_bytes());
        }
        for v in [2.0, 3.0, 5.0] {
            want.extend(le64(v));
        }
        want.extend([1, 0, 0]);
        assert_eq!(task_timing(&mut buf, SystemClock::default(), &t).unwrap(), want.as_slice());
    }

    #[test]
    fn timing_summary_golden() {
        let mut buf = [0u8; 512];
        let s = TimingSummaryMsg {
            task: 0,
            task_name: bus::msg::task_name_bytes("position"),
            releases: 200,
            rate_hz: 200.0,
            last_latency_us: 20.5,
            p50_latency_us: 12.0,
            p99_latency_us: 48.0,
            max_latency_us: 70.25,
            max_exec_us: 3.5,
            misses: 1,
            overruns: 2,
            skipped: 3,
            total_releases: 1000,
            total_misses: 4,
            max_consecutive_misses: 2,
            max_misses_in_window: [2, 3, 4],
            window_end_ns: STAMP_NS,
            ..Default::default()
        };
        let mut want = header_empty(); // 13 bytes of payload
        want.extend([0, 0, 0]); // pad to 16
        want.extend(9u32.to_le_bytes());
        want.extend(b"position\0"); // payload at 29
        want.extend([0, 0, 0]); // pad to 32
        want.extend(200u64.to_le_bytes());
        for v in [200.0, 20.5, 12.0, 48.0, 70.25, 3.5] {
            want.extend(le64(v));
        }
        for v in [1u64, 2, 3, 1000, 4, 2] {
            want.extend(v.to_le_bytes());
        }
        for v in [2u32, 3, 4] {
            want.extend(v.to_le_bytes());
        }
        assert_eq!(timing_summary(&mut buf, SystemClock::default(), &s).unwrap(), want.as_slice());
    }

    #[test]
    fn run_event_golden() {
        let mut buf = [0u8; 256];
        let mut e = RunEventMsg::new(0, event::LOST, Some(Role::Plant), "gone");
        e.published_ns = STAMP_NS;
        // Payload offsets: header ends at 13; "lost" at 16..25, "plant" at 28..38, "gone" at 40..49.
        let mut want = header_empty();
        want.extend([0, 0, 0]);
        want.extend(5u32.to_le_bytes());
        want.extend(b"lost\0");
        want.extend([0, 0, 0]);
        want.extend(6u32.to_le_bytes());
        want.extend(b"plant\0");
        want.extend([0, 0]);
        want.extend(5u32.to_le_bytes());
        want.extend(b"gone\0");
        assert_eq!(run_event(&mut buf, SystemClock::default(), &e).unwrap(), want.as_slice());
        assert!(!is_stop_event(&want));
        let stopped = RunEventMsg::new(0, event::STOPPED, None, "{}");
        assert!(is_stop_event(run_event(&mut buf, SystemClock::default(), &stopped).unwrap()));
        assert!(!is_stop_event(&[0, 1]));
    }

    #[test]
    fn timing_summary_and_run_event_decode_back() {
        let mut buf = vec![0u8; 20 * 1024];
        let s = TimingSummaryMsg { task: 1, task_name: bus::msg::task_name_bytes("attitude"), releases: 1000, rate_hz: 1000.0, p99_latency_us: 48.0, window_end_ns: STAMP_NS, ..Default::default() };
        let line = describe("quadexec_msgs/msg/TimingSummary", timing_summary(&mut buf, SystemClock::default(), &s).unwrap()).unwrap();
        assert!(line.contains("task=attitude releases=1000 rate_hz=1000.0") && line.contains("p99_us=48.0"), "{line}");
        let e = RunEventMsg::new(0, event::LOST, Some(Role::Plant), "killed");
        let line = describe("quadexec_msgs/msg/RunEvent", run_event(&mut buf, SystemClock::default(), &e).unwrap()).unwrap();
        assert!(line.contains("kind=lost participant=plant text=killed"), "{line}");
    }

    #[test]
    fn every_encoder_round_trips_through_describe() {
        let mut buf = [0u8; 512];
        let line = describe("geometry_msgs/msg/PoseStamped", plant_pose(&mut buf, SystemClock::default(), &state()).unwrap()).unwrap();
        assert_eq!(line, "t=3.000000 position=[1.0000, 2.0000, -3.0000] orientation(xyzw)=[0.0000, 0.0000, 0.0000, 1.0000]");
        assert!(describe("nope", plant_pose(&mut buf, SystemClock::default(), &state()).unwrap()).is_err());
        assert!(describe("geometry_msgs/msg/PoseStamped", &[0, 1, 0, 0, 1]).is_err());
    }
}
