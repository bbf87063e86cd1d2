//! The flight recorder's process, from the executive's side: started before the flight (this
//! program again, `flight-recorder`, tied to its life), waited for after it, and its record
//! read back into the run's timing script.

use crate::flight_record::writer::READY;
use crate::flight_record::segment::{Checkpoint, Logs};
use crate::flight_record::{self, Recorded};
use bus::RunId;
use flight::script::TimingScript;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

/// How long the recorder may take to subscribe, and to write its last segment once the flight
/// has ended.
const READY_WITHIN: Duration = Duration::from_secs(10);
const DONE_WITHIN: Duration = Duration::from_secs(10);

#[derive(Debug)]
pub struct RecorderChild {
    child: Child,
    dir: PathBuf,
}

/// Starts the recorder of `run` writing into `dir`, once it is subscribed.
pub fn start(run: &RunId, dir: &Path) -> Result<RecorderChild, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate this program to start its flight recorder: {e}"))?;
    let args = ["flight-recorder".to_owned(), "--run".into(), run.as_str().into(), "--dir".into(), dir.display().to_string()];
    let (child, _) = super::telemetry_children::start_ready(&exe, "flight-recorder", &args, READY, READY_WITHIN)?;
    Ok(RecorderChild { child, dir: dir.to_owned() })
}

/// Waits for the recorder to write its last segment and end (told to, where the flight ended
/// without saying so), then reads its record.
pub fn finish(mut r: RecorderChild) -> Result<Recorded, String> {
    let deadline = Instant::now() + DONE_WITHIN;
    let mut told = false;
    let status = loop {
        if let Some(status) = r.child.try_wait().map_err(|e| e.to_string())? {
            break status;
        }
        if Instant::now() > deadline {
            let _ = r.child.kill();
            break r.child.wait().map_err(|e| e.to_string())?;
        }
        if !told && Instant::now() + DONE_WITHIN / 2 > deadline {
            realtime::signals::signal(r.child.id(), libc::SIGTERM);
            told = true;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    if !status.success() {
        realtime::diag!("executive: warning: the flight recorder ended {}: the record holds what it wrote before", super::participants::describe(&status));
    }
    flight_record::read(&r.dir)
}

/// `script` (put together from the run's own state) with its logs from the record, any length.
/// Where the record lost batches, or does not reach the flight's end (its recorder was stopped
/// first), the script is the span that it holds whole (up to the checkpoint returned), so a
/// replay never flies on a gap.
pub fn into_script(script: &mut TimingScript, recorded: Recorded) -> Option<Checkpoint> {
    script.not_kept = recorded.batches_lost;
    let whole = recorded.lost_after_frame.is_none() && recorded.ended;
    let (l, span) = match whole {
        true => (recorded.logs, None),
        false => match recorded.through_checkpoint() {
            Some((logs, c)) => (logs, Some(c)),
            None => (Logs::default(), Some(Checkpoint { frame: 0, states: 0, digest: [0; 32] })),
        },
    };
    // The final release ran where the monitor ended one frame more than the dispatcher ran.
    script.finished = span.is_none() && l.drained.len() == l.frame_ends.len() + 1;
    (script.releases, script.frame_ends, script.reads, script.drained, script.commands, script.states) = (l.releases, l.frame_ends, l.reads, l.drained, l.commands, l.states);
    span
}
