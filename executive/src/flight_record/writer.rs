//! The recorder process, `executive flight-recorder --run NAME --dir DIR` (started by `run
//! --out`, never by hand): it takes the flight record's batches off iceoryx2 as the cycle sends
//! them and writes a segment each time the trajectory digest's checkpoint is followed by a
//! frame's end, so each segment ends on a frame whose every entry it holds, and beside it the
//! segment's rows of `trace.csv` (a CSV file of its own, header included: pandas and polars read
//! each, or all of them concatenated). A batch lost (the
//! queue overflowed while this process was held off) is counted by its sequence number. On the
//! flight's end, or SIGTERM (the executive died: the parent-death signal), it writes what is
//! left and exits.

use super::segment::{Checkpoint, Logs, Segment, trace_path_of, write_whole};
use flight::trace_line::{TraceLine, WORDS};
use bus::msg::{FlightRecordMsg, RecordAckMsg, RecordEntry, record};
use bus::port::send;
use bus::{Bus, RunId, Topic};
use flight::script::ScriptState;
use scheduling::ReleaseRecord;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Duration;

/// The recorder's node name in the run.
pub const RECORDER_ROLE: &str = "recorder";

/// A test hook: this many µs of stall after each batch, a disk that falls behind.
pub const STALL_VAR: &str = "QUADEXEC_RECORDER_STALL_US";

/// The recorder's nice value.
const NICE: libc::c_int = 10;

/// What the recorder prints once it is subscribed.
pub const READY: &str = "flight-recorder: ready";

struct Writer {
    dir: PathBuf,
    open: Logs,
    /// The open segment's rows of the trace, as `trace.csv` prints them, and the row being put
    /// together from its parts.
    trace: Vec<u8>,
    row: [u64; WORDS],
    index: u64,
    expected_seq: u64,
    batches_lost: u64,
    /// The last frame whose end came, and that frame when the first batch was lost.
    last_frame_end: Option<u64>,
    lost_after_frame: Option<u64>,
    pending: Option<Checkpoint>,
    epoch_ns: Option<u64>,
    ended: bool,
}

impl Writer {
    fn take(&mut self, m: &FlightRecordMsg) -> std::io::Result<()> {
        if m.seq > self.expected_seq && self.lost_after_frame.is_none() {
            self.lost_after_frame = Some(self.last_frame_end.unwrap_or(0));
        }
        self.batches_lost += m.seq.saturating_sub(self.expected_seq);
        self.expected_seq = m.seq + 1;
        for e in &m.entries[..(m.len as usize).min(m.entries.len())] {
            self.apply(e)?;
        }
        Ok(())
    }

    fn apply(&mut self, e: &RecordEntry) -> std::io::Result<()> {
        let w = e.words;
        let l = &mut self.open;
        match e.kind {
            record::RELEASE => l.releases.push(ReleaseRecord { task: e.task as usize, frame: w[0], release: w[1], release_ns: w[2], start_ns: w[3], end_ns: w[4], deadline_ns: w[5], flags: w[6] as u32 }),
            record::FRAME_END => {
                l.frame_ends.push((w[0], w[1]));
                self.last_frame_end = Some(w[0]);
                if self.pending.is_some_and(|c| w[0] > c.frame) {
                    let checkpoint = self.pending.take();
                    self.close(checkpoint)?;
                }
            }
            record::READ => l.reads.push(w[0]),
            record::DRAINED => l.drained.push(w[0]),
            record::COMMAND => l.commands.push((w[0], w[1])),
            record::STATE => l.states.push(ScriptState { cycle: w[0], published_ns: w[1], applied_command_cycle: w[2], late_disturbances: w[3] }),
            record::CHECKPOINT => {
                let mut digest = [0u8; 32];
                for (i, word) in w[2..6].iter().enumerate() {
                    digest[i * 8..i * 8 + 8].copy_from_slice(&word.to_le_bytes());
                }
                self.pending = Some(Checkpoint { frame: w[0], states: w[1], digest });
            }
            record::EPOCH => self.epoch_ns = Some(w[0]),
            record::TRACE => {
                let part = e.task as usize;
                if let Some(words) = self.row.get_mut(part * 7..part * 7 + 7) {
                    words.copy_from_slice(&w);
                }
                if part == WORDS / 7 - 1 {
                    TraceLine::from_words(&self.row).write_csv(&mut self.trace)?;
                }
            }
            record::END => {
                self.ended = true;
                let checkpoint = self.pending.take();
                self.close(checkpoint)?;
            }
            _ => {}
        }
        Ok(())
    }

    /// Writes the open segment, closed by `checkpoint`: its rows of the trace first, so a
    /// segment that exists has its trace beside it.
    fn close(&mut self, checkpoint: Option<Checkpoint>) -> std::io::Result<()> {
        write_whole(&trace_path_of(&self.dir, self.index), &[flight::trace_line::HEADER.as_bytes(), b"\n", &std::mem::take(&mut self.trace)].concat())?;
        let segment = Segment { index: self.index, checkpoint, batches_lost: self.batches_lost, lost_after_frame: self.lost_after_frame, epoch_ns: self.epoch_ns, end: self.ended, logs: std::mem::take(&mut self.open) };
        segment.write(&self.dir)?;
        self.index += 1;
        Ok(())
    }
}

/// The recorder's body: records run `run` into `dir` until the flight ends or it is told to stop.
pub fn record(run: &str, dir: &Path) -> Result<(), String> {
    let run = RunId::new(run).map_err(|e| e.to_string())?;
    let stop = realtime::signals::stop_on_signals()?;
    // Below the plant and the disturbance generator, which share the other CPUs with it: the
    // queue holds seconds of record, so waiting costs nothing.
    // SAFETY: setpriority has no memory preconditions; a refusal leaves the priority as it was.
    #[allow(unsafe_code)]
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, 0, NICE);
    }
    let bus = Bus::new(&run, RECORDER_ROLE).map_err(|e| e.to_string())?;
    let batches = bus.subscriber::<FlightRecordMsg>(Topic::FlightRecord).map_err(|e| e.to_string())?;
    let acks = bus.publisher::<RecordAckMsg>(Topic::FlightRecordAck).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let stall = std::env::var(STALL_VAR).ok().and_then(|v| v.parse::<u64>().ok()).map(Duration::from_micros);
    println!("{READY}");
    let mut w = Writer { dir: dir.to_owned(), open: Logs::default(), trace: Vec::new(), row: [0; WORDS], index: 0, expected_seq: 0, batches_lost: 0, last_frame_end: None, lost_after_frame: None, pending: None, epoch_ns: None, ended: false };
    let failed = |e: std::io::Error| format!("cannot write a segment into {}: {e}", dir.display());
    while !w.ended {
        let stopping = stop.load(Ordering::Relaxed);
        let mut got = false;
        while let Ok(Some(batch)) = batches.receive() {
            got = true;
            w.take(&batch).map_err(failed)?;
            if let Some(d) = stall {
                std::thread::sleep(d);
            }
            if w.ended {
                break;
            }
        }
        if got {
            send(&acks, RecordAckMsg { taken: w.expected_seq });
        }
        if stopping && !w.ended {
            // Everything queued before the signal was taken above.
            w.close(None).map_err(failed)?;
            return Ok(());
        }
        if !got {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    Ok(())
}
