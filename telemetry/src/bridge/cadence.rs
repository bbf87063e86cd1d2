//! When the bridge wakes: just after the next plant state is due.

/// When the next plant state is due, from the stamps of the last two: the bridge sleeps until
/// just after it instead of polling at a fixed rate, so a state waits for the bridge a few
/// microseconds, not half a poll period on average.
#[derive(Debug, Default, Clone, Copy)]
pub struct Cadence {
    last_ns: Option<u64>,
    period_ns: Option<u64>,
}

impl Cadence {
    /// How long after the state is due the bridge wakes.
    pub const MARGIN_NS: u64 = 10_000;
    /// How long it sleeps while a due state is late (up to a period), and otherwise with nothing
    /// to expect (no cadence yet, or the states stopped): the poll of old.
    pub const RETRY_NS: u64 = 20_000;
    pub const IDLE_NS: u64 = 500_000;

    pub fn saw(&mut self, published_ns: u64) {
        if let Some(last) = self.last_ns {
            let d = published_ns.saturating_sub(last);
            if (100_000..=10_000_000).contains(&d) {
                self.period_ns = Some(d);
            }
        }
        self.last_ns = Some(published_ns);
    }

    /// The CLOCK_MONOTONIC instant to sleep until, at `now_ns`, with nothing queued.
    pub fn wake_at(&self, now_ns: u64) -> u64 {
        let (Some(last), Some(period)) = (self.last_ns, self.period_ns) else { return now_ns + Self::IDLE_NS };
        let due = last + period + Self::MARGIN_NS;
        match now_ns.checked_sub(due) {
            None => due.min(now_ns + Self::IDLE_NS.max(period)),
            Some(late) if late < period => now_ns + Self::RETRY_NS,
            Some(_) => now_ns + Self::IDLE_NS,
        }
    }
}


#[cfg(test)]
mod tests {
    use super::Cadence;

    #[test]
    fn the_bridge_wakes_just_after_the_next_state_is_due() {
        let mut c = Cadence::default();
        assert_eq!(c.wake_at(1_000), 1_000 + Cadence::IDLE_NS, "no cadence yet: the poll of old");
        c.saw(10_000_000);
        c.saw(11_000_000);
        assert_eq!(c.wake_at(11_100_000), 12_000_000 + Cadence::MARGIN_NS);
        assert_eq!(c.wake_at(12_050_000), 12_050_000 + Cadence::RETRY_NS, "a due state late: retry soon");
        assert_eq!(c.wake_at(14_000_000), 14_000_000 + Cadence::IDLE_NS, "the states stopped: back to the poll");
        c.saw(11_000_050);
        assert_eq!(c.wake_at(11_100_000), 12_000_050 + Cadence::MARGIN_NS, "a gap under 100 µs is no period");
    }
}
