//! Faults on the tasks' own inputs and outputs, at exact cycles: a NaN in the state the tasks
//! read, a NaN out of the attitude core, commands not sent, or sent as the hover speed. Data, so the same fault at the same
//! cycle gives the same flight every time, and a replay of a run can inject it again. (A run's
//! faults on processes, freezing or killing one, are the run's own.)

/// A fault on the tasks' data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataFault {
    /// The tasks read NaN in the plant's position.
    NanState,
    /// The attitude core's command comes out NaN (before the failsafe).
    NanCommand,
    /// No rotor command is sent.
    DropCommands,
    /// The rotors get the hover speed instead of the attitude task's command: a lost frame whose
    /// stand-in is the linearised loop's zero output (no torque, the thrust that holds the
    /// vehicle's weight). Sent as a command, so the ESCs' timeout never sees a gap.
    HoverCommands,
}

/// The data faults of a flight, each over cycles `from..until`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DataFaults {
    windows: Vec<(DataFault, u64, u64)>,
}

impl DataFaults {
    pub fn new(windows: Vec<(DataFault, u64, u64)>) -> Self {
        Self { windows }
    }

    /// Whether `fault` acts at `cycle`.
    #[inline]
    pub fn active(&self, fault: DataFault, cycle: u64) -> bool {
        self.windows.iter().any(|&(f, from, until)| f == fault && (from..until).contains(&cycle))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fault_acts_over_its_window_only() {
        let f = DataFaults::new(vec![(DataFault::DropCommands, 10, 12)]);
        assert_eq!((9..13).map(|c| f.active(DataFault::DropCommands, c)).collect::<Vec<_>>(), [false, true, true, false]);
        assert!(!f.active(DataFault::NanState, 10));
    }
}
