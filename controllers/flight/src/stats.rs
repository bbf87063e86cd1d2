//! What a flight counts as it goes: states seen and what the plant said of each, outputs sent,
//! stale inputs, the failsafe's commands, and the latencies across the loop. Fixed histograms:
//! counting never allocates.

use crate::io::{NO_CYCLE, StateSample};
use scheduling::timing::LatencyHistogram;

#[derive(Debug, Clone, Default)]
pub struct FlightStats {
    /// From the plant publishing state k to the plant taking the command computed from it.
    pub sensor_to_actuator: LatencyHistogram,
    /// From the plant publishing state k to the attitude task sending the command for it.
    pub state_to_command: LatencyHistogram,
    /// States the monitor saw, and the newest cycle among them.
    pub states: u64,
    pub newest_cycle: Option<u64>,
    /// Attitude releases that found no state newer than the previous frame's.
    pub stale_inputs: u64,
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
    /// Scheduled actuation, from the plant's newest state: how long before its actuation
    /// instant each applied command was sent; inputs that missed their instant, and the first
    /// cycle one did (from which the run no longer flies what the model flies).
    pub command_slack: LatencyHistogram,
    pub late_commands: u64,
    pub late_disturbances: u64,
    pub diverged_at_cycle: Option<u64>,
}

impl FlightStats {
    /// What state `m` says of the plant's side of the loop.
    pub fn note_state(&mut self, m: &StateSample) {
        self.states += 1;
        self.newest_cycle = Some(m.cycle);
        if m.applied_command_cycle != NO_CYCLE {
            self.sensor_to_actuator.record(m.applied_command_latency_ns);
            if m.applied_command_slack_ns > 0 {
                self.command_slack.record(m.applied_command_slack_ns);
            }
        }
        self.late_commands = m.late_commands;
        self.late_disturbances = m.late_disturbances;
        self.diverged_at_cycle = (m.diverged_at_cycle != NO_CYCLE).then_some(m.diverged_at_cycle);
    }
}
