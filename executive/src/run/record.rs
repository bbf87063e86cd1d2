//! The cycle's side of the flight recorder: what a run keeps for its timing script (every
//! release and frame end, each read's answer, the states the monitor recorded, the commands
//! sent, the trajectory digest every few seconds) goes, entry by entry, into a batch allocated
//! before the cycle, and each full batch (and one a tenth of a second at the latest) out over
//! iceoryx2 to the recorder process ([`crate::recorder`]), which writes it to disk. No file is
//! touched in this process while it flies; a batch that cannot be sent is counted, never waited
//! for.
//!
//! The timing sinks and the run's world both write into it, on the dispatcher's thread alone:
//! they share it as an `Rc<RefCell<…>>` (a borrow flag, not a lock).

use bus::msg::{FlightRecordMsg, RECORD_BATCH, RecordEntry, record};
use bus::port::{Pub, send};
use scheduling::ReleaseRecord;
use std::cell::RefCell;
use std::rc::Rc;

/// Frames between two flushes of a part-filled batch.
const FLUSH_FRAMES: u64 = 100;

/// Seconds of flight a segment of the record holds: a crash loses at most this, and what the
/// recorder had not yet been sent.
pub const SEGMENT_S: f64 = 5.0;

/// Frames of `tick_s` in a segment: the digest's checkpoints are this far apart.
pub fn segment_frames(tick_s: f64) -> u64 {
    ((SEGMENT_S / tick_s).round() as u64).max(1)
}

#[derive(Debug)]
pub struct FlightRecorder {
    publisher: Pub<FlightRecordMsg>,
    batch: Box<FlightRecordMsg>,
    /// Frames between two checkpoints of the trajectory digest.
    checkpoint_frames: u64,
    /// Batches that could not be sent.
    pub send_failures: u64,
}

/// The recorder as the timing sinks and the world share it.
pub type Recording = Rc<RefCell<FlightRecorder>>;

impl FlightRecorder {
    pub fn new(publisher: Pub<FlightRecordMsg>, checkpoint_frames: u64) -> Recording {
        Rc::new(RefCell::new(Self { publisher, batch: Box::default(), checkpoint_frames: checkpoint_frames.max(1), send_failures: 0 }))
    }

    #[inline]
    fn push(&mut self, kind: u32, task: u32, words: [u64; 7]) {
        let b = &mut self.batch;
        b.entries[b.len as usize] = RecordEntry { kind, task, words };
        b.len += 1;
        if b.len as usize == RECORD_BATCH {
            self.flush();
        }
    }

    /// Sends the batch so far, if it holds anything.
    #[inline]
    pub fn flush(&mut self) {
        if self.batch.len == 0 {
            return;
        }
        if !send(&self.publisher, *self.batch) {
            self.send_failures += 1;
        }
        self.batch.seq += 1;
        self.batch.len = 0;
    }

    #[inline]
    pub fn release(&mut self, r: &ReleaseRecord) {
        self.push(record::RELEASE, r.task as u32, [r.frame, r.release, r.release_ns, r.start_ns, r.end_ns, r.deadline_ns, u64::from(r.flags)]);
    }

    #[inline]
    pub fn frame_end(&mut self, frame: u64, now_ns: u64) {
        self.push(record::FRAME_END, 0, [frame, now_ns, 0, 0, 0, 0, 0]);
        if frame % FLUSH_FRAMES == 0 {
            self.flush();
        }
    }

    #[inline]
    pub fn read(&mut self, cycle: u64) {
        self.push(record::READ, 0, [cycle, 0, 0, 0, 0, 0, 0]);
    }

    #[inline]
    pub fn drained(&mut self, cycle: u64) {
        self.push(record::DRAINED, 0, [cycle, 0, 0, 0, 0, 0, 0]);
    }

    #[inline]
    pub fn command(&mut self, cycle: u64, sent_ns: u64) {
        self.push(record::COMMAND, 0, [cycle, sent_ns, 0, 0, 0, 0, 0]);
    }

    #[inline]
    pub fn state(&mut self, cycle: u64, published_ns: u64, applied_command_cycle: u64, late_disturbances: u64) {
        self.push(record::STATE, 0, [cycle, published_ns, applied_command_cycle, late_disturbances, 0, 0, 0]);
    }

    /// Whether the digest after frame `frame` is kept: at the last frame of every
    /// `checkpoint_frames`.
    #[inline]
    pub fn checkpoint_due(&self, frame: u64) -> bool {
        (frame + 1) % self.checkpoint_frames == 0
    }

    #[inline]
    pub fn checkpoint(&mut self, frame: u64, states: u64, digest: [u8; 32]) {
        let w = |i: usize| u64::from_le_bytes(digest[i * 8..i * 8 + 8].try_into().expect("8 bytes"));
        self.push(record::CHECKPOINT, 0, [frame, states, w(0), w(1), w(2), w(3), 0]);
        self.flush();
    }

    pub fn epoch(&mut self, epoch_ns: u64) {
        self.push(record::EPOCH, 0, [epoch_ns, 0, 0, 0, 0, 0, 0]);
        self.flush();
    }

    /// The flight is over: the last batch goes, and the recorder closes its record.
    pub fn end(&mut self) {
        self.push(record::END, 0, [0; 7]);
        self.flush();
    }
}
