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
    /// [`crate::msg::TimingSummaryMsg`], executive → telemetry: per task, once a second.
    TimingSummary,
    /// [`crate::msg::ReferenceMsg`], position task → telemetry.
    Reference,
    /// [`crate::msg::EstimateMsg`], the executive's estimators → telemetry.
    Estimate,
    /// [`crate::msg::RunEventMsg`], executive → telemetry.
    RunEvent,
    /// Event: wakes the disturbance generator on lockstep ticks where a draw is due.
    DisturbanceWake,
    /// [`crate::msg::FlightRecordMsg`], executive → its flight recorder: what a run keeps for
    /// its timing script, in batches.
    FlightRecord,
    /// [`crate::msg::RecordAckMsg`], flight recorder → executive: the batches it has taken, so
    /// a lockstep run (virtual time) waits for it rather than outrun its queue.
    FlightRecordAck,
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
            Self::TimingSummary => "executive/timing_summary",
            Self::Reference => "executive/reference",
            Self::Estimate => "executive/estimate",
            Self::RunEvent => "run/event",
            Self::DisturbanceWake => "disturbance/wake",
            Self::FlightRecord => "executive/flight_record",
            Self::FlightRecordAck => "recorder/ack",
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
            // The control loop reads only the newest of these; the depth is for the telemetry
            // bridge, which polls every millisecond or so: it rides out half a second of a
            // stalled reader before the oldest samples go.
            Self::PlantState | Self::RotorCommand | Self::AttitudeSetpoint | Self::Estimate => 512,
            Self::Disturbance => 16,
            // Telemetry readers poll every millisecond or so; these depths ride out ~0.5 s stalls.
            Self::TaskTiming => 1024 + 256,
            Self::TimingSummary | Self::Reference => 256,
            Self::RunEvent => 32,
            Self::DisturbanceWake => 1,
            // About a hundred batches a second: the recorder may fall 10 s behind before the
            // oldest go (and are counted, by their sequence numbers).
            Self::FlightRecord => 1024,
            // Only the newest counts.
            Self::FlightRecordAck => 4,
        }
    }

    /// Subscribers a service admits. The flight record's has one reader (and room for one
    /// more), so its shared memory (every subscriber's queue) stays small: it is locked into
    /// the executive's memory with the rest.
    pub fn max_subscribers(self) -> usize {
        match self {
            Self::FlightRecord | Self::FlightRecordAck => 2,
            _ => 8,
        }
    }

    /// Samples a new subscriber receives from before it joined.
    pub fn history(self) -> usize {
        match self {
            Self::RunSpec | Self::Disturbance => 1,
            Self::Join => 4,
            Self::RunEvent => 8,
            _ => 0,
        }
    }

    /// The full service name for run `run`.
    pub fn service_name(self, run: &str) -> String {
        format!("quadexec/{run}/{}", self.suffix())
    }
}
