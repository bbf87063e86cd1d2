//! Tying every process to its run, so none outlives it.
//!
//! * [`stop_on_signals`]: SIGINT, SIGTERM and SIGHUP (a closed terminal) raise one flag that a
//!   process's loop polls; nothing runs in the handler.
//! * [`die_with_parent`]: a child started by the executive gets SIGTERM from the kernel when the
//!   executive dies, however it dies (`PR_SET_PDEATHSIG`), and handles it like any stop.
//! * [`signal`]: a signal to a process of the run, for stopping children and injecting faults.
//! * [`ExecutiveWatch`]: a participant started by hand has no parent to lose; it watches the
//!   executive's control messages instead (the executive heartbeats while a run is live).

use std::os::unix::process::CommandExt;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// A flag raised by SIGINT, SIGTERM or SIGHUP.
pub fn stop_on_signals() -> Result<Arc<AtomicBool>, String> {
    let stop = Arc::new(AtomicBool::new(false));
    for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        signal_hook::flag::register(s, stop.clone()).map_err(|e| format!("cannot handle signals: {e}"))?;
    }
    Ok(stop)
}

/// Makes the child that `cmd` starts receive SIGTERM when this process dies. Call it from the
/// thread that lives as long as the process (the kernel ties the signal to the forking thread).
pub fn die_with_parent(cmd: &mut Command) -> &mut Command {
    // SAFETY: getpid is async-signal-safe; taken before fork, it is the parent's pid.
    #[allow(unsafe_code)]
    let parent = unsafe { libc::getpid() };
    // SAFETY: the closure runs in the forked child before exec and calls only the
    // async-signal-safe prctl, getppid and _exit.
    #[allow(unsafe_code)]
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent may have died between fork and prctl: then no signal would come.
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        })
    }
}

/// Sends `sig` to process `pid` (0: nothing is sent). The caller names a process of its own run
/// (a child not yet reaped, or a participant's announced pid); a process already gone is no
/// error.
pub fn signal(pid: u32, sig: libc::c_int) {
    if pid != 0 {
        // SAFETY: kill(2) takes no memory; a stale pid is the only risk, excluded by the caller.
        #[allow(unsafe_code)]
        unsafe {
            libc::kill(pid as libc::pid_t, sig);
        }
    }
}

/// How long a participant waits for word from the executive before it gives the run up.
#[derive(Debug, Clone, Copy)]
pub struct ExecutiveWatch {
    silence_ns: u64,
    last_heard_ns: u64,
}

impl ExecutiveWatch {
    pub fn new(silence_ms: u32) -> Self {
        Self { silence_ns: u64::from(silence_ms.max(1)) * 1_000_000, last_heard_ns: crate::time::now_ns() }
    }

    /// Something came from the executive at `now_ns`.
    #[inline]
    pub fn heard(&mut self, now_ns: u64) {
        self.last_heard_ns = now_ns;
    }

    /// The executive has been silent past the bound.
    #[inline]
    pub fn silent(&self, now_ns: u64) -> bool {
        now_ns.saturating_sub(self.last_heard_ns) > self.silence_ns
    }

    pub fn bound_ms(&self) -> u64 {
        self.silence_ns / 1_000_000
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_watch_trips_only_after_its_bound() {
        let mut w = ExecutiveWatch::new(5);
        w.heard(1_000_000_000);
        assert!(!w.silent(1_004_000_000));
        assert!(w.silent(1_006_000_000));
        w.heard(1_006_000_000);
        assert!(!w.silent(1_010_000_000));
    }
}
