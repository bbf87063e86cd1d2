//! A participant started by hand has no parent to lose: it watches the executive's control
//! messages instead (the executive heartbeats while a run is live), and leaves the run when they
//! stop (see also `realtime::signals` for the signals that end every process with its run).

/// How long a participant waits for word from the executive before it gives the run up.
#[derive(Debug, Clone, Copy)]
pub struct ExecutiveWatch {
    silence_ns: u64,
    last_heard_ns: u64,
}

impl ExecutiveWatch {
    pub fn new(silence_ms: u32) -> Self {
        Self { silence_ns: u64::from(silence_ms.max(1)) * 1_000_000, last_heard_ns: realtime::time::now_ns() }
    }

    /// Something came from the executive at `now_ns`.
    #[inline]
    pub fn heard(&mut self, now_ns: u64) {
        self.last_heard_ns = now_ns;
    }

    /// The executive has been silent past the bound.
    #[inline]
    pub fn silent(&self, now_ns: u64) -> bool {
        now_ns.saturating_sub(self.last_heard_ns) > self.silence_ns
    }

    pub fn bound_ms(&self) -> u64 {
        self.silence_ns / 1_000_000
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_watch_trips_only_after_its_bound() {
        let mut w = ExecutiveWatch::new(5);
        w.heard(1_000_000_000);
        assert!(!w.silent(1_004_000_000));
        assert!(w.silent(1_006_000_000));
        w.heard(1_006_000_000);
        assert!(!w.silent(1_010_000_000));
    }
}
