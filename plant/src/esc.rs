//! What the electronic speed controllers do with the commands they receive: the plant side of
//! the failsafe. A command that stops coming, or that is not a number, never keeps the rotors
//! spinning: after `timeout_ticks` ticks without a fresh command, or at once for a non-finite
//! one, the rotors are commanded to zero, as an ESC does when its signal stops.

/// The ESCs of the four rotors.
#[derive(Debug, Clone, PartialEq)]
pub struct Esc {
    timeout_ticks: u64,
    command: [f64; 4],
    last_fresh_tick: u64,
    /// Ticks on which the rotors were cut for a missing command.
    pub timed_out_ticks: u64,
    /// Commands refused for a non-finite value.
    pub non_finite_commands: u64,
}

impl Esc {
    /// ESCs holding `initial` as if it had arrived at tick 0; `timeout_ticks == 0` never times out.
    pub fn new(initial: [f64; 4], timeout_ticks: u64) -> Self {
        Self { timeout_ticks, command: initial, last_fresh_tick: 0, timed_out_ticks: 0, non_finite_commands: 0 }
    }

    /// A command arrived before tick `tick`.
    #[inline]
    pub fn receive(&mut self, tick: u64, command: [f64; 4]) {
        self.last_fresh_tick = tick;
        if command.iter().all(|c| c.is_finite()) {
            self.command = command;
        } else {
            self.non_finite_commands += 1;
            self.command = [0.0; 4];
        }
    }

    /// The command the rotors get over tick `tick`.
    #[inline]
    pub fn output(&mut self, tick: u64) -> [f64; 4] {
        if self.timeout_ticks > 0 && tick.saturating_sub(self.last_fresh_tick) > self.timeout_ticks {
            self.timed_out_ticks += 1;
            [0.0; 4]
        } else {
            self.command
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fresh_command_passes_and_is_held_up_to_the_timeout() {
        let mut esc = Esc::new([400.0; 4], 3);
        esc.receive(1, [500.0, 501.0, 502.0, 503.0]);
        assert_eq!(esc.output(1), [500.0, 501.0, 502.0, 503.0]);
        assert_eq!(esc.output(4), [500.0, 501.0, 502.0, 503.0], "3 ticks old: still held");
        assert_eq!(esc.output(5), [0.0; 4], "4 ticks old: cut");
        assert_eq!(esc.timed_out_ticks, 1);
        esc.receive(6, [450.0; 4]);
        assert_eq!(esc.output(6), [450.0; 4], "a fresh command brings the rotors back");
    }

    #[test]
    fn a_non_finite_command_cuts_the_rotors_at_once() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut esc = Esc::new([400.0; 4], 0);
            esc.receive(1, [500.0, bad, 500.0, 500.0]);
            assert_eq!(esc.output(1), [0.0; 4]);
            assert_eq!(esc.non_finite_commands, 1);
            assert_eq!(esc.output(1_000_000), [0.0; 4], "no timeout configured: the cut holds");
        }
    }
}
