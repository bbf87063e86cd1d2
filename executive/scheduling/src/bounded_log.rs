//! A log allocated before the cycle and filled in it without allocating: for what a run's trace
//! file (`trace.json`) needs of every release. At its capacity it keeps nothing more and counts
//! what it did not keep.

use crate::dispatch::{ReleaseRecord, TimingSink};

#[derive(Debug, Clone)]
pub struct BoundedLog<T> {
    entries: Vec<T>,
    /// Entries that came after the log was full.
    pub dropped: u64,
}

impl<T: Copy> BoundedLog<T> {
    /// A log of `capacity` entries (0: a log that keeps and counts nothing).
    pub fn with_capacity(capacity: usize) -> Self {
        Self { entries: Vec::with_capacity(capacity), dropped: 0 }
    }

    #[inline]
    pub fn push(&mut self, entry: T) {
        if self.entries.len() < self.entries.capacity() {
            self.entries.push(entry);
        } else if self.entries.capacity() > 0 {
            self.dropped += 1;
        }
    }

    pub fn entries(&self) -> &[T] {
        &self.entries
    }
}

impl TimingSink for BoundedLog<ReleaseRecord> {
    #[inline]
    fn record(&mut self, r: &ReleaseRecord) {
        self.push(*r);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_up_to_its_capacity_without_growing_and_counts_the_rest() {
        let mut log = BoundedLog::with_capacity(3);
        for i in 0..5u64 {
            log.push(i);
        }
        assert_eq!(log.entries(), &[0, 1, 2]);
        assert_eq!(log.dropped, 2);
        assert_eq!(log.entries.capacity(), 3);
        let mut off = BoundedLog::with_capacity(0);
        off.push(1u8);
        assert_eq!((off.entries().len(), off.dropped), (0, 0));
    }
}
