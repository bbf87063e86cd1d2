//! Why a release was late: each release later than the threshold is matched to the sampler's
//! evidence around it ([`super::sampler`]) and given its likeliest cause.
//!
//! Whose evidence: a frame released on time whose task started late was held up on the
//! dispatcher's side; in sensor release, a frame whose state did not come in its window (it is
//! released at its tick, stamped with it) was held up on the plant's. A release that came while
//! an earlier late frame was still running, or waiting to, is blamed on that frame's cause.
//!
//! The order of the rules: a named thread that ran while the late thread waited to run (unless
//! the sampler, asleep past its wake-up on that CPU meanwhile, shows the CPU itself away); steal
//! counted by the kernel; an interrupt storm; page faults; then a stall that no thread can have
//! caused: the sampler's own wake-up on that CPU came late without waiting to run, or everything
//! else that can have run on the CPU around the release adds up to less than half the delay;
//! then `IRQ latency`: the late thread hardly waited to run (a tenth of the delay), so the delay
//! came before it was woken, as rtla timerlat splits IRQ from thread latency (the host, firmware,
//! or a kernel section with interrupts off: no thread to name).
//! `/proc/stat` counts steal in 10 ms ticks, so a host's stall of a few milliseconds rarely
//! shows as steal; it shows as such a stall.

use super::sampler::{Ran, Sample, Sampled, ThreadSample};
use scheduling::bounded_log::BoundedLog;
use scheduling::dispatch::{ReleaseRecord, TimingSink, flags};
use serde::Serialize;
use std::collections::HashMap;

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
    #[serde(skip)]
    pub release_ns: u64,
    /// From the release to the start (a skipped release: its deadline).
    pub late_us: f64,
    pub cause: String,
    pub evidence: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Causes {
    /// What counts as late: `deadline`, or a start later than this many µs after the release.
    pub threshold: String,
    /// Releases later than the threshold, or skipped.
    pub late_releases: u64,
    pub samples: u64,
    /// The sampler's own CPU time per second of run (ms), its budget, and what it left out to
    /// keep to it: scans skipped, and samples taken after a stretched period.
    pub sampler_cpu_ms_per_s: f64,
    pub sampler_budget_ms_per_s: f64,
    pub scans_skipped: u64,
    pub stretched_periods: u64,
    pub table: Vec<CauseRow>,
    /// The 20 latest, with their evidence.
    pub worst: Vec<LateRelease>,
    /// Every late release, in release order (for the trace).
    #[serde(skip)]
    pub each: Vec<LateRelease>,
}

/// Keeps the releases that started later than the threshold after their release (`None`: their
/// deadline), and the skipped ones.
#[derive(Debug)]
pub struct LateLog {
    pub log: BoundedLog<ReleaseRecord>,
    pub threshold_ns: Option<u64>,
}

impl TimingSink for LateLog {
    #[inline]
    fn record(&mut self, r: &ReleaseRecord) {
        let threshold = self.threshold_ns.unwrap_or_else(|| r.deadline_ns.saturating_sub(r.release_ns));
        if r.flags & flags::SKIPPED != 0 || r.start_ns.saturating_sub(r.release_ns) > threshold {
            self.log.push(*r);
        }
    }
}

/// How the run released its frames: in sensor release, frame k's tick is `epoch + k × minor`.
#[derive(Debug, Clone, Copy)]
pub struct Release {
    pub sensor_ticks: Option<(u64, u64)>,
    /// The name of a stall that no thread caused: `host stall` on a virtual machine.
    pub stall: &'static str,
}

/// A watched thread's evidence over a span of samples.
struct Evidence {
    waited_ns: u64,
    held_off: bool,
    nonvoluntary: u64,
    irqs: u64,
    typical_irqs: u64,
    steal: u64,
    faults: u64,
    cpu: usize,
    /// The thread seen running most on its CPU meanwhile, summed over the scans; one that can
    /// preempt the watched thread before any that cannot.
    top: Option<Ran>,
    /// Everything else that ran on its CPU in the scans covering the span, and the span they
    /// cover (ns); `None` where no scans cover it.
    others: Option<(u64, u64)>,
    /// The sampler's late wake-ups on the same CPU (ns).
    probe_late_ns: u64,
}

impl Evidence {
    fn gather(samples: &[Sample], w: usize, from_ns: u64, to_ns: u64, typical_irqs: u64) -> Option<Evidence> {
        // Samples are in time order: binary searches, as a long run has thousands of both.
        let a = samples.partition_point(|s| s.t_ns <= from_ns).checked_sub(1)?;
        let b = Some(samples.partition_point(|s| s.t_ns < to_ns)).filter(|&b| b < samples.len() && b > a)?;
        let (sa, sb): (&ThreadSample, &ThreadSample) = (samples[a].threads.get(w)?, samples[b].threads.get(w)?);
        // The scans that cover the span: those after sample a, to the first one taken at or
        // after its end (over budget, a long wait's owed scan may come 100 ms on). The thread
        // seen running most in them is the one named; a scan later than an owed one can come
        // covers too much to name anyone.
        // What else ran on the CPU from sample a to b: the threads read every sample, plus
        // whatever the covering scans found that those reads did not (a thread new to the CPU),
        // which may have run anywhere in the scans' span.
        let near = |from: usize, to: usize| samples[from..=to].iter().map(|s| s.threads[w].near_ns).sum::<u64>();
        let mut top: HashMap<u32, Ran> = HashMap::new();
        let mut others = None;
        let (mut scanned, mut since) = (0u64, u64::MAX);
        for (i, s) in samples.iter().enumerate().skip(a + 1) {
            if let Some(scan) = &s.threads[w].scan {
                if let Some(ran) = scan.top.as_ref().filter(|_| s.t_ns <= to_ns + super::sampler::OWED_SCAN_WITHIN_NS) {
                    let seen = top.entry(ran.tid).or_insert(Ran { ns: 0, ..ran.clone() });
                    seen.ns += ran.ns;
                    seen.preempts |= ran.preempts;
                }
                scanned += scan.others_ns;
                since = since.min(scan.since_ns);
                if s.t_ns >= to_ns {
                    if since <= from_ns {
                        let first = samples.partition_point(|s| s.t_ns <= since);
                        let unseen = scanned.saturating_sub(near(first, i));
                        others = Some((near(a + 1, b) + unseen, samples[b].t_ns - samples[a].t_ns));
                    }
                    break;
                }
            }
        }
        let cpu = sb.cpu;
        Some(Evidence {
            waited_ns: sb.wait_ns.saturating_sub(sa.wait_ns),
            held_off: samples[a + 1..=b].iter().any(|s| s.threads[w].held_off),
            nonvoluntary: sb.nonvoluntary.saturating_sub(sa.nonvoluntary),
            irqs: (sb.irqs + sb.softirqs).saturating_sub(sa.irqs + sa.softirqs),
            typical_irqs: typical_irqs * (b - a) as u64,
            steal: sb.steal.saturating_sub(sa.steal),
            faults: sb.faults.saturating_sub(sa.faults),
            cpu,
            // A thread below the watched one's priority that ran longer over a long scan before
            // or after cannot have held it off.
            top: top.into_values().max_by_key(|r| (r.preempts, r.ns)),
            others,
            probe_late_ns: samples[a + 1..=b].iter().filter(|s| s.probe_cpu == cpu).map(|s| s.probe_late_ns).max().unwrap_or(0),
        })
    }

    fn describe(&self) -> String {
        let mut text = format!(
            "on CPU {}: run-queue wait {:.0} µs{}, involuntary switches {}, irqs+softirqs {} (typical {}), steal {} ticks, page faults {}",
            self.cpu,
            self.waited_ns as f64 / 1000.0,
            if self.held_off { " (held off its CPU while sampled)" } else { "" },
            self.nonvoluntary,
            self.irqs,
            self.typical_irqs,
            self.steal,
            self.faults
        );
        if let Some(r) = &self.top {
            text += &format!(", {} (tid {}) ran {:.0} µs", r.name, r.tid, r.ns as f64 / 1000.0);
        }
        if let Some((ns, span)) = self.others {
            text += &format!(", all other threads at most {:.0} µs in the {:.0} ms around it", ns as f64 / 1000.0, span as f64 / 1e6);
        }
        if self.probe_late_ns > 0 {
            text += &format!(", the sampler's wake-up {:.0} µs late", self.probe_late_ns as f64 / 1000.0);
        }
        text
    }

    fn cause(&self, late_ns: u64, stall: &str) -> String {
        let stalled = self.probe_late_ns * 2 >= late_ns || self.others.is_some_and(|(ns, _)| ns * 2 < late_ns);
        if self.held_off || (self.waited_ns > 0 && self.waited_ns * 2 >= late_ns) {
            match &self.top {
                // A stolen CPU counts as run-queue wait too; the sampler asleep past its wake-up
                // on that CPU ran nothing meanwhile, whatever the scans around it saw.
                _ if self.probe_late_ns * 2 >= self.waited_ns.max(late_ns / 2) => stall.into(),
                Some(r) if self.held_off || r.ns * 2 >= self.waited_ns => format!("preempted by {}", r.name),
                _ if self.steal > 0 => "steal".into(),
                _ if stalled => stall.into(),
                _ => "preempted".into(),
            }
        } else if self.steal > 0 {
            "steal".into()
        } else if self.irqs > 4 * self.typical_irqs.max(1) {
            "interrupts".into()
        } else if self.faults > 0 {
            "page faults".into()
        } else if stalled {
            stall.into()
        } else if self.waited_ns * 10 < late_ns {
            // It hardly waited to run: the delay came before it was woken, in the timer
            // interrupt that wakes it (rtla timerlat's IRQ latency, against thread latency).
            "IRQ latency".into()
        } else {
            "unexplained".into()
        }
    }
}

const BEHIND_WITHIN_NS: u64 = 1_000_000_000;

/// Gives each late release in `late` (task names from `names`) its likeliest cause from the
/// samples around it.
pub fn attribute(late: &[ReleaseRecord], names: &[&'static str], sampled: &Sampled, release: Release, threshold_ns: Option<u64>) -> Causes {
    let samples = &sampled.samples;
    let (dispatcher, plant) = (sampled.index_of("dispatcher").unwrap_or(0), sampled.index_of("plant"));
    // A typical sampling interval's interrupts on the dispatcher's CPU, to tell a storm from the
    // usual rate.
    let mut irq_rates: Vec<u64> = samples
        .windows(2)
        .filter_map(|w| Some((w[1].threads.get(dispatcher)?, w[0].threads.get(dispatcher)?)))
        .map(|(b, a)| (b.irqs + b.softirqs).saturating_sub(a.irqs + a.softirqs))
        .collect();
    irq_rates.sort_unstable();
    let typical_irqs = irq_rates.get(irq_rates.len() / 2).copied().unwrap_or(0);
    let mut each: Vec<LateRelease> = Vec::with_capacity(late.len());
    for (i, r) in late.iter().enumerate() {
        let skipped = r.flags & flags::SKIPPED != 0;
        let end = if skipped { r.deadline_ns } else { r.start_ns };
        let late_ns = end.saturating_sub(r.release_ns);
        let row = |cause: String, evidence: String| LateRelease { task: names.get(r.task).copied().unwrap_or("?"), frame: r.frame, release_ns: r.release_ns, late_us: late_ns as f64 / 1000.0, cause, evidence };
        // The late frame still running, or waiting to, when this one was due: this one could
        // not start before it ended.
        // (Looked for among the late releases of the second before it, so that a long run's
        // thousands stay a linear pass.)
        let behind = late[..i]
            .iter()
            .enumerate()
            .rev()
            .take_while(|(_, p)| p.release_ns + BEHIND_WITHIN_NS >= r.release_ns)
            .find(|(_, p)| p.flags & flags::SKIPPED == 0 && p.release_ns <= r.release_ns && p.end_ns >= r.release_ns)
            .map(|(j, _)| j);
        if let Some(p) = behind {
            let blamed = each[p].cause.clone();
            let evidence = format!("{} behind {} frame {}", if skipped { "skipped" } else { "waited" }, each[p].task, each[p].frame);
            each.push(row(blamed, evidence));
            continue;
        }
        // A state that missed its window released its frame at its tick.
        let state_missed = release.sensor_ticks.is_some_and(|(epoch, minor)| r.release_ns == epoch + r.frame * minor);
        let (side, w, from) = match (state_missed, plant) {
            (true, Some(p)) => ("the plant's state late: ", p, r.release_ns.saturating_sub(release.sensor_ticks.map_or(0, |t| t.1))),
            _ => ("", dispatcher, r.release_ns),
        };
        each.push(match Evidence::gather(samples, w, from, end, typical_irqs) {
            Some(e) => row(format!("{side}{}", e.cause(late_ns, release.stall)), format!("{}: {}", sampled.watched[w].name, e.describe())),
            None => row(format!("{side}unexplained"), "no samples around it".into()),
        });
    }
    let mut table: Vec<CauseRow> = Vec::new();
    for row in &each {
        match table.iter_mut().find(|t| t.cause == row.cause) {
            Some(t) => {
                t.count += 1;
                t.worst_us = t.worst_us.max(row.late_us);
            }
            None => table.push(CauseRow { cause: row.cause.clone(), count: 1, share: 0.0, worst_us: row.late_us }),
        }
    }
    for t in &mut table {
        t.share = t.count as f64 / each.len().max(1) as f64;
    }
    table.sort_by_key(|t| std::cmp::Reverse(t.count));
    let mut worst = each.clone();
    worst.sort_by(|a, b| b.late_us.total_cmp(&a.late_us));
    worst.truncate(20);
    let sampler_cpu_ms_per_s = if sampled.span_ns > 0 { sampled.cpu_ns as f64 / sampled.span_ns as f64 * 1000.0 } else { 0.0 };
    Causes {
        threshold: threshold_ns.map_or_else(|| "deadline".to_owned(), |t| format!("{} µs", t / 1000)),
        late_releases: late.len() as u64,
        samples: samples.len() as u64,
        sampler_cpu_ms_per_s,
        sampler_budget_ms_per_s: super::sampler::BUDGET_MS_PER_S,
        scans_skipped: sampled.scans_skipped,
        stretched_periods: sampled.stretched_periods,
        table,
        worst,
        each,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::sampler::{CpuScan, Watched};

    fn ran(name: &str, tid: u32, ns: u64) -> Ran {
        Ran { name: name.into(), tid, ns, preempts: false }
    }

    const MS: u64 = 1_000_000;
    const VM: Release = Release { sensor_ticks: None, stall: "host stall" };

    /// 150 quiet samples 4 ms apart of a dispatcher (index 0, CPU 1) and a plant (index 1,
    /// CPU 0), each running 100 µs a sample, with baseline scans every 200 ms in which other
    /// threads ran 50 µs; `edit` then changes sample i.
    fn sampled(edit: impl Fn(usize, &mut Sample)) -> Sampled {
        let watched = vec![Watched { name: "dispatcher", pid: 1, tid: 10 }, Watched { name: "plant", pid: 2, tid: 2 }];
        let samples = (0..150u64)
            .map(|i| {
                let thread = |cpu| ThreadSample {
                    run_ns: i * 100_000,
                    cpu,
                    irqs: i * 10,
                    scan: (i % 50 == 0).then(|| CpuScan { since_ns: (i.saturating_sub(50)) * 4 * MS, top: None, others_ns: 50_000 }),
                    ..Default::default()
                };
                let mut s = Sample { t_ns: i * 4 * MS, threads: vec![thread(1), thread(0)], probe_cpu: 0, probe_late_ns: 0 };
                edit(i as usize, &mut s);
                s
            })
            .collect();
        Sampled { watched, samples, cpu_ns: 0, span_ns: 600 * MS, ..Sampled::default() }
    }

    fn late(task: usize, frame: u64, release_ns: u64, start_ns: u64) -> ReleaseRecord {
        ReleaseRecord { task, frame, release: frame, release_ns, start_ns, end_ns: start_ns + 10_000, deadline_ns: release_ns + 500_000, flags: flags::DEADLINE_MISS }
    }

    fn causes_of(late: &[ReleaseRecord], sampled: &Sampled, release: Release) -> Vec<String> {
        attribute(late, &["attitude", "position"], sampled, release, None).each.into_iter().map(|r| r.cause).collect()
    }

    #[test]
    fn a_thread_that_ran_while_the_dispatcher_was_held_off_is_named() {
        let s = sampled(|i, s| {
            if (10..=12).contains(&i) {
                s.threads[0].run_ns = 10 * 100_000;
                s.threads[0].held_off = true;
                s.threads[0].scan = Some(CpuScan { since_ns: 36 * MS, top: Some(ran("hog-test", 99, 4 * MS)), others_ns: 4 * MS });
            }
        });
        assert_eq!(causes_of(&[late(0, 10, 39 * MS, 49 * MS)], &s, VM), ["preempted by hog-test"]);
        // Waiting to run while the sampler on that CPU slept 8 ms past its wake-up: the CPU was
        // away, whoever the scans saw.
        let away = sampled(|i, s| {
            if i >= 10 {
                s.threads[0].wait_ns = 8 * MS;
            }
            if (10..=12).contains(&i) {
                s.threads[0].scan = Some(CpuScan { since_ns: 36 * MS, top: Some(ran("sampler", 98, 4 * MS)), others_ns: 4 * MS });
                s.probe_cpu = 1;
                s.probe_late_ns = 8 * MS;
            }
        });
        assert_eq!(causes_of(&[late(0, 10, 39 * MS, 49 * MS)], &away, VM), ["host stall"]);
    }

    #[test]
    fn a_long_wait_is_named_by_the_owed_scan_that_came_after_it() {
        // Over budget: the dispatcher held off from 40 to 90 ms by a real-time hog, no scan
        // during it, and the one owed to it put off to 148 ms, 14 samples after the wait's end.
        let held = |hog_scan: Option<(usize, u64)>| {
            sampled(move |i, s| {
                if (10..=22).contains(&i) {
                    s.threads[0].run_ns = 10 * 100_000;
                    s.threads[0].held_off = true;
                }
                if i >= 23 {
                    s.threads[0].wait_ns = 50 * MS;
                }
                if let Some((_, since_ns)) = hog_scan.filter(|(at, _)| *at == i) {
                    s.threads[0].scan = Some(CpuScan { since_ns, top: Some(Ran { preempts: true, ..ran("hog-test", 99, 47 * MS) }), others_ns: 48 * MS });
                }
                // A scan 4 ms into the wait found only a CPU hog below the dispatcher's priority,
                // which ran longer over the 44 ms it covers than the real-time hog in all.
                if i == 11 && hog_scan.is_some_and(|(_, since)| since > 0) {
                    s.threads[0].scan = Some(CpuScan { since_ns: 0, top: Some(ran("stress-ng-cpu", 7, 100 * MS)), others_ns: 100 * MS });
                }
            })
        };
        let late_ones = [late(0, 41, 41 * MS, 90 * MS), late(0, 60, 60 * MS, 90 * MS + 20_000)];
        let causes = |s: &Sampled| attribute(&late_ones, &["attitude", "position"], s, VM, None);
        let c = causes(&held(Some((37, 0))));
        assert_eq!(c.each.iter().map(|r| r.cause.as_str()).collect::<Vec<_>>(), ["preempted by hog-test"; 2]);
        assert!(c.each[0].evidence.contains("hog-test (tid 99) ran 47000 µs"), "{}", c.each[0].evidence);
        let c = causes(&held(Some((37, 44 * MS))));
        assert_eq!(c.each.iter().map(|r| r.cause.as_str()).collect::<Vec<_>>(), ["preempted by hog-test"; 2], "the one that can preempt it, over scans too");
        // Where the scan after it saw no hog (the baseline's, at 200 ms: 50 µs of other threads),
        // none is named.
        assert_eq!(causes(&held(None)).each[0].cause, "host stall");
    }

    #[test]
    fn a_scan_long_after_a_short_wait_names_no_one() {
        // A 600 µs wait to run at 241 ms, over budget: no scan until one 355 ms after it, which
        // found a CPU hog that ran most of its span; then the same with the scan 76 ms after.
        let late_scan = |at: usize| {
            sampled(move |i, s| {
                if let Some(scan) = &mut s.threads[0].scan {
                    scan.others_ns = 20 * MS;
                }
                if i >= 61 {
                    s.threads[0].wait_ns = 600_000;
                }
                s.threads[0].scan = match i {
                    50 | 100 => None,
                    _ if i == at => Some(CpuScan { since_ns: 200 * MS, top: Some(ran("stress-ng-cpu", 7, 1500 * MS)), others_ns: 1500 * MS }),
                    _ => s.threads[0].scan.take(),
                };
            })
        };
        let record = late(0, 60, 241 * MS, 241 * MS + 700_000);
        assert_eq!(causes_of(&[record], &late_scan(149), VM), ["preempted"], "596 ms on: too late to name");
        assert_eq!(causes_of(&[record], &late_scan(80), VM), ["preempted by stress-ng-cpu"], "76 ms on: an owed scan's time");
    }

    #[test]
    fn a_late_wake_up_with_nothing_else_on_the_cpu_is_a_stall_and_on_a_busy_cpu_irq_latency() {
        // The dispatcher slept through 4 ms with no wait to run; other threads ran 50 µs in the
        // 200 ms scanned around it.
        let quiet = sampled(|_, _| {});
        let record = late(0, 60, 241 * MS, 245 * MS);
        assert_eq!(causes_of(&[record], &quiet, VM), ["host stall"]);
        assert_eq!(causes_of(&[record], &quiet, Release { stall: "CPU stall", ..VM }), ["CPU stall"]);
        let busy = sampled(|_, s| {
            if let Some(scan) = &mut s.threads[0].scan {
                scan.others_ns = 20 * MS;
            }
        });
        assert_eq!(causes_of(&[record], &busy, VM), ["IRQ latency"], "no wait to run: the wake-up itself was late");
        let busy_and_waited = sampled(|i, s| {
            if let Some(scan) = &mut s.threads[0].scan {
                scan.others_ns = 20 * MS;
            }
            if i >= 61 {
                s.threads[0].wait_ns = MS;
            }
        });
        assert_eq!(causes_of(&[record], &busy_and_waited, VM), ["unexplained"], "a wait to run with no thread to blame");
        // The same busy scans, with the threads read every sample placing the 20 ms away from
        // the release, or on it.
        let busy_at = |at: usize| {
            sampled(move |i, s| {
                if let Some(scan) = &mut s.threads[0].scan {
                    scan.others_ns = 20 * MS;
                }
                if i == at {
                    s.threads[0].near_ns = 20 * MS;
                }
            })
        };
        assert_eq!(causes_of(&[record], &busy_at(80), VM), ["host stall"]);
        assert_eq!(causes_of(&[record], &busy_at(61), VM), ["IRQ latency"]);
        let stolen = sampled(|i, s| s.threads[0].steal = u64::from(i >= 61));
        assert_eq!(causes_of(&[record], &stolen, VM), ["steal"]);
    }

    #[test]
    fn a_frame_whose_state_missed_its_window_is_blamed_on_the_plant_side() {
        // Sensor release with ticks every 1 ms from 0: frame 100 released at its tick is a miss.
        let sensor = Release { sensor_ticks: Some((0, MS)), ..VM };
        let s = sampled(|i, s| {
            // The plant's other threads were busy, but the sampler's wake-up on its CPU came 3 ms late.
            if let Some(scan) = &mut s.threads[1].scan {
                scan.others_ns = 30 * MS;
            }
            if i == 26 {
                s.probe_late_ns = 3 * MS;
            }
        });
        assert_eq!(causes_of(&[late(0, 100, 100 * MS, 104 * MS)], &s, sensor), ["the plant's state late: host stall"]);
        // The same frame released by a state that came (stamped after its tick) is the dispatcher's.
        assert_eq!(causes_of(&[late(0, 100, 100 * MS + 20_000, 104 * MS)], &s, sensor), ["host stall"]);
    }

    #[test]
    fn a_skipped_release_takes_the_cause_of_the_late_frame_it_was_skipped_behind() {
        let s = sampled(|i, s| s.threads[0].steal = u64::from(i >= 61));
        let first = late(0, 60, 241 * MS, 245 * MS);
        let skipped = ReleaseRecord { frame: 61, release_ns: 242 * MS, start_ns: 0, end_ns: 0, deadline_ns: 242 * MS + 500_000, flags: flags::SKIPPED, ..first };
        // The position frame released while the attitude frame still waited: it ran after it.
        let waited = late(1, 60, 244 * MS, 245 * MS + 10_000);
        let c = attribute(&[first, skipped, waited], &["attitude", "position"], &s, VM, None);
        assert_eq!(c.each.iter().map(|r| r.cause.as_str()).collect::<Vec<_>>(), ["steal", "steal", "steal"]);
        assert_eq!((c.each[1].evidence.as_str(), c.each[2].evidence.as_str()), ("skipped behind attitude frame 60", "waited behind attitude frame 60"));
        assert_eq!(c.table, [CauseRow { cause: "steal".into(), count: 3, share: 1.0, worst_us: 4000.0 }]);
    }

    #[test]
    fn the_late_log_keeps_what_starts_after_the_threshold_or_the_deadline() {
        let on_time = late(0, 1, MS, MS + 100_000);
        let after_threshold = late(0, 2, 2 * MS, 2 * MS + 300_000);
        let after_deadline = late(0, 3, 3 * MS, 3 * MS + 600_000);
        let kept = |threshold_ns| {
            let mut log = LateLog { log: BoundedLog::with_capacity(8), threshold_ns };
            for r in [on_time, after_threshold, after_deadline] {
                log.record(&r);
            }
            log.log.entries().iter().map(|r| r.frame).collect::<Vec<_>>()
        };
        assert_eq!(kept(None), [3]);
        assert_eq!(kept(Some(200_000)), [2, 3]);
    }
}
