//! Signals, and tying a child to its parent, so no process outlives its run.
//!
//! * [`stop_on_signals`]: SIGINT, SIGTERM and SIGHUP (a closed terminal) raise one flag that a
//!   process's loop polls; nothing runs in the handler.
//! * [`die_with_parent`]: a child started by the executive gets SIGTERM from the kernel when the
//!   executive dies, however it dies (`PR_SET_PDEATHSIG`), and handles it like any stop.
//! * [`signal`]: a signal to a process of the run, for stopping children and injecting faults.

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

/// Lets a closed standard output end the process quietly, as it ends `cat` (`tool | head`), rather
/// than make every print a panic: Rust starts with SIGPIPE ignored.
pub fn quiet_on_closed_pipe() {
    // SAFETY: restoring a signal's default disposition has no preconditions.
    #[allow(unsafe_code)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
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
