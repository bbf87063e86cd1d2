//! The bridge's account of the path downstream: its link to the router (lost when, back when,
//! what was put meanwhile), how far behind the run it published, and the flush before it closes.

use std::time::{Duration, Instant};
use zenoh::Wait;

/// A client's link to its router: whether one is connected, how often it was lost and came
/// back (and when: seconds since the bridge got ready), and the samples put while none was
/// connected (they went nowhere).
#[derive(Debug)]
pub struct Link {
    pub up: bool,
    lost: u64,
    reconnected: u64,
    pub undelivered: u64,
    since: Instant,
    lost_at_s: Vec<f64>,
    reconnected_at_s: Vec<f64>,
}

impl Link {
    pub const CHECK_EVERY: Duration = Duration::from_millis(50);

    pub fn new(up: bool) -> Self {
        Self { up, lost: 0, reconnected: 0, undelivered: 0, since: Instant::now(), lost_at_s: Vec::new(), reconnected_at_s: Vec::new() }
    }

    pub fn check(&mut self, routers: usize) {
        let up = routers > 0;
        let at = self.since.elapsed().as_secs_f64();
        if self.up && !up {
            self.lost += 1;
            self.lost_at_s.push(at);
            realtime::diag!("bridge: warning: lost the Zenoh router {at:.3} s in; counting what is not delivered until it is back");
        } else if !self.up && up && self.lost > 0 {
            self.reconnected += 1;
            self.reconnected_at_s.push(at);
            realtime::diag!("bridge: reconnected to the Zenoh router {at:.3} s in ({} samples not delivered meanwhile)", self.undelivered);
        }
        self.up = up;
    }

    pub fn report(&self) -> serde_json::Value {
        serde_json::json!({
            "lost": self.lost, "reconnected": self.reconnected, "undelivered": self.undelivered, "up_at_end": self.up,
            "lost_at_s": self.lost_at_s, "reconnected_at_s": self.reconnected_at_s,
        })
    }
}

/// How far behind the run the bridge published: the age of each plant state when it was put.
/// Zenoh's push-back (a slow router or station) shows here first, then as drops.
#[derive(Debug, Default, Clone, Copy)]
pub struct Lag {
    max_ns: u64,
    /// States put more than [`Lag::LATE_NS`] after they were published.
    late: u64,
    last_ns: u64,
}

impl Lag {
    const LATE_NS: u64 = 100_000_000;

    pub fn saw(&mut self, age_ns: u64) {
        self.max_ns = self.max_ns.max(age_ns);
        self.late += u64::from(age_ns > Self::LATE_NS);
        self.last_ns = age_ns;
    }

    pub fn report(&self) -> serde_json::Value {
        let ms = |ns: u64| (ns as f64 / 1e3).round() / 1e3;
        serde_json::json!({ "max_ms": ms(self.max_ns), "at_end_ms": ms(self.last_ns), "states_over_100_ms": self.late })
    }
}

/// The longest the bridge waits, at the end, for what it put to leave (see [`flush`]).
pub const FLUSH_TIMEOUT: Duration = Duration::from_secs(5);

/// What the flush before closing found.
#[derive(Debug, Clone, Copy)]
pub struct Flushed {
    /// As a client: whether everything put reached the router (`false` too with no router
    /// connected). `None` for a peer: its subscribers read it directly, with nothing between.
    pub done: Option<bool>,
    pub waited_ms: u64,
}

/// As a client, waits up to `timeout` until everything put so far has reached the router: a
/// query nobody answers, sent after the last sample. The router handles a link's messages in
/// order and answers such a query with its final reply once it has routed every sample before
/// it; then the session may close, whatever becomes of the connection. (A peer's query would go
/// to no one and come back at once, proving nothing; so would a client's with no router.)
pub fn flush(session: &zenoh::Session, link: Option<&Link>, key: &str, timeout: Duration) -> Flushed {
    let started = Instant::now();
    let Some(link) = link else { return Flushed { done: None, waited_ms: 0 } };
    if !link.up {
        return Flushed { done: Some(false), waited_ms: 0 };
    }
    let done = match session.get(key).timeout(timeout).wait() {
        Ok(replies) => {
            let mut timed_out = false;
            while let Ok(reply) = replies.recv() {
                timed_out |= reply.result().is_err_and(|e| e.payload().try_to_string().is_ok_and(|t| t.contains("Timeout")));
            }
            !timed_out
        }
        Err(_) => false,
    };
    Flushed { done: Some(done), waited_ms: started.elapsed().as_millis() as u64 }
}


#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_link_counts_each_loss_and_return_once_with_when() {
        let mut link = Link::new(true);
        link.check(1);
        link.check(0);
        link.check(0);
        link.check(2);
        let r = link.report();
        assert_eq!((&r["lost"], &r["reconnected"], &r["up_at_end"]), (&1.into(), &1.into(), &true.into()));
        assert_eq!((r["lost_at_s"].as_array().unwrap().len(), r["reconnected_at_s"].as_array().unwrap().len()), (1, 1));
    }

    #[test]
    fn lag_keeps_the_worst_the_last_and_the_states_over_100_ms() {
        let mut lag = Lag::default();
        for ns in [5_000_000, 250_000_000, 1_000_000] {
            lag.saw(ns);
        }
        assert_eq!(lag.report(), serde_json::json!({"max_ms": 250.0, "at_end_ms": 1.0, "states_over_100_ms": 1}));
    }
}
