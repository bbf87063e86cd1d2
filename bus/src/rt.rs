//! Real-time set-up of the calling thread or process. Every step returns a [`Grant`] saying
//! whether the kernel agreed, so a refusal becomes a warning in the report, never a silent
//! difference. None of these run inside the cycle.

use std::fs::File;
use std::io::Write;

/// The outcome of one set-up step.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grant {
    /// What was asked: "sched_fifo", "affinity", "mlockall", "timer_slack", "cpu_dma_latency".
    pub setting: &'static str,
    /// The value asked for, as text ("80", "cpu 1", …).
    pub requested: String,
    pub granted: bool,
    /// The reason when refused (the OS error), or a note.
    pub detail: String,
}

fn grant(setting: &'static str, requested: impl Into<String>, result: Result<(), String>) -> Grant {
    let (granted, detail) = match result {
        Ok(()) => (true, String::new()),
        Err(e) => (false, e),
    };
    Grant { setting, requested: requested.into(), granted, detail }
}

fn os_error(rc: libc::c_int) -> Result<(), String> {
    if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error().to_string()) }
}

/// Pins the calling thread to `cpu`.
pub fn pin_to_cpu(cpu: usize) -> Grant {
    // The machine's CPUs, not the caller's: a thread spawned by a pinned one may move elsewhere.
    let online = online_cpus();
    let result = if cpu >= online {
        Err(format!("cpu {cpu} is not one of this machine's {online} CPUs"))
    } else if core_affinity::set_for_current(core_affinity::CoreId { id: cpu }) {
        Ok(())
    } else {
        Err("sched_setaffinity refused".into())
    };
    grant("affinity", format!("cpu {cpu}"), result)
}

/// Moves the calling thread to SCHED_FIFO at `priority` (1–99).
pub fn set_fifo(priority: i32) -> Grant {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: `param` is valid for the call; pthread_self() is the calling thread.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    let result = if rc == 0 { Ok(()) } else { Err(std::io::Error::from_raw_os_error(rc).to_string()) };
    grant("sched_fifo", priority.to_string(), result)
}

/// Moves the calling thread back to SCHED_OTHER (a thread a real-time one spawns inherits its
/// policy).
pub fn set_normal() -> Grant {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` is valid for the call; pthread_self() is the calling thread.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_OTHER, &param) };
    let result = if rc == 0 { Ok(()) } else { Err(std::io::Error::from_raw_os_error(rc).to_string()) };
    grant("sched_other", "0".to_string(), result)
}

/// The calling thread's scheduling policy name and priority.
pub fn current_policy() -> (&'static str, i32) {
    let mut policy = 0;
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: both out-pointers are valid for the call.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
    if rc != 0 {
        return ("unknown", 0);
    }
    let name = match policy {
        libc::SCHED_FIFO => "SCHED_FIFO",
        libc::SCHED_RR => "SCHED_RR",
        libc::SCHED_OTHER => "SCHED_OTHER",
        libc::SCHED_BATCH => "SCHED_BATCH",
        libc::SCHED_IDLE => "SCHED_IDLE",
        _ => "other",
    };
    (name, param.sched_priority)
}

/// Whether this process may lock all its memory: CAP_IPC_LOCK, or no RLIMIT_MEMLOCK bound.
/// Without either, `mlockall(MCL_FUTURE)` can succeed and then make a later mapping (a thread's
/// stack, a shared-memory segment) fail once the locked total passes the limit, and the process
/// dies of it. The lock is refused up front instead, with the limit as the reason.
fn may_lock_all() -> Result<(), String> {
    const CAP_IPC_LOCK: u32 = 14;
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let effective = status
        .lines()
        .find_map(|l| l.strip_prefix("CapEff:"))
        .and_then(|hex| u64::from_str_radix(hex.trim(), 16).ok())
        .unwrap_or(0);
    if effective & (1 << CAP_IPC_LOCK) != 0 {
        return Ok(());
    }
    let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: `limit` is a valid out-pointer for the call.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut limit) };
    if rc == 0 && limit.rlim_cur == libc::RLIM_INFINITY {
        return Ok(());
    }
    Err(format!(
        "no CAP_IPC_LOCK and RLIMIT_MEMLOCK is {} KiB: locking all memory would make later allocations fail (raise it with `ulimit -l unlimited`)",
        limit.rlim_cur / 1024
    ))
}

/// Locks current and future pages in RAM and pre-faults `stack_bytes` of stack, so the cycle
/// never takes a page fault. Refused, not attempted, where the memory-lock limit would bite.
pub fn lock_memory(stack_bytes: usize) -> Grant {
    let result = may_lock_all().and_then(|()| {
        // SAFETY: mlockall has no memory-safety preconditions.
        #[allow(unsafe_code)]
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        os_error(rc)
    });
    if result.is_ok() {
        prefault_stack(stack_bytes);
    }
    grant("mlockall", "MCL_CURRENT|MCL_FUTURE", result)
}

#[inline(never)]
fn prefault_stack(bytes: usize) {
    const CHUNK: usize = 16 * 1024;
    fn touch(remaining: usize) {
        let mut buf = [0u8; CHUNK];
        std::hint::black_box(&mut buf);
        if remaining > CHUNK {
            touch(remaining - CHUNK);
        }
    }
    touch(bytes);
}

/// Sets the calling thread's timer slack (the kernel's licence to delay its wake-ups).
pub fn set_timer_slack(ns: u64) -> Grant {
    // SAFETY: PR_SET_TIMERSLACK takes one integer argument.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, ns as libc::c_ulong, 0, 0, 0) };
    grant("timer_slack", format!("{ns} ns"), os_error(rc))
}

/// Asks the CPUs to stay out of deep idle states (wake-up latency ≤ `us` µs) for as long as the
/// returned file stays open.
pub fn cpu_dma_latency(us: i32) -> (Grant, Option<File>) {
    let open = File::options().write(true).open("/dev/cpu_dma_latency");
    match open.and_then(|mut f| f.write_all(&us.to_ne_bytes()).map(|()| f)) {
        Ok(f) => (grant("cpu_dma_latency", format!("{us} us"), Ok(())), Some(f)),
        Err(e) => (grant("cpu_dma_latency", format!("{us} us"), Err(e.to_string())), None),
    }
}

/// Number of CPUs this process may run on.
pub fn available_cpus() -> usize {
    core_affinity::get_core_ids().map_or(1, |c| c.len())
}

/// The CPUs online on this machine.
pub fn online_cpus() -> usize {
    // SAFETY: sysconf has no preconditions.
    #[allow(unsafe_code)]
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).unwrap_or(1).max(1)
}

/// The calling thread's id (what `/proc/self/task/<tid>` names).
pub fn thread_id() -> u32 {
    // SAFETY: gettid has no preconditions and cannot fail.
    #[allow(unsafe_code)]
    let tid = unsafe { libc::gettid() };
    tid as u32
}

/// Kernel release and whether it is PREEMPT_RT.
pub fn kernel() -> (String, bool) {
    let release = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default().trim().to_owned();
    let version = std::fs::read_to_string("/proc/sys/kernel/version").unwrap_or_default();
    let rt_flag = std::fs::read_to_string("/sys/kernel/realtime").map(|s| s.trim() == "1").unwrap_or(false);
    (release, rt_flag || version.contains("PREEMPT_RT"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timer_slack_is_granted_to_anyone() {
        assert!(set_timer_slack(1).granted);
    }

    #[test]
    fn refusals_carry_the_os_reason() {
        let g = set_fifo(1000);
        assert!(!g.granted);
        assert!(!g.detail.is_empty());
        assert!(!pin_to_cpu(100_000).granted);
    }

    #[test]
    fn policy_and_kernel_are_readable() {
        assert_ne!(current_policy().0, "unknown");
        assert!(!kernel().0.is_empty());
        assert!(available_cpus() >= 1);
    }
}
