//! Where a multi-process run's release records go, all of them allocated before the cycle: the
//! statistics, the telemetry publisher, the trace's log of every release, and the log of late
//! releases the cause attribution explains.

use super::causes::LateLog;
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
}

impl TimingSink for TimingSinks {
    #[inline]
    fn record(&mut self, r: &ReleaseRecord) {
        self.stats.record(r);
        self.publisher.record(r);
        self.releases.record(r);
        self.late.record(r);
    }
}
