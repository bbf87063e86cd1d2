//! Payload types. All are plain `#[repr(C)]` data, `Copy`, with explicit padding, so a sample is
//! the same bytes in every process. Times are nanoseconds: `*_ns` stamps are CLOCK_MONOTONIC
//! (system-wide, comparable across processes); `time_ns` is the run's own time (cycle × period).

use iceoryx2::prelude::*;

/// Marks "no cycle" in cycle-id fields.
pub const NO_CYCLE: u64 = u64::MAX;

/// The plant's state at one cycle (NED, FRD body rates, quaternion body→world scalar last).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::PlantState")]
pub struct PlantStateMsg {
    pub cycle: u64,
    pub time_ns: u64,
    /// When the plant published this sample.
    pub published_ns: u64,
    /// Cycle id of the rotor command applied over the step that led here ([`NO_CYCLE`] if none).
    pub applied_command_cycle: u64,
    /// Sensor-to-actuator latency of that command (0 if none). Scheduled actuation: from the
    /// instant of the state it was computed from to its actuation instant (the configured
    /// delay). Latest: from the plant publishing that state to the plant taking the command.
    pub applied_command_latency_ns: u64,
    /// Scheduled actuation: how long before its actuation instant that command was sent.
    pub applied_command_slack_ns: u64,
    /// Scheduled actuation in real time: commands and disturbance samples that missed their
    /// instant so far (the previous one held), and the first cycle that did ([`NO_CYCLE`]: none),
    /// from which the run no longer flies what `sim` flies.
    pub late_commands: u64,
    pub late_disturbances: u64,
    pub diverged_at_cycle: u64,
    /// The plant's ESCs so far: ticks with the rotors cut for a missing command, and non-finite
    /// commands refused (see `plant::Esc`).
    pub esc_timed_out_ticks: u64,
    pub esc_non_finite_commands: u64,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub attitude: [f64; 4],
    pub body_rates: [f64; 3],
    pub rotor_speeds: [f64; 4],
    /// What the plant's sensors read at this state (all zeros: a plant without sensors).
    pub sensors: SensorsMsg,
}

/// Bits of [`SensorsMsg::flags`].
pub mod sensors {
    /// The IMU sample is there.
    pub const IMU: u32 = 1;
    /// A position fix arrived on this tick.
    pub const FIX: u32 = 2;
    /// The fix carries a velocity, and a heading.
    pub const FIX_VELOCITY: u32 = 4;
    pub const FIX_HEADING: u32 = 8;
}

/// The sensors' readings at one state: the IMU sample of its tick (body frame: rad/s, m/s²) and
/// the position fix that arrived on that tick (NED), each stamped with the tick it was sampled
/// on and that tick's time (s).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::Sensors")]
pub struct SensorsMsg {
    /// [`sensors`] bits; 0: no readings.
    pub flags: u32,
    pub _pad: u32,
    pub imu_cycle: u64,
    pub imu_time: f64,
    pub gyro: [f64; 3],
    pub accel: [f64; 3],
    pub fix_cycle: u64,
    pub fix_time: f64,
    pub fix_position: [f64; 3],
    pub fix_velocity: [f64; 3],
    pub fix_heading: f64,
}

/// The disturbance acceleration (m/s², NED), held from `cycle` until the next sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::Disturbance")]
pub struct DisturbanceMsg {
    /// Draws so far (consecutive unless a reader lost some).
    pub seq: u64,
    pub cycle: u64,
    pub published_ns: u64,
    pub acceleration: [f64; 3],
}

/// The position task's output: the attitude task's setpoint.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::AttitudeSetpoint")]
pub struct AttitudeSetpointMsg {
    /// Position task releases that produced a setpoint so far.
    pub seq: u64,
    /// Cycle id of the state it was computed from.
    pub cycle: u64,
    pub published_ns: u64,
    /// Collective thrust (N) and Euler angle commands (rad).
    pub thrust: f64,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    /// Sliding variables and commanded acceleration, for telemetry and plots.
    pub sliding: [f64; 3],
    pub accel_cmd: [f64; 3],
}

/// Rotor speed commands (rad/s), computed from the state of `cycle`. In lockstep, command k is
/// also the plant's order to step to k + 1 (no [`ControlMsg::TICK`] follows it).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::RotorCommand")]
pub struct RotorCommandMsg {
    /// Attitude task releases that produced a command so far.
    pub seq: u64,
    pub cycle: u64,
    /// `published_ns` of the state it was computed from, so the plant can time the loop.
    pub state_published_ns: u64,
    pub published_ns: u64,
    pub rotor_speeds: [f64; 4],
    pub saturated: u32,
    pub _pad: u32,
}

/// How often the executive's supervisor sends [`ControlMsg::HEARTBEAT`].
pub const HEARTBEAT_PERIOD_MS: u64 = 50;

/// What the executive tells its participants.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::Control")]
pub struct ControlMsg {
    pub kind: u32,
    /// The process ids the executive admitted, by role (plant, disturbance), on every order
    /// but a heartbeat; 0 before it has admitted any. Whoever finds another pid in its role's
    /// place was not admitted (a second plant of the run's name) and must leave, not play.
    pub admitted: [u32; 2],
    pub _pad: u32,
    /// Lockstep: the cycle released. Real time: unused.
    pub cycle: u64,
    /// Real time: CLOCK_MONOTONIC instant of cycle 0, the run's shared epoch.
    pub epoch_ns: u64,
}

impl ControlMsg {
    /// Lockstep release of `cycle`: the plant advances to it, the disturbance generator draws if
    /// due. Sent for cycle 0, for cycles where no rotor command ordered the plant on, and for
    /// every draw (a plant already at `cycle` ignores it).
    pub const TICK: u32 = 1;
    /// Real time: start, with cycle 0 at `epoch_ns`.
    pub const START: u32 = 2;
    /// End of run: participants stop and exit.
    pub const STOP: u32 = 3;
    /// The executive is alive (sent every [`HEARTBEAT_PERIOD_MS`] while its run is live); a
    /// participant that hears nothing for the spec's `executive_silence_ms` gives the run up.
    pub const HEARTBEAT: u32 = 4;

    pub fn tick(cycle: u64) -> Self {
        Self { kind: Self::TICK, cycle, ..Default::default() }
    }
    pub fn start(epoch_ns: u64) -> Self {
        Self { kind: Self::START, epoch_ns, ..Default::default() }
    }
    pub fn stop() -> Self {
        Self { kind: Self::STOP, ..Default::default() }
    }
    pub fn heartbeat() -> Self {
        Self { kind: Self::HEARTBEAT, ..Default::default() }
    }

    /// This order, naming the participants admitted to the run.
    pub fn admitting(self, admitted: [u32; 2]) -> Self {
        Self { admitted, ..self }
    }

    /// The pid admitted as `role`, where this order names one.
    pub fn admitted_as(&self, role: Role) -> Option<u32> {
        Some(self.admitted[role as usize - 1]).filter(|&pid| pid != 0)
    }
}

/// Which participant a message is from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Role {
    Plant = 1,
    Disturbance = 2,
}

impl Role {
    pub fn name(self) -> &'static str {
        match self {
            Self::Plant => "plant",
            Self::Disturbance => "disturbance",
        }
    }

    /// The role whose [`Role::name`] is `name`.
    pub fn named(name: &str) -> Option<Self> {
        [Self::Plant, Self::Disturbance].into_iter().find(|r| r.name() == name)
    }

    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            1 => Some(Self::Plant),
            2 => Some(Self::Disturbance),
            _ => None,
        }
    }
}

/// A participant announcing itself, with the real-time settings it was granted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::Join")]
pub struct JoinMsg {
    pub role: u32,
    pub pid: u32,
    /// Bit set of [`JoinMsg::FIFO`], [`JoinMsg::PINNED`], [`JoinMsg::MLOCKED`].
    pub granted: u32,
    /// SCHED_FIFO priority granted (0: none) and CPU pinned to (−1: none).
    pub priority: i32,
    pub cpu: i32,
    pub _pad: u32,
}

impl JoinMsg {
    pub const FIFO: u32 = 1;
    pub const PINNED: u32 = 2;
    pub const MLOCKED: u32 = 4;

    /// `role`'s announcement from this process, with what its real-time set-up was granted.
    pub fn new(role: Role, setup: &realtime::setup::RtSetup) -> Self {
        use realtime::setup::{Grant, Setting};
        let mut join = Self { role: role as u32, pid: std::process::id(), cpu: -1, ..Self::default() };
        for g in &setup.grants {
            match g {
                Grant::Granted(Setting::Affinity { cpu }) => {
                    join.granted |= Self::PINNED;
                    join.cpu = *cpu as i32;
                }
                Grant::Granted(Setting::Fifo { priority }) => {
                    join.granted |= Self::FIFO;
                    join.priority = i32::from(*priority);
                }
                Grant::Granted(Setting::LockMemory { .. }) => join.granted |= Self::MLOCKED,
                _ => {}
            }
        }
        join
    }

    /// The CPU it was pinned to, if it was.
    pub fn pinned_cpu(&self) -> Option<usize> {
        (self.granted & Self::PINNED != 0).then_some(self.cpu as usize)
    }
}

/// Run modes.
pub mod mode {
    pub const LOCKSTEP: u32 = 1;
    pub const REALTIME: u32 = 2;
}

/// The airframe's parameters (the paper's Table 1 and the rotor limits), as the plant is built from
/// them: m, g, d, k_T, k_Q, J (x, y, z), T_m, Ω_min, Ω_max. Each side converts it once, from its
/// plan and into its plant.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::Airframe")]
pub struct AirframeMsg {
    pub mass: f64,
    pub gravity: f64,
    pub arm_length: f64,
    pub thrust_coeff: f64,
    pub drag_coeff: f64,
    pub inertia: [f64; 3],
    pub motor_time_constant: f64,
    pub rotor_speed_min: f64,
    pub rotor_speed_max: f64,
}

/// One IMU triad's error figures (see `plant::sensors::TriadParams`).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::Triad")]
pub struct TriadMsg {
    pub noise_density: f64,
    pub random_walk: f64,
    pub turn_on_bias_sigma: f64,
    pub range: f64,
    pub resolution: f64,
}

/// The plant's sensors, as the plant builds them (see `plant::SensorSettings`).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::SensorSpec")]
pub struct SensorSpecMsg {
    /// 0: no sensors (the rest is unused).
    pub enabled: u32,
    /// [`sensors::FIX_VELOCITY`] and [`sensors::FIX_HEADING`]: the fix's optional outputs.
    pub fix_outputs: u32,
    pub seed: u64,
    pub gyro: TriadMsg,
    pub accel: TriadMsg,
    /// The position sensor's rate (Hz; 0: every tick), σ per axis, heading σ and latency (s).
    pub fix_rate_hz: f64,
    pub fix_position_sigma: [f64; 3],
    pub fix_velocity_sigma: [f64; 3],
    pub fix_heading_sigma: f64,
    pub fix_latency_s: f64,
}

/// Everything a participant needs to play its part, published once (with history) by the
/// executive so a participant started by hand gets it when it joins.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::RunSpec")]
pub struct RunSpecMsg {
    /// [`mode::LOCKSTEP`] or [`mode::REALTIME`].
    pub mode: u32,
    pub disturbance_enabled: u32,
    /// The plant's tick (= the attitude period) and the number of ticks in the run.
    pub tick_ns: u64,
    pub ticks: u64,
    pub integration_step_s: f64,
    pub airframe: AirframeMsg,
    /// Where the vehicle starts, hovering at rest (NED).
    pub start_position: [f64; 3],
    pub disturbance_amplitude: f64,
    pub disturbance_seed: u64,
    pub disturbance_hold_ticks: u32,
    /// Real-time settings for the participants: SCHED_FIFO priority (0: none), CPU
    /// ([`RunSpecMsg::NO_CPU`]: none), mlockall (0/1); read as one request,
    /// [`RunSpecMsg::participant_request`].
    pub participant_priority: i32,
    pub participant_cpu: i32,
    pub lock_memory: u32,
    /// A participant that hears nothing from the executive for this long (ms) stops its rotors,
    /// leaves the run and exits.
    pub executive_silence_ms: u32,
    /// The plant's ESC timeout: a rotor command older than this many ticks (or non-finite) sets
    /// the rotors to zero, as an ESC does when its signal stops.
    pub command_timeout_ticks: u32,
    pub _pad: u32,
    /// Scheduled actuation: command k takes effect this long after tick k (s, the executive's
    /// own value, so both sides integrate the same sub-steps bit for bit). 0: latest (the newest
    /// command, at once in lockstep, at the next tick in real time).
    pub actuation_delay_s: f64,
    /// Real time: the plant finishes the sleep to each tick with a spin this long (ns; 0: sleep
    /// only), as the dispatcher does with `realtime.spin_us`.
    pub spin_ns: u64,
    pub sensors: SensorSpecMsg,
}

impl RunSpecMsg {
    /// `participant_cpu` when the participants are not pinned.
    pub const NO_CPU: i32 = -1;

    /// What a participant of a real-time run asks of the kernel (lockstep: nothing).
    pub fn participant_request(&self) -> realtime::setup::RtRequest {
        if self.mode != mode::REALTIME {
            return realtime::setup::RtRequest::default();
        }
        realtime::setup::RtRequest {
            cpu: usize::try_from(self.participant_cpu).ok(),
            fifo: u8::try_from(self.participant_priority).ok().filter(|&p| p > 0),
            lock_memory: self.lock_memory != 0,
            timer_slack_ns: Some(1),
            cpu_dma_latency: false,
        }
    }
}

/// The reference the position task flew at one of its releases (NED).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::Reference")]
pub struct ReferenceMsg {
    pub seq: u64,
    /// Cycle id of the state the position task ran on, the run time of that cycle, and when the
    /// plant published that state.
    pub cycle: u64,
    pub time_ns: u64,
    pub state_published_ns: u64,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub acceleration: [f64; 3],
    pub yaw: f64,
}

/// The estimators' belief after a frame (`[estimator] kind = "complementary"`), executive →
/// telemetry: the truth is in [`PlantStateMsg`], the belief here.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::Estimate")]
pub struct EstimateMsg {
    pub seq: u64,
    /// The tick of the IMU sample the attitude is of, and when the plant published its state.
    pub attitude_cycle: u64,
    pub state_published_ns: u64,
    /// The tick the position estimate is of ([`NO_CYCLE`]: the position estimator has not run).
    pub position_cycle: u64,
    pub published_ns: u64,
    /// Body FRD → NED, scalar last.
    pub attitude: [f64; 4],
    /// Body rates less the estimated gyro bias (rad/s).
    pub rates: [f64; 3],
    pub position: [f64; 3],
    pub velocity: [f64; 3],
}

/// Bytes of a task's name in the timing messages.
pub const TASK_NAME: usize = 24;

/// The length of `text` cut to at most `max` bytes on a character boundary.
fn cut(text: &str, max: usize) -> usize {
    let mut end = text.len().min(max);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    end
}

/// `name` as the timing messages carry it: zero-padded, cut at [`TASK_NAME`] bytes.
pub fn task_name_bytes(name: &str) -> [u8; TASK_NAME] {
    let mut bytes = [0u8; TASK_NAME];
    let end = cut(name, TASK_NAME);
    bytes[..end].copy_from_slice(&name.as_bytes()[..end]);
    bytes
}

/// The task name a timing message carries.
pub fn task_name_str(bytes: &[u8; TASK_NAME]) -> &str {
    let len = bytes.iter().position(|&b| b == 0).unwrap_or(TASK_NAME);
    std::str::from_utf8(&bytes[..len]).unwrap_or("")
}

/// One release of one task, as timed by the executive.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::TaskTiming")]
pub struct TaskTimingMsg {
    /// Count of timing records of the run so far (all tasks): consecutive unless a reader lost
    /// some.
    pub seq: u64,
    /// Index of the task in the schedule's task set, and its name ([`task_name_str`]).
    pub task: u32,
    /// Bit set of [`TaskTimingMsg::DEADLINE_MISS`], [`TaskTimingMsg::OVERRUN`],
    /// [`TaskTimingMsg::SKIPPED`].
    pub flags: u32,
    /// Release count of this task (0, 1, …) and the minor frame it belongs to.
    pub release: u64,
    pub frame: u64,
    pub release_ns: u64,
    pub start_ns: u64,
    pub end_ns: u64,
    pub deadline_ns: u64,
    pub task_name: [u8; TASK_NAME],
}

impl TaskTimingMsg {
    pub const DEADLINE_MISS: u32 = 1;
    pub const OVERRUN: u32 = 2;
    pub const SKIPPED: u32 = 4;
}

/// One task's timing over the last second of the run.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::TimingSummary")]
pub struct TimingSummaryMsg {
    pub seq: u64,
    /// The task's index in the schedule and its name ([`task_name_str`]).
    pub task: u32,
    pub _pad: u32,
    pub task_name: [u8; TASK_NAME],
    /// CLOCK_MONOTONIC instants the window covers.
    pub window_start_ns: u64,
    pub window_end_ns: u64,
    /// Releases in the window, and the release rate (Hz).
    pub releases: u64,
    pub rate_hz: f64,
    /// Release latency of the window (µs): last, p50 and p99 (upper edges of log buckets, at
    /// most 19 % above the true values), max.
    pub last_latency_us: f64,
    pub p50_latency_us: f64,
    pub p99_latency_us: f64,
    pub max_latency_us: f64,
    pub max_exec_us: f64,
    /// Deadline misses, overruns and skipped releases in the window, and since the start.
    pub misses: u64,
    pub overruns: u64,
    pub skipped: u64,
    pub total_releases: u64,
    pub total_misses: u64,
    /// Since the start, as weakly-hard constraints count misses (deadline misses and skipped
    /// releases): the longest run of them, and the most in any 10, 100, 1000 releases.
    pub max_consecutive_misses: u64,
    pub max_misses_in_window: [u32; 3],
    pub _pad2: u32,
}

/// Run event kinds.
pub mod event {
    pub const STARTED: u32 = 1;
    pub const JOINED: u32 = 2;
    pub const LOST: u32 = 3;
    pub const FAULT: u32 = 4;
    /// The run ended; the text is the final report as JSON.
    pub const STOPPED: u32 = 5;
    /// The failsafe tripped: cause, cycle and actions.
    pub const FAILSAFE: u32 = 6;

    pub fn name(kind: u32) -> &'static str {
        match kind {
            STARTED => "started",
            JOINED => "joined",
            LOST => "lost",
            FAULT => "fault",
            STOPPED => "stopped",
            FAILSAFE => "failsafe",
            _ => "unknown",
        }
    }
}

/// Longest text a run event carries (bytes): the final report fits.
pub const EVENT_TEXT: usize = 16 * 1024;

/// Something that happened to the run: started, a participant joined or was lost, a fault, the
/// stop with the final report.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::RunEvent")]
pub struct RunEventMsg {
    pub seq: u64,
    pub published_ns: u64,
    /// See [`event`].
    pub kind: u32,
    /// The participant concerned ([`Role`] as u32; 0: none).
    pub role: u32,
    pub text_len: u32,
    pub _pad: u32,
    pub text: [u8; EVENT_TEXT],
}

impl RunEventMsg {
    /// An event with `text` (cut at [`EVENT_TEXT`] bytes, on a character boundary).
    pub fn new(seq: u64, kind: u32, role: Option<Role>, text: &str) -> Self {
        let end = cut(text, EVENT_TEXT);
        let mut buf = [0u8; EVENT_TEXT];
        buf[..end].copy_from_slice(&text.as_bytes()[..end]);
        Self {
            seq,
            published_ns: realtime::time::now_ns(),
            kind,
            role: role.map_or(0, |r| r as u32),
            text_len: end as u32,
            _pad: 0,
            text: buf,
        }
    }

    pub fn text(&self) -> &str {
        std::str::from_utf8(&self.text[..self.text_len as usize]).unwrap_or("")
    }
}

/// One entry of a run's flight record: `kind` says what it is and how `task` and `words` are
/// read (see [`record`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct RecordEntry {
    pub kind: u32,
    pub task: u32,
    pub words: [u64; 7],
}

/// The kinds of [`RecordEntry`], and what their words hold.
pub mod record {
    /// A release: `task`; frame, release count, release, start, end and deadline instants, flags.
    pub const RELEASE: u32 = 1;
    /// A frame run: frame, the dispatcher's instant after it.
    pub const FRAME_END: u32 = 2;
    /// A read of the newest state: the cycle it returned ([`super::NO_CYCLE`]: nothing new).
    pub const READ: u32 = 3;
    /// At a frame's end, the newest state the monitor had taken.
    pub const DRAINED: u32 = 4;
    /// A command sent: its state's cycle, when it was sent.
    pub const COMMAND: u32 = 5;
    /// A state the monitor recorded: cycle, published, the command cycle applied, late draws.
    pub const STATE: u32 = 6;
    /// The trajectory digest after the monitor drained a frame: frame, states hashed, then
    /// the 32 bytes of the digest in four little-endian words.
    pub const CHECKPOINT: u32 = 7;
    /// Real time: cycle 0's instant (CLOCK_MONOTONIC, ns).
    pub const EPOCH: u32 = 8;
    /// The flight is over: nothing follows.
    pub const END: u32 = 9;
    /// A part of a row of the trace (`task`: which part, from 0): its words in order.
    pub const TRACE: u32 = 10;
}

/// Entries in one [`FlightRecordMsg`].
pub const RECORD_BATCH: usize = 64;

/// A batch of a run's flight record, in the order the cycle logged it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::FlightRecord")]
pub struct FlightRecordMsg {
    /// Batches sent so far: consecutive unless the recorder lost some.
    pub seq: u64,
    pub len: u64,
    pub entries: [RecordEntry; RECORD_BATCH],
}

/// The flight recorder's progress: batches taken so far (the next sequence number it expects).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("quadexec::RecordAck")]
pub struct RecordAckMsg {
    pub taken: u64,
}

impl Default for FlightRecordMsg {
    fn default() -> Self {
        Self { seq: 0, len: 0, entries: [RecordEntry::default(); RECORD_BATCH] }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payload_sizes_are_what_the_layout_says() {
        // No implicit padding: the size is the sum of the fields.
        assert_eq!(size_of::<PlantStateMsg>(), 11 * 8 + 17 * 8 + size_of::<SensorsMsg>());
        assert_eq!(size_of::<SensorsMsg>(), 8 + 17 * 8);
        assert_eq!(size_of::<SensorSpecMsg>(), 2 * 8 + 10 * 8 + 9 * 8);
        assert_eq!(size_of::<DisturbanceMsg>(), 3 * 8 + 3 * 8);
        assert_eq!(size_of::<AttitudeSetpointMsg>(), 3 * 8 + 4 * 8 + 6 * 8);
        assert_eq!(size_of::<RotorCommandMsg>(), 4 * 8 + 4 * 8 + 8);
        assert_eq!(size_of::<ControlMsg>(), 32);
        assert_eq!(size_of::<JoinMsg>(), 24);
        assert_eq!(size_of::<TaskTimingMsg>(), 64 + TASK_NAME);
        assert_eq!(size_of::<FlightRecordMsg>(), 16 + RECORD_BATCH * 64);
        assert_eq!(size_of::<EstimateMsg>(), 5 * 8 + 13 * 8);
        assert_eq!(size_of::<ReferenceMsg>(), 4 * 8 + 10 * 8);
        assert_eq!(size_of::<TimingSummaryMsg>(), 17 * 8 + 4 * 4 + TASK_NAME);
    }

    #[test]
    fn an_order_names_the_admitted_pid_of_each_role_once_it_has_one() {
        let tick = ControlMsg::tick(3).admitting([7, 0]);
        assert_eq!((tick.kind, tick.cycle), (ControlMsg::TICK, 3));
        assert_eq!(tick.admitted_as(Role::Plant), Some(7));
        assert_eq!(tick.admitted_as(Role::Disturbance), None);
        assert_eq!(ControlMsg::heartbeat().admitted_as(Role::Plant), None);
    }

    #[test]
    fn event_text_is_cut_on_a_character_boundary() {
        let long = "é".repeat(EVENT_TEXT);
        let e = RunEventMsg::new(0, event::STOPPED, None, &long);
        assert!(e.text().len() <= EVENT_TEXT && e.text().chars().all(|c| c == 'é'));
        assert_eq!(RunEventMsg::new(1, event::JOINED, Some(Role::Plant), "pid 7").text(), "pid 7");
    }

    #[test]
    fn task_names_travel_cut_on_a_character_boundary() {
        assert_eq!(task_name_str(&task_name_bytes("position-estimator")), "position-estimator");
        let long = "é".repeat(TASK_NAME);
        assert_eq!(task_name_str(&task_name_bytes(&long)), "é".repeat(TASK_NAME / 2));
        assert_eq!(task_name_str(&[0; TASK_NAME]), "");
    }

    #[test]
    fn roles_round_trip() {
        for r in [Role::Plant, Role::Disturbance] {
            assert_eq!(Role::from_u32(r as u32), Some(r));
        }
        assert_eq!(Role::from_u32(9), None);
    }
}
