//! Where a multi-process run's release records go, all of them allocated before the cycle: the
//! statistics, the telemetry publisher, the log of late releases the cause attribution
//! explains, each task's series for the tail fit, and the flight recorder (every release and
//! the instant each frame ended on, for the timing script).

use super::causes::LateLog;
use super::record::Recording;
use super::tail::SeriesLog;
use crate::telemetry_out::TimingPublisher;
use scheduling::timing::TimingStats;
use scheduling::{ReleaseRecord, TimingSink};

#[derive(Debug)]
pub struct TimingSinks {
    pub stats: TimingStats,
    pub publisher: TimingPublisher,
    /// Real time: the releases later than the threshold.
    pub late: LateLog,
    /// Real time: each task's latency and response time, release by release.
    pub series: SeriesLog,
    /// The flight recorder, where the run keeps its timing script (`--out`).
    pub recording: Option<Recording>,
}

impl TimingSink for TimingSinks {
    #[inline]
    fn record(&mut self, r: &ReleaseRecord) {
        self.stats.record(r);
        self.publisher.record(r);
        self.late.record(r);
        self.series.record(r);
        if let Some(rec) = &self.recording {
            rec.borrow_mut().release(r);
        }
    }

    #[inline]
    fn frame_ended(&mut self, frame: u64, now_ns: u64) {
        if let Some(r) = &self.recording {
            r.borrow_mut().frame_end(frame, now_ns);
        }
    }
}
