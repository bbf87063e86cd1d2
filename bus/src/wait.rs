//! Bounded waiting for a sample in lockstep: spin briefly (the answer usually comes within
//! microseconds), then yield the CPU, then sleep in short naps, until a deadline. Spinning alone
//! would starve a two-core machine when several runs share it; sleeping alone would cost a
//! wake-up (tens of microseconds on this VM) per hand-off.

use realtime::time::now_ns;
use std::time::Duration;

/// Escalating back-off with a deadline.
#[derive(Debug, Clone)]
pub struct Backoff {
    started_ns: u64,
    deadline_ns: u64,
    polls: u32,
}

/// Polls spent spinning, then yielding, before napping.
const SPIN_POLLS: u32 = 2_000;
const YIELD_POLLS: u32 = 4_000;
const NAP: Duration = Duration::from_micros(50);

impl Backoff {
    /// A back-off that gives up `timeout` from now.
    pub fn new(timeout: Duration) -> Self {
        let started_ns = now_ns();
        Self { started_ns, deadline_ns: started_ns + timeout.as_nanos() as u64, polls: 0 }
    }

    /// Waits a little before the next poll; false once the deadline has passed.
    #[inline]
    pub fn pause(&mut self) -> bool {
        self.polls = self.polls.saturating_add(1);
        if self.polls < SPIN_POLLS {
            std::hint::spin_loop();
        } else if self.polls < SPIN_POLLS + YIELD_POLLS {
            std::thread::yield_now();
        } else {
            std::thread::sleep(NAP);
        }
        // Reading the clock is cheap (vDSO); check it every few polls anyway.
        self.polls % 64 != 0 || now_ns() < self.deadline_ns
    }

    /// Time waited so far.
    pub fn waited(&self) -> Duration {
        Duration::from_nanos(now_ns() - self.started_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gives_up_after_the_timeout_and_not_much_later() {
        let mut b = Backoff::new(Duration::from_millis(20));
        while b.pause() {}
        let waited = b.waited();
        assert!(waited >= Duration::from_millis(20));
        assert!(waited < Duration::from_secs(2), "{waited:?}");
    }
}
