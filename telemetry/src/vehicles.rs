//! The vehicles a station tool has heard, and how each one's run ended: with its `stopped`
//! event, or in silence.
//!
//! A tool that ends "when every vehicle has stopped" (`record`, `foxglove --exit-after-run`)
//! cannot wait for the `stopped` event alone: a bench whose last samples never reach the station
//! (its bridge died, its link to the router went, a backlog was lost on the way) sends none, and
//! the tool would wait forever. A vehicle heard and then silent for the tool's bound counts as
//! gone, and the tool says so. Every bench publishes at least its 1 Hz timing summary, so a
//! bound of a few seconds never mistakes a live vehicle for a gone one.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// The silence after which a vehicle heard before counts as gone, unless a tool is told otherwise.
pub const DEFAULT_SILENCE_S: f64 = 5.0;

/// How a vehicle's run ended, as the station saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ended {
    /// Its `stopped` event came.
    Stopped,
    /// Nothing came for the tool's bound, and no `stopped` event.
    Silent,
}

#[derive(Debug, Clone, Copy)]
struct Heard {
    last: Instant,
    ended: Option<Ended>,
}

/// The vehicles heard so far, by namespace.
#[derive(Debug)]
pub struct Vehicles {
    silence: Duration,
    heard: BTreeMap<String, Heard>,
}

impl Vehicles {
    pub fn new(silence: Duration) -> Self {
        Self { silence, heard: BTreeMap::new() }
    }

    /// A sample of `vehicle` came at `now`. A vehicle counted gone that speaks again is live again
    /// (a new run under the same namespace); returns true then, so the tool can say so.
    pub fn heard(&mut self, vehicle: &str, now: Instant) -> bool {
        match self.heard.get_mut(vehicle) {
            Some(h) => {
                h.last = now;
                let back = h.ended == Some(Ended::Silent);
                if back {
                    h.ended = None;
                }
                back
            }
            None => {
                self.heard.insert(vehicle.to_owned(), Heard { last: now, ended: None });
                false
            }
        }
    }

    /// `vehicle`'s `stopped` event came at `now`.
    pub fn stopped(&mut self, vehicle: &str, now: Instant) {
        self.heard(vehicle, now);
        if let Some(h) = self.heard.get_mut(vehicle) {
            h.ended = Some(Ended::Stopped);
        }
    }

    /// The vehicles that fell silent by `now` since the last call, from now on counted as gone.
    pub fn fell_silent(&mut self, now: Instant) -> Vec<String> {
        let mut gone = Vec::new();
        for (name, h) in &mut self.heard {
            if h.ended.is_none() && now.saturating_duration_since(h.last) >= self.silence {
                h.ended = Some(Ended::Silent);
                gone.push(name.clone());
            }
        }
        gone
    }

    /// Whether at least one vehicle was heard and every one heard has ended.
    pub fn all_ended(&self) -> bool {
        !self.heard.is_empty() && self.heard.values().all(|h| h.ended.is_some())
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.heard.keys().map(String::as_str)
    }

    pub fn ended(&self, vehicle: &str) -> Option<Ended> {
        self.heard.get(vehicle).and_then(|h| h.ended)
    }

    /// Those counted gone in silence.
    pub fn gone(&self) -> Vec<&str> {
        self.heard.iter().filter(|(_, h)| h.ended == Some(Ended::Silent)).map(|(n, _)| n.as_str()).collect()
    }

    /// The bound, for messages.
    pub fn silence(&self) -> Duration {
        self.silence
    }

    /// How each vehicle's run ended, for a tool's closing JSON line: `stopped`, `silent`, or
    /// `running` (the tool ended first).
    pub fn endings(&self) -> serde_json::Map<String, serde_json::Value> {
        self.heard
            .iter()
            .map(|(n, h)| {
                let how = match h.ended {
                    Some(Ended::Stopped) => "stopped",
                    Some(Ended::Silent) => "silent",
                    None => "running",
                };
                (n.clone(), how.into())
            })
            .collect()
    }
}

/// `--silence SECONDS`, checked: a positive number of seconds.
pub fn silence_bound(seconds: f64) -> Result<Duration, String> {
    match realtime::time::checked_seconds("--silence", seconds)? {
        d if d.is_zero() => Err("--silence must be positive (got 0)".into()),
        d => Ok(d),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vehicle_silent_past_the_bound_counts_as_gone_once_and_the_rest_end_by_their_event() {
        let t0 = Instant::now();
        let s = Duration::from_secs(5);
        let mut sut = Vehicles::new(s);
        sut.heard("quad0", t0);
        sut.heard("quad1", t0);
        assert!(sut.fell_silent(t0 + Duration::from_secs(4)).is_empty());
        sut.heard("quad0", t0 + Duration::from_secs(4));
        assert_eq!(sut.fell_silent(t0 + s), ["quad1"], "quad1 heard last at t0");
        assert!(sut.fell_silent(t0 + s).is_empty(), "said once");
        assert!(!sut.all_ended());
        sut.stopped("quad0", t0 + Duration::from_secs(6));
        assert!(sut.all_ended());
        assert_eq!(sut.gone(), ["quad1"]);
        assert_eq!(serde_json::Value::Object(sut.endings()), serde_json::json!({"quad0": "stopped", "quad1": "silent"}));
    }

    #[test]
    fn nothing_heard_is_not_all_ended_and_a_vehicle_that_speaks_again_is_back() {
        let t0 = Instant::now();
        let mut sut = Vehicles::new(Duration::from_secs(1));
        assert!(!sut.all_ended());
        sut.heard("quad0", t0);
        sut.fell_silent(t0 + Duration::from_secs(2));
        assert!(sut.all_ended());
        assert!(sut.heard("quad0", t0 + Duration::from_secs(3)), "back");
        assert!(!sut.all_ended());
        assert_eq!(sut.ended("quad0"), None);
    }
}
