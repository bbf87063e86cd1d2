//! What the executive publishes for telemetry over iceoryx2 (never Zenoh: that is the bridge's
//! job, in another process): one timing record per task release, and once a second per task a
//! summary of the last second. Both are sent from the cycle with one `send_copy` each, so they
//! cost the cycle no more than any other sample; the summary's quantile comes from 64 fixed
//! logarithmic buckets, not from the full histograms.

use scheduling::dispatch::{ReleaseRecord, TimingSink, flags};
use scheduling::weakly_hard::WeaklyHard;
use bus::msg::{TASK_NAME, TaskTimingMsg, TimingSummaryMsg, task_name_bytes};
use bus::port::{Pub, send};

const BUCKETS: usize = 64;

/// Bucket of a latency: four per octave, from 62.5 ns (bucket 0) to about 3.4 s (bucket 63).
#[inline]
fn bucket(ns: u64) -> usize {
    let x = (ns.max(1) as f64 / 1000.0).log2() * 4.0 + 16.0;
    x.clamp(0.0, (BUCKETS - 1) as f64) as usize
}

/// Upper edge of a bucket (µs).
fn bucket_top_us(b: usize) -> f64 {
    2f64.powf((b as f64 + 1.0 - 16.0) / 4.0)
}

#[derive(Debug, Clone)]
struct Window {
    start_ns: u64,
    releases: u64,
    counts: [u32; BUCKETS],
    last_us: f64,
    max_us: f64,
    max_exec_us: f64,
    misses: u64,
    overruns: u64,
    skipped: u64,
    total_releases: u64,
    total_misses: u64,
}

impl Window {
    fn new(start_ns: u64) -> Self {
        Self {
            start_ns,
            releases: 0,
            counts: [0; BUCKETS],
            last_us: 0.0,
            max_us: 0.0,
            max_exec_us: 0.0,
            misses: 0,
            overruns: 0,
            skipped: 0,
            total_releases: 0,
            total_misses: 0,
        }
    }

    /// The upper edge of the bucket that holds the `percent`th percentile.
    fn percentile_us(&self, percent: u64) -> f64 {
        let total: u64 = self.counts.iter().map(|&c| u64::from(c)).sum();
        let mut seen = 0;
        for (b, &c) in self.counts.iter().enumerate() {
            seen += u64::from(c);
            if seen * 100 >= total * percent && total > 0 {
                return bucket_top_us(b);
            }
        }
        0.0
    }
}

/// A [`TimingSink`] that publishes every release and the 1 Hz summaries.
#[derive(Debug)]
pub struct TimingPublisher {
    records: Pub<TaskTimingMsg>,
    summaries: Pub<TimingSummaryMsg>,
    windows: Vec<Window>,
    /// Each task's name as the messages carry it, and its weakly-hard profile so far, by task
    /// index.
    names: Vec<[u8; TASK_NAME]>,
    weakly_hard: Vec<WeaklyHard>,
    seq: u64,
    summary_seq: u64,
    /// Records that could not be sent.
    pub send_failures: u64,
}

const WINDOW_NS: u64 = 1_000_000_000;

impl TimingPublisher {
    /// A publisher for the tasks named `tasks`, by task index.
    pub fn new(records: Pub<TaskTimingMsg>, summaries: Pub<TimingSummaryMsg>, tasks: &[&str]) -> Self {
        let names = tasks.iter().map(|name| task_name_bytes(name)).collect();
        let weakly_hard = vec![WeaklyHard::default(); tasks.len()];
        Self { records, summaries, windows: vec![Window::new(0); tasks.len()], names, weakly_hard, seq: 0, summary_seq: 0, send_failures: 0 }
    }

    /// Summaries published so far (their sequence numbers are 0..this).
    pub fn summaries_sent(&self) -> u64 {
        self.summary_seq
    }

    fn publish_summary(&mut self, task: usize, end_ns: u64) {
        let w = &self.windows[task];
        let span = (end_ns - w.start_ns) as f64 * 1e-9;
        let msg = TimingSummaryMsg {
            seq: self.summary_seq,
            task: task as u32,
            _pad: 0,
            task_name: self.names[task],
            window_start_ns: w.start_ns,
            window_end_ns: end_ns,
            releases: w.releases,
            rate_hz: if span > 0.0 { w.releases as f64 / span } else { 0.0 },
            last_latency_us: w.last_us,
            p50_latency_us: w.percentile_us(50),
            p99_latency_us: w.percentile_us(99),
            max_latency_us: w.max_us,
            max_exec_us: w.max_exec_us,
            misses: w.misses,
            overruns: w.overruns,
            skipped: w.skipped,
            total_releases: w.total_releases,
            total_misses: w.total_misses,
            max_consecutive_misses: self.weakly_hard[task].max_consecutive_misses(),
            max_misses_in_window: self.weakly_hard[task].windows().map(|(_, n)| n),
            _pad2: 0,
        };
        self.summary_seq += 1;
        if !send(&self.summaries, msg) {
            self.send_failures += 1;
        }
    }
}

impl TimingSink for TimingPublisher {
    #[inline]
    fn record(&mut self, r: &ReleaseRecord) {
        let msg = TaskTimingMsg {
            seq: self.seq,
            task: r.task as u32,
            flags: r.flags,
            release: r.release,
            frame: r.frame,
            release_ns: r.release_ns,
            start_ns: r.start_ns,
            end_ns: r.end_ns,
            deadline_ns: r.deadline_ns,
            task_name: self.names[r.task],
        };
        self.seq += 1;
        if !send(&self.records, msg) {
            self.send_failures += 1;
        }
        if self.windows[r.task].start_ns == 0 {
            self.windows[r.task] = Window::new(r.release_ns);
        } else if r.release_ns >= self.windows[r.task].start_ns + WINDOW_NS {
            self.publish_summary(r.task, r.release_ns);
            let prev = &self.windows[r.task];
            let (total_releases, total_misses) = (prev.total_releases, prev.total_misses);
            self.windows[r.task] = Window { total_releases, total_misses, ..Window::new(r.release_ns) };
        }
        self.weakly_hard[r.task].note(r.flags & flags::DEADLINE_MISS != 0, r.flags & flags::SKIPPED != 0);
        let w = &mut self.windows[r.task];
        w.releases += 1;
        w.total_releases += 1;
        if r.flags & flags::SKIPPED != 0 {
            w.skipped += 1;
            w.total_misses += 1;
            return;
        }
        let latency_us = r.start_ns.saturating_sub(r.release_ns) as f64 / 1000.0;
        w.counts[bucket(r.start_ns.saturating_sub(r.release_ns))] += 1;
        w.last_us = latency_us;
        w.max_us = w.max_us.max(latency_us);
        w.max_exec_us = w.max_exec_us.max(r.end_ns.saturating_sub(r.start_ns) as f64 / 1000.0);
        if r.flags & flags::DEADLINE_MISS != 0 {
            w.misses += 1;
            w.total_misses += 1;
        }
        if r.flags & flags::OVERRUN != 0 {
            w.overruns += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_are_monotonic_and_their_tops_bound_the_value_within_19_percent() {
        let mut last = 0;
        for ns in [50u64, 100, 999, 1000, 1500, 20_000, 70_000, 1_000_000, 5_000_000_000] {
            let b = bucket(ns);
            assert!(b >= last);
            last = b;
            let us = ns as f64 / 1000.0;
            if (1..BUCKETS - 1).contains(&b) {
                assert!(bucket_top_us(b) >= us && bucket_top_us(b) <= us * 1.19 + 1e-9, "{ns} ns -> {}", bucket_top_us(b));
            }
        }
    }
}
