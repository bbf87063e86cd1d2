//! A run's flight record: what the cycle logs for the timing script, taken off the real-time
//! path by the recorder process ([`writer`]) and kept in the run folder's `record/` as segments
//! ([`segment`]) from the first seconds of the flight on. A run that ends writes its
//! `timing-script.bin` from the segments (any length: nothing is held in the executive's memory
//! for it) and removes them; a run killed part way leaves them, and [`read`] gives back the
//! flight up to the last checkpoint of the trajectory digest, which `replay` flies and checks.
//!
//! `record/header.json`, written before the flight, holds what the segments do not: the mode,
//! what flew the run, the faults and the tasks' deadlines.

pub mod segment;
pub mod writer;

use crate::flown_by::FlownBy;
use crate::run::faults::Fault;
use segment::{Checkpoint, Logs, Segment};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The record's folder in a run folder, and its header's file.
pub const RECORD_DIR: &str = "record";
pub const HEADER_FILE: &str = "header.json";

/// What a record's segments do not hold, written before the flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordHeader {
    pub mode: String,
    pub flown_by: FlownBy,
    pub faults: Vec<Fault>,
    /// Each task's relative deadline (µs), by task id.
    pub deadlines_us: Vec<u64>,
}

impl RecordHeader {
    /// Writes it into `run_dir`'s record folder (made here).
    pub fn write(&self, run_dir: &Path) -> std::io::Result<()> {
        let dir = run_dir.join(RECORD_DIR);
        std::fs::create_dir_all(&dir)?;
        std::fs::write(dir.join(HEADER_FILE), serde_json::to_string_pretty(self).expect("a header serialises"))
    }

    pub fn read(run_dir: &Path) -> Result<Self, String> {
        let path = run_dir.join(RECORD_DIR).join(HEADER_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// The record read back, segment after segment.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recorded {
    pub logs: Logs,
    /// Every checkpoint of the trajectory digest, in order.
    pub checkpoints: Vec<Checkpoint>,
    pub batches_lost: u64,
    /// The last frame whose end came before the first batch lost.
    pub lost_after_frame: Option<u64>,
    pub epoch_ns: Option<u64>,
    /// The flight's end is in the record.
    pub ended: bool,
    pub segments: u64,
}

impl Recorded {
    /// The last checkpoint before any batch was lost: the end of the span the record holds
    /// whole.
    pub fn whole_through(&self) -> Option<Checkpoint> {
        self.checkpoints.iter().rev().find(|c| self.lost_after_frame.is_none_or(|f| c.frame < f)).copied()
    }

    /// The logs of the frames up to [`Recorded::whole_through`], every entry of which the record
    /// holds (what a replay of a run that never ended, or lost batches, flies), and that
    /// checkpoint.
    pub fn through_checkpoint(&self) -> Option<(Logs, Checkpoint)> {
        let c = self.whole_through()?;
        let l = &self.logs;
        let frame_ends: Vec<(u64, u64)> = l.frame_ends.iter().copied().take_while(|&(f, _)| f <= c.frame).collect();
        let logs = Logs {
            releases: l.releases.iter().copied().take_while(|r| r.frame <= c.frame).collect(),
            drained: l.drained.iter().copied().take(frame_ends.len()).collect(),
            frame_ends,
            // Entries past the span are never asked for: the replay stops at its end.
            reads: l.reads.clone(),
            commands: l.commands.clone(),
            states: l.states.clone(),
        };
        Some((logs, c))
    }
}

/// The segments of `record_dir`, in order (a segment missing ends the record there).
pub fn read(record_dir: &Path) -> Result<Recorded, String> {
    let mut out = Recorded::default();
    for index in 0.. {
        let path: PathBuf = segment::path_of(record_dir, index);
        let Ok(bytes) = std::fs::read(&path) else { break };
        let s = Segment::from_bytes(&bytes).map_err(|why| format!("{}: not a segment of a flight record ({why})", path.display()))?;
        out.logs.append(s.logs);
        out.checkpoints.extend(s.checkpoint);
        out.batches_lost = s.batches_lost;
        out.lost_after_frame = s.lost_after_frame;
        out.epoch_ns = out.epoch_ns.or(s.epoch_ns);
        out.ended = s.end;
        out.segments += 1;
    }
    Ok(out)
}

/// Writes the record's rows of the trace, segment after segment, as one `trace.csv` at `out`:
/// streamed, so a day's trace takes no more memory than a segment's.
pub fn concat_trace(record_dir: &Path, out: &Path) -> std::io::Result<()> {
    use std::io::{BufRead, Write};
    let mut w = std::io::BufWriter::new(std::fs::File::create(out)?);
    writeln!(w, "{}", flight::trace_line::HEADER)?;
    for index in 0.. {
        let Ok(file) = std::fs::File::open(segment::trace_path_of(record_dir, index)) else { break };
        for line in std::io::BufReader::new(file).lines().skip(1) {
            writeln!(w, "{}", line?)?;
        }
    }
    w.flush()
}
