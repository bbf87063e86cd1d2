//! `executive doctor`: is this machine ready for real-time runs, and if not, what to change.
//!
//! Each check reads what the kernel exposes in `/proc` and `/sys` (through [`Host`], so the
//! checks are tested on recorded contents of other machines: a PREEMPT_RT one, one with isolated
//! CPUs) and gives pass, warn or fail, its evidence and the exact fix. Only the privileges a
//! real-time run needs are a must-have; the rest cost latency, and the evidence says how. `run`
//! stores the result in its report, so a report always says on what kind of machine it was
//! measured.

use serde::Serialize;
use std::path::PathBuf;

/// Where the checks read the machine from.
pub trait Host {
    /// A file's contents (`None`: absent or unreadable).
    fn read(&self, path: &str) -> Option<String>;
    /// The names in a directory (empty when it cannot be read).
    fn list(&self, dir: &str) -> Vec<String>;
    /// Whether this process may open the file for writing.
    fn writable(&self, path: &str) -> bool;
}

/// This machine.
#[derive(Debug, Clone, Copy, Default)]
pub struct ThisMachine;

impl Host for ThisMachine {
    fn read(&self, path: &str) -> Option<String> {
        std::fs::read_to_string(path).ok()
    }
    fn list(&self, dir: &str) -> Vec<String> {
        std::fs::read_dir(dir).map(|d| d.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect()).unwrap_or_default()
    }
    fn writable(&self, path: &str) -> bool {
        std::fs::OpenOptions::new().write(true).open(path).is_ok()
    }
}

/// Contents recorded from a machine under `root` (`root/proc/...`, `root/sys/...`); a file
/// that exists there counts as writable.
#[derive(Debug, Clone)]
pub struct Recorded(pub PathBuf);

impl Recorded {
    fn at(&self, path: &str) -> PathBuf {
        self.0.join(path.trim_start_matches('/'))
    }
}

impl Host for Recorded {
    fn read(&self, path: &str) -> Option<String> {
        std::fs::read_to_string(self.at(path)).ok()
    }
    fn list(&self, dir: &str) -> Vec<String> {
        ThisMachine.list(&self.at(dir).to_string_lossy())
    }
    fn writable(&self, path: &str) -> bool {
        self.at(path).exists()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Pass,
    Warn,
    Fail,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Self::Pass => "pass",
            Self::Warn => "warn",
            Self::Fail => "fail",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    pub check: &'static str,
    pub status: Status,
    pub evidence: String,
    /// What to do about a warn or a fail.
    pub fix: Option<String>,
}

fn pass(check: &'static str, evidence: String) -> Check {
    Check { check, status: Status::Pass, evidence, fix: None }
}

fn flag(check: &'static str, status: Status, evidence: String, fix: String) -> Check {
    Check { check, status, evidence, fix: Some(fix) }
}

/// What the checks need to know of the run: its real-time CPUs and priority.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Target {
    pub cpus: Vec<usize>,
    pub priority: u8,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Readiness {
    pub cpus: Vec<usize>,
    pub checks: Vec<Check>,
    pub pass: usize,
    pub warn: usize,
    pub fail: usize,
}

impl Readiness {
    /// One line: the counts and the names of what did not pass.
    pub fn one_line(&self) -> String {
        let named = |status: Status| self.checks.iter().filter(|c| c.status == status).map(|c| c.check).collect::<Vec<_>>().join(", ");
        let mut line = format!("readiness: {} pass, {} warn, {} fail", self.pass, self.warn, self.fail);
        for status in [Status::Fail, Status::Warn] {
            let names = named(status);
            if !names.is_empty() {
                line += &format!(" | {}: {names}", status.name());
            }
        }
        line + " (`executive doctor` says why and what to change)"
    }
}

/// The kernel's CPU list syntax (`1-3,5`); items that are not CPUs (`isolcpus` flags such as
/// `domain` or `managed_irq`) are left out.
pub fn cpu_list(text: &str) -> Vec<usize> {
    let mut cpus = Vec::new();
    for item in text.trim().split(',') {
        match item.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    cpus.extend(a..=b);
                }
            }
            None => cpus.extend(item.parse::<usize>()),
        }
    }
    cpus
}

fn list_text(cpus: &[usize]) -> String {
    cpus.iter().map(ToString::to_string).collect::<Vec<_>>().join(",")
}

fn kernel(host: &dyn Host) -> Check {
    let release = host.read("/proc/sys/kernel/osrelease").unwrap_or_default().trim().to_owned();
    let version = host.read("/proc/sys/kernel/version").unwrap_or_default().trim().to_owned();
    let rt = host.read("/sys/kernel/realtime").is_some_and(|s| s.trim() == "1") || version.contains("PREEMPT_RT");
    if rt {
        pass("kernel", format!("PREEMPT_RT: {release} {version}"))
    } else {
        flag(
            "kernel",
            Status::Warn,
            format!("not PREEMPT_RT: {release} {version}; wake-ups have millisecond tails a PREEMPT_RT kernel removes"),
            "boot a PREEMPT_RT kernel (Debian: apt-get install linux-image-rt-amd64)".into(),
        )
    }
}

fn isolation(host: &dyn Host, cpus: &[usize]) -> Check {
    let cmdline = host.read("/proc/cmdline").unwrap_or_default();
    let param = |name: &str| cmdline.split_whitespace().find_map(|w| w.strip_prefix(name).and_then(|v| v.strip_prefix('='))).map(cpu_list).unwrap_or_default();
    let missing: Vec<&str> = ["isolcpus", "nohz_full", "rcu_nocbs"].into_iter().filter(|p| !cpus.iter().all(|c| param(p).contains(c))).collect();
    let cpus_text = list_text(cpus);
    if missing.is_empty() {
        return pass("isolation", format!("CPUs {cpus_text} isolated: isolcpus, nohz_full and rcu_nocbs cover them"));
    }
    let fix = missing.iter().map(|p| format!("{p}={cpus_text}")).collect::<Vec<_>>().join(" ");
    let online = host.read("/sys/devices/system/cpu/online").map(|o| cpu_list(&o)).unwrap_or_default();
    if !online.is_empty() && online.iter().all(|c| cpus.contains(c)) {
        return flag(
            "isolation",
            Status::Warn,
            format!("the run's real-time threads are on every CPU of this machine ({cpus_text}): none is left for the rest"),
            format!("on a machine with more CPUs, set realtime.cpu and realtime.participant_cpu to CPUs booted with `{fix}`"),
        );
    }
    flag(
        "isolation",
        Status::Warn,
        format!("{} not covering CPUs {cpus_text}: the scheduler, the tick and RCU callbacks still run there", missing.join(", ")),
        format!("add `{fix}` to the kernel command line and reboot"),
    )
}

fn governor(host: &dyn Host, cpus: &[usize]) -> Check {
    let governors: Vec<(usize, String)> = cpus
        .iter()
        .filter_map(|c| host.read(&format!("/sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor")).map(|g| (*c, g.trim().to_owned())))
        .collect();
    if governors.is_empty() {
        return pass("governor", format!("no cpufreq on CPUs {}: the frequency is not this kernel's to change", list_text(cpus)));
    }
    let slow: Vec<String> = governors.iter().filter(|(_, g)| g != "performance").map(|(c, g)| format!("CPU {c}: {g}")).collect();
    if slow.is_empty() {
        return pass("governor", "performance".into());
    }
    flag(
        "governor",
        Status::Warn,
        format!("{}: the clock ramps up after each idle spell, so the first work after a wake-up is slower", slow.join(", ")),
        "cpupower frequency-set -g performance (or write performance to /sys/devices/system/cpu/cpuN/cpufreq/scaling_governor)".into(),
    )
}

fn smt(host: &dyn Host, cpus: &[usize]) -> Check {
    let shared: Vec<String> = cpus
        .iter()
        .filter_map(|c| {
            let siblings = cpu_list(&host.read(&format!("/sys/devices/system/cpu/cpu{c}/topology/thread_siblings_list"))?);
            let others: Vec<usize> = siblings.into_iter().filter(|s| s != c).collect();
            (!others.is_empty()).then(|| format!("CPU {c} shares its core with {}", list_text(&others)))
        })
        .collect();
    if shared.is_empty() {
        return pass("smt", format!("CPUs {} have a core each", list_text(cpus)));
    }
    flag("smt", Status::Warn, shared.join("; "), "echo off > /sys/devices/system/cpu/smt/control, or keep the sibling CPUs idle".into())
}

fn rt_throttling(host: &dyn Host) -> Check {
    let runtime = host.read("/proc/sys/kernel/sched_rt_runtime_us").and_then(|s| s.trim().parse::<i64>().ok());
    match runtime {
        Some(-1) => flag(
            "rt_throttling",
            Status::Warn,
            "off: a runaway SCHED_FIFO thread can starve everything else on its CPU".into(),
            "echo 950000 > /proc/sys/kernel/sched_rt_runtime_us".into(),
        ),
        Some(us) if us >= 900_000 => pass("rt_throttling", format!("FIFO threads may use {us} µs of each second; the run's spinning stays near 100 ms/s")),
        Some(us) => flag(
            "rt_throttling",
            Status::Warn,
            format!("FIFO threads may use only {us} µs of each second: the spinning waits can be throttled"),
            "echo 950000 > /proc/sys/kernel/sched_rt_runtime_us".into(),
        ),
        None => flag("rt_throttling", Status::Warn, "/proc/sys/kernel/sched_rt_runtime_us unreadable".into(), "check the kernel's RT group scheduling settings".into()),
    }
}

/// A soft limit from `/proc/self/limits` (`None`: unlimited).
fn soft_limit(limits: &str, name: &str) -> Option<Option<u64>> {
    let rest = limits.lines().find_map(|l| l.strip_prefix(name))?;
    let soft = rest.split_whitespace().next()?;
    Some(if soft == "unlimited" { None } else { Some(soft.parse().ok()?) })
}

fn privileges(host: &dyn Host, priority: u8) -> Check {
    let status = host.read("/proc/self/status").unwrap_or_default();
    let field = |name: &str| status.lines().find_map(|l| l.strip_prefix(name)).map(|v| v.trim().to_owned());
    let caps = field("CapEff:").and_then(|h| u64::from_str_radix(&h, 16).ok()).unwrap_or(0);
    let uid = field("Uid:").and_then(|u| u.split_whitespace().next().map(str::to_owned)).unwrap_or_else(|| "?".into());
    let (sys_nice, ipc_lock) = (caps & (1 << 23) != 0, caps & (1 << 14) != 0);
    let limits = host.read("/proc/self/limits").unwrap_or_default();
    let rtprio = soft_limit(&limits, "Max realtime priority").unwrap_or(Some(0));
    let memlock = soft_limit(&limits, "Max locked memory").unwrap_or(Some(0));
    let fifo = sys_nice || rtprio.is_none_or(|p| p >= u64::from(priority));
    let lock = ipc_lock || memlock.is_none();
    let shown = |l: Option<u64>| l.map_or("unlimited".to_owned(), |v| v.to_string());
    let evidence = format!(
        "uid {uid}; CAP_SYS_NICE {}, CAP_IPC_LOCK {}; RLIMIT_RTPRIO {}, RLIMIT_MEMLOCK {}",
        if sys_nice { "yes" } else { "no" },
        if ipc_lock { "yes" } else { "no" },
        shown(rtprio),
        shown(memlock)
    );
    if fifo && lock {
        return pass("privileges", format!("SCHED_FIFO {priority} and mlockall allowed: {evidence}"));
    }
    let missing = [(!fifo).then_some(format!("SCHED_FIFO {priority}")), (!lock).then_some("mlockall".to_owned())].into_iter().flatten().collect::<Vec<_>>().join(" and ");
    flag(
        "privileges",
        Status::Fail,
        format!("{missing} refused: {evidence}; a run degrades to SCHED_OTHER / pageable memory, with a warning"),
        "run as root; or in /etc/security/limits.conf: `<user> - rtprio 99` and `<user> - memlock unlimited` (log in again); or setcap cap_sys_nice,cap_ipc_lock+ep on the binaries".into(),
    )
}

fn dma_latency(host: &dyn Host) -> Check {
    let path = "/dev/cpu_dma_latency";
    if host.writable(path) {
        pass("cpu_dma_latency", format!("{path} writable: the run holds deep C-states off"))
    } else if host.read("/proc/misc").is_some_and(|m| m.contains("cpu_dma_latency")) {
        flag("cpu_dma_latency", Status::Warn, format!("{path} not writable by this user: deep C-states stay allowed, each wake-up from them costs tens of µs"), format!("run as root, or a udev rule giving this user write access to {path}"))
    } else {
        flag("cpu_dma_latency", Status::Warn, format!("{path} absent"), "a kernel with PM QoS (CONFIG_PM)".into())
    }
}

fn transparent_huge_pages(host: &dyn Host) -> Check {
    let setting = host.read("/sys/kernel/mm/transparent_hugepage/enabled").and_then(|s| s.split_once('[').and_then(|(_, r)| r.split_once(']')).map(|(m, _)| m.to_owned()));
    match setting.as_deref() {
        Some("always") => flag(
            "transparent_huge_pages",
            Status::Warn,
            "always: khugepaged compacts and collapses pages behind the run's back".into(),
            "echo madvise > /sys/kernel/mm/transparent_hugepage/enabled".into(),
        ),
        Some(mode) => pass("transparent_huge_pages", mode.to_owned()),
        None => pass("transparent_huge_pages", "not built in".into()),
    }
}

fn swap(host: &dyn Host) -> Check {
    let devices = host.read("/proc/swaps").map_or(0, |s| s.lines().skip(1).filter(|l| !l.trim().is_empty()).count());
    if devices == 0 {
        return pass("swap", "no swap".into());
    }
    flag("swap", Status::Warn, format!("{devices} swap device(s): mlockall keeps the run resident, the rest of the machine can still stall on swap-in"), "swapoff -a".into())
}

fn irqs(host: &dyn Host, cpus: &[usize]) -> Check {
    let balancer = host.list("/proc").iter().filter(|p| p.bytes().all(|b| b.is_ascii_digit())).any(|p| host.read(&format!("/proc/{p}/comm")).is_some_and(|c| c.trim() == "irqbalance"));
    let irqs: Vec<String> = host.list("/proc/irq").into_iter().filter(|n| n.bytes().all(|b| b.is_ascii_digit())).collect();
    let landing = irqs.iter().filter(|n| host.read(&format!("/proc/irq/{n}/smp_affinity_list")).is_some_and(|a| cpu_list(&a).iter().any(|c| cpus.contains(c)))).count();
    let cpus_text = list_text(cpus);
    let mut evidence = Vec::new();
    if balancer {
        evidence.push("irqbalance is running and moves interrupts onto any CPU".to_owned());
    }
    if landing > 0 {
        evidence.push(format!("{landing} of {} IRQs may be served on CPUs {cpus_text}", irqs.len()));
    }
    if evidence.is_empty() {
        return pass("irq_affinity", format!("no IRQ may be served on CPUs {cpus_text}"));
    }
    flag(
        "irq_affinity",
        Status::Warn,
        evidence.join("; "),
        format!("stop irqbalance (or IRQBALANCE_BANNED_CPULIST={cpus_text}) and write the other CPUs to each /proc/irq/N/smp_affinity_list"),
    )
}

fn guest(host: &dyn Host) -> bool {
    host.read("/proc/cpuinfo").is_some_and(|c| c.lines().any(|l| l.starts_with("flags") && l.split_whitespace().any(|f| f == "hypervisor")))
}

/// This machine is a virtual machine (its CPUs have the hypervisor flag).
pub fn is_virtual_machine() -> bool {
    guest(&ThisMachine)
}

fn virtual_machine(host: &dyn Host) -> Check {
    let guest = guest(host);
    let steal = host.read("/proc/stat").and_then(|s| {
        let fields: Vec<u64> = s.lines().next()?.split_whitespace().skip(1).filter_map(|f| f.parse().ok()).collect();
        let total: u64 = fields.iter().take(8).sum();
        let steal = *fields.get(7)?;
        (total > 0).then(|| 100.0 * steal as f64 / total as f64)
    });
    let steal_text = steal.map_or(String::new(), |s| format!("; steal {s:.2} % of CPU time since boot"));
    if !guest {
        return pass("virtual_machine", format!("bare metal{steal_text}"));
    }
    flag(
        "virtual_machine",
        Status::Warn,
        format!("a virtual machine (hypervisor flag){steal_text}: the host's scheduling shows as stalls of milliseconds that no setting here removes"),
        "final numbers on bare metal; on a VM, dedicated (pinned) vCPUs".into(),
    )
}

fn stale_nodes(dead: &[String]) -> Check {
    if dead.is_empty() {
        return pass("stale_iceoryx2", "no dead run left iceoryx2 resources".into());
    }
    flag("stale_iceoryx2", Status::Warn, format!("{} dead node(s) left resources: {}", dead.len(), dead.join(", ")), "executive doctor --clean".into())
}

/// Every check, for a run on `target`'s CPUs; `dead_nodes` are the iceoryx2 nodes of dead
/// runs found (iceoryx2 keeps them in shared memory, not in `/proc`).
pub fn examine(host: &dyn Host, target: &Target, dead_nodes: &[String]) -> Readiness {
    let cpus = &target.cpus;
    let checks = vec![
        privileges(host, target.priority),
        kernel(host),
        isolation(host, cpus),
        governor(host, cpus),
        smt(host, cpus),
        rt_throttling(host),
        dma_latency(host),
        transparent_huge_pages(host),
        swap(host),
        irqs(host, cpus),
        virtual_machine(host),
        stale_nodes(dead_nodes),
    ];
    let count = |s: Status| checks.iter().filter(|c| c.status == s).count();
    Readiness { cpus: cpus.clone(), pass: count(Status::Pass), warn: count(Status::Warn), fail: count(Status::Fail), checks }
}

/// The checks as text, one per line, each fix under its check.
pub fn text(r: &Readiness) -> String {
    let mut out = format!("doctor: real-time CPUs {}\n", list_text(&r.cpus));
    for c in &r.checks {
        out += &format!("  {}  {:<23} {}\n", c.status.name(), c.check, c.evidence);
        if let Some(fix) = &c.fix {
            out += &format!("        {:<23} fix: {fix}\n", "");
        }
    }
    out + &format!("{} pass, {} warn, {} fail\n", r.pass, r.warn, r.fail)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A recorded machine: `files` written under a fresh folder.
    fn machine(name: &str, files: &[(&str, &str)]) -> Recorded {
        let root = std::env::temp_dir().join(format!("doctor-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        for (path, text) in files {
            let p = root.join(path.trim_start_matches('/'));
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        }
        Recorded(root)
    }

    fn status_of(r: &Readiness, check: &str) -> Status {
        r.checks.iter().find(|c| c.check == check).unwrap_or_else(|| panic!("no check {check}")).status
    }

    /// This project's two-core VM, as recorded: a generic PREEMPT_DYNAMIC kernel, nothing
    /// isolated, no cpufreq, no SMT, THP on madvise, no swap, 19 IRQs on CPUs 0-1, root.
    fn this_vm() -> Vec<(&'static str, &'static str)> {
        vec![
            ("/proc/sys/kernel/osrelease", "6.18.44-fc-v2771\n"),
            ("/proc/sys/kernel/version", "#1 SMP PREEMPT_DYNAMIC @0\n"),
            ("/proc/cmdline", "mitigations=auto console=ttyS0 quiet reboot=k panic=1 cpuidle_haltpoll.force=1\n"),
            ("/sys/devices/system/cpu/online", "0-1\n"),
            ("/sys/devices/system/cpu/cpu1/topology/thread_siblings_list", "1\n"),
            ("/proc/sys/kernel/sched_rt_runtime_us", "950000\n"),
            ("/sys/kernel/mm/transparent_hugepage/enabled", "always [madvise] never\n"),
            ("/proc/swaps", "Filename\t\t\t\tType\t\tSize\t\tUsed\t\tPriority\n"),
            ("/proc/self/status", "Name:\tcat\nUid:\t0\t0\t0\t0\nCapEff:\t000001fffeffffff\n"),
            ("/proc/self/limits", "Max locked memory         8388608              8388608              bytes     \nMax realtime priority     0                    0                    \n"),
            ("/dev/cpu_dma_latency", ""),
            ("/proc/irq/24/smp_affinity_list", "0-1\n"),
            ("/proc/irq/25/smp_affinity_list", "0-1\n"),
            ("/proc/cpuinfo", "processor\t: 0\nflags\t\t: fpu vme de pse tsc msr hypervisor lahf_lm\n"),
            ("/proc/stat", "cpu  376878 0 24895 187828 1254 0 252 713 0 0\n"),
        ]
    }

    #[test]
    fn this_vm_passes_the_must_haves_and_warns_of_what_costs_it_latency() {
        let r = examine(&machine("vm", &this_vm()), &Target { cpus: vec![1], priority: 80 }, &[]);
        assert_eq!(r.fail, 0, "{}", text(&r));
        for check in ["privileges", "governor", "smt", "rt_throttling", "cpu_dma_latency", "transparent_huge_pages", "swap", "stale_iceoryx2"] {
            assert_eq!(status_of(&r, check), Status::Pass, "{check}: {}", text(&r));
        }
        for check in ["kernel", "isolation", "irq_affinity", "virtual_machine"] {
            assert_eq!(status_of(&r, check), Status::Warn, "{check}: {}", text(&r));
        }
        let vm = r.checks.iter().find(|c| c.check == "virtual_machine").unwrap();
        assert!(vm.evidence.contains("steal 0.12 %"), "{}", vm.evidence);
        let isolation = r.checks.iter().find(|c| c.check == "isolation").unwrap();
        assert_eq!(isolation.fix.as_deref(), Some("add `isolcpus=1 nohz_full=1 rcu_nocbs=1` to the kernel command line and reboot"));
        let both = examine(&machine("vm2", &this_vm()), &Target { cpus: vec![0, 1], priority: 80 }, &[]);
        let isolation = both.checks.iter().find(|c| c.check == "isolation").unwrap();
        assert!(isolation.evidence.contains("every CPU of this machine"), "{}", isolation.evidence);
        assert!(r.one_line().starts_with("readiness: 8 pass, 4 warn, 0 fail | warn: kernel, isolation, irq_affinity, virtual_machine"), "{}", r.one_line());
    }

    #[test]
    fn a_preempt_rt_bench_with_isolated_cpus_passes_everything() {
        let files = [
            ("/proc/sys/kernel/osrelease", "6.1.0-27-rt-amd64\n"),
            ("/proc/sys/kernel/version", "#1 SMP PREEMPT_RT Debian 6.1.115-1 (2024-11-01)\n"),
            ("/sys/kernel/realtime", "1\n"),
            ("/proc/cmdline", "BOOT_IMAGE=/vmlinuz-6.1.0-27-rt-amd64 root=UUID=x ro isolcpus=domain,managed_irq,2-3 nohz_full=2-3 rcu_nocbs=2-3 quiet\n"),
            ("/sys/devices/system/cpu/cpu2/cpufreq/scaling_governor", "performance\n"),
            ("/sys/devices/system/cpu/cpu3/cpufreq/scaling_governor", "performance\n"),
            ("/sys/devices/system/cpu/cpu2/topology/thread_siblings_list", "2\n"),
            ("/sys/devices/system/cpu/cpu3/topology/thread_siblings_list", "3\n"),
            ("/proc/sys/kernel/sched_rt_runtime_us", "950000\n"),
            ("/sys/kernel/mm/transparent_hugepage/enabled", "always madvise [never]\n"),
            ("/proc/swaps", "Filename\t\t\t\tType\t\tSize\t\tUsed\t\tPriority\n"),
            // An ordinary user whose limits allow real time.
            ("/proc/self/status", "Name:\tcat\nUid:\t1000\t1000\t1000\t1000\nCapEff:\t0000000000000000\n"),
            ("/proc/self/limits", "Max locked memory         unlimited            unlimited            bytes     \nMax realtime priority     99                   99                   \n"),
            ("/dev/cpu_dma_latency", ""),
            ("/proc/irq/0/smp_affinity_list", "0-1\n"),
            ("/proc/irq/9/smp_affinity_list", "0\n"),
            ("/proc/cpuinfo", "processor\t: 0\nflags\t\t: fpu vme de pse tsc msr lahf_lm\n"),
            ("/proc/stat", "cpu  1000 0 100 90000 10 0 5 0 0 0\n"),
        ];
        let r = examine(&machine("rt", &files), &Target { cpus: vec![2, 3], priority: 80 }, &[]);
        assert_eq!((r.pass, r.warn, r.fail), (12, 0, 0), "{}", text(&r));
        assert!(r.checks.iter().all(|c| c.fix.is_none()));
    }

    #[test]
    fn a_desktop_for_an_unprivileged_user_fails_the_must_have_and_says_how_to_fix_each_item() {
        let files = [
            ("/proc/sys/kernel/osrelease", "6.8.0-45-generic\n"),
            ("/proc/sys/kernel/version", "#45-Ubuntu SMP PREEMPT_DYNAMIC\n"),
            ("/proc/cmdline", "BOOT_IMAGE=/vmlinuz root=UUID=x ro quiet splash isolcpus=3\n"),
            ("/sys/devices/system/cpu/cpu1/cpufreq/scaling_governor", "powersave\n"),
            ("/sys/devices/system/cpu/cpu1/topology/thread_siblings_list", "1,5\n"),
            ("/proc/sys/kernel/sched_rt_runtime_us", "-1\n"),
            ("/sys/kernel/mm/transparent_hugepage/enabled", "[always] madvise never\n"),
            ("/proc/swaps", "Filename\tType\tSize\tUsed\tPriority\n/swap.img\tfile\t2097148\t0\t-2\n"),
            ("/proc/self/status", "Name:\tcat\nUid:\t1000\t1000\t1000\t1000\nCapEff:\t0000000000000000\n"),
            ("/proc/self/limits", "Max locked memory         8388608              8388608              bytes     \nMax realtime priority     0                    0                    \n"),
            ("/proc/misc", "259 cpu_dma_latency\n"),
            ("/proc/812/comm", "irqbalance\n"),
            ("/proc/cpuinfo", "flags\t\t: fpu vme\n"),
        ];
        let r = examine(&machine("desktop", &files), &Target { cpus: vec![1], priority: 80 }, &["run-7/plant".to_owned()]);
        assert_eq!(status_of(&r, "privileges"), Status::Fail, "{}", text(&r));
        assert_eq!(r.fail, 1);
        for check in ["kernel", "isolation", "governor", "smt", "rt_throttling", "cpu_dma_latency", "transparent_huge_pages", "swap", "irq_affinity", "stale_iceoryx2"] {
            assert_eq!(status_of(&r, check), Status::Warn, "{check}: {}", text(&r));
        }
        assert!(r.checks.iter().filter(|c| c.status != Status::Pass).all(|c| c.fix.is_some()));
        let privileges = r.checks.iter().find(|c| c.check == "privileges").unwrap();
        assert!(privileges.evidence.starts_with("SCHED_FIFO 80 and mlockall refused: uid 1000"), "{}", privileges.evidence);
        assert!(text(&r).contains("fix: executive doctor --clean"));
        assert_eq!(status_of(&r, "virtual_machine"), Status::Pass);
    }

    #[test]
    fn cpu_lists_read_as_the_kernel_writes_them() {
        assert_eq!(cpu_list("1-3,5\n"), vec![1, 2, 3, 5]);
        assert_eq!(cpu_list("domain,managed_irq,2-3"), vec![2, 3]);
        assert_eq!(cpu_list(""), Vec::<usize>::new());
    }
}
