//! The world of a multi-process run as the flight's tasks and the run's clocks see it: the
//! executive's iceoryx2 ports, the state inbox, the participants' liveness, the process faults.
//! The dispatcher hands it by `&mut` to the clock and to the task set in turn, so what passes
//! between them (the state that releases a frame, the command that ordered the plant on in
//! lockstep, a disturbance generator declared lost at a hand-off) is in its fields, in plain view.
//!
//! The executive subscribes to the plant's state once: the clocks (sensor and lockstep release
//! wait for state k), both tasks (each flies the newest state) and the monitor (which records
//! every state) read one ring drained from one subscriber. In lockstep, where a tick is a few
//! microseconds, three more subscribers cost about a fifth of the run's time. The ring holds the
//! states the monitor has not recorded yet, as deep as the subscriber's queue; it is allocated
//! once, before the cycle.

use super::record::Recording;
use super::faults::Faults;
use super::flags::RunFlags;
use super::stop::{LostReason, Stop};
use bus::msg::{AttitudeSetpointMsg, DisturbanceMsg, EstimateMsg, NO_CYCLE, PlantStateMsg, ReferenceMsg, RotorCommandMsg, SensorsMsg, sensors};
use bus::port::{Pub, Sub, send};
use bus::topic::Topic;
use flight::estimation::Estimate;
use flight::io::{CommandSample, DisturbanceSample, FlightIo, Seen, SetpointSample, StateSample, StateSource};
use nalgebra::{Quaternion, UnitQuaternion};
use plant::sensors::{ImuSample, PositionSample, SensorReadings};
use plant::{PlantState, Vec3, Vec4};
use realtime::time::now_ns;
use std::sync::Arc;

/// The sensors' readings a sample carries (`None`: a plant without sensors).
pub fn readings(m: &SensorsMsg) -> Option<SensorReadings> {
    let has = |bit| m.flags & bit != 0;
    let imu = ImuSample { cycle: m.imu_cycle, time: m.imu_time, gyro: Vec3::from(m.gyro), accel: Vec3::from(m.accel) };
    let position = has(sensors::FIX).then(|| PositionSample {
        cycle: m.fix_cycle,
        time: m.fix_time,
        position: Vec3::from(m.fix_position),
        velocity: has(sensors::FIX_VELOCITY).then(|| Vec3::from(m.fix_velocity)),
        heading: has(sensors::FIX_HEADING).then_some(m.fix_heading),
    });
    has(sensors::IMU).then_some(SensorReadings { imu, position })
}

/// The plant state carried by a sample, bit for bit (the quaternion is not renormalised).
#[inline]
pub fn state_sample(m: &PlantStateMsg) -> StateSample {
    let [x, y, z, w] = m.attitude;
    StateSample {
        cycle: m.cycle,
        time_ns: m.time_ns,
        published_ns: m.published_ns,
        state: PlantState {
            position: Vec3::from(m.position),
            velocity: Vec3::from(m.velocity),
            attitude: UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)),
            body_rates: Vec3::from(m.body_rates),
            rotor_speeds: Vec4::from(m.rotor_speeds),
        },
        applied_command_cycle: m.applied_command_cycle,
        applied_command_latency_ns: m.applied_command_latency_ns,
        applied_command_slack_ns: m.applied_command_slack_ns,
        late_commands: m.late_commands,
        late_disturbances: m.late_disturbances,
        diverged_at_cycle: m.diverged_at_cycle,
        esc_timed_out_ticks: m.esc_timed_out_ticks,
        esc_non_finite_commands: m.esc_non_finite_commands,
        sensors: readings(&m.sensors),
    }
}

/// The executive's one subscription to the plant's state, drained into a ring.
#[derive(Debug)]
pub struct StateInbox {
    sub: Sub<PlantStateMsg>,
    /// States not yet taken by the monitor, oldest at `head`.
    ring: Box<[PlantStateMsg]>,
    head: usize,
    len: usize,
    newest: Option<PlantStateMsg>,
    /// The last poll found the state that released the frame (see [`StateInbox::arrived`]).
    released: bool,
    /// States received so far, and those the ring dropped unrecorded (it was full).
    received: u64,
    overflowed: u64,
}

impl StateInbox {
    pub fn new(sub: Sub<PlantStateMsg>) -> Self {
        let ring = vec![PlantStateMsg::default(); Topic::PlantState.queue_depth()].into_boxed_slice();
        Self { sub, ring, head: 0, len: 0, newest: None, released: false, received: 0, overflowed: 0 }
    }

    #[inline]
    fn poll(&mut self) {
        while let Ok(Some(sample)) = self.sub.receive() {
            let m = *sample;
            if self.len == self.ring.len() {
                self.head = (self.head + 1) % self.ring.len();
                self.len -= 1;
                self.overflowed += 1;
            }
            let slot = (self.head + self.len) % self.ring.len();
            self.ring[slot] = m;
            self.len += 1;
            self.newest = Some(m);
            self.received += 1;
        }
    }

    /// The newest state, if one came since `seen` (which is moved up to now). Right after the
    /// state that released the frame was found, the tasks take it without polling again: the
    /// plant publishes the next only a tick later (in lockstep, only once this frame's command
    /// is sent), and a poll that finds nothing is a tenth of a lockstep tick.
    #[inline]
    pub fn newest_since(&mut self, seen: &mut Seen) -> Option<PlantStateMsg> {
        if !self.released {
            self.poll();
        }
        if self.received == seen.0 {
            return None;
        }
        seen.0 = self.received;
        self.newest
    }

    /// The first state of cycle `cycle` or later that has come, looking at those the monitor
    /// has not taken yet and then at the newest: the state that releases frame `cycle`.
    #[inline]
    pub fn arrived(&mut self, cycle: u64) -> Option<PlantStateMsg> {
        self.poll();
        let n = self.ring.len();
        let found = (0..self.len).map(|i| self.ring[(self.head + i) % n]).find(|s| s.cycle >= cycle).or(self.newest.filter(|s| s.cycle >= cycle));
        self.released = found.is_some();
        found
    }

    /// The oldest state the monitor has not taken yet, taken, if its cycle is `up_to` or earlier.
    #[inline]
    pub fn take_unread(&mut self, up_to: u64) -> Option<PlantStateMsg> {
        self.released = false;
        self.poll();
        if self.len == 0 || self.ring[self.head].cycle > up_to {
            return None;
        }
        let m = self.ring[self.head];
        self.head = (self.head + 1) % self.ring.len();
        self.len -= 1;
        Some(m)
    }

    /// States dropped before the monitor recorded them (the ring was full: the dispatcher
    /// stalled for longer than the subscriber's queue lasts).
    pub fn overflowed(&self) -> u64 {
        self.overflowed
    }
}

/// The executive's ports to the rest of the run.
#[derive(Debug)]
pub struct Ports {
    pub states: StateInbox,
    pub setpoint_out: Pub<AttitudeSetpointMsg>,
    pub reference_out: Pub<ReferenceMsg>,
    pub estimate_out: Pub<EstimateMsg>,
    pub command_out: Pub<RotorCommandMsg>,
    pub disturbances: Sub<DisturbanceMsg>,
}

impl Ports {
    pub fn open(bus: &bus::Bus) -> Result<Self, bus::BusError> {
        Ok(Self {
            states: StateInbox::new(bus.subscriber(Topic::PlantState)?),
            setpoint_out: bus.publisher(Topic::AttitudeSetpoint)?,
            reference_out: bus.publisher(Topic::Reference)?,
            estimate_out: bus.publisher(Topic::Estimate)?,
            command_out: bus.publisher(Topic::RotorCommand)?,
            disturbances: bus.subscriber(Topic::Disturbance)?,
        })
    }

    /// Connects every port to the participants' (see [`bus::port::connect`]).
    pub fn connect(&self) {
        use bus::port::connect;
        connect(&self.states.sub);
        connect(&self.setpoint_out);
        connect(&self.reference_out);
        connect(&self.estimate_out);
        connect(&self.command_out);
        connect(&self.disturbances);
    }
}

/// What the run watches besides the plant's states, and how.
#[derive(Debug, Clone, Copy, Default)]
pub struct Watch {
    /// A plant that publishes nothing new for this long is lost (ns; 0: not watched).
    pub plant_silence_ns: u64,
    /// The same for the disturbance generator.
    pub disturbance_silence_ns: u64,
    /// Real time: declare the disturbance generator lost as soon as the supervisor finds it so,
    /// or it falls silent. Never in lockstep, where wall time must not change the flight (there
    /// the clock declares it, at the hand-off it missed).
    pub wall_clock: bool,
    /// The disturbance generator's pid, killed once it is declared lost (0: unknown), so that a
    /// frozen one never comes back into the flight.
    pub disturbance_pid: u32,
}

/// The world of a run (see the module header).
#[derive(Debug)]
pub struct RunIo {
    pub ports: Ports,
    flags: Arc<RunFlags>,
    watch: Watch,
    faults: Faults,
    /// The newest rotor command sent: its cycle and when (ns). In lockstep, command k is also the
    /// plant's order to step to k + 1, so the clock sends no tick of its own after one.
    pub last_command: Option<(u64, u64)>,
    /// The position task's output and the estimators' newest belief, published at the end of
    /// the frame, once the frame's command has gone: the telemetry copies must not delay the
    /// plant's order. And the copies that could not be sent.
    setpoint_outbox: Option<(AttitudeSetpointMsg, ReferenceMsg)>,
    estimate_outbox: Option<EstimateMsg>,
    pub estimates_sent: u64,
    pub copy_send_failures: u64,
    /// The cycle the disturbance generator was declared lost at, and how it was found: by the
    /// lockstep clock at the hand-off it missed, or in real time by [`FlightIo::end_frame`].
    disturbance_loss: Option<(u64, LostReason)>,
    last_new_state_ns: u64,
    last_disturbance_ns: u64,
    /// The newest state the monitor took: what a frame's end records as drained.
    last_taken: u64,
    /// The flight recorder, where the run keeps its timing script (`--out`).
    pub recording: Option<Recording>,
}

impl RunIo {
    pub fn new(ports: Ports, flags: Arc<RunFlags>, watch: Watch, faults: Faults) -> Self {
        let now = now_ns();
        Self {
            ports,
            flags,
            watch,
            faults,
            last_command: None,
            setpoint_outbox: None,
            estimate_outbox: None,
            estimates_sent: 0,
            copy_send_failures: 0,
            disturbance_loss: None,
            last_new_state_ns: now,
            last_disturbance_ns: now,
            last_taken: NO_CYCLE,
            recording: None,
        }
    }

    pub fn flags(&self) -> &RunFlags {
        &self.flags
    }

    /// Declares the disturbance generator lost at `cycle` (the first declaration stands). Once,
    /// it is killed: a frozen one would otherwise come back into the flight when it thaws. The
    /// plant holds the last disturbance it received; the flight's failsafe brings the vehicle down.
    #[cold]
    pub fn declare_disturbance_lost(&mut self, cycle: u64, how: LostReason) {
        if self.disturbance_loss.is_none() {
            self.disturbance_loss = Some((cycle, how));
            realtime::signals::signal(self.watch.disturbance_pid, libc::SIGKILL);
            self.faults.forget_disturbance();
        }
    }

    pub fn disturbance_loss(&self) -> Option<(u64, LostReason)> {
        self.disturbance_loss
    }

    /// Resumes what a freeze fault still holds stopped; call once the cycle is over.
    pub fn end_faults(&mut self) {
        self.faults.resume_all();
    }

    fn silent_for_ms(now: u64, since: u64) -> u32 {
        (now.saturating_sub(since) / 1_000_000) as u32
    }
}

impl StateSource for RunIo {
    #[inline]
    fn newest_state(&mut self, seen: &mut Seen) -> Option<StateSample> {
        let newest = self.ports.states.newest_since(seen);
        if let Some(r) = &self.recording {
            r.borrow_mut().read(newest.map_or(NO_CYCLE, |m| m.cycle));
        }
        newest.map(|m| state_sample(&m))
    }
}

impl FlightIo for RunIo {
    type Stop = Stop;

    #[inline]
    fn take_unrecorded_state(&mut self, up_to: u64) -> Option<StateSample> {
        let m = self.ports.states.take_unread(up_to)?;
        self.last_new_state_ns = now_ns();
        self.last_taken = m.cycle;
        let s = state_sample(&m);
        if let Some(r) = &self.recording {
            r.borrow_mut().state(s.cycle, s.published_ns, s.applied_command_cycle, s.late_disturbances);
        }
        Some(s)
    }

    #[inline]
    fn take_disturbance(&mut self) -> Option<DisturbanceSample> {
        let d = *self.ports.disturbances.receive().ok()??;
        self.last_disturbance_ns = now_ns();
        Some(DisturbanceSample { cycle: d.cycle, acceleration: d.acceleration })
    }

    #[inline]
    fn publish_setpoint(&mut self, s: &SetpointSample) -> bool {
        let sp = s.output.setpoint;
        let setpoint = AttitudeSetpointMsg {
            seq: s.seq,
            cycle: s.cycle,
            published_ns: s.published_ns,
            thrust: sp.thrust,
            roll: sp.roll,
            pitch: sp.pitch,
            yaw: sp.yaw,
            sliding: s.output.sliding.into(),
            accel_cmd: s.output.accel_cmd.into(),
        };
        let r = &s.reference;
        let flown = ReferenceMsg {
            seq: s.seq,
            cycle: s.cycle,
            time_ns: s.time_ns,
            state_published_ns: s.state_published_ns,
            position: r.position.into(),
            velocity: r.velocity.into(),
            acceleration: r.acceleration.into(),
            yaw: r.yaw,
        };
        self.setpoint_outbox = Some((setpoint, flown));
        true
    }

    #[inline]
    fn publish_estimate(&mut self, e: &Estimate, state_published_ns: u64) {
        let q = e.attitude.coords;
        self.estimate_outbox = Some(EstimateMsg {
            seq: self.estimates_sent,
            attitude_cycle: e.attitude_cycle,
            state_published_ns,
            position_cycle: e.position_cycle.unwrap_or(NO_CYCLE),
            published_ns: 0,
            attitude: [q.x, q.y, q.z, q.w],
            rates: e.rates.into(),
            position: e.position.into(),
            velocity: e.velocity.into(),
        });
    }

    #[inline]
    fn send_command(&mut self, c: &CommandSample) -> bool {
        let msg = RotorCommandMsg {
            seq: c.seq,
            cycle: c.cycle,
            state_published_ns: c.state_published_ns,
            published_ns: c.published_ns,
            rotor_speeds: c.rotor_speeds,
            saturated: u32::from(c.saturated),
            _pad: 0,
        };
        let sent = send(&self.ports.command_out, msg);
        if let Some(r) = &self.recording {
            r.borrow_mut().command(c.cycle, c.published_ns);
        }
        if sent {
            self.last_command = Some((c.cycle, c.published_ns));
        }
        sent
    }

    #[inline]
    fn now_ns(&self) -> u64 {
        now_ns()
    }

    #[inline]
    fn at_frame(&mut self, frame: u64) {
        self.faults.at_frame(frame);
    }

    #[inline]
    fn checkpoint_due(&self, frame: u64) -> bool {
        self.recording.as_ref().is_some_and(|r| r.borrow().checkpoint_due(frame))
    }

    fn checkpoint(&mut self, frame: u64, states: u64, digest: [u8; 32]) {
        if let Some(r) = &self.recording {
            r.borrow_mut().checkpoint(frame, states, digest);
        }
    }

    /// The participants' liveness: a plant silent past its bound ends the run; in real time a
    /// disturbance generator the supervisor found dead, or silent past its bound, is declared
    /// lost at this frame; then the run's flags (a signal, a lost plant).
    fn end_frame(&mut self, frame: u64) -> Result<(), Stop> {
        if let Some(r) = &self.recording {
            r.borrow_mut().drained(self.last_taken);
        }
        if let Some((setpoint, flown)) = self.setpoint_outbox.take()
            && !(send(&self.ports.setpoint_out, setpoint) & send(&self.ports.reference_out, flown))
        {
            self.copy_send_failures += 1;
        }
        if let Some(estimate) = self.estimate_outbox.take() {
            self.estimates_sent += 1;
            if !send(&self.ports.estimate_out, EstimateMsg { published_ns: now_ns(), ..estimate }) {
                self.copy_send_failures += 1;
            }
        }
        self.flags.frame.store(frame, std::sync::atomic::Ordering::Relaxed);
        let now = now_ns();
        if self.watch.plant_silence_ns > 0 && now.saturating_sub(self.last_new_state_ns) > self.watch.plant_silence_ns {
            let reason = LostReason::Silent { for_ms: Self::silent_for_ms(now, self.last_new_state_ns) };
            return Err(Stop::ParticipantLost { participant: bus::msg::Role::Plant, reason, cycle: frame });
        }
        if self.watch.wall_clock && self.disturbance_loss.is_none() {
            if let Some(how) = self.flags.disturbance_lost() {
                self.declare_disturbance_lost(frame, how);
            } else if self.watch.disturbance_silence_ns > 0 && now.saturating_sub(self.last_disturbance_ns) > self.watch.disturbance_silence_ns {
                self.declare_disturbance_lost(frame, LostReason::Silent { for_ms: Self::silent_for_ms(now, self.last_disturbance_ns) });
            }
        }
        self.flags.check(frame)
    }

    fn disturbance_lost_at(&self) -> Option<u64> {
        self.disturbance_loss.map(|(cycle, _)| cycle)
    }

    fn lost_at(&self, stop: &Stop) -> Option<u64> {
        match stop {
            Stop::ParticipantLost { cycle, .. } => Some(*cycle),
            Stop::Signal => None,
        }
    }
}
