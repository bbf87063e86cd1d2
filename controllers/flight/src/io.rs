//! What the flight's tasks read and write, as the world around them presents it: the plant's
//! states, the setpoint between the position and the attitude task, the rotor commands, the
//! disturbance in force. In-process ([`crate::sim`]) that world is a plant stepped in memory; in a
//! multi-process run it is the executive's iceoryx2 ports. The task set is one and the same over
//! either, so the order of a tick is written once.
//!
//! The samples here are the flight's own plain types: each side converts its messages into them
//! once, at its boundary.

use crate::estimation::Estimate;
use plant::PlantState;
use plant::sensors::SensorReadings;

/// "No cycle" in the fields of a sample that may have none.
pub const NO_CYCLE: u64 = u64::MAX;

/// A state of the plant, as the plant published it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateSample {
    pub cycle: u64,
    /// Run time of the cycle (ns) and when the plant published the state (CLOCK_MONOTONIC ns,
    /// or virtual time in-process).
    pub time_ns: u64,
    pub published_ns: u64,
    pub state: PlantState,
    /// The command the plant applied over the step that led here: its cycle ([`NO_CYCLE`]: none),
    /// from its state's publication to its taking effect (ns), and how long before its actuation
    /// instant it was sent (ns; 0 where not measured).
    pub applied_command_cycle: u64,
    pub applied_command_latency_ns: u64,
    pub applied_command_slack_ns: u64,
    /// Scheduled actuation's account in real time: inputs that missed their instant so far, and
    /// the first cycle one did ([`NO_CYCLE`]: none).
    pub late_commands: u64,
    pub late_disturbances: u64,
    pub diverged_at_cycle: u64,
    /// The plant's ESCs so far: ticks with the rotors cut for want of a command, non-finite
    /// commands refused.
    pub esc_timed_out_ticks: u64,
    pub esc_non_finite_commands: u64,
    /// What the plant's sensors read at this state (`None`: a plant without sensors): the IMU
    /// sample of this tick, and the position fix that arrived on it, stamped with its own tick.
    pub sensors: Option<SensorReadings>,
}

impl StateSample {
    /// The values the failsafe checks for being finite: position, velocity, body rates.
    pub fn flight_values(&self) -> [f64; 9] {
        let s = &self.state;
        [s.position.x, s.position.y, s.position.z, s.velocity.x, s.velocity.y, s.velocity.z, s.body_rates.x, s.body_rates.y, s.body_rates.z]
    }

    /// The attitude quaternion as (x, y, z, w), as it came.
    pub fn attitude_xyzw(&self) -> [f64; 4] {
        let q = self.state.attitude.coords;
        [q.x, q.y, q.z, q.w]
    }
}

/// The position task's output: the setpoint for the attitude task, with what it came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetpointSample {
    pub seq: u64,
    /// The state it was computed from: its cycle, run time and publication.
    pub cycle: u64,
    pub time_ns: u64,
    pub state_published_ns: u64,
    pub published_ns: u64,
    pub output: controllers::PositionOutput,
    pub reference: controllers::RefSample,
}

/// The attitude task's output: the rotor command sent for a state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandSample {
    pub seq: u64,
    pub cycle: u64,
    pub state_published_ns: u64,
    pub published_ns: u64,
    pub rotor_speeds: [f64; 4],
    pub saturated: bool,
}

/// A disturbance draw: the acceleration in force from `cycle` until the next draw (m/s², NED).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DisturbanceSample {
    pub cycle: u64,
    pub acceleration: [f64; 3],
}

/// A reader's place among the states: how many it had seen when it last looked.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Seen(pub u64);

/// What a task can read of the plant: the newest state since it last looked (each task has its
/// own [`Seen`]).
pub trait StateSource {
    fn newest_state(&mut self, seen: &mut Seen) -> Option<StateSample>;
}

/// The world around the flight's tasks.
pub trait FlightIo: StateSource {
    /// Why the world can end the run (a participant lost, a signal); never, in-process.
    type Stop;
    /// The oldest state not recorded yet, taken, if its cycle is `up_to` or earlier: the monitor
    /// records every state once, after the frame that flew on it (a state that came early, the
    /// plant already stepped on by the command just sent, waits for its own frame).
    fn take_unrecorded_state(&mut self, up_to: u64) -> Option<StateSample>;
    /// The next disturbance draw not seen yet, taken.
    fn take_disturbance(&mut self) -> Option<DisturbanceSample>;
    /// Publishes the position task's output (for telemetry: the attitude task gets it from the
    /// task set); false if it could not be sent. A run defers the send to the end of the frame
    /// and counts its failures there, so it answers true.
    fn publish_setpoint(&mut self, setpoint: &SetpointSample) -> bool;
    /// Publishes the estimators' belief each time it changes, of the state published at
    /// `state_published_ns` (for telemetry; a run sends the frame's last at the end of the
    /// frame). In-process: nothing.
    fn publish_estimate(&mut self, _estimate: &Estimate, _state_published_ns: u64) {}
    /// Sends a rotor command to the plant; false if it could not be sent.
    fn send_command(&mut self, command: &CommandSample) -> bool;
    /// Now (ns): CLOCK_MONOTONIC in a run, virtual time in-process.
    fn now_ns(&self) -> u64;
    /// Once frame `frame` is released, before its first task: what the world does at exact
    /// cycles (a run's process faults), outside every task's measured time.
    fn at_frame(&mut self, _frame: u64) {}
    /// After each frame's tasks and monitor: whatever outside the flight ends the run.
    fn end_frame(&mut self, frame: u64) -> Result<(), Self::Stop>;
    /// Whether the world keeps the trajectory digest after frame `frame` (a run's recorder,
    /// every few seconds of flight): then [`FlightIo::checkpoint`] is given it.
    fn checkpoint_due(&self, _frame: u64) -> bool {
        false
    }
    /// The trajectory digest after the monitor drained frame `frame`, over `states` states.
    fn checkpoint(&mut self, _frame: u64, _states: u64, _digest: [u8; 32]) {}
    /// The cycle a participant was lost at, where `stop` (what ended the run) is that loss: a
    /// run's, and a replay's on the run's own answers. In-process: never.
    fn lost_at(&self, _stop: &Self::Stop) -> Option<u64> {
        None
    }
    /// The cycle the disturbance generator was declared lost at, if it was (a run's; never
    /// in-process).
    fn disturbance_lost_at(&self) -> Option<u64> {
        None
    }
}

/// The world as a task's context holds it: the states to read, and the outputs the built-in
/// tasks put out (the setpoint and the estimate published, the command sent). Every
/// [`FlightIo`] is one.
pub trait TaskWorld: StateSource {
    fn publish_setpoint(&mut self, setpoint: &SetpointSample) -> bool;
    fn publish_estimate(&mut self, estimate: &Estimate, state_published_ns: u64);
    fn send_command(&mut self, command: &CommandSample) -> bool;
    fn now_ns(&self) -> u64;
}

impl<T: FlightIo> TaskWorld for T {
    #[inline]
    fn publish_setpoint(&mut self, setpoint: &SetpointSample) -> bool {
        FlightIo::publish_setpoint(self, setpoint)
    }
    #[inline]
    fn publish_estimate(&mut self, estimate: &Estimate, state_published_ns: u64) {
        FlightIo::publish_estimate(self, estimate, state_published_ns);
    }
    #[inline]
    fn send_command(&mut self, command: &CommandSample) -> bool {
        FlightIo::send_command(self, command)
    }
    #[inline]
    fn now_ns(&self) -> u64 {
        FlightIo::now_ns(self)
    }
}
