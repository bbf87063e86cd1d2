//! The monitor: after each frame's tasks, it takes every new state and disturbance draw from the
//! world, matches each state with what the controllers did with it, and hands the sample to the
//! flight sinks; it keeps the plant's own account (the command each state applied, the ESCs'
//! cuts, late inputs) in the flight's statistics, and trips the failsafe when the ESCs report
//! they cut the rotors. The one place a [`Control`] is built, whichever way the flight runs.

use crate::cores::Timeline;
use crate::estimation::Estimate;
use crate::failsafe::{Action, Cause, Failsafe};
use crate::io::{DisturbanceSample, FlightIo, NO_CYCLE};
use crate::sample::{Control, FlightSink, Sample};
use crate::stats::FlightStats;
use controllers::{AttitudeSetpoint, PositionOutput};
use plant::Vec3;

/// A state the monitor saw, for a run's trace and timing script: when the plant published it, the
/// cycle of the command it had applied over the step that led to it ([`NO_CYCLE`]: none).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateSeen {
    pub cycle: u64,
    pub published_ns: u64,
    pub applied_command_cycle: u64,
    /// The plant's count of disturbance draws that came late, so far.
    pub late_disturbances: u64,
}

/// The attitude task's latest command, as the monitor matches it to its state.
#[derive(Debug, Clone, Copy)]
pub struct SentCommand {
    /// The state cycle it was computed from.
    pub cycle: u64,
    pub rotor_speeds: [f64; 4],
    pub saturated: bool,
    pub setpoint: AttitudeSetpoint,
    pub failsafe: Option<Action>,
}

/// What the tasks last put out, for the monitor to match with the states.
#[derive(Debug, Clone, Copy, Default)]
pub struct LastOutputs {
    pub position: Option<(u64, PositionOutput)>,
    pub command: Option<SentCommand>,
    /// The estimators' newest belief (`None`: no estimator, or none yet).
    pub estimate: Option<Estimate>,
}

#[derive(Debug)]
pub struct Monitor<S> {
    sink: S,
    timeline: Timeline,
    /// The disturbance draw in force, and the next one (a run may see a draw a little ahead of
    /// its cycle).
    disturbance: [DisturbanceSample; 2],
}

impl<S: FlightSink> Monitor<S> {
    pub fn new(sink: S, timeline: Timeline) -> Self {
        Self { sink, timeline, disturbance: [DisturbanceSample::default(); 2] }
    }

    pub fn sink(&self) -> &S {
        &self.sink
    }

    pub fn into_sink(self) -> S {
        self.sink
    }

    /// The disturbance in force at `cycle`, from the draws seen.
    fn disturbance_at(&self, cycle: u64) -> Vec3 {
        Vec3::from(self.disturbance.iter().rev().find(|d| d.cycle <= cycle).map_or([0.0; 3], |d| d.acceleration))
    }

    /// Drains the world's new draws and states into the sinks (see the module header); returns
    /// whether a new state came.
    pub fn drain<Io: FlightIo>(&mut self, io: &mut Io, frame: u64, last: &LastOutputs, failsafe: &mut Failsafe, stats: &mut FlightStats) -> bool {
        while let Some(d) = io.take_disturbance() {
            self.disturbance = [self.disturbance[1], d];
        }
        let mut got_new = false;
        while let Some(m) = io.take_unrecorded_state(frame) {
            got_new = true;
            stats.note_state(&m);
            if m.esc_timed_out_ticks > stats.esc_timed_out_ticks {
                failsafe.raise(Cause::CommandTimeout, frame);
            }
            stats.esc_timed_out_ticks = m.esc_timed_out_ticks;
            stats.esc_non_finite_commands = m.esc_non_finite_commands;
            let control = last.command.filter(|c| c.cycle == m.cycle).map(|c| Control {
                position: last.position.filter(|p| p.0 == m.cycle).map(|p| p.1),
                setpoint: c.setpoint,
                rotor_command: c.rotor_speeds,
                mixer_saturated: c.saturated,
                failsafe: c.failsafe,
                disturbance: self.disturbance_at(m.cycle),
            });
            let reference = self.timeline.reference_at(m.cycle);
            let t = self.timeline.time_of(m.cycle);
            let estimate = last.estimate.filter(|e| e.attitude_cycle == m.cycle);
            self.sink.record(&Sample { tick: m.cycle, t, state: &m.state, reference: &reference, control: control.as_ref(), sensors: m.sensors.as_ref(), estimate: estimate.as_ref() });
        }
        got_new
    }
}

/// `NO_CYCLE` as `None`.
pub fn cycle_of(c: u64) -> Option<u64> {
    (c != NO_CYCLE).then_some(c)
}
