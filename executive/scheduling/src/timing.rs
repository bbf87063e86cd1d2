//! Per-task timing statistics in fixed histograms: release latency (start − release), execution
//! time (end − start), response time (end − release), and the counts of deadline misses,
//! overruns and skipped releases, and the weakly-hard profile. Recording never allocates: the histograms are sized when the
//! run is planned (1 ns to 10 s, three significant digits).

use crate::dispatch::{ReleaseRecord, TimingSink, flags};
use crate::weakly_hard::WeaklyHard;
use hdrhistogram::Histogram;

/// A latency distribution, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distribution {
    pub min: f64,
    pub avg: f64,
    pub p50: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}

/// A fixed histogram of nanosecond values.
#[derive(Debug, Clone)]
pub struct LatencyHistogram(Histogram<u64>);

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self(Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds are valid"))
    }
}

impl LatencyHistogram {
    #[inline]
    pub fn record(&mut self, ns: u64) {
        self.0.saturating_record(ns.max(1));
    }

    pub fn count(&self) -> u64 {
        self.0.len()
    }

    /// Quantiles in µs; `None` when empty.
    pub fn distribution(&self) -> Option<Distribution> {
        let h = &self.0;
        let us = |ns: u64| ns as f64 / 1000.0;
        (!h.is_empty()).then(|| Distribution {
            min: us(h.min()),
            avg: h.mean().round() / 1000.0,
            p50: us(h.value_at_quantile(0.5)),
            p99: us(h.value_at_quantile(0.99)),
            p999: us(h.value_at_quantile(0.999)),
            max: us(h.max()),
        })
    }

    /// The values recorded (ns, the top of each bucket) and how many fell there, ascending.
    pub fn recorded(&self) -> impl Iterator<Item = (u64, u64)> + '_ {
        self.0.iter_recorded().map(|v| (v.value_iterated_to(), v.count_since_last_iteration()))
    }

    /// Counts per whole microsecond, `0..buckets` (the last bucket holds everything above), as
    /// cyclictest's histogram does.
    pub fn per_microsecond(&self, buckets: usize) -> Vec<u64> {
        let mut out = vec![0; buckets];
        for v in self.0.iter_recorded() {
            let us = (v.value_iterated_to() / 1000) as usize;
            out[us.min(buckets - 1)] += v.count_since_last_iteration();
        }
        out
    }
}

/// The statistics of one task.
#[derive(Debug, Clone, Default)]
pub struct TaskStats {
    pub release_latency: LatencyHistogram,
    pub exec: LatencyHistogram,
    pub response: LatencyHistogram,
    pub releases: u64,
    pub deadline_misses: u64,
    pub overruns: u64,
    pub skipped: u64,
    pub weakly_hard: WeaklyHard,
}

/// Statistics of every task of a run, indexed by task id.
#[derive(Debug, Clone)]
pub struct TimingStats {
    pub tasks: Vec<TaskStats>,
}

impl TimingStats {
    pub fn new(task_count: usize) -> Self {
        Self { tasks: vec![TaskStats::default(); task_count] }
    }
}

impl TimingSink for TimingStats {
    #[inline]
    fn record(&mut self, r: &ReleaseRecord) {
        let t = &mut self.tasks[r.task];
        t.releases += 1;
        t.weakly_hard.note(r.flags & flags::DEADLINE_MISS != 0, r.flags & flags::SKIPPED != 0);
        if r.flags & flags::SKIPPED != 0 {
            t.skipped += 1;
            return;
        }
        t.release_latency.record(r.start_ns.saturating_sub(r.release_ns));
        t.exec.record(r.end_ns.saturating_sub(r.start_ns));
        t.response.record(r.end_ns.saturating_sub(r.release_ns));
        if r.flags & flags::DEADLINE_MISS != 0 {
            t.deadline_misses += 1;
        }
        if r.flags & flags::OVERRUN != 0 {
            t.overruns += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(start: u64, end: u64, flags: u32) -> ReleaseRecord {
        ReleaseRecord { task: 0, frame: 0, release: 0, release_ns: 1000, start_ns: start, end_ns: end, deadline_ns: 0, flags }
    }

    #[test]
    fn records_the_three_figures_and_the_counts() {
        let mut sut = TimingStats::new(1);
        sut.record(&rec(3000, 5000, 0));
        sut.record(&rec(11_000, 12_000, flags::DEADLINE_MISS | flags::OVERRUN));
        sut.record(&ReleaseRecord { flags: flags::SKIPPED, ..rec(0, 0, 0) });
        let t = &sut.tasks[0];
        assert_eq!((t.releases, t.deadline_misses, t.overruns, t.skipped), (3, 1, 1, 1));
        assert_eq!((t.weakly_hard.max_consecutive_misses(), t.weakly_hard.max_consecutive_skipped()), (2, 1), "the miss, then the skip");
        // Three significant digits: values come back within 0.1 %.
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-3 * b;
        let lat = t.release_latency.distribution().unwrap();
        assert!(close(lat.min, 2.0) && close(lat.max, 10.0), "{lat:?}");
        assert!(close(t.exec.distribution().unwrap().max, 2.0));
        assert!(close(t.response.distribution().unwrap().max, 11.0));
        assert_eq!(t.release_latency.per_microsecond(5), vec![0, 0, 1, 0, 1]);
    }
}
