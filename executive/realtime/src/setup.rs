//! Real-time set-up of the calling thread or process, asked for in one [`RtRequest`] and applied
//! by [`apply`] in one order for every process: pin, lock memory (pre-faulting the stack), timer
//! slack, `/dev/cpu_dma_latency`, and SCHED_FIFO last (so the page faults of the lock are not taken
//! at real-time priority). Every step returns a [`Grant`]: the kernel agreed, or it refused and
//! why, so a refusal becomes a warning in the report, never a silent difference. None of these
//! run inside the cycle.

use std::fs::File;
use std::io::Write;

/// A real-time setting, with the value asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    /// The calling thread pinned to this CPU.
    Affinity { cpu: usize },
    /// SCHED_FIFO at this priority (1–99).
    Fifo { priority: u8 },
    /// Back to SCHED_OTHER (a thread spawned by a real-time one inherits its policy).
    Normal,
    /// mlockall(MCL_CURRENT | MCL_FUTURE), this much of the stack pre-faulted.
    LockMemory { stack_bytes: usize },
    /// The kernel's licence to delay this thread's wake-ups.
    TimerSlack { ns: u64 },
    /// The CPUs kept out of deep idle (wake-up latency at most this), while the file is held.
    CpuDmaLatency { us: i32 },
}

impl Setting {
    /// Its name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Affinity { .. } => "affinity",
            Self::Fifo { .. } => "sched_fifo",
            Self::Normal => "sched_other",
            Self::LockMemory { .. } => "mlockall",
            Self::TimerSlack { .. } => "timer_slack",
            Self::CpuDmaLatency { .. } => "cpu_dma_latency",
        }
    }

    /// The value asked for, as a person reads it.
    pub fn requested(self) -> String {
        match self {
            Self::Affinity { cpu } => format!("cpu {cpu}"),
            Self::Fifo { priority } => priority.to_string(),
            Self::Normal => "0".to_owned(),
            Self::LockMemory { .. } => "MCL_CURRENT|MCL_FUTURE".to_owned(),
            Self::TimerSlack { ns } => format!("{ns} ns"),
            Self::CpuDmaLatency { us } => format!("{us} us"),
        }
    }
}

/// The outcome of one set-up step.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Grant {
    Granted(Setting),
    /// Refused, with the kernel's reason (or why it was not attempted).
    Refused { setting: Setting, reason: String },
}

impl Grant {
    pub fn setting(&self) -> Setting {
        match self {
            Self::Granted(s) | Self::Refused { setting: s, .. } => *s,
        }
    }

    pub fn granted(&self) -> bool {
        matches!(self, Self::Granted(_))
    }

    /// The reason of a refusal; empty when granted.
    pub fn reason(&self) -> &str {
        match self {
            Self::Granted(_) => "",
            Self::Refused { reason, .. } => reason,
        }
    }
}

fn grant(setting: Setting, result: Result<(), String>) -> Grant {
    match result {
        Ok(()) => Grant::Granted(setting),
        Err(reason) => Grant::Refused { setting, reason },
    }
}

fn os_error(rc: libc::c_int) -> Result<(), String> {
    if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error().to_string()) }
}

/// What a thread asks of the kernel before its cycle. `None`: leave that setting as it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RtRequest {
    pub cpu: Option<usize>,
    /// A SCHED_FIFO priority, 1–99.
    pub fifo: Option<u8>,
    pub lock_memory: bool,
    pub timer_slack_ns: Option<u64>,
    pub cpu_dma_latency: bool,
}

/// How much stack [`apply`] pre-faults when it locks memory: the deepest a cycle goes, with room.
pub const STACK_PREFAULT_BYTES: usize = 512 * 1024;

/// The calling thread after [`apply`]: what was granted, and the `/dev/cpu_dma_latency` file to
/// hold open for as long as the request should last.
#[derive(Debug, Default)]
pub struct RtSetup {
    pub grants: Vec<Grant>,
    pub cpu_dma_latency: Option<File>,
}

impl RtSetup {
    /// The CPU the thread was pinned to, if it was.
    pub fn pinned_cpu(&self) -> Option<usize> {
        self.grants.iter().find_map(|g| match g {
            Grant::Granted(Setting::Affinity { cpu }) => Some(*cpu),
            _ => None,
        })
    }

    pub fn memory_locked(&self) -> bool {
        self.grants.iter().any(|g| matches!(g, Grant::Granted(Setting::LockMemory { .. })))
    }

    pub fn fifo(&self) -> bool {
        self.grants.iter().any(|g| matches!(g, Grant::Granted(Setting::Fifo { .. })))
    }
}

/// Applies `request` to the calling thread (and, for the memory lock, its process), in the one
/// order of the module header.
pub fn apply(request: &RtRequest) -> RtSetup {
    let mut setup = RtSetup::default();
    if let Some(cpu) = request.cpu {
        setup.grants.push(pin_to_cpu(cpu));
    }
    if request.lock_memory {
        setup.grants.push(lock_memory(STACK_PREFAULT_BYTES));
    }
    if let Some(ns) = request.timer_slack_ns {
        setup.grants.push(set_timer_slack(ns));
    }
    if request.cpu_dma_latency {
        let (g, file) = cpu_dma_latency(0);
        setup.grants.push(g);
        setup.cpu_dma_latency = file;
    }
    if let Some(priority) = request.fifo {
        setup.grants.push(set_fifo(priority));
    }
    setup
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
    grant(Setting::Affinity { cpu }, result)
}

/// Moves the calling thread to SCHED_FIFO at `priority` (1–99).
pub fn set_fifo(priority: u8) -> Grant {
    let param = libc::sched_param { sched_priority: i32::from(priority) };
    // SAFETY: `param` is valid for the call; pthread_self() is the calling thread.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    let result = if rc == 0 { Ok(()) } else { Err(std::io::Error::from_raw_os_error(rc).to_string()) };
    grant(Setting::Fifo { priority }, result)
}

/// Moves the calling thread back to SCHED_OTHER (a thread a real-time one spawns inherits its
/// policy).
pub fn set_normal() -> Grant {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` is valid for the call; pthread_self() is the calling thread.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_OTHER, &param) };
    let result = if rc == 0 { Ok(()) } else { Err(std::io::Error::from_raw_os_error(rc).to_string()) };
    grant(Setting::Normal, result)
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
    grant(Setting::LockMemory { stack_bytes }, result)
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
    grant(Setting::TimerSlack { ns }, os_error(rc))
}

/// Asks the CPUs to stay out of deep idle states (wake-up latency ≤ `us` µs) for as long as the
/// returned file stays open.
pub fn cpu_dma_latency(us: i32) -> (Grant, Option<File>) {
    let open = File::options().write(true).open("/dev/cpu_dma_latency");
    match open.and_then(|mut f| f.write_all(&us.to_ne_bytes()).map(|()| f)) {
        Ok(f) => (Grant::Granted(Setting::CpuDmaLatency { us }), Some(f)),
        Err(e) => (Grant::Refused { setting: Setting::CpuDmaLatency { us }, reason: e.to_string() }, None),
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
        assert!(set_timer_slack(1).granted());
    }

    #[test]
    fn refusals_carry_the_os_reason() {
        let g = pin_to_cpu(100_000);
        assert!(!g.granted());
        assert!(g.reason().contains("100000"), "{g:?}");
    }

    #[test]
    fn a_request_is_applied_in_one_order_and_each_step_answered() {
        let setup = apply(&RtRequest { cpu: Some(100_000), timer_slack_ns: Some(1), ..RtRequest::default() });
        let names: Vec<&str> = setup.grants.iter().map(|g| g.setting().name()).collect();
        assert_eq!(names, ["affinity", "timer_slack"]);
        assert_eq!(setup.pinned_cpu(), None, "refused: not pinned");
        assert!(setup.grants[1].granted(), "{:?}", setup.grants[1]);
    }

    #[test]
    fn policy_and_kernel_are_readable() {
        assert_ne!(current_policy().0, "unknown");
        assert!(!kernel().0.is_empty());
        assert!(available_cpus() >= 1);
    }
}
