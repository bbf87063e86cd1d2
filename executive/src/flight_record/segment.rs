//! A segment of a run's flight record, `record/segment-NNNNNN.bin`: what the cycle logged
//! between two of the trajectory digest's checkpoints, in the timing script's column codec
//! (each value the zigzag LEB128 of its difference from the row before), after a short header:
//! the checkpoint that closed it (the frame, the states hashed, the digest), the batches lost so
//! far, the epoch where it came, and whether the flight ended in it.
//!
//! Written beside its name, synced and renamed, so a segment that exists is whole.

use super::super::replay::script_file::{Reader, put_table, put_varint};
use flight::script::ScriptState;
use scheduling::ReleaseRecord;
use std::io::Write;
use std::path::{Path, PathBuf};

const MAGIC: &[u8] = b"quadexec record segment 1\n";

/// The trajectory digest after the monitor drained `frame`, over `states` states.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Checkpoint {
    pub frame: u64,
    pub states: u64,
    pub digest: [u8; 32],
}

/// The logs of a stretch of the flight, in the order the cycle logged them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Logs {
    pub releases: Vec<ReleaseRecord>,
    pub frame_ends: Vec<(u64, u64)>,
    pub reads: Vec<u64>,
    pub drained: Vec<u64>,
    pub commands: Vec<(u64, u64)>,
    pub states: Vec<ScriptState>,
}

impl Logs {
    /// `other` after these.
    pub fn append(&mut self, other: Logs) {
        self.releases.extend(other.releases);
        self.frame_ends.extend(other.frame_ends);
        self.reads.extend(other.reads);
        self.drained.extend(other.drained);
        self.commands.extend(other.commands);
        self.states.extend(other.states);
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Segment {
    pub index: u64,
    /// The checkpoint that closed it (`None`: the flight's end, or the recorder stopped).
    pub checkpoint: Option<Checkpoint>,
    /// Batches of the record lost before this segment closed (counted from their sequence
    /// numbers), and the last frame whose end came before the first of them.
    pub batches_lost: u64,
    pub lost_after_frame: Option<u64>,
    pub epoch_ns: Option<u64>,
    /// The flight ended in this segment.
    pub end: bool,
    pub logs: Logs,
}

/// The path of segment `index` in `dir`, and of its rows of the trace.
pub fn path_of(dir: &Path, index: u64) -> PathBuf {
    dir.join(format!("segment-{index:06}.bin"))
}

pub fn trace_path_of(dir: &Path, index: u64) -> PathBuf {
    dir.join(format!("trace-{index:06}.csv"))
}

/// Writes `bytes` to `path` whole: beside it, synced, renamed, its folder synced.
pub fn write_whole(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let beside = path.with_extension("tmp");
    let mut f = std::fs::File::create(&beside)?;
    f.write_all(bytes)?;
    f.sync_all()?;
    std::fs::rename(&beside, path)?;
    std::fs::File::open(path.parent().unwrap_or(Path::new(".")))?.sync_all()
}

impl Segment {
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(16 * self.logs.releases.len() + 256);
        out.extend_from_slice(MAGIC);
        put_varint(&mut out, self.index);
        match self.checkpoint {
            Some(c) => {
                put_varint(&mut out, 1);
                put_varint(&mut out, c.frame);
                put_varint(&mut out, c.states);
                out.extend_from_slice(&c.digest);
            }
            None => put_varint(&mut out, 0),
        }
        put_varint(&mut out, self.batches_lost);
        put_varint(&mut out, self.lost_after_frame.map_or(0, |f| f + 1));
        put_varint(&mut out, self.epoch_ns.map_or(0, |e| e + 1));
        put_varint(&mut out, u64::from(self.end));
        let l = &self.logs;
        let releases: Vec<[u64; 8]> = l
            .releases
            .iter()
            .map(|r| [r.task as u64, u64::from(r.flags), r.frame, r.release, r.release_ns, r.start_ns.wrapping_sub(r.release_ns), r.end_ns.wrapping_sub(r.start_ns), r.deadline_ns.wrapping_sub(r.release_ns)])
            .collect();
        put_table(&mut out, &releases);
        put_table(&mut out, &l.frame_ends.iter().map(|&(f, n)| [f, n]).collect::<Vec<_>>());
        put_table(&mut out, &l.reads.iter().map(|&c| [c]).collect::<Vec<_>>());
        put_table(&mut out, &l.drained.iter().map(|&c| [c]).collect::<Vec<_>>());
        put_table(&mut out, &l.commands.iter().map(|&(c, t)| [c, t]).collect::<Vec<_>>());
        put_table(&mut out, &l.states.iter().map(|x| [x.cycle, x.published_ns, x.applied_command_cycle, x.late_disturbances]).collect::<Vec<_>>());
        out
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let body = bytes.strip_prefix(MAGIC).ok_or("it does not begin with a segment's first line")?;
        let mut r = Reader { bytes: body, at: 0 };
        let index = r.varint()?;
        let checkpoint = match r.varint()? {
            0 => None,
            _ => {
                let (frame, states) = (r.varint()?, r.varint()?);
                let digest: [u8; 32] = body.get(r.at..r.at + 32).ok_or("its digest is cut short")?.try_into().expect("32 bytes");
                r.at += 32;
                Some(Checkpoint { frame, states, digest })
            }
        };
        let batches_lost = r.varint()?;
        let lost_after_frame = r.varint()?.checked_sub(1);
        let epoch_ns = r.varint()?.checked_sub(1);
        let end = r.varint()? != 0;
        let releases = r
            .table::<8>()?
            .into_iter()
            .map(|[task, flags, frame, release, release_ns, latency, response, deadline]| {
                let start_ns = release_ns.wrapping_add(latency);
                ReleaseRecord { task: task as usize, frame, release, release_ns, start_ns, end_ns: start_ns.wrapping_add(response), deadline_ns: release_ns.wrapping_add(deadline), flags: flags as u32 }
            })
            .collect();
        let frame_ends = r.table::<2>()?.into_iter().map(|[f, n]| (f, n)).collect();
        let reads = r.table::<1>()?.into_iter().map(|[c]| c).collect();
        let drained = r.table::<1>()?.into_iter().map(|[c]| c).collect();
        let commands = r.table::<2>()?.into_iter().map(|[c, t]| (c, t)).collect();
        let states = r.table::<4>()?.into_iter().map(|[cycle, published_ns, applied_command_cycle, late_disturbances]| ScriptState { cycle, published_ns, applied_command_cycle, late_disturbances }).collect();
        if r.at != body.len() {
            return Err(format!("{} bytes follow its last table", body.len() - r.at));
        }
        Ok(Self { index, checkpoint, batches_lost, lost_after_frame, epoch_ns, end, logs: Logs { releases, frame_ends, reads, drained, commands, states } })
    }

    /// Writes it into `dir` whole.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        write_whole(&path_of(dir, self.index), &self.to_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_segment_comes_back_as_it_was_written_and_one_cut_short_is_refused() {
        let segment = Segment {
            index: 3,
            checkpoint: Some(Checkpoint { frame: 4999, states: 5000, digest: [7; 32] }),
            batches_lost: 2,
            lost_after_frame: Some(2),
            epoch_ns: Some(123),
            end: false,
            logs: Logs {
                releases: vec![ReleaseRecord { task: 1, frame: 3, release: 3, release_ns: 1_003_000_000, start_ns: 1_003_000_100, end_ns: 1_003_000_900, deadline_ns: 1_003_500_000, flags: 2 }],
                frame_ends: vec![(3, 1_003_001_000)],
                reads: vec![3, u64::MAX],
                drained: vec![3],
                commands: vec![(3, 1_003_000_800)],
                states: vec![ScriptState { cycle: 3, published_ns: 1_003_000_020, applied_command_cycle: 2, late_disturbances: 0 }],
            },
        };
        let bytes = segment.to_bytes();
        assert_eq!(Segment::from_bytes(&bytes).unwrap(), segment);
        assert!(Segment::from_bytes(&bytes[..bytes.len() - 1]).is_err());
        assert!(Segment::from_bytes(b"garbage").unwrap_err().contains("first line"));
        let none = Segment { checkpoint: None, lost_after_frame: None, epoch_ns: None, end: true, ..segment };
        assert_eq!(Segment::from_bytes(&none.to_bytes()).unwrap(), none);
    }
}
