//! Service names. Every service of a run lives under `quadexec/<run>/`, so runs never cross.

/// The services of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// [`crate::msg::RunSpecMsg`], executive → participants, kept in history for late joiners.
    RunSpec,
    /// [`crate::msg::ControlMsg`], executive → participants: ticks, start, stop.
    Control,
    /// [`crate::msg::JoinMsg`], participants → executive.
    Join,
    /// [`crate::msg::PlantStateMsg`], plant → executive (and telemetry).
    PlantState,
    /// [`crate::msg::RotorCommandMsg`], executive's attitude task → plant.
    RotorCommand,
    /// [`crate::msg::DisturbanceMsg`], disturbance generator → plant (and executive).
    Disturbance,
    /// [`crate::msg::AttitudeSetpointMsg`], position task → attitude task.
    AttitudeSetpoint,
    /// [`crate::msg::TaskTimingMsg`], executive → telemetry: one per task release.
    TaskTiming,
    /// Event: wakes the disturbance generator on lockstep ticks where a draw is due.
    DisturbanceWake,
}

impl Topic {
    /// The name below the run's prefix.
    pub fn suffix(self) -> &'static str {
        match self {
            Self::RunSpec => "run/spec",
            Self::Control => "run/control",
            Self::Join => "run/join",
            Self::PlantState => "plant/state",
            Self::RotorCommand => "plant/rotor_command",
            Self::Disturbance => "disturbance/acceleration",
            Self::AttitudeSetpoint => "executive/attitude_setpoint",
            Self::TaskTiming => "executive/task_timing",
            Self::DisturbanceWake => "disturbance/wake",
        }
    }

    /// Subscriber queue depth. Queues are bounded and overflow drops the oldest sample, so a slow
    /// reader never blocks a writer.
    pub fn queue_depth(self) -> usize {
        match self {
            Self::RunSpec => 1,
            Self::Join => 16,
            // The disturbance generator, asleep between draws, reads only the newest tick.
            Self::Control => 8,
            // The executive drains states every frame; the depth covers a stalled frame or two.
            Self::PlantState => 64,
            Self::RotorCommand | Self::Disturbance | Self::AttitudeSetpoint => 16,
            Self::TaskTiming => 1024,
            Self::DisturbanceWake => 1,
        }
    }

    /// Samples a new subscriber receives from before it joined.
    pub fn history(self) -> usize {
        match self {
            Self::RunSpec | Self::Disturbance => 1,
            Self::Join => 4,
            _ => 0,
        }
    }

    /// The full service name for run `run`.
    pub fn service_name(self, run: &str) -> String {
        format!("quadexec/{run}/{}", self.suffix())
    }
}
