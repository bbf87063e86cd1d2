//! A run folder's `manifest.json`: written with `config.toml` before the flight's first tick and
//! completed once every output is written, so a folder whose run was killed (`kill -9`, a power
//! cut) says so instead of not existing, and the readers that need the run's outputs
//! (`compare`, `tail`) tell a user that, not that a file is missing; `replay` flies the flight
//! record such a folder holds.
//!
//! The manifest is replaced whole (written beside, synced, renamed), so a reader never sees half
//! of one. A folder without a manifest is one an earlier version wrote, read as before.

use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

pub const MANIFEST_FILE: &str = "manifest.json";

/// Where a run stands, as its folder records it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Started and not ended: flying still, or killed.
    Flying,
    /// Every output written.
    Complete,
    /// Ended with an error before its outputs were written (`failure` says which).
    Failed,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The manifest's own format.
    pub format: u32,
    /// The program and its subcommand (`executive`, `run`).
    pub program: String,
    pub command: String,
    /// `sim`, `lockstep` or `realtime`.
    pub mode: String,
    /// The process that flew it.
    pub pid: u32,
    pub started_unix_ms: u64,
    /// The flight's planned length (s).
    pub planned_duration_s: f64,
    pub status: Status,
    pub ended_unix_ms: Option<u64>,
    /// Why a failed run ended.
    pub failure: Option<String>,
    /// The files the run wrote, once complete.
    pub outputs: Vec<String>,
}

fn now_unix_ms() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}

/// A run's folder, opened before its flight.
#[derive(Debug)]
pub struct RunFolder {
    dir: PathBuf,
    manifest: Manifest,
}

impl RunFolder {
    /// Creates `dir` (or takes it as it is), writes `config_toml` as its `config.toml` and a
    /// manifest that says the run is flying.
    pub fn begin(dir: &Path, program: &str, command: &str, mode: &str, planned_duration_s: f64, config_toml: &str) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        std::fs::write(dir.join("config.toml"), config_toml)?;
        let manifest = Manifest {
            format: 1,
            program: program.to_owned(),
            command: command.to_owned(),
            mode: mode.to_owned(),
            pid: std::process::id(),
            started_unix_ms: now_unix_ms(),
            planned_duration_s,
            status: Status::Flying,
            ended_unix_ms: None,
            failure: None,
            outputs: Vec::new(),
        };
        let folder = Self { dir: dir.to_owned(), manifest };
        folder.write()?;
        Ok(folder)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Marks the run complete: every file now in the folder is its output.
    pub fn complete(mut self) -> std::io::Result<()> {
        let mut outputs: Vec<String> = std::fs::read_dir(&self.dir)?.filter_map(|e| e.ok()?.file_name().into_string().ok()).filter(|n| n != MANIFEST_FILE && !n.ends_with(".tmp")).collect();
        outputs.sort();
        self.manifest.outputs = outputs;
        self.end(Status::Complete, None)
    }

    /// Marks the run failed, with `why`.
    pub fn fail(self, why: &str) -> std::io::Result<()> {
        self.end(Status::Failed, Some(why.to_owned()))
    }

    fn end(mut self, status: Status, failure: Option<String>) -> std::io::Result<()> {
        self.manifest.status = status;
        self.manifest.failure = failure;
        self.manifest.ended_unix_ms = Some(now_unix_ms());
        self.write()
    }

    /// Replaces the manifest whole: written beside it, synced, renamed over it, the folder synced.
    fn write(&self) -> std::io::Result<()> {
        let path = self.dir.join(MANIFEST_FILE);
        let beside = self.dir.join(format!("{MANIFEST_FILE}.tmp"));
        let mut f = std::fs::File::create(&beside)?;
        f.write_all(serde_json::to_string_pretty(&self.manifest).expect("a manifest serialises").as_bytes())?;
        f.write_all(b"\n")?;
        f.sync_all()?;
        std::fs::rename(&beside, &path)?;
        std::fs::File::open(&self.dir)?.sync_all()
    }
}

/// `Ok` where `dir` holds a run that ended with its outputs written, or was written before
/// manifests; otherwise why it cannot be read as a run's outputs.
pub fn check_complete(dir: &Path) -> Result<(), String> {
    let path = dir.join(MANIFEST_FILE);
    let Ok(text) = std::fs::read_to_string(&path) else { return Ok(()) };
    let m: Manifest = serde_json::from_str(&text).map_err(|e| format!("{}: not a run's manifest: {e}", path.display()))?;
    let ago_s = now_unix_ms().saturating_sub(m.started_unix_ms) as f64 / 1e3;
    let started = format!("`{} {}` ({}, {} s planned) started it {ago_s:.0} s ago as pid {}", m.program, m.command, m.mode, m.planned_duration_s, m.pid);
    match m.status {
        Status::Complete => Ok(()),
        Status::Failed => Err(format!("{}: the run failed before writing its outputs: {}; {started}", dir.display(), m.failure.as_deref().unwrap_or("no reason recorded"))),
        Status::Flying if process_alive(m.pid) => Err(format!("{}: the run is still flying: {started}, and that process is alive; its outputs are written when it ends", dir.display())),
        Status::Flying => Err(format!(
            "{}: the run did not finish: {started}, and it ended without completing its folder (killed, or the machine went down), so its report and outputs were never written; `replay` flies what its flight record holds",
            dir.display()
        )),
    }
}

/// Whether a process `pid` runs (it may be another that took the number): not a zombie, whose
/// parent has not reaped it yet.
fn process_alive(pid: u32) -> bool {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else { return false };
    // `pid (comm) state ...`: comm may hold spaces and parentheses, so the state follows the last `)`.
    stat.rsplit_once(')').and_then(|(_, rest)| rest.split_whitespace().next()).is_some_and(|state| !matches!(state, "Z" | "X"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_is_flying_until_completed_and_says_so() {
        let dir = std::env::temp_dir().join(format!("run-folder-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let folder = RunFolder::begin(&dir, "executive", "run", "realtime", 20.0, "[scenario]\n").unwrap();
        assert!(dir.join("config.toml").is_file());
        let why = check_complete(&dir).unwrap_err();
        assert!(why.contains("the run is still flying"), "this process is the one flying it: {why}");
        std::fs::write(dir.join("report.json"), "{}").unwrap();
        folder.complete().unwrap();
        assert_eq!(check_complete(&dir), Ok(()));
        let m: Manifest = serde_json::from_str(&std::fs::read_to_string(dir.join(MANIFEST_FILE)).unwrap()).unwrap();
        assert_eq!((m.status, m.outputs.clone()), (Status::Complete, vec!["config.toml".to_owned(), "report.json".to_owned()]));
        // A killed run: flying, its process gone.
        let mut dead = m.clone();
        (dead.status, dead.pid) = (Status::Flying, u32::MAX);
        std::fs::write(dir.join(MANIFEST_FILE), serde_json::to_string(&dead).unwrap()).unwrap();
        let why = check_complete(&dir).unwrap_err();
        assert!(why.contains("the run did not finish") && why.contains("`replay` flies what its flight record holds"), "{why}");
        let failed = RunFolder::begin(&dir, "executive", "run", "lockstep", 1.0, "").unwrap();
        failed.fail("the plant did not start").unwrap();
        assert!(check_complete(&dir).unwrap_err().contains("the run failed before writing its outputs: the plant did not start"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
