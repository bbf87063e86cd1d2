//! Why a release was late: a sampler beside the cycle, and the attribution after it.
//!
//! A thread of its own (SCHED_OTHER, so it never takes the CPU from a real-time thread) reads,
//! every few milliseconds, what can make the dispatcher late: its run-queue wait and involuntary
//! switches (`/proc/self/task/<tid>/schedstat`, `status`), its page faults (`stat`), and on its
//! CPU the interrupts, softirqs and steal time (`/proc/interrupts`, `/proc/softirqs`,
//! `/proc/stat`). While the dispatcher is runnable but not running, and when its run-queue wait
//! grew, it scans every thread of the machine for the one that ran on that CPU meanwhile (also
//! every 200 ms, as a baseline), and names it. Nothing of
//! this runs in the cycle; after the run, each late release is matched to the samples around it
//! and given the likeliest cause.

use crate::scheduling::dispatch::{ReleaseRecord, flags};
use bus::time::now_ns;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Sampling period.
pub const PERIOD: Duration = Duration::from_millis(4);
/// A run-queue wait this long between two samples triggers a scan for the thread that ran.
const WAIT_TRIGGER_NS: u64 = 100_000;
const BASELINE_SCAN_NS: u64 = 200_000_000;

#[derive(Debug, Clone, Default)]
pub struct Sample {
    pub t_ns: u64,
    /// The dispatcher's cumulative run time and run-queue wait (ns), involuntary switches and
    /// page faults.
    pub run_ns: u64,
    pub wait_ns: u64,
    pub nonvoluntary: u64,
    pub faults: u64,
    /// On the dispatcher's CPU, cumulative: interrupts, softirqs, steal (USER_HZ ticks).
    pub irqs: u64,
    pub softirqs: u64,
    pub steal: u64,
    /// The dispatcher was runnable but not running (its run time stood still since the sample
    /// before).
    pub held_off: bool,
    /// The thread that ran most on the dispatcher's CPU since the previous scan, if this sample
    /// scanned: its name, tid and the time it ran (ns).
    pub ran: Option<(String, u32, u64)>,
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

/// Every thread's cumulative run time (ns), name and last CPU.
fn scan_threads() -> HashMap<u32, (String, u64, usize)> {
    let mut threads = HashMap::new();
    for p in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let pid = p.file_name();
        let Some(pid) = pid.to_str().filter(|s| s.bytes().all(|b| b.is_ascii_digit())) else { continue };
        for t in std::fs::read_dir(format!("/proc/{pid}/task")).into_iter().flatten().flatten() {
            let tid_name = t.file_name();
            let Some(tid) = tid_name.to_str().and_then(|s| s.parse::<u32>().ok()) else { continue };
            let base = format!("/proc/{pid}/task/{tid}");
            let run_ns = read(&format!("{base}/schedstat")).split_whitespace().next().and_then(|v| v.parse().ok()).unwrap_or(0);
            let stat = read(&format!("{base}/stat"));
            let (comm, fields) = stat_fields(&stat);
            // Field 39 of stat (`processor`) is the 37th after the name and state.
            let cpu = fields.get(36).and_then(|v| v.parse().ok()).unwrap_or(usize::MAX);
            threads.insert(tid, (comm, run_ns, cpu));
        }
    }
    threads
}

/// What the sampler gathered, and what it cost: its own CPU time over its span (ns).
#[derive(Debug, Default)]
pub struct Sampled {
    pub samples: Vec<Sample>,
    pub cpu_ns: u64,
    pub span_ns: u64,
}

/// Samples the dispatcher (`tid`, on `cpu`) until `stop`.
pub fn sample(tid: u32, cpu: usize, stop: Arc<AtomicBool>) -> Sampled {
    let started = now_ns();
    let mut samples = Vec::with_capacity(16_384);
    let base = format!("/proc/self/task/{tid}");
    let mut last_scan = (0u64, scan_threads());
    while !stop.load(Ordering::Relaxed) {
        let t_ns = now_ns();
        let schedstat = read(&format!("{base}/schedstat"));
        let field = |i: usize| schedstat.split_whitespace().nth(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
        let (run_ns, wait_ns) = (field(0), field(1));
        let nonvoluntary = read(&format!("{base}/status")).lines().find_map(|l| l.strip_prefix("nonvoluntary_ctxt_switches:")?.trim().parse().ok()).unwrap_or(0);
        let stat = read(&format!("{base}/stat"));
        let (_, fields) = stat_fields(&stat);
        let fault = |i: usize| fields.get(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
        let faults = fault(7) + fault(9);
        let steal = read("/proc/stat").lines().find(|l| l.starts_with(&format!("cpu{cpu} "))).and_then(|l| l.split_whitespace().nth(8)?.parse().ok()).unwrap_or(0);
        let mut s = Sample { t_ns, run_ns, wait_ns, nonvoluntary, faults, irqs: column_sum(&read("/proc/interrupts"), cpu), softirqs: column_sum(&read("/proc/softirqs"), cpu), steal, held_off: false, ran: None };
        // Scan while the dispatcher is runnable but not running (its run time stands still): the
        // thread that keeps it off its CPU is there to be named now, and may be gone later. And
        // after a wait, for one that ran between two samples.
        let held_off = fields.first() == Some(&"R") && samples.last().is_some_and(|p: &Sample| p.run_ns == run_ns);
        let waited = samples.last().is_some_and(|p: &Sample| wait_ns.saturating_sub(p.wait_ns) >= WAIT_TRIGGER_NS);
        s.held_off = held_off;
        if held_off || waited || t_ns.saturating_sub(last_scan.0) >= BASELINE_SCAN_NS {
            let now = scan_threads();
            s.ran = now
                .iter()
                .filter(|(t, (_, _, c))| **t != tid && *c == cpu)
                .filter_map(|(t, (comm, run, _))| {
                    let before = last_scan.1.get(t).map_or(0, |b| b.1);
                    Some((comm.clone(), *t, run.checked_sub(before).filter(|d| *d > 0)?))
                })
                .max_by_key(|r| r.2);
            last_scan = (t_ns, now);
        }
        samples.push(s);
        std::thread::sleep(PERIOD);
    }
    let cpu_ns = read("/proc/thread-self/schedstat").split_whitespace().next().and_then(|v| v.parse().ok()).unwrap_or(0);
    Sampled { samples, cpu_ns, span_ns: now_ns() - started }
}

/// One cause's share of the late releases.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CauseRow {
    pub cause: String,
    pub count: u64,
    pub share: f64,
    pub worst_us: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LateRelease {
    pub task: &'static str,
    pub frame: u64,
    /// From the release to the start (a skipped release: its deadline).
    pub late_us: f64,
    pub cause: String,
    pub evidence: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Causes {
    /// Releases later than their deadline, or skipped.
    pub late_releases: u64,
    pub samples: u64,
    /// The sampler's own CPU time per second of run (ms).
    pub sampler_cpu_ms_per_s: f64,
    pub table: Vec<CauseRow>,
    /// The 20 latest, with their evidence.
    pub worst: Vec<LateRelease>,
}

/// Gives each late release in `late` (task names from `names`, deadlines in ns) its likeliest
/// cause from the samples around it.
pub fn attribute(late: &[ReleaseRecord], names: &[&'static str], sampled: &Sampled) -> Causes {
    let samples = &sampled.samples;
    // A typical sampling interval's interrupts, to tell a storm from the usual rate.
    let mut irq_rates: Vec<u64> = samples.windows(2).map(|w| (w[1].irqs + w[1].softirqs).saturating_sub(w[0].irqs + w[0].softirqs)).collect();
    irq_rates.sort_unstable();
    let typical_irqs = irq_rates.get(irq_rates.len() / 2).copied().unwrap_or(0);
    let mut rows: Vec<LateRelease> = Vec::new();
    for r in late {
        let skipped = r.flags & flags::SKIPPED != 0;
        let end = if skipped { r.deadline_ns } else { r.start_ns };
        let late_ns = end.saturating_sub(r.release_ns);
        // The samples just before the release and just after the start.
        let a = samples.iter().rposition(|s| s.t_ns <= r.release_ns);
        let b = samples.iter().position(|s| s.t_ns >= end);
        let (cause, evidence) = match (a, b) {
            (Some(a), Some(b)) if b > a => {
                let (sa, sb) = (&samples[a], &samples[b]);
                let waited = sb.wait_ns.saturating_sub(sa.wait_ns);
                let intervals = (b - a) as u64;
                let irqs = (sb.irqs + sb.softirqs).saturating_sub(sa.irqs + sa.softirqs);
                let (steal, faults) = (sb.steal.saturating_sub(sa.steal), sb.faults.saturating_sub(sa.faults));
                // The named thread: the one seen running most on the CPU, summed over the scans
                // from the release to just after the start.
                let mut ran_by_thread: HashMap<u32, (&str, u64)> = HashMap::new();
                for (name, tid, ns) in samples[a + 1..].iter().take(b - a + 2).filter_map(|s| s.ran.as_ref()) {
                    ran_by_thread.entry(*tid).or_insert((name.as_str(), 0)).1 += ns;
                }
                let ran = ran_by_thread.into_iter().map(|(tid, (name, ns))| (name.to_owned(), tid, ns)).max_by_key(|r| r.2);
                let ran = ran.as_ref();
                // The wait is accounted when the dispatcher runs again; while it is held off, the
                // samples see it runnable with its run time standing still.
                let held_off = samples[a + 1..=b].iter().any(|s| s.held_off);
                let evidence = format!(
                    "run-queue wait {:.0} µs{}, involuntary switches {}, irqs+softirqs {irqs} (typical {}), steal {steal} ticks, page faults {faults}{}",
                    waited as f64 / 1000.0,
                    if held_off { " (held off its CPU while sampled)" } else { "" },
                    sb.nonvoluntary.saturating_sub(sa.nonvoluntary),
                    typical_irqs * intervals,
                    ran.map_or(String::new(), |(n, t, ns)| format!(", {n} (tid {t}) ran {:.0} µs on the CPU", *ns as f64 / 1000.0))
                );
                let cause = if held_off || (waited * 2 >= late_ns && waited > 0) {
                    ran.filter(|r| held_off || r.2 * 2 >= waited).map_or_else(|| "preempted".to_owned(), |(n, _, _)| format!("preempted by {n}"))
                } else if steal > 0 {
                    "steal".to_owned()
                } else if irqs > 4 * typical_irqs.max(1) * intervals {
                    "interrupts".to_owned()
                } else if faults > 0 {
                    "page faults".to_owned()
                } else {
                    "unexplained".to_owned()
                };
                (cause, evidence)
            }
            _ => ("unexplained".to_owned(), "no samples around it".to_owned()),
        };
        rows.push(LateRelease { task: names.get(r.task).copied().unwrap_or("?"), frame: r.frame, late_us: late_ns as f64 / 1000.0, cause, evidence });
    }
    let mut table: Vec<CauseRow> = Vec::new();
    for row in &rows {
        match table.iter_mut().find(|t| t.cause == row.cause) {
            Some(t) => {
                t.count += 1;
                t.worst_us = t.worst_us.max(row.late_us);
            }
            None => table.push(CauseRow { cause: row.cause.clone(), count: 1, share: 0.0, worst_us: row.late_us }),
        }
    }
    for t in &mut table {
        t.share = t.count as f64 / rows.len().max(1) as f64;
    }
    table.sort_by_key(|t| std::cmp::Reverse(t.count));
    rows.sort_by(|a, b| b.late_us.total_cmp(&a.late_us));
    rows.truncate(20);
    let sampler_cpu_ms_per_s = if sampled.span_ns > 0 { sampled.cpu_ns as f64 / sampled.span_ns as f64 * 1000.0 } else { 0.0 };
    Causes { late_releases: late.len() as u64, samples: samples.len() as u64, sampler_cpu_ms_per_s, table, worst: rows }
}

/// Keeps the releases later than their deadline (start − release) and the skipped ones.
#[derive(Debug)]
pub struct LateLog(pub crate::scheduling::bounded_log::BoundedLog<ReleaseRecord>);

impl crate::scheduling::dispatch::TimingSink for LateLog {
    #[inline]
    fn record(&mut self, r: &ReleaseRecord) {
        let deadline = r.deadline_ns.saturating_sub(r.release_ns);
        if r.flags & flags::SKIPPED != 0 || r.start_ns.saturating_sub(r.release_ns) > deadline {
            self.0.push(*r);
        }
    }
}
