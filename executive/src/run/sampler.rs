//! What can make a release late, sampled beside the cycle.
//!
//! A thread of its own (SCHED_OTHER, so it never takes the CPU from a real-time thread) reads,
//! every few milliseconds, for each watched thread (the dispatcher, and the plant whose state
//! releases a frame): its run time, run-queue wait and involuntary switches
//! (`/proc/<pid>/task/<tid>/schedstat`, `status`), its page faults (`stat`), and on its CPU the
//! interrupts, softirqs and steal time (`/proc/interrupts`, `/proc/softirqs`, `/proc/stat`).
//! While a watched thread is runnable but not running, when its run-queue wait grew, and every
//! 200 ms as a baseline, it scans every thread of the machine for what ran on that CPU since the
//! scan before: the one that ran most (named), and all of them together (which bounds what any
//! thread can have taken). The sampler's own late wake-ups probe its CPU for stalls that no
//! thread caused. Nothing of this runs in the cycle; [`super::causes`] reads the samples
//! after the run.
//!
//! What it costs grows with the machine, not with the run: a scan reads two files per thread of
//! the machine, and the threads near a watched one are read every sample. On a busy VM (many
//! threads, long run-queue waits that trigger scans, slow `/proc`) that reached 182 ms of CPU a
//! second. So the sampler keeps to a budget ([`BUDGET_MS_PER_S`] of its own CPU time a second,
//! measured from its schedstat): over it, it skips scans (counted) and reads no near threads, and
//! it lengthens its period until it is under again. Late releases in those stretches keep the
//! evidence of the plain samples, or are unexplained, with one exception ([`ScanPolicy`]): a
//! wait of milliseconds (a watched thread held off its CPU while sampled, or a millisecond of
//! run-queue wait between two samples) is owed a scan whatever the budget, taken at once or, if
//! a forced scan was taken less than 100 ms before, at the first sample 100 ms after it; so the
//! budget costs precision on short waits, never the name of what took the CPU on long ones.

use realtime::time::now_ns;
use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Sampling period, and the longest it stretches to while over budget.
pub const PERIOD: Duration = Duration::from_millis(4);
const LONGEST_PERIOD: Duration = Duration::from_millis(32);
/// The sampler's CPU budget (ms of its own CPU time per second of run).
pub const BUDGET_MS_PER_S: f64 = 45.0;
/// A run-queue wait this long between two samples triggers a scan for the thread that ran.
const WAIT_TRIGGER_NS: u64 = 100_000;
const BASELINE_SCAN_NS: u64 = 200_000_000;
/// Over budget, a run-queue wait this long is still owed a scan; forced scans keep this spacing:
/// ten a second at most, which is within the budget where a scan costs under 4.5 ms (a watched
/// thread held off for seconds on a machine of slower scans takes the sampler over it, and the
/// report's figure says so).
const LONG_WAIT_NS: u64 = 1_000_000;
const FORCED_SCAN_SPACING_NS: u64 = 100_000_000;
/// The latest an owed scan comes after the wait it is owed to: the forced scans' spacing and a
/// stretched period. A scan later than that covers too much to name what took the CPU.
pub const OWED_SCAN_WITHIN_NS: u64 = FORCED_SCAN_SPACING_NS + LONGEST_PERIOD.as_nanos() as u64;

/// A thread to watch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Watched {
    pub name: &'static str,
    pub pid: u32,
    pub tid: u32,
}

/// One watched thread at one sample. Counters are cumulative.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ThreadSample {
    /// Its run time and run-queue wait (ns), involuntary switches and page faults.
    pub run_ns: u64,
    pub wait_ns: u64,
    pub nonvoluntary: u64,
    pub faults: u64,
    /// The CPU it last ran on, and there: interrupts, softirqs, steal (USER_HZ ticks).
    pub cpu: usize,
    pub irqs: u64,
    pub softirqs: u64,
    pub steal: u64,
    /// Runnable but not running: its run time stood still since the sample before.
    pub held_off: bool,
    /// If this sample scanned: what ran on its CPU since the scan before, other than itself.
    pub scan: Option<CpuScan>,
    /// Since the sample before, the run time of the threads that ran on its CPU in the last
    /// scan's interval (ns): a finer bound than the scans on what took the CPU, short of a
    /// thread that came to the CPU since (the next scan's total holds that one).
    pub near_ns: u64,
}

/// A thread that ran on a CPU between two scans.
#[derive(Debug, Clone, PartialEq)]
pub struct Ran {
    pub name: String,
    pub tid: u32,
    /// Its run time meanwhile (ns).
    pub ns: u64,
    /// It can preempt the watched thread: both real-time, it of the same priority or above.
    pub preempts: bool,
}

/// What other threads ran on a CPU between two scans.
#[derive(Debug, Clone, PartialEq)]
pub struct CpuScan {
    /// When the scan before was taken.
    pub since_ns: u64,
    /// The one that ran most, or most of those that can preempt the watched thread.
    pub top: Option<Ran>,
    /// All of them together (ns).
    pub others_ns: u64,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sample {
    pub t_ns: u64,
    /// One per watched thread, in the order given to [`sample`].
    pub threads: Vec<ThreadSample>,
    /// The sampler's own CPU, and how much later than asked its sleep before this sample ended,
    /// less the time it then waited to run (ns): a timer that fired late on a CPU where nothing
    /// held the sampler off means the CPU itself was away (a virtual machine's host, or firmware).
    pub probe_cpu: usize,
    pub probe_late_ns: u64,
}

/// What the sampler gathered, and what it cost: its own CPU time over its span (ns), and the
/// scans it skipped and the samples it took late to keep to its budget.
#[derive(Debug, Default)]
pub struct Sampled {
    pub watched: Vec<Watched>,
    pub samples: Vec<Sample>,
    pub cpu_ns: u64,
    pub span_ns: u64,
    pub scans_skipped: u64,
    pub stretched_periods: u64,
}

/// Keeps the sampler to its CPU budget over a window of about a second.
#[derive(Debug)]
struct Budget {
    window_start_ns: u64,
    window_start_cpu_ns: u64,
    period: Duration,
    /// The first window holds the first scan, taken before any sample: it gets a second's
    /// budget from its start, where a later window is held to its share as it goes.
    first: bool,
}

impl Budget {
    /// The first window, from the sampler's start (`cpu_ns`: its CPU time then, before its
    /// first scan).
    fn new(now_ns: u64, cpu_ns: u64) -> Self {
        Self { window_start_ns: now_ns, window_start_cpu_ns: cpu_ns, period: PERIOD, first: true }
    }

    /// Whether the sampler is within its budget at `now_ns`, having used `cpu_ns` in all; the
    /// window restarts every second.
    fn within(&mut self, now_ns: u64, cpu_ns: u64) -> bool {
        let elapsed = now_ns.saturating_sub(self.window_start_ns);
        let spent = cpu_ns.saturating_sub(self.window_start_cpu_ns);
        let share_of = if self.first { 1_000_000_000 } else { elapsed.max(PERIOD.as_nanos() as u64) };
        let within = (spent as f64) <= BUDGET_MS_PER_S * 1e-3 * (share_of as f64);
        if elapsed >= 1_000_000_000 {
            *self = Self { period: self.period, first: false, ..Self::new(now_ns, cpu_ns) };
        }
        self.period = if within { PERIOD } else { (self.period * 2).min(LONGEST_PERIOD) };
        within
    }
}

/// What the sampler does about a scan at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ScanDecision {
    /// Nothing asked for one.
    None,
    /// Within budget, asked for.
    Scan,
    /// Over budget, for a long wait it owed one.
    Forced,
    /// Asked for, or owed and put off, over budget.
    Skipped,
}

/// When to scan: asked for within budget; over budget only for a long wait, which is owed a scan
/// until one is taken.
///
/// A long wait is seen twice: while it lasts, as a watched thread held off its CPU (runnable,
/// and it has not run since the sample before), and once it is over, as run-queue wait: the
/// kernel adds a wait to `schedstat` only when the thread gets its CPU back. Scanning at the
/// first reads the thread that holds the CPU while it still runs; the second is a scan after
/// the wait, which the evidence of every release in it reads ([`super::causes`]). Both are owed
/// whatever the budget; only forced scans count against their spacing.
#[derive(Debug, Default)]
struct ScanPolicy {
    owed: bool,
    last_forced_ns: Option<u64>,
}

impl ScanPolicy {
    /// At `t_ns`: whether a scan is `wanted` (a short wait, a baseline due), a `long_wait` was
    /// seen since the sample before, and the sampler is `within_budget`.
    fn decide(&mut self, t_ns: u64, wanted: bool, long_wait: bool, within_budget: bool) -> ScanDecision {
        self.owed |= long_wait;
        let spaced = self.last_forced_ns.is_none_or(|at| t_ns.saturating_sub(at) >= FORCED_SCAN_SPACING_NS);
        let decision = if (wanted || self.owed) && within_budget {
            ScanDecision::Scan
        } else if self.owed && spaced {
            self.last_forced_ns = Some(t_ns);
            ScanDecision::Forced
        } else if wanted || self.owed {
            ScanDecision::Skipped
        } else {
            ScanDecision::None
        };
        if matches!(decision, ScanDecision::Scan | ScanDecision::Forced) {
            self.owed = false;
        }
        decision
    }
}

impl Sampled {
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.watched.iter().position(|w| w.name == name)
    }
}

fn read(path: &str) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

/// The sum of column `cpu` of `/proc/interrupts` or `/proc/softirqs`.
fn column_sum(text: &str, cpu: usize) -> u64 {
    let mut lines = text.lines();
    let Some(header) = lines.next() else { return 0 };
    let Some(col) = header.split_whitespace().position(|c| c == format!("CPU{cpu}")) else { return 0 };
    lines.filter_map(|l| l.split_whitespace().nth(col + 1)?.parse::<u64>().ok()).sum()
}

/// Fields of a `/proc/.../stat` line after the command name (which may hold spaces).
fn stat_fields(stat: &str) -> (String, Vec<&str>) {
    let open = stat.find('(').unwrap_or(0);
    let close = stat.rfind(')').unwrap_or(stat.len().saturating_sub(1));
    let comm = stat.get(open + 1..close).unwrap_or("").to_owned();
    (comm, stat.get(close + 2..).unwrap_or("").split_whitespace().collect())
}

/// Field 39 of stat (`processor`), the 37th after the name and state.
fn last_cpu(fields: &[&str]) -> usize {
    fields.get(36).and_then(|v| v.parse().ok()).unwrap_or(usize::MAX)
}

/// Field 40 of stat (`rt_priority`, 0 for a thread that is not real-time).
fn rt_priority(fields: &[&str]) -> u32 {
    fields.get(37).and_then(|v| v.parse().ok()).unwrap_or(0)
}

/// A scanned thread: its name, cumulative run time (ns), last CPU, real-time priority and
/// schedstat path.
#[derive(Debug)]
struct Scanned {
    comm: String,
    run_ns: u64,
    cpu: usize,
    rt_priority: u32,
    schedstat: String,
}

/// Every thread's cumulative run time (ns), name and last CPU, by tid.
fn scan_threads() -> HashMap<u32, Scanned> {
    let mut threads = HashMap::new();
    for p in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let pid = p.file_name();
        let Some(pid) = pid.to_str().filter(|s| s.bytes().all(|b| b.is_ascii_digit())) else { continue };
        for t in std::fs::read_dir(format!("/proc/{pid}/task")).into_iter().flatten().flatten() {
            let tid_name = t.file_name();
            let Some(tid) = tid_name.to_str().and_then(|s| s.parse::<u32>().ok()) else { continue };
            let base = format!("/proc/{pid}/task/{tid}");
            let schedstat = format!("{base}/schedstat");
            let run_ns = run_time(&schedstat);
            let stat = read(&format!("{base}/stat"));
            let (comm, fields) = stat_fields(&stat);
            threads.insert(tid, Scanned { comm, run_ns, cpu: last_cpu(&fields), rt_priority: rt_priority(&fields), schedstat });
        }
    }
    threads
}

fn run_time(schedstat: &str) -> u64 {
    read(schedstat).split_whitespace().next().and_then(|v| v.parse().ok()).unwrap_or(0)
}

/// The threads on `cpu`, other than `tid`, that ran between the scans `before` and `now`, with
/// their run time meanwhile.
fn ran_between<'a>(before: &HashMap<u32, Scanned>, now: &'a HashMap<u32, Scanned>, tid: u32, cpu: usize) -> impl Iterator<Item = (u32, &'a Scanned, u64)> {
    now.iter().filter(move |(t, s)| **t != tid && s.cpu == cpu).filter_map(|(t, s)| {
        let before = before.get(t).map_or(0, |b| b.run_ns);
        Some((*t, s, s.run_ns.checked_sub(before).filter(|d| *d > 0)?))
    })
}

/// What ran on `cpu`, other than `tid`, between the scans `before` and `now`.
///
/// The one that ran most is named, except that a real-time thread is held off only by threads
/// of its priority or above: where such a thread ran, the one of them that ran most is named
/// (a CPU hog of lower priority may have run longer over the scans' window, before and after).
fn scanned(before: &HashMap<u32, Scanned>, now: &HashMap<u32, Scanned>, tid: u32, cpu: usize, since_ns: u64) -> CpuScan {
    let own = now.get(&tid).map_or(0, |s| s.rt_priority);
    let ran: Vec<(&Scanned, u32, u64, bool)> = ran_between(before, now, tid, cpu).map(|(t, s, ns)| (s, t, ns, own > 0 && s.rt_priority >= own)).collect();
    let top = ran.iter().max_by_key(|r| (r.3, r.2)).map(|&(s, tid, ns, preempts)| Ran { name: s.comm.clone(), tid, ns, preempts });
    CpuScan { since_ns, others_ns: ran.iter().map(|r| r.2).sum(), top }
}

/// The machine-wide counters, read once per sample.
struct CpuCounters {
    interrupts: String,
    softirqs: String,
    stat: String,
}

impl CpuCounters {
    fn read() -> Self {
        Self { interrupts: read("/proc/interrupts"), softirqs: read("/proc/softirqs"), stat: read("/proc/stat") }
    }

    fn steal(&self, cpu: usize) -> u64 {
        self.stat.lines().find(|l| l.starts_with(&format!("cpu{cpu} "))).and_then(|l| l.split_whitespace().nth(8)?.parse().ok()).unwrap_or(0)
    }
}

fn thread_sample(w: &Watched, counters: &CpuCounters, before: Option<&ThreadSample>) -> (ThreadSample, bool) {
    let base = format!("/proc/{}/task/{}", w.pid, w.tid);
    let schedstat = read(&format!("{base}/schedstat"));
    let field = |i: usize| schedstat.split_whitespace().nth(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
    let nonvoluntary = read(&format!("{base}/status")).lines().find_map(|l| l.strip_prefix("nonvoluntary_ctxt_switches:")?.trim().parse().ok()).unwrap_or(0);
    let stat = read(&format!("{base}/stat"));
    let (_, fields) = stat_fields(&stat);
    let count = |i: usize| fields.get(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
    let cpu = last_cpu(&fields);
    let run_ns = field(0);
    let s = ThreadSample {
        run_ns,
        wait_ns: field(1),
        nonvoluntary,
        faults: count(7) + count(9),
        cpu,
        irqs: column_sum(&counters.interrupts, cpu),
        softirqs: column_sum(&counters.softirqs, cpu),
        steal: counters.steal(cpu),
        // The thread that keeps it off its CPU is there to be named now, and may be gone later.
        held_off: fields.first() == Some(&"R") && before.is_some_and(|p| p.run_ns == run_ns),
        scan: None,
        near_ns: 0,
    };
    let waited = before.is_some_and(|p| s.wait_ns.saturating_sub(p.wait_ns) >= WAIT_TRIGGER_NS);
    let wants_scan = s.held_off || waited;
    (s, wants_scan)
}

/// A thread read every sample: it ran on a watched thread's CPU in the last scan's interval.
struct Near {
    tid: u32,
    cpu: usize,
    run_ns: u64,
    schedstat: String,
}

fn near_threads(before: &HashMap<u32, Scanned>, now: &HashMap<u32, Scanned>, threads: &[ThreadSample]) -> Vec<Near> {
    let mut cpus: Vec<usize> = threads.iter().map(|t| t.cpu).collect();
    cpus.sort_unstable();
    cpus.dedup();
    cpus.iter()
        .flat_map(|&cpu| ran_between(before, now, u32::MAX, cpu))
        .map(|(tid, s, _)| Near { tid, cpu: s.cpu, run_ns: s.run_ns, schedstat: s.schedstat.clone() })
        .collect()
}

/// Starts the sampler beside a dispatcher pinned to `cpu` (the calling thread), watching it and
/// the plant's stepping thread (`plant_pid`, 0: none), until `stop`. SCHED_OTHER (it would inherit
/// the dispatcher's FIFO), and never on the dispatcher's CPU: its reads of /proc run in the
/// kernel, where even a real-time thread waits for them.
pub fn spawn(cpu: usize, plant_pid: u32, stop: Arc<AtomicBool>) -> Option<std::thread::JoinHandle<Sampled>> {
    let mut watched = vec![Watched { name: "dispatcher", pid: std::process::id(), tid: realtime::setup::thread_id() }];
    // The plant steps on its main thread; its state releases each frame.
    watched.extend((plant_pid != 0).then_some(Watched { name: "plant", pid: plant_pid, tid: plant_pid }));
    let elsewhere = super::cpu_other_than(cpu);
    std::thread::Builder::new()
        .name("sampler".into())
        .spawn(move || {
            let _ = realtime::setup::set_normal();
            if let Some(c) = elsewhere {
                let _ = realtime::setup::pin_to_cpu(c);
            }
            sample(watched, stop)
        })
        .ok()
}

/// Samples the `watched` threads until `stop`.
pub fn sample(watched: Vec<Watched>, stop: Arc<AtomicBool>) -> Sampled {
    let started = now_ns();
    let mut samples: Vec<Sample> = Vec::with_capacity(16_384);
    let mut last_scan = (started, scan_threads());
    let mut near: Vec<Near> = Vec::new();
    // Its own CPU, run time and run-queue wait (ns).
    let own = || {
        let stat = read("/proc/thread-self/stat");
        let (_, fields) = stat_fields(&stat);
        let schedstat = read("/proc/thread-self/schedstat");
        let field = |i: usize| schedstat.split_whitespace().nth(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
        (last_cpu(&fields), field(0), field(1))
    };
    let (_, _, mut own_wait) = own();
    // From no CPU time: the first scan counts against the first window, as it counts in the
    // figure the report gives (all of the sampler's CPU over its span).
    let mut budget = Budget::new(started, 0);
    let mut policy = ScanPolicy::default();
    let (mut scans_skipped, mut stretched_periods) = (0, 0);
    let mut asleep_at = now_ns();
    let mut period = PERIOD;
    while !stop.load(Ordering::Relaxed) {
        let t_ns = now_ns();
        let (probe_cpu, own_cpu_ns, wait) = own();
        let overslept = t_ns.saturating_sub(asleep_at + period.as_nanos() as u64);
        let probe_late_ns = overslept.saturating_sub(wait.saturating_sub(own_wait));
        let within_budget = budget.within(t_ns, own_cpu_ns);
        if !within_budget {
            near.clear();
        }
        let mut wants_scan = t_ns.saturating_sub(last_scan.0) >= BASELINE_SCAN_NS;
        let mut threads = Vec::with_capacity(watched.len());
        let counters = CpuCounters::read();
        for (i, w) in watched.iter().enumerate() {
            let (s, wants) = thread_sample(w, &counters, samples.last().and_then(|p| p.threads.get(i)));
            wants_scan |= wants;
            threads.push(s);
        }
        for c in &mut near {
            let run_ns = run_time(&c.schedstat);
            let ran = run_ns.saturating_sub(c.run_ns);
            c.run_ns = run_ns;
            for (w, s) in watched.iter().zip(&mut threads) {
                if c.cpu == s.cpu && c.tid != w.tid {
                    s.near_ns += ran;
                }
            }
        }
        let previous = samples.last().map_or(&[][..], |p| &p.threads[..]);
        let long_wait = threads.iter().zip(previous).any(|(s, p)| s.held_off || s.wait_ns.saturating_sub(p.wait_ns) >= LONG_WAIT_NS);
        let decision = policy.decide(t_ns, wants_scan, long_wait, within_budget);
        // An owed scan put off is counted once, at the sample that wanted it.
        scans_skipped += u64::from(decision == ScanDecision::Skipped && wants_scan);
        if matches!(decision, ScanDecision::Scan | ScanDecision::Forced) {
            let now = scan_threads();
            for (w, s) in watched.iter().zip(&mut threads) {
                s.scan = Some(scanned(&last_scan.1, &now, w.tid, s.cpu, last_scan.0));
            }
            near = near_threads(&last_scan.1, &now, &threads);
            last_scan = (t_ns, now);
        }
        samples.push(Sample { t_ns, threads, probe_cpu, probe_late_ns });
        own_wait = wait;
        period = budget.period;
        stretched_periods += u64::from(period > PERIOD);
        asleep_at = now_ns();
        std::thread::sleep(period);
    }
    let cpu_ns = own().1;
    Sampled { watched, samples, cpu_ns, span_ns: now_ns() - started, scans_skipped, stretched_periods }
}

#[cfg(test)]
mod tests {
    use super::{Budget, LONGEST_PERIOD, PERIOD, ScanDecision, ScanPolicy, Scanned, scanned};
    use std::collections::HashMap;

    fn thread(comm: &str, run_ns: u64, rt_priority: u32) -> Scanned {
        Scanned { comm: comm.into(), run_ns, cpu: 1, rt_priority, schedstat: String::new() }
    }

    #[test]
    fn a_real_time_thread_is_blamed_on_the_real_time_thread_that_ran_not_the_longer_hog_below_it() {
        let before = HashMap::from([(1, thread("dispatcher", 0, 80)), (2, thread("stress-ng-cpu", 0, 0))]);
        let with_hog = HashMap::from([(1, thread("dispatcher", 10, 80)), (2, thread("stress-ng-cpu", 135_000_000, 0)), (3, thread("hog-test", 50_000_000, 90))]);
        assert_eq!(scanned(&before, &with_hog, 1, 1, 0).top.map(|t| (t.name, t.preempts)), Some(("hog-test".to_owned(), true)));
        let without = HashMap::from([(1, thread("dispatcher", 10, 80)), (2, thread("stress-ng-cpu", 135_000_000, 0))]);
        assert_eq!(scanned(&before, &without, 1, 1, 0).top.map(|t| (t.name, t.preempts)), Some(("stress-ng-cpu".to_owned(), false)), "none above it: the one that ran most");
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn over_budget_a_long_wait_is_scanned_while_it_lasts_and_after_it_whatever_came_before() {
        use ScanDecision::{Forced, None, Scan, Skipped};
        // The samples of a failed run of the hog test (ms from the sampler's start): a baseline
        // scan within budget 3 ms into the hog's 50 ms burst, then, over budget, the dispatcher
        // held off at 1278 and 1295 and its 50 ms of run-queue wait credited at 1327, when it ran
        // again. Before, all three were skipped (the wait not yet credited, then 69 ms after the
        // baseline scan), and no scan covered the late releases.
        let mut p = ScanPolicy::default();
        let mut at = |t_ms: u64, wanted: bool, long_wait: bool, within: bool| p.decide(t_ms * MS, wanted, long_wait, within);
        assert_eq!(at(1258, true, false, true), Scan, "the baseline, within budget");
        assert_eq!(at(1269, false, false, false), None);
        assert_eq!(at(1278, true, true, false), Forced, "held off: the hog is read while it runs");
        assert_eq!(at(1295, true, true, false), Skipped, "17 ms after the forced scan: owed");
        assert_eq!(at(1327, false, true, false), Skipped, "the wait credited, 49 ms after: still owed");
        assert_eq!(at(1360, false, false, false), Skipped, "82 ms after: still owed");
        assert_eq!(at(1392, false, false, false), Forced, "the scan after the wait, once spaced");
        assert_eq!(at(1425, false, false, false), None, "paid");
        // A short wait over budget is skipped and not owed; within budget anything is scanned.
        assert_eq!(at(1600, true, false, false), Skipped);
        assert_eq!(at(1604, false, false, false), None);
        assert_eq!(at(1608, false, true, false), Forced);
        assert_eq!(at(1612, false, true, false), Skipped);
        assert_eq!(at(1616, false, false, true), Scan, "within budget, what is owed is scanned at once");
        assert_eq!(at(1620, false, false, false), None);
    }

    #[test]
    fn the_first_window_holds_the_first_scan_within_a_seconds_budget() {
        let mut b = Budget::new(0, 0);
        assert!(b.within(4 * MS, 12 * MS), "a 12 ms first scan, 4 ms in: within the first second's 45 ms");
        assert_eq!(b.period, PERIOD);
        assert!(!b.within(500 * MS, 46 * MS), "46 ms before the second is out: over");
        assert!(!b.within(1000 * MS, 50 * MS), "the first window's last reading: over");
        assert!(b.within(1500 * MS, 60 * MS), "the next window is held to its share: 10 ms in 500 ms");
        assert!(!b.within(1600 * MS, 90 * MS), "40 ms in 600 ms: over its share");
    }

    #[test]
    fn over_budget_the_period_doubles_up_to_its_longest_and_comes_back_once_under() {
        let mut b = Budget { first: false, ..Budget::new(0, 0) };
        assert!(b.within(100 * MS, 4 * MS), "4 ms in 100 ms is within 45 ms/s");
        assert_eq!(b.period, PERIOD);
        // 10 ms of CPU in the next 100 ms: 14 ms in 200 ms, over.
        assert!(!b.within(200 * MS, 14 * MS));
        assert_eq!(b.period, PERIOD * 2);
        for t in 3..8 {
            assert!(!b.within(t * 100 * MS, 14 * MS + t * 10 * MS));
        }
        assert_eq!(b.period, LONGEST_PERIOD, "it stretches no further");
        // A new window a second in, spent lightly: under again at once.
        assert!(!b.within(1000 * MS, 100 * MS), "the window's last reading is still over");
        assert!(b.within(1500 * MS, 110 * MS), "10 ms in the new window's 500 ms");
        assert_eq!(b.period, PERIOD);
    }
}
