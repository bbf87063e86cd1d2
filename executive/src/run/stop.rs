//! Why a multi-process run ends before its last frame, as the run's clocks and tasks report it
//! to the dispatcher (which only passes it on). Plain data, so stopping allocates nothing.

use bus::msg::Role;

/// Why a run ends before its last frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// Ctrl-C, SIGTERM or SIGHUP.
    Signal,
    /// A participant died, exited or fell silent; `cycle` is the frame that noticed.
    ParticipantLost { participant: Role, reason: LostReason, cycle: u64 },
}

/// How a participant was found lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LostReason {
    /// Its process ended (the supervisor reaped it).
    ProcessEnded,
    /// Its iceoryx2 node is dead (the process was killed; found by the node monitor).
    NodeDead,
    /// Real time: it published nothing new for this long.
    Silent { for_ms: u32 },
    /// Lockstep: it did not answer a release within the hand-off timeout.
    NoHandOff { waited_ms: u32 },
}

impl std::fmt::Display for LostReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::ProcessEnded => write!(f, "its process ended"),
            Self::NodeDead => write!(f, "its node died (process killed)"),
            Self::Silent { for_ms } => write!(f, "it published nothing for {for_ms} ms"),
            Self::NoHandOff { waited_ms } => write!(f, "it did not answer within {waited_ms} ms"),
        }
    }
}
