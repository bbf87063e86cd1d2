//! Where a multi-process run's release records go, all of them allocated before the cycle: the
//! statistics, the telemetry publisher, the trace's log of every release, the log of late
//! releases the cause attribution explains, each task's series for the tail fit, and the
//! instants each frame ended on (for the timing script), and the flight recorder.

use super::causes::LateLog;
use super::record::Recording;
use super::tail::SeriesLog;
use crate::telemetry_out::TimingPublisher;
use scheduling::bounded_log::BoundedLog;
use scheduling::timing::TimingStats;
use scheduling::{ReleaseRecord, TimingSink};

#[derive(Debug)]
pub struct TimingSinks {
    pub stats: TimingStats,
    pub publisher: TimingPublisher,
    /// Every release, when the run keeps its timeline (`--out`).
    pub releases: BoundedLog<ReleaseRecord>,
    /// Real time: the releases later than the threshold.
    pub late: LateLog,
    /// Real time: each task's latency and response time, release by release.
    pub series: SeriesLog,
    /// Each frame run, and the instant the dispatcher found after it (for the timing script).
    pub frame_ends: BoundedLog<(u64, u64)>,
    /// The flight recorder, where the run keeps its timing script (`--out`).
    pub recording: Option<Recording>,
}

impl TimingSink for TimingSinks {
    #[inline]
    fn record(&mut self, r: &ReleaseRecord) {
        self.stats.record(r);
        self.publisher.record(r);
        self.releases.record(r);
        self.late.record(r);
        self.series.record(r);
        if let Some(rec) = &self.recording {
            rec.borrow_mut().release(r);
        }
    }

    #[inline]
    fn frame_ended(&mut self, frame: u64, now_ns: u64) {
        self.frame_ends.push((frame, now_ns));
        if let Some(r) = &self.recording {
            r.borrow_mut().frame_end(frame, now_ns);
        }
    }
}
