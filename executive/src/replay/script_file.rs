//! `timing-script.bin`, the file a run's `--out` writes its timing script to and `replay` reads:
//! a magic line, a JSON header (the run's mode, digest, faults, how its frames were due, the
//! causes' names), then each log as a table, column by column, each value the zigzag LEB128 of
//! its difference from the row before. Instants, cycles and frames all move by small steps, so
//! a 30 s run's script is about a third of its `trace.csv`.

use crate::flown_by::FlownBy;
use crate::run::faults::Fault;
use flight::script::{LateEvent, Nominal, ScriptState, TimingScript};
use scheduling::ReleaseRecord;
use serde::{Deserialize, Serialize};
use std::path::Path;

const MAGIC: &[u8] = b"quadexec timing script 2\n";
/// The first line of the scripts written before runs recorded what flew them.
const MAGIC_1: &[u8] = b"quadexec timing script 1\n";

/// A script as its file holds it: with what replaying it needs besides.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptFile {
    pub mode: String,
    /// The program and the task set that flew the run.
    pub flown_by: FlownBy,
    /// The run's trajectory digest, which an exact replay must give.
    pub trajectory_digest: String,
    pub faults: Vec<Fault>,
    /// Each task's relative deadline (µs), by task id.
    pub deadlines_us: Vec<u64>,
    /// Where the run's record lost batches: the span it holds whole, which the script is.
    pub span: Option<Span>,
    pub script: TimingScript,
}

/// The part of a run a script holds, where not all of it: through frame `through_frame`, the
/// trajectory digest there `digest`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Span {
    pub through_frame: u64,
    pub digest: String,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    mode: String,
    flown_by: FlownBy,
    trajectory_digest: String,
    faults: Vec<Fault>,
    /// `[epoch_ns, minor_ns, offset_ns, by_state]` (by_state 1: sensor release), or null (lockstep).
    nominal: Option<[u64; 4]>,
    actuation_delay_ns: u64,
    disturbance_lost_at: Option<u64>,
    plant_lost_at: Option<u64>,
    finished: bool,
    not_kept: u64,
    states_unrecorded: u64,
    causes: Vec<String>,
    /// Each task's relative deadline (µs), by task id.
    deadlines_us: Vec<u64>,
    #[serde(default)]
    span: Option<Span>,
}

/// Why a script file cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ScriptFileError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: not a timing script ({why})")]
    Format { path: String, why: String },
}

fn zigzag(d: i64) -> u64 {
    ((d << 1) ^ (d >> 63)) as u64
}

fn unzigzag(z: u64) -> i64 {
    ((z >> 1) as i64) ^ -((z & 1) as i64)
}

pub(crate) fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// Writes `rows` column by column (see the module header).
pub(crate) fn put_table<const N: usize>(out: &mut Vec<u8>, rows: &[[u64; N]]) {
    put_varint(out, rows.len() as u64);
    for column in 0..N {
        let mut before = 0u64;
        for row in rows {
            put_varint(out, zigzag(row[column].wrapping_sub(before) as i64));
            before = row[column];
        }
    }
}

/// Reads what [`put_table`] wrote.
pub(crate) struct Reader<'a> {
    pub(crate) bytes: &'a [u8],
    pub(crate) at: usize,
}

impl Reader<'_> {
    pub(crate) fn varint(&mut self) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self.bytes.get(self.at).ok_or("it ends in the middle of a table")?;
            self.at += 1;
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("a number is longer than 64 bits".into())
    }

    pub(crate) fn table<const N: usize>(&mut self) -> Result<Vec<[u64; N]>, String> {
        let len = self.varint()? as usize;
        if len > self.bytes.len() {
            return Err(format!("a table of {len} rows is longer than the file"));
        }
        let mut rows = vec![[0u64; N]; len];
        for column in 0..N {
            let mut before = 0u64;
            for row in rows.iter_mut() {
                before = before.wrapping_add(unzigzag(self.varint()?) as u64);
                row[column] = before;
            }
        }
        Ok(rows)
    }
}

impl ScriptFile {
    pub fn to_bytes(&self) -> Vec<u8> {
        let s = &self.script;
        let header = Header {
            mode: self.mode.clone(),
            flown_by: self.flown_by.clone(),
            trajectory_digest: self.trajectory_digest.clone(),
            faults: self.faults.clone(),
            nominal: s.nominal.map(|n| [n.epoch_ns, n.minor_ns, n.offset_ns, u64::from(n.by_state)]),
            actuation_delay_ns: s.actuation_delay_ns,
            disturbance_lost_at: s.disturbance_lost_at,
            plant_lost_at: s.plant_lost_at,
            finished: s.finished,
            not_kept: s.not_kept,
            states_unrecorded: s.states_unrecorded,
            causes: s.causes.clone(),
            deadlines_us: self.deadlines_us.clone(),
            span: self.span.clone(),
        };
        let json = serde_json::to_vec(&header).expect("the header serialises");
        let mut out = Vec::with_capacity(64 * s.releases.len() / 8 + json.len() + 64);
        out.extend_from_slice(MAGIC);
        put_varint(&mut out, json.len() as u64);
        out.extend_from_slice(&json);
        // Latency and response rather than instants: they change little from one release to the next.
        let releases: Vec<[u64; 7]> = s.releases.iter().map(|r| [r.task as u64, u64::from(r.flags), r.frame, r.release, r.release_ns, r.start_ns.wrapping_sub(r.release_ns), r.end_ns.wrapping_sub(r.start_ns)]).collect();
        put_table(&mut out, &releases);
        put_table(&mut out, &s.frame_ends.iter().map(|&(f, n)| [f, n]).collect::<Vec<_>>());
        put_table(&mut out, &s.reads.iter().map(|&c| [c]).collect::<Vec<_>>());
        put_table(&mut out, &s.drained.iter().map(|&c| [c]).collect::<Vec<_>>());
        put_table(&mut out, &s.commands.iter().map(|&(c, t)| [c, t]).collect::<Vec<_>>());
        put_table(&mut out, &s.states.iter().map(|x| [x.cycle, x.published_ns, x.applied_command_cycle, x.late_disturbances]).collect::<Vec<_>>());
        put_table(&mut out, &s.late.iter().map(|l| [l.frame, l.task as u64, u64::from(l.cause)]).collect::<Vec<_>>());
        out
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        if bytes.starts_with(MAGIC_1) {
            return Err("it was written before runs recorded the program and task set that flew them: fly the run again to replay it".into());
        }
        let body = bytes.strip_prefix(MAGIC).ok_or("it does not begin with the timing script's first line")?;
        let mut r = Reader { bytes: body, at: 0 };
        let len = r.varint()? as usize;
        let json = body.get(r.at..r.at + len).ok_or("its header is cut short")?;
        let h: Header = serde_json::from_slice(json).map_err(|e| format!("its header: {e}"))?;
        r.at += len;
        let deadline_us: Vec<u64> = h.deadlines_us.clone();
        let mut releases = Vec::new();
        for [task, flags, frame, release, release_ns, latency, response] in r.table::<7>()? {
            let deadline = *deadline_us.get(task as usize).ok_or_else(|| format!("a release of task {task}, which the header does not list"))?;
            let start_ns = release_ns.wrapping_add(latency);
            releases.push(ReleaseRecord { task: task as usize, frame, release, release_ns, start_ns, end_ns: start_ns.wrapping_add(response), deadline_ns: release_ns + deadline * 1000, flags: flags as u32 });
        }
        let frame_ends = r.table::<2>()?.into_iter().map(|[f, n]| (f, n)).collect();
        let reads = r.table::<1>()?.into_iter().map(|[c]| c).collect();
        let drained = r.table::<1>()?.into_iter().map(|[c]| c).collect();
        let commands = r.table::<2>()?.into_iter().map(|[c, t]| (c, t)).collect();
        let states = r.table::<4>()?.into_iter().map(|[cycle, published_ns, applied_command_cycle, late_disturbances]| ScriptState { cycle, published_ns, applied_command_cycle, late_disturbances }).collect();
        let late: Vec<LateEvent> = r.table::<3>()?.into_iter().map(|[frame, task, cause]| LateEvent { frame, task: task as usize, cause: cause as u16 }).collect();
        if late.iter().any(|l| usize::from(l.cause) >= h.causes.len()) {
            return Err("a late release names a cause the header does not list".into());
        }
        if r.at != body.len() {
            return Err(format!("{} bytes follow its last table", body.len() - r.at));
        }
        let script = TimingScript {
            nominal: h.nominal.map(|[epoch_ns, minor_ns, offset_ns, by_state]| Nominal { epoch_ns, minor_ns, offset_ns, by_state: by_state != 0 }),
            actuation_delay_ns: h.actuation_delay_ns,
            disturbance_lost_at: h.disturbance_lost_at,
            plant_lost_at: h.plant_lost_at,
            finished: h.finished,
            releases,
            frame_ends,
            reads,
            drained,
            commands,
            states,
            causes: h.causes,
            late,
            not_kept: h.not_kept,
            states_unrecorded: h.states_unrecorded,
        };
        Ok(Self { mode: h.mode, flown_by: h.flown_by, trajectory_digest: h.trajectory_digest, faults: h.faults, deadlines_us: h.deadlines_us, span: h.span, script })
    }

    pub fn write(&self, path: &Path) -> Result<(), ScriptFileError> {
        std::fs::write(path, self.to_bytes()).map_err(|source| ScriptFileError::Io { path: path.display().to_string(), source })
    }

    pub fn read(path: &Path) -> Result<Self, ScriptFileError> {
        let bytes = std::fs::read(path).map_err(|source| ScriptFileError::Io { path: path.display().to_string(), source })?;
        Self::from_bytes(&bytes).map_err(|why| ScriptFileError::Format { path: path.display().to_string(), why })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_script_comes_back_as_it_was_written() {
        let script = TimingScript {
            nominal: Some(Nominal { epoch_ns: 1_000_000_000, minor_ns: 1_000_000, offset_ns: 0, by_state: true }),
            actuation_delay_ns: 200_000,
            disturbance_lost_at: Some(7),
            plant_lost_at: None,
            finished: true,
            releases: vec![ReleaseRecord { task: 1, frame: 3, release: 3, release_ns: 1_003_000_000, start_ns: 1_003_000_100, end_ns: 1_003_000_900, deadline_ns: 1_003_500_000, flags: 0 }],
            frame_ends: vec![(0, 5), (1, 3)],
            reads: vec![0, u64::MAX, 2],
            drained: vec![u64::MAX, 1],
            commands: vec![(0, 9), (2, 11)],
            states: vec![ScriptState { cycle: 0, published_ns: 1, applied_command_cycle: u64::MAX, late_disturbances: 0 }],
            causes: vec!["host stall".into()],
            late: vec![LateEvent { frame: 3, task: 1, cause: 0 }],
            not_kept: 0,
            states_unrecorded: 0,
        };
        let flown_by = FlownBy { program: "user_controller".into(), tasks: vec!["position".into(), "attitude".into()], position_law: "pd-ff".into(), attitude_law: "cascade-pid".into(), mixer: "x-quad".into(), task_set: "0123456789abcdef".into() };
        let file = ScriptFile { mode: "realtime".into(), flown_by, trajectory_digest: "ab".into(), faults: Vec::new(), deadlines_us: vec![500, 500], span: Some(Span { through_frame: 4999, digest: "cd".into() }), script };
        let bytes = file.to_bytes();
        assert_eq!(ScriptFile::from_bytes(&bytes).unwrap(), file);
        assert!(ScriptFile::from_bytes(&bytes[..bytes.len() - 1]).is_err(), "a file cut short is refused");
        assert!(ScriptFile::from_bytes(b"garbage").unwrap_err().contains("first line"));
        assert!(ScriptFile::from_bytes(b"quadexec timing script 1\n{}").unwrap_err().contains("fly the run again"), "an old script is refused by what it lacks");
    }
}
