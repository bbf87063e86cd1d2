//! What the built-in tasks share beyond the signals they declare: the failsafe and the guard
//! every rotor command passes on its way out, the flight's counters, the last outputs the
//! monitor matches with the states, and the estimators' ring. It is the flight's, not a task's:
//! a user's task never reaches it and changes the flight only through the signals it writes.

use crate::cores::Timeline;
use crate::estimation::Estimation;
use crate::failsafe::Failsafe;
use crate::faults::{DataFault, DataFaults};
use crate::io::{CommandSample, SetpointSample, StateSample, TaskWorld};
use crate::monitor::{LastOutputs, SentCommand};
use crate::stats::FlightStats;
use controllers::{AttitudeSetpoint, MixerOutput, PositionOutput, RefSample};

#[derive(Debug)]
pub struct Shared {
    pub(crate) timeline: Timeline,
    pub(crate) failsafe: Failsafe,
    pub(crate) faults: DataFaults,
    /// The rotor speed that holds the vehicle's weight (rad/s): what [`DataFault::HoverCommands`]
    /// sends.
    pub(crate) hover: f64,
    /// Real time: each release's timing feeds the failsafe's miss counter (never in virtual time,
    /// where wall time must not change the flight).
    pub(crate) count_misses: bool,
    /// Releases late and on time since the attitude task last fed the miss counter.
    pub(crate) misses: (u32, u32),
    pub(crate) last: LastOutputs,
    pub(crate) stats: FlightStats,
    /// The built-in estimators' state, where the plan has them.
    pub(crate) estimation: Option<Estimation>,
    /// When the plant published the state the attitude estimator last stepped on.
    pub(crate) estimated_state_published_ns: u64,
}

impl Shared {
    /// Publishes the position law's `output`, computed from `input` and `reference`.
    pub(crate) fn publish_position(&mut self, world: &mut dyn TaskWorld, input: &StateSample, output: PositionOutput, reference: RefSample) {
        let seq = self.stats.position_outputs;
        self.stats.position_outputs += 1;
        let sample = SetpointSample { seq, cycle: input.cycle, time_ns: input.time_ns, state_published_ns: input.published_ns, published_ns: world.now_ns(), output, reference };
        if !world.publish_setpoint(&sample) {
            self.stats.send_failures += 1;
        }
        self.last.position = Some((input.cycle, output));
    }

    /// Feeds the releases timed since the last call into the failsafe's miss counter.
    pub(crate) fn feed_misses(&mut self, frame: u64) {
        let (missed, on_time) = std::mem::take(&mut self.misses);
        for _ in 0..missed {
            self.failsafe.note_release(true, frame);
        }
        for _ in 0..on_time {
            self.failsafe.note_release(false, frame);
        }
    }

    /// Whether the attitude task of `frame` may fly on `input` (the failsafe's checks of it).
    pub(crate) fn admit(&mut self, frame: u64, input: &StateSample) -> bool {
        self.failsafe.check_state(frame, input.cycle, &input.flight_values(), input.attitude_xyzw())
    }

    /// The guard between the mixer and the rotors: `mix` (`None`: none could be computed from
    /// `input`) passed through the failsafe and the data faults, sent, and counted. Returns the
    /// rotor speeds that left, always finite.
    pub(crate) fn send_command(&mut self, world: &mut dyn TaskWorld, frame: u64, input: &StateSample, mut mix: Option<MixerOutput>, setpoint: AttitudeSetpoint) -> [f64; 4] {
        if let Some(m) = &mut mix
            && self.faults.active(DataFault::NanCommand, frame)
        {
            m.rotor_speeds = [f64::NAN; 4];
        }
        let mut rotor_speeds = self.failsafe.command(frame, mix.map(|m| m.rotor_speeds));
        if self.faults.active(DataFault::HoverCommands, frame) && self.failsafe.acting().is_none() {
            rotor_speeds = [self.hover; 4];
        }
        let saturated = mix.is_some_and(|m| m.saturated);
        if self.failsafe.trip().is_some() {
            self.stats.failsafe_commands += 1;
        }
        if !rotor_speeds.iter().all(|w| w.is_finite()) {
            self.stats.non_finite_commands_sent += 1;
        }
        let published_ns = world.now_ns();
        self.stats.state_to_command.record(published_ns.saturating_sub(input.published_ns));
        let command = CommandSample { seq: self.stats.commands, cycle: input.cycle, state_published_ns: input.published_ns, published_ns, rotor_speeds, saturated };
        if !self.faults.active(DataFault::DropCommands, frame) {
            self.stats.commands += 1;
            if !world.send_command(&command) {
                self.stats.send_failures += 1;
            }
        }
        self.last.command = Some(SentCommand { cycle: input.cycle, rotor_speeds, saturated, setpoint, failsafe: self.failsafe.acting() });
        rotor_speeds
    }

    /// Publishes the estimators' belief if it changed since `before`.
    pub(crate) fn publish_estimate(&mut self, world: &mut dyn TaskWorld, before: Option<crate::estimation::Estimate>) {
        if let Some(e) = self.last.estimate.filter(|e| Some(*e) != before) {
            world.publish_estimate(&e, self.estimated_state_published_ns);
        }
    }
}
