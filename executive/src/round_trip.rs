//! This machine's raw iceoryx2 round trip between two processes, measured in the same run as the
//! figure it is set against (`executive baseline`, and a lockstep run's tick): VMs of one kind
//! differ by 2.5× in it, so a speed is stated as a multiple of it, never as an absolute.
//!
//! The executive starts itself again as the answering side (the hidden `executive echo`), tied to
//! its life, and pings it over [`bus::probe`], both sides busy-polling. The median of the timed
//! round trips is the figure: it is what a hand-off costs when neither side is preempted.

use bus::RunId;
use bus::probe::{answer_pings, time_round_trips};
use scheduling::timing::LatencyHistogram;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Round trips timed after the warm-up: a few milliseconds of both CPUs.
const SAMPLES: u32 = 5_000;
const WARM_UP: u32 = 500;

/// The round trip's distribution (µs).
pub type RoundTrip = crate::run::report::Distribution;

/// The name of the hidden subcommand that answers pings.
pub const ECHO_SUBCOMMAND: &str = "echo";

/// Measures the round trip against a child process; an error says what failed (the run that asked
/// goes on without the figure).
pub fn measure() -> Result<RoundTrip, String> {
    let run = RunId::new(&format!("rt-{}-{}", std::process::id(), realtime::time::now_ns() % 1_000_000_000)).map_err(|e| e.to_string())?;
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate this program to start its echo: {e}"))?;
    let mut cmd = Command::new(&exe);
    cmd.args([ECHO_SUBCOMMAND, "--run", run.as_str()]).stdin(Stdio::null()).stdout(Stdio::null());
    let mut child = realtime::signals::die_with_parent(&mut cmd).spawn().map_err(|e| format!("cannot start `{} {ECHO_SUBCOMMAND}`: {e}", exe.display()))?;
    let timed = time_round_trips(&run, WARM_UP, SAMPLES, Duration::from_secs(10));
    // Told to leave either way; killed if it has not within a second.
    let deadline = Instant::now() + Duration::from_secs(1);
    while child.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(2));
    }
    if child.try_wait().ok().flatten().is_none() {
        let _ = child.kill();
        let _ = child.wait();
    }
    let times = timed.map_err(|e| format!("round trip to `{ECHO_SUBCOMMAND}`: {e}"))?;
    let mut h = LatencyHistogram::default();
    times.iter().for_each(|&ns| h.record(ns));
    RoundTrip::of(&h).ok_or_else(|| "no round trip was timed".to_owned())
}

/// The answering side, as `executive echo --run NAME` runs it: until told to leave, or two seconds
/// without a ping.
pub fn echo(run: &str) -> Result<(), String> {
    let run = RunId::new(run).map_err(|e| e.to_string())?;
    answer_pings(&run, Duration::from_secs(2)).map(drop).map_err(|e| e.to_string())
}
