//! The cycle's side of the flight recorder: what a run keeps for its timing script (every
//! release and frame end, each read's answer, the states the monitor recorded, the commands
//! sent, the trajectory digest every few seconds) goes, entry by entry, into a batch allocated
//! before the cycle, and each full batch (and one a tenth of a second at the latest) out over
//! iceoryx2 to the recorder process ([`crate::recorder`]), which writes it to disk. No file is
//! touched in this process while it flies; a batch that cannot be sent is counted, never waited
//! for in real time. A lockstep run (virtual time) waits instead for a recorder more than half
//! its queue behind, so its record is whole at any speed.
//!
//! The timing sinks and the run's world both write into it, on the dispatcher's thread alone:
//! they share it as an `Rc<RefCell<…>>` (a borrow flag, not a lock).

use bus::msg::{FlightRecordMsg, RECORD_BATCH, RecordAckMsg, RecordEntry, record};
use flight::sample::{FlightSink, Sample};
use flight::sinks::TraceRow;
use flight::trace_line::{TraceLine, WORDS};
use bus::port::{Pub, Sub, send};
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
    /// The recorder's progress, and whether to wait for it (lockstep: virtual time, where
    /// waiting costs the flight nothing; never in real time, where a batch lost is counted).
    acks: Sub<RecordAckMsg>,
    taken: u64,
    wait: bool,
    batch: Box<FlightRecordMsg>,
    /// Frames between two checkpoints of the trajectory digest.
    checkpoint_frames: u64,
    /// A lockstep run's recorder stopped taking batches: the run flew on without waiting.
    pub recorder_silent: bool,
}

/// Batches a lockstep run may be ahead of its recorder: half its queue.
const AHEAD: u64 = 512;
/// How long a lockstep run waits for a recorder that takes nothing before it flies on without
/// waiting (s).
pub const SILENT_S: u64 = 5;
const SILENT_NS: u64 = SILENT_S * 1_000_000_000;

/// The recorder as the timing sinks and the world share it.
pub type Recording = Rc<RefCell<FlightRecorder>>;

impl FlightRecorder {
    /// `wait`: a lockstep run, which keeps within [`AHEAD`] batches of the recorder.
    pub fn new(publisher: Pub<FlightRecordMsg>, acks: Sub<RecordAckMsg>, checkpoint_frames: u64, wait: bool) -> Recording {
        Rc::new(RefCell::new(Self { publisher, acks, taken: 0, wait, batch: Box::default(), checkpoint_frames: checkpoint_frames.max(1), recorder_silent: false }))
    }

    /// Connects to the recorder before the cycle (a first send or receive would, in it).
    pub fn connect(&self) {
        bus::port::connect(&self.publisher);
        bus::port::connect(&self.acks);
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
        // One that cannot go leaves a gap in the sequence: the recorder counts it.
        let _ = send(&self.publisher, *self.batch);
        self.batch.seq += 1;
        self.batch.len = 0;
    }

    /// Lockstep: waits until the recorder is less than [`AHEAD`] batches behind. Called at a
    /// frame's end, outside every task's measured time.
    fn keep_within_reach(&mut self) {
        let mut since = None;
        loop {
            while let Ok(Some(ack)) = self.acks.receive() {
                self.taken = self.taken.max(ack.taken);
            }
            if self.batch.seq.saturating_sub(self.taken) < AHEAD {
                return;
            }
            let since = *since.get_or_insert_with(realtime::time::now_ns);
            if realtime::time::now_ns() - since > SILENT_NS {
                (self.recorder_silent, self.wait) = (true, false);
                return;
            }
            std::thread::sleep(std::time::Duration::from_micros(100));
        }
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
        if self.wait {
            self.keep_within_reach();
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

    /// A row of the trace, in [`TRACE_ENTRIES`] entries (`task`: its part).
    #[inline]
    pub fn trace_line(&mut self, line: &TraceLine) {
        let words = line.to_words();
        for (part, chunk) in words.chunks_exact(7).enumerate() {
            self.push(record::TRACE, part as u32, chunk.try_into().expect("7 words"));
        }
    }

    /// The flight is over: the last batch goes, and the recorder closes its record.
    pub fn end(&mut self) {
        self.push(record::END, 0, [0; 7]);
        self.flush();
    }
}

/// Entries a row of the trace takes.
pub const TRACE_ENTRIES: usize = WORDS / 7;

/// The run's trace, sent row by row to the recorder (which writes `trace.csv`'s segments)
/// instead of kept in memory: a flight sink of the monitor's.
#[derive(Debug, Default)]
pub struct RecordedTrace {
    pub recording: Option<Recording>,
}

impl FlightSink for RecordedTrace {
    #[inline]
    fn record(&mut self, sample: &Sample<'_>) {
        if let Some(r) = &self.recording
            && let Some(row) = TraceRow::of(sample)
        {
            r.borrow_mut().trace_line(&TraceLine::of(&row));
        }
    }
}
