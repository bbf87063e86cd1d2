//! The participants as child processes: found beside the `executive` binary, started in their
//! own process group (so a terminal's Ctrl-C reaches only the executive, which then stops them in
//! order), watched by a supervisor thread while the run goes on, and stopped at the end.
//!
//! The supervisor is outside the real-time path: it polls the children every 5 ms and the
//! iceoryx2 node list every 20 ms, and reports a loss through [`RunFlags`], which the
//! dispatcher reads with one atomic load per frame. It also removes the shared-memory resources
//! a killed participant left behind, so the next run starts cleanly, and sends the heartbeat
//! that participants started by hand watch. Children get SIGTERM from the kernel if the
//! executive dies (`PR_SET_PDEATHSIG`), so none outlives it.

use super::flags::RunFlags;
use super::stop::LostReason;
use bus::msg::{ControlMsg, HEARTBEAT_PERIOD_MS, Role};
use bus::port::send;
use realtime::time::now_ns;
use bus::{Bus, RunId, Topic};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// A participant process started by the executive.
#[derive(Debug)]
pub struct ChildParticipant {
    pub role: Role,
    pub child: Child,
    /// How it ended, once reaped.
    pub status: Option<ExitStatus>,
}

/// What the supervisor saw.
#[derive(Debug, Default, Clone)]
pub struct Losses {
    /// Per lost participant: who, how, when (CLOCK_MONOTONIC ns), and the exit status if any.
    pub lost: Vec<(Role, LostReason, u64, Option<String>)>,
    /// Dead nodes whose resources were removed.
    pub cleaned: Vec<String>,
}

/// Describes an exit status as a person would.
pub fn describe(status: &ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with code {code}"),
        (None, Some(9)) => "killed by SIGKILL".to_owned(),
        (None, Some(sig)) => format!("killed by signal {sig}"),
        _ => "ended".to_owned(),
    }
}

/// The directory holding the `executive` binary, where the participant binaries are built too;
/// for a program built as a cargo example (`target/<profile>/examples/`), the profile's directory
/// above it.
pub fn binary_dir() -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate the executive binary: {e}"))?;
    let dir = exe.parent().ok_or("the executive binary has no parent directory")?;
    match dir.parent() {
        Some(profile) if dir.file_name().is_some_and(|n| n == "examples") && !dir.join("plant").is_file() => Ok(profile.to_path_buf()),
        _ => Ok(dir.to_path_buf()),
    }
}

/// Starts `plant` and `disturbance` for `run` from `dir`.
pub fn spawn(run: &RunId, dir: &Path, join_timeout: Duration) -> Result<Vec<ChildParticipant>, String> {
    let mut children = Vec::new();
    for role in [Role::Plant, Role::Disturbance] {
        let path = dir.join(role.name());
        if !path.is_file() {
            kill_all(&mut children);
            return Err(format!(
                "the `{}` binary is not beside the executive ({}): build the workspace (`cargo build --release`)",
                role.name(),
                path.display()
            ));
        }
        let mut command = Command::new(&path);
        command
            .args(["--run", run.as_str(), "--wait", &format!("{}", join_timeout.as_secs_f64())])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .process_group(0);
        realtime::signals::die_with_parent(&mut command);
        let child = command
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", path.display()));
        match child {
            Ok(child) => children.push(ChildParticipant { role, child, status: None }),
            Err(e) => {
                kill_all(&mut children);
                return Err(e);
            }
        }
    }
    Ok(children)
}

/// SIGKILLs and reaps every child not yet reaped.
fn kill_all(children: &mut [ChildParticipant]) {
    for c in children.iter_mut().filter(|c| c.status.is_none()) {
        let _ = c.child.kill();
        c.status = c.child.wait().ok();
    }
}

/// Supervisor passes (5 ms each) per scan of the node list for dead nodes: a scan reads every
/// node's files, and costs a lockstep run, whose two spinning processes it preempts, more than
/// anything else the supervisor does. Children are reaped every pass.
const DEAD_NODE_SCAN_EVERY: u64 = 20;

/// Watches `children` (and, for participants started by hand, the node list of `run`) until
/// `flags.over`; returns the children and what it saw.
pub fn supervise(run: RunId, mut children: Vec<ChildParticipant>, flags: Arc<RunFlags>) -> (Vec<ChildParticipant>, Losses) {
    let mut losses = Losses::default();
    let bus = Bus::new(&run, "supervisor").ok();
    // The heartbeat participants watch (bus::watch::ExecutiveWatch): from this thread, not
    // the dispatcher, so it says "the executive process lives", and it costs the cycle nothing.
    let heartbeat = bus.as_ref().and_then(|b| b.publisher::<ControlMsg>(Topic::Control).ok());
    let beat_every = HEARTBEAT_PERIOD_MS / 5;
    let mut tick = 0u64;
    while !flags.over.load(Ordering::SeqCst) {
        if tick % beat_every == 0
            && let Some(h) = &heartbeat
        {
            send(h, ControlMsg::heartbeat());
        }
        for c in children.iter_mut().filter(|c| c.status.is_none()) {
            if let Ok(Some(status)) = c.child.try_wait() {
                c.status = Some(status);
                flags.set_lost(c.role, LostReason::ProcessEnded);
                losses.lost.push((c.role, LostReason::ProcessEnded, now_ns(), Some(describe(&status))));
            }
        }
        if tick % DEAD_NODE_SCAN_EVERY == 0
            && let Some(bus) = &bus
        {
            for name in bus.clean_up_dead_nodes() {
                losses.cleaned.push(name.clone());
                if let Some(role) = Role::named(&name)
                    && !losses.lost.iter().any(|l| l.0 == role)
                {
                    flags.set_lost(role, LostReason::NodeDead);
                    losses.lost.push((role, LostReason::NodeDead, now_ns(), None));
                }
            }
        }
        tick += 1;
        std::thread::sleep(Duration::from_millis(5));
    }
    (children, losses)
}

/// After the executive sent STOP: waits for the children to exit, then SIGTERM, then SIGKILL.
/// A child already found lost (dead, hung or frozen) is killed at once: it will not answer.
pub fn stop(children: &mut [ChildParticipant], grace: Duration, lost: &[Role]) {
    for c in children.iter_mut().filter(|c| c.status.is_none() && lost.contains(&c.role)) {
        let _ = c.child.kill();
        c.status = c.child.wait().ok();
    }
    let deadline = now_ns() + grace.as_nanos() as u64;
    let reap = |children: &mut [ChildParticipant]| {
        for c in children.iter_mut().filter(|c| c.status.is_none()) {
            if let Ok(Some(s)) = c.child.try_wait() {
                c.status = Some(s);
            }
        }
        children.iter().all(|c| c.status.is_some())
    };
    while !reap(children) && now_ns() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    for c in children.iter_mut().filter(|c| c.status.is_none()) {
        realtime::signals::signal(c.child.id(), libc::SIGTERM);
    }
    let deadline = now_ns() + 1_000_000_000;
    while !reap(children) && now_ns() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    kill_all(children);
}
