//! Flags shared between the dispatcher, the supervisor and the signal handler. The dispatcher
//! only loads atomics: no lock, no system call.

use crate::dispatch::{LostReason, Stop};
use bus::msg::Role;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};

#[derive(Debug, Default)]
pub struct RunFlags {
    /// Set by SIGINT, SIGTERM or SIGHUP.
    pub signal: Arc<AtomicBool>,
    /// Role of a lost participant (0: none), and how it was found.
    lost_role: AtomicU32,
    lost_how: AtomicU32,
    /// Set when the dispatcher is done, so the supervisor stops watching.
    pub over: AtomicBool,
    /// The frame the dispatcher last finished, for progress lines (one relaxed store per frame).
    pub frame: AtomicU64,
}

impl RunFlags {
    /// Flags whose stop signal is `signal` (raised by the process's signal handlers).
    pub fn new(signal: Arc<AtomicBool>) -> Arc<Self> {
        Arc::new(Self { signal, ..Self::default() })
    }

    /// Records the first participant found lost (later ones are ignored).
    pub fn set_lost(&self, role: Role, how: LostReason) {
        let code = match how {
            LostReason::NodeDead => 2,
            _ => 1,
        };
        if self.lost_role.compare_exchange(0, role as u32, Ordering::SeqCst, Ordering::SeqCst).is_ok() {
            self.lost_how.store(code, Ordering::SeqCst);
        }
    }

    /// The reason the run must stop now, if any.
    #[inline]
    pub fn check(&self, cycle: u64) -> Result<(), Stop> {
        if self.signal.load(Ordering::Relaxed) {
            return Err(Stop::Signal);
        }
        match Role::from_u32(self.lost_role.load(Ordering::Relaxed)) {
            None => Ok(()),
            Some(role) => {
                let reason = if self.lost_how.load(Ordering::Relaxed) == 2 { LostReason::NodeDead } else { LostReason::ProcessEnded };
                Err(Stop::ParticipantLost { participant: role.name(), reason, cycle })
            }
        }
    }
}
