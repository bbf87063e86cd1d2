//! The executive's tasks over iceoryx2, and the monitor that feeds the flight sinks.
//!
//! Each task has its own ports, as a task on a flight computer would: the position task reads
//! the plant state and publishes the attitude setpoint; the attitude task reads the state and the
//! setpoint and publishes the rotor command. Both delegate to the same pure cores as the
//! in-process loop ([`PositionCore`], [`AttitudeCore`]), fed the same values, so a lockstep run
//! reproduces it bit for bit. The monitor runs after the tasks of each frame (it is not a task):
//! it drains every new state into the flight sinks and watches the participants' liveness.
//!
//! Between the attitude core and the rotors sits the [`Failsafe`]: every command sent passes
//! through it, so a NaN never reaches a rotor. Injected faults ([`Faults`]) act here too, on the
//! tasks' inputs and outputs, at exact cycles.

use super::faults::{FaultKind, Faults};
use super::flags::RunFlags;
use super::inbox::{Seen, StateInbox};
use super::stop::{LostReason, Stop};
use crate::scheduling::dispatch::{ReleaseRecord, TaskSet, TimingSink, flags as release_flags};
use crate::failsafe::{Action, Cause, Failsafe};
use crate::flight::{AttitudeCore, Control, FlightSink, PositionCore, Sample};
use crate::plan::{ATTITUDE_TASK, POSITION_TASK, Plan};
use crate::scheduling::bounded_log::BoundedLog;
use crate::scheduling::schedule::TaskId;
use crate::scheduling::timing::LatencyHistogram;
use bus::msg::{AttitudeSetpointMsg, DisturbanceMsg, NO_CYCLE, PlantStateMsg, ReferenceMsg, RotorCommandMsg};
use bus::port::{Pub, Sub, latest, send};
use realtime::time::now_ns;
use controllers::{AttitudeSetpoint, PositionOutput};
use nalgebra::{Quaternion, UnitQuaternion};
use plant::{PlantState, Vec3, Vec4};
use std::cell::Cell;
use std::rc::Rc;
use std::sync::Arc;

/// The plant state carried by a sample, bit for bit (the quaternion is not renormalised).
#[inline]
pub fn plant_state(m: &PlantStateMsg) -> PlantState {
    let [x, y, z, w] = m.attitude;
    PlantState {
        position: Vec3::from(m.position),
        velocity: Vec3::from(m.velocity),
        attitude: UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)),
        body_rates: Vec3::from(m.body_rates),
        rotor_speeds: Vec4::from(m.rotor_speeds),
    }
}

/// The ports the tasks and the monitor own.
#[derive(Debug)]
pub struct TaskPorts {
    /// The plant's state, read by both tasks and the monitor (and by the clock).
    pub states: StateInbox,
    pub setpoint_out: Pub<AttitudeSetpointMsg>,
    pub reference_out: Pub<ReferenceMsg>,
    pub setpoint_in: Sub<AttitudeSetpointMsg>,
    pub command_out: Pub<RotorCommandMsg>,
    pub monitor_disturbance: Sub<DisturbanceMsg>,
}

impl TaskPorts {
    /// Connects every port to the participants' (see [`bus::port::connect`]).
    pub fn connect(&self) {
        use bus::port::connect;
        self.states.subscriber_connect();
        connect(&self.setpoint_out);
        connect(&self.reference_out);
        connect(&self.setpoint_in);
        connect(&self.command_out);
        connect(&self.monitor_disturbance);
    }
}

/// Counters the monitor keeps.
#[derive(Debug, Clone, Default)]
pub struct MonitorStats {
    /// From the plant publishing state k to the plant taking the command computed from it.
    pub sensor_to_actuator: LatencyHistogram,
    /// From the plant publishing state k to the attitude task sending the command for it.
    pub state_to_command: LatencyHistogram,
    /// States the monitor saw, and the newest cycle among them.
    pub states: u64,
    pub newest_cycle: Option<u64>,
    /// Attitude releases that found no state newer than the previous frame's.
    pub stale_inputs: u64,
    /// States dropped from the inbox before the monitor recorded them.
    pub states_unrecorded: u64,
    /// Samples that could not be sent.
    pub send_failures: u64,
    /// Setpoints and rotor commands sent (their sequence numbers).
    pub position_outputs: u64,
    pub commands: u64,
    /// Commands sent with a non-finite value: the failsafe makes this 0, and the tests hold it.
    pub non_finite_commands_sent: u64,
    /// Commands the failsafe shaped (hold, descent, rotors off) instead of the attitude core.
    pub failsafe_commands: u64,
    /// The plant's ESC counts, from its newest state.
    pub esc_timed_out_ticks: u64,
    pub esc_non_finite_commands: u64,
    /// The cycle the disturbance generator was declared lost at, and how it was found.
    pub disturbance_lost: Option<(u64, LostReason)>,
    /// Scheduled actuation, from the plant's newest state: how long before its actuation
    /// instant each applied command was sent; inputs that missed their instant, and the first
    /// cycle one did (from which the run no longer flies what `sim` flies).
    pub command_slack: LatencyHistogram,
    pub late_commands: u64,
    pub late_disturbances: u64,
    pub diverged_at_cycle: Option<u64>,
}

/// Misses and on-time releases since the attitude task last looked, from the timing sink to
/// the failsafe's up/down counter (both on the dispatcher thread).
#[derive(Debug, Clone, Default)]
pub struct MissFeed(Rc<Cell<(u32, u32)>>);

impl MissFeed {
    fn take(&self) -> (u32, u32) {
        self.0.replace((0, 0))
    }
}

impl TimingSink for MissFeed {
    #[inline]
    fn record(&mut self, r: &ReleaseRecord) {
        let (missed, on_time) = self.0.get();
        let late = r.flags & (release_flags::DEADLINE_MISS | release_flags::SKIPPED) != 0;
        self.0.set(if late { (missed.saturating_add(1), on_time) } else { (missed, on_time.saturating_add(1)) });
    }
}

/// The cycle at which the disturbance generator was declared lost, and how it was found: by
/// the lockstep clock at the hand-off it missed, or by the tasks in real time.
#[derive(Debug, Clone, Default)]
pub struct DisturbanceLoss(Rc<Cell<Option<(u64, LostReason)>>>);

impl DisturbanceLoss {
    /// Declares the loss at `cycle` (the first declaration stands).
    #[inline]
    pub fn declare(&self, cycle: u64, how: LostReason) {
        if self.0.get().is_none() {
            self.0.set(Some((cycle, how)));
        }
    }

    #[inline]
    pub fn get(&self) -> Option<(u64, LostReason)> {
        self.0.get()
    }
}

/// The newest rotor command the attitude task sent: its cycle and when (ns). In lockstep,
/// command k is also the plant's order to step to k + 1, so the clock sends no tick of its own
/// after one.
#[derive(Debug, Clone, Default)]
pub struct LastCommand(Rc<Cell<Option<(u64, u64)>>>);

impl LastCommand {
    #[inline]
    pub fn get(&self) -> Option<(u64, u64)> {
        self.0.get()
    }
}

/// The cells the tasks share with the clock and the timing sinks, all on the dispatcher thread.
#[derive(Debug, Clone, Default)]
pub struct TaskFeeds {
    pub misses: MissFeed,
    pub disturbance_loss: DisturbanceLoss,
    pub last_command: LastCommand,
}

/// What the tasks watch besides the plant, and how.
#[derive(Debug, Clone, Copy, Default)]
pub struct Watch {
    /// A plant that publishes nothing new for this long is lost (ns; 0: not watched).
    pub plant_silence_ns: u64,
    /// The same for the disturbance generator.
    pub disturbance_silence_ns: u64,
    /// Real time: feed release timing to the failsafe's miss counter, and declare the
    /// disturbance generator lost as soon as the supervisor finds it so. Never in lockstep,
    /// where wall time must not change the flight (there the clock declares it, at a hand-off).
    pub wall_clock: bool,
    /// The disturbance generator's pid, killed once it is declared lost (0: unknown), so that a
    /// frozen one never comes back into the flight.
    pub disturbance_pid: u32,
}

/// A state the monitor saw, for the run's trace: when the plant published it, and the cycle of
/// the command it had applied over the step that led to it ([`NO_CYCLE`]: none).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateSeen {
    pub cycle: u64,
    pub published_ns: u64,
    pub applied_command_cycle: u64,
}

/// The attitude task's latest command, for the flight sinks.
#[derive(Debug, Clone, Copy)]
struct SentCommand {
    /// The state cycle it was computed from.
    cycle: u64,
    rotor_speeds: [f64; 4],
    saturated: bool,
    setpoint: AttitudeSetpoint,
    failsafe: Option<Action>,
}

#[derive(Debug)]
pub struct ExecutiveTasks<S: FlightSink> {
    position: PositionCore,
    attitude: AttitudeCore,
    ports: TaskPorts,
    sink: S,
    flags: Arc<RunFlags>,
    watch: Watch,
    pub failsafe: Failsafe,
    faults: Faults,
    misses: MissFeed,
    disturbance_loss: DisturbanceLoss,
    last_command_sent: LastCommand,
    position_input: Option<PlantStateMsg>,
    attitude_input: Option<PlantStateMsg>,
    position_seen: Seen,
    attitude_seen: Seen,
    last_position: Option<(u64, PositionOutput)>,
    last_command: Option<SentCommand>,
    /// The disturbance sample in force, and the next one (real time publishes each half a hold
    /// period ahead of its cycle), for the flight sinks.
    disturbance: [DisturbanceMsg; 2],
    last_new_state_ns: u64,
    last_disturbance_ns: u64,
    states_seen: BoundedLog<StateSeen>,
    pub stats: MonitorStats,
}

/// A copy of `m` with NaN in its position, as a corrupt sensor sample would carry.
fn corrupted(mut m: PlantStateMsg) -> PlantStateMsg {
    m.position[0] = f64::NAN;
    m
}

fn flight_values(m: &PlantStateMsg) -> [f64; 9] {
    let (p, v, w) = (m.position, m.velocity, m.body_rates);
    [p[0], p[1], p[2], v[0], v[1], v[2], w[0], w[1], w[2]]
}

impl<S: FlightSink> ExecutiveTasks<S> {
    pub fn new(plan: &Plan, ports: TaskPorts, sink: S, flags: Arc<RunFlags>, watch: Watch, faults: Faults, feeds: TaskFeeds) -> Self {
        let hover = plan.airframe.hover_rotor_speed();
        let now = now_ns();
        Self {
            position: PositionCore::new(plan),
            attitude: AttitudeCore::new(plan),
            ports,
            sink,
            flags,
            watch,
            failsafe: Failsafe::new(plan.failsafe, [hover; 4]),
            faults,
            misses: feeds.misses,
            disturbance_loss: feeds.disturbance_loss,
            last_command_sent: feeds.last_command,
            position_input: None,
            attitude_input: None,
            position_seen: Seen::default(),
            attitude_seen: Seen::default(),
            last_position: None,
            last_command: None,
            disturbance: [DisturbanceMsg::default(); 2],
            last_new_state_ns: now,
            last_disturbance_ns: now,
            states_seen: BoundedLog::with_capacity(0),
            stats: MonitorStats::default(),
        }
    }

    /// Resumes what a freeze fault still holds stopped; call once the cycle is over.
    pub fn end_faults(&mut self) {
        self.faults.resume_all();
    }

    /// Keeps the first `capacity` states the monitor sees, for the run's trace (allocated now,
    /// before the cycle).
    pub fn keep_states(&mut self, capacity: usize) {
        self.states_seen = BoundedLog::with_capacity(capacity);
    }

    pub fn into_sink(mut self) -> (S, MonitorStats, BoundedLog<StateSeen>) {
        self.stats.states_unrecorded = self.ports.states.overflowed();
        (self.sink, self.stats, self.states_seen)
    }

    fn run_position(&mut self, frame: u64) {
        if let Some(s) = self.ports.states.newest_since(&mut self.position_seen) {
            self.position_input = Some(if self.faults.active(FaultKind::NanState, frame) { corrupted(s) } else { s });
        }
        let Some(input) = self.position_input else { return };
        // A state that cannot be flown on leaves the last setpoint in force; the attitude task's
        // failsafe check reports it.
        if !flight_values(&input).iter().chain(&input.attitude).all(|v| v.is_finite()) {
            return;
        }
        let state = plant_state(&input);
        let reference = self.position.reference_at(input.cycle);
        let out = self.position.step(&state, &reference);
        let sp = out.setpoint;
        let seq = self.stats.position_outputs;
        self.stats.position_outputs += 1;
        let msg = AttitudeSetpointMsg {
            seq,
            cycle: input.cycle,
            published_ns: now_ns(),
            thrust: sp.thrust,
            roll: sp.roll,
            pitch: sp.pitch,
            yaw: sp.yaw,
            sliding: out.sliding.into(),
            accel_cmd: out.accel_cmd.into(),
        };
        let flown = ReferenceMsg {
            seq,
            cycle: input.cycle,
            time_ns: input.time_ns,
            state_published_ns: input.published_ns,
            position: reference.position.into(),
            velocity: reference.velocity.into(),
            acceleration: reference.acceleration.into(),
            yaw: reference.yaw,
        };
        if !send(&self.ports.setpoint_out, msg) | !send(&self.ports.reference_out, flown) {
            self.stats.send_failures += 1;
        }
        self.last_position = Some((input.cycle, out));
    }

    fn run_attitude(&mut self, frame: u64) {
        self.faults.at_frame(frame);
        match self.ports.states.newest_since(&mut self.attitude_seen) {
            Some(s) => self.attitude_input = Some(if self.faults.active(FaultKind::NanState, frame) { corrupted(s) } else { s }),
            None => self.stats.stale_inputs += 1,
        }
        if let Some(sp) = latest(&self.ports.setpoint_in) {
            self.attitude.set_setpoint(AttitudeSetpoint { thrust: sp.thrust, roll: sp.roll, pitch: sp.pitch, yaw: sp.yaw });
        }
        if self.watch.wall_clock {
            let (missed, on_time) = self.misses.take();
            for _ in 0..missed {
                self.failsafe.note_release(true, frame);
            }
            for _ in 0..on_time {
                self.failsafe.note_release(false, frame);
            }
        }
        let Some(input) = self.attitude_input else { return };
        let flyable = self.failsafe.check_state(frame, input.cycle, &flight_values(&input), input.attitude);
        let mut mix = flyable.then(|| self.attitude.step(&plant_state(&input)));
        if let Some(m) = &mut mix
            && self.faults.active(FaultKind::NanCommand, frame)
        {
            m.rotor_speeds = [f64::NAN; 4];
        }
        let rotor_speeds = self.failsafe.command(frame, mix.map(|m| m.rotor_speeds));
        let saturated = mix.is_some_and(|m| m.saturated);
        if self.failsafe.trip().is_some() {
            self.stats.failsafe_commands += 1;
        }
        if !rotor_speeds.iter().all(|w| w.is_finite()) {
            self.stats.non_finite_commands_sent += 1;
        }
        let published_ns = now_ns();
        self.stats.state_to_command.record(published_ns.saturating_sub(input.published_ns));
        let msg = RotorCommandMsg {
            seq: self.stats.commands,
            cycle: input.cycle,
            state_published_ns: input.published_ns,
            published_ns,
            rotor_speeds,
            saturated: u32::from(saturated),
            _pad: 0,
        };
        if !self.faults.active(FaultKind::DropCommands, frame) {
            self.stats.commands += 1;
            if send(&self.ports.command_out, msg) {
                self.last_command_sent.0.set(Some((input.cycle, published_ns)));
            } else {
                self.stats.send_failures += 1;
            }
        }
        self.last_command = Some(SentCommand { cycle: input.cycle, rotor_speeds, saturated, setpoint: *self.attitude.setpoint(), failsafe: self.failsafe.acting() });
    }

    /// Drains new states into the flight sinks; the final call after the last frame picks up the
    /// last state.
    pub fn monitor(&mut self, frame: u64) -> Result<(), Stop> {
        self.flags.frame.store(frame, std::sync::atomic::Ordering::Relaxed);
        let now = now_ns();
        while let Ok(Some(d)) = self.ports.monitor_disturbance.receive() {
            self.disturbance = [self.disturbance[1], *d];
            self.last_disturbance_ns = now;
        }
        let mut got_new = false;
        while let Some(m) = self.ports.states.take_unread() {
            self.states_seen.push(StateSeen { cycle: m.cycle, published_ns: m.published_ns, applied_command_cycle: m.applied_command_cycle });
            got_new = true;
            self.stats.states += 1;
            self.stats.newest_cycle = Some(m.cycle);
            if m.applied_command_cycle != NO_CYCLE {
                self.stats.sensor_to_actuator.record(m.applied_command_latency_ns);
                if m.applied_command_slack_ns > 0 {
                    self.stats.command_slack.record(m.applied_command_slack_ns);
                }
            }
            self.stats.late_commands = m.late_commands;
            self.stats.late_disturbances = m.late_disturbances;
            self.stats.diverged_at_cycle = (m.diverged_at_cycle != NO_CYCLE).then_some(m.diverged_at_cycle);
            if m.esc_timed_out_ticks > self.stats.esc_timed_out_ticks {
                self.failsafe.raise(Cause::CommandTimeout, frame);
            }
            self.stats.esc_timed_out_ticks = m.esc_timed_out_ticks;
            self.stats.esc_non_finite_commands = m.esc_non_finite_commands;
            let control = self.last_command.filter(|c| c.cycle == m.cycle).map(|c| Control {
                position: self.last_position.filter(|p| p.0 == m.cycle).map(|p| p.1),
                setpoint: c.setpoint,
                rotor_command: c.rotor_speeds,
                mixer_saturated: c.saturated,
                disturbance: Vec3::from(self.disturbance.iter().rev().find(|d| d.cycle <= m.cycle).map_or([0.0; 3], |d| d.acceleration)),
                failsafe: c.failsafe,
            });
            let state = plant_state(&m);
            let reference = self.position.reference_at(m.cycle);
            let t = self.position.time_of(m.cycle);
            self.sink.record(&Sample { tick: m.cycle, t, state: &state, reference: &reference, control: control.as_ref() });
        }
        if got_new {
            self.last_new_state_ns = now;
        }
        let silent_for = |since: u64| ((now.saturating_sub(since)) / 1_000_000) as u32;
        if self.watch.plant_silence_ns > 0 && now.saturating_sub(self.last_new_state_ns) > self.watch.plant_silence_ns {
            let reason = LostReason::Silent { for_ms: silent_for(self.last_new_state_ns) };
            return Err(Stop::ParticipantLost { participant: "plant", reason, cycle: frame });
        }
        if self.watch.wall_clock && self.disturbance_loss.get().is_none() {
            if let Some(how) = self.flags.disturbance_lost() {
                self.disturbance_loss.declare(frame, how);
            } else if self.watch.disturbance_silence_ns > 0 && now.saturating_sub(self.last_disturbance_ns) > self.watch.disturbance_silence_ns {
                self.disturbance_loss.declare(frame, LostReason::Silent { for_ms: silent_for(self.last_disturbance_ns) });
            }
        }
        if let Some((cycle, how)) = self.disturbance_loss.get()
            && self.stats.disturbance_lost.is_none()
        {
            self.lose_disturbance(cycle, how);
        }
        self.flags.check(frame)
    }

    /// Once, when the disturbance generator is declared lost: the failsafe brings the vehicle
    /// down, and the generator is killed (a frozen one would otherwise come back into the
    /// flight when it thaws). The plant holds the last disturbance it received.
    #[cold]
    fn lose_disturbance(&mut self, cycle: u64, how: LostReason) {
        self.stats.disturbance_lost = Some((cycle, how));
        self.failsafe.raise(Cause::DisturbanceLost, cycle);
        realtime::signals::signal(self.watch.disturbance_pid, libc::SIGKILL);
        self.faults.forget_disturbance();
    }
}

impl<S: FlightSink> TaskSet for ExecutiveTasks<S> {
    type Stop = Stop;

    #[inline]
    fn run(&mut self, task: TaskId, frame: u64) {
        match task {
            POSITION_TASK => self.run_position(frame),
            ATTITUDE_TASK => self.run_attitude(frame),
            _ => {}
        }
    }

    fn end_frame(&mut self, frame: u64) -> Result<(), Stop> {
        self.monitor(frame)
    }
}
