//! Flags shared between the dispatcher, the supervisor and the signal handler. The dispatcher
//! only loads atomics: no lock, no system call.

use super::stop::{LostReason, Stop};
use bus::msg::Role;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};

#[derive(Debug, Default)]
pub struct RunFlags {
    /// Set by SIGINT, SIGTERM or SIGHUP.
    pub signal: Arc<AtomicBool>,
    /// Role of a lost participant the run cannot go on without (0: none), and how it was found.
    lost_role: AtomicU32,
    lost_how: AtomicU32,
    /// How the disturbance generator was found lost (0: it was not). The run flies on without
    /// it, in failsafe; the clock or the tasks declare the loss at a cycle of their own.
    disturbance_lost_how: AtomicU32,
    /// Set when the dispatcher is done, so the supervisor stops watching.
    pub over: AtomicBool,
    /// The frame the dispatcher last finished, for progress lines (one relaxed store per frame).
    pub frame: AtomicU64,
}

/// How a supervisor's finding is stored: 1 the process ended, 2 its node died.
fn code_of(how: LostReason) -> u32 {
    if how == LostReason::NodeDead { 2 } else { 1 }
}

fn reason_of(code: u32) -> Option<LostReason> {
    match code {
        0 => None,
        2 => Some(LostReason::NodeDead),
        _ => Some(LostReason::ProcessEnded),
    }
}

impl RunFlags {
    /// Flags whose stop signal is `signal` (raised by the process's signal handlers).
    pub fn new(signal: Arc<AtomicBool>) -> Arc<Self> {
        Arc::new(Self { signal, ..Self::default() })
    }

    /// Records the first participant found lost (later ones are ignored). A lost plant stops
    /// the run; a lost disturbance generator is only noted ([`Self::disturbance_lost`]).
    pub fn set_lost(&self, role: Role, how: LostReason) {
        let first_of = |cell: &AtomicU32, value: u32| cell.compare_exchange(0, value, Ordering::SeqCst, Ordering::SeqCst).is_ok();
        match role {
            Role::Disturbance => {
                first_of(&self.disturbance_lost_how, code_of(how));
            }
            Role::Plant => {
                if first_of(&self.lost_role, role as u32) {
                    self.lost_how.store(code_of(how), Ordering::SeqCst);
                }
            }
        }
    }

    /// How the supervisor found the disturbance generator lost, if it did.
    #[inline]
    pub fn disturbance_lost(&self) -> Option<LostReason> {
        reason_of(self.disturbance_lost_how.load(Ordering::Relaxed))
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
                let reason = reason_of(self.lost_how.load(Ordering::Relaxed)).unwrap_or(LostReason::ProcessEnded);
                Err(Stop::ParticipantLost { participant: role, reason, cycle })
            }
        }
    }
}
