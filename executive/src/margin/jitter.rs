//! The jitter margin: the largest factor by which a real-time run's measured lateness can be
//! scaled before its flight fails the margin's bound ([`super::Judge`]'s: the 3D RMSE over the
//! steady window at `--rmse-ratio` times the ideal flight's, a failsafe trip, or divergence).
//!
//! The run's timing script ([`TimingScript`]) is scaled by α ([`scaled`]) and flown again in
//! virtual time on answers derived from its instants ([`Answers::Derived`]): which state a read
//! returns, whether a command came in time, which frames the dispatcher skips all follow from
//! the scaled instants. α is bracketed by doubling from 1 and bisected to a relative
//! resolution ([`jitter_margin`]). The reference is the run's plan flown with ideal timing and
//! the run's data faults ([`Run::ideal`]). See docs/margin.md.

use super::Failure;
use crate::replay::{Flown as Replayed, Run};
use flight::replay::Answers;
use flight::script::TimingScript;
use scheduling::dispatch::flags;
use serde::Serialize;

/// `x` ns of lateness scaled by `alpha`, to the nearest ns (exact at α = 1).
fn scale(x: u64, alpha: f64) -> u64 {
    if alpha == 1.0 { x } else { (x as f64 * alpha).round() as u64 }
}

/// `script` with every lateness multiplied by `alpha`:
///
/// * each frame's release, after its nominal instant (where it was later than nominal);
/// * each release's start, after the instant it could have started: its frame's release for the
///   first task of the frame, the previous task's end for the others (so a task's wait behind
///   the one before it is scaled, and that one's response is not counted twice);
/// * each state's publication, after its tick.
///
/// Each release's response (end − start) and each frame's tail (its end after its last
/// release's end) are kept. Deadlines move with their release; the deadline-miss and overrun
/// flags are worked out again from the scaled instants (the replay's dispatcher takes its own
/// decisions anyway; the flags only choose which releases count as on time for the typical
/// instants). Releases the run skipped are kept as they were: a derived replay never reads
/// them, and its dispatcher decides again, from the scaled frame ends, which frames to skip;
/// a frame the run skipped and the scaled flight runs gets the scaled script's typical
/// instants. The world's recorded answers (reads, drains, commands, the plant's applied
/// commands) are left as the run had them: the scaled script is for derived answers only.
/// Lockstep scripts (no nominal instants) come back unchanged.
pub fn scaled(script: &TimingScript, alpha: f64) -> TimingScript {
    let mut out = script.clone();
    let Some(nominal) = script.nominal else { return out };
    let mut i = 0;
    let mut ends = 0;
    while i < script.releases.len() {
        let frame = script.releases[i].frame;
        let j = i + script.releases[i..].iter().take_while(|r| r.frame == frame).count();
        // (original, scaled) end of the last release of this frame that ran.
        let mut before: Option<(u64, u64)> = None;
        for k in i..j {
            let r = &script.releases[k];
            if r.flags & flags::SKIPPED != 0 {
                continue;
            }
            let due = nominal.of(frame);
            let release = if r.release_ns > due { due + scale(r.release_ns - due, alpha) } else { r.release_ns };
            let (ready, new_ready) = before.map_or((r.release_ns, release), |(end, new_end)| (r.release_ns.max(end), release.max(new_end)));
            let start = new_ready + scale(r.start_ns.saturating_sub(ready), alpha);
            let end = start + r.end_ns.saturating_sub(r.start_ns);
            let o = &mut out.releases[k];
            o.deadline_ns = (r.deadline_ns + release).saturating_sub(r.release_ns);
            (o.release_ns, o.start_ns, o.end_ns) = (release, start, end);
            o.flags = (r.flags & !(flags::DEADLINE_MISS | flags::OVERRUN)) | if end > o.deadline_ns { flags::DEADLINE_MISS } else { 0 };
            before = Some((r.end_ns, end));
        }
        // The frame's end, if the run ran it: its tail after its last release kept.
        while ends < script.frame_ends.len() && script.frame_ends[ends].0 < frame {
            ends += 1;
        }
        if let (Some(&(f, at)), Some((end, new_end))) = (script.frame_ends.get(ends), before)
            && f == frame
        {
            let new_at = new_end + at.saturating_sub(end);
            out.frame_ends[ends].1 = new_at;
            if new_at > nominal.of(frame + 1) {
                for o in &mut out.releases[i..j] {
                    if o.flags & flags::SKIPPED == 0 {
                        o.flags |= flags::OVERRUN;
                    }
                }
            }
        }
        i = j;
    }
    for s in &mut out.states {
        let tick = nominal.tick(s.cycle);
        if s.published_ns > tick {
            s.published_ns = tick + scale(s.published_ns - tick, alpha);
        }
    }
    out
}

/// One flight of the scaled script, judged.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScaledFlight {
    pub factor: f64,
    /// 3D RMSE over the steady window (m), and its ratio to the ideal flight's.
    pub rmse_m: f64,
    pub ratio: f64,
    pub failure: Option<Failure>,
}

/// The jitter margin of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JitterMargin {
    pub run_dir: String,
    /// The largest factor found to pass (`null`: even the run with no lateness at all fails).
    pub factor: Option<f64>,
    /// The smallest found to fail, within the resolution of `factor` (`null`: nothing up to
    /// `max_factor` failed), and the bound it failed.
    pub failed_at_factor: Option<f64>,
    pub bound: Option<Failure>,
    /// The run's own timing (α = 1) flown on derived answers: its RMSE ratio, and its failure
    /// if it already fails.
    pub at_measured_ratio: f64,
    pub at_measured_failure: Option<Failure>,
    /// Whether that flight is the run's own, bit for bit (its trajectory digest); where not, the
    /// derived answers misjudged a read or a command near its instant.
    pub at_measured_is_the_run: bool,
    /// The reference: the plan with ideal timing and the run's data faults (3D RMSE over the
    /// steady window, m).
    pub ideal_rmse_m: f64,
    pub resolution: f64,
    pub max_factor: f64,
    pub flights: u32,
    pub elapsed_s: f64,
}

/// Why a run has no jitter margin to measure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JitterError {
    #[error("the run was in lockstep: its timing is virtual, with no lateness to scale (make a real-time run: `executive run --mode realtime --out DIR`)")]
    Lockstep,
    #[error("the run's plan fails with ideal timing ({}): there is no margin to measure", .0.describe())]
    IdealFails(Failure),
    #[error("the steady window (t ≥ {0} s) holds no sample: the run was too short")]
    NoSteadyWindow(f64),
}

/// The verdict on a replayed flight against the ideal steady RMSE `ideal` and the bound.
fn judge(f: &Replayed, ideal: f64, bound: f64) -> (f64, f64, Option<Failure>) {
    let rmse = f.cost.rmse_steady_m.map_or(f64::NAN, |a| a.norm);
    let failure = if let Some(d) = &f.divergence {
        Some(Failure::Diverged { cycle: Some(d.cycle), why: "the replay could not follow its script" })
    } else if let Some(t) = f.failsafe {
        Some(Failure::FailsafeTrip { cause: t.cause, cycle: t.cycle })
    } else if !rmse.is_finite() {
        Some(Failure::Diverged { cycle: None, why: "non-finite state" })
    } else {
        None
    };
    let judged = super::Flown::judged(rmse, ideal, bound, failure);
    (judged.rmse_m, judged.ratio, judged.failure)
}

/// The jitter margin of `run`: α bracketed by doubling from 1 (up to `max_factor`), then
/// bisected until the failing factor is at most `resolution` (relative) above the passing one;
/// where the run's own timing fails already, bisected between 0 and 1. Assumes, like the other
/// searches, that a factor that fails is followed by no factor that passes.
pub fn jitter_margin(run: &Run, rmse_ratio_bound: f64, resolution: f64, max_factor: f64, progress: &dyn Fn(&str)) -> Result<JitterMargin, JitterError> {
    let started = std::time::Instant::now();
    if run.script().nominal.is_none() {
        return Err(JitterError::Lockstep);
    }
    let ideal = run.ideal();
    let ideal_rmse = ideal.cost.rmse_steady_m.map_or(f64::NAN, |a| a.norm);
    if let Some(t) = ideal.failsafe {
        return Err(JitterError::IdealFails(Failure::FailsafeTrip { cause: t.cause, cycle: t.cycle }));
    }
    if !(ideal_rmse.is_finite() && ideal_rmse > 0.0) {
        return Err(JitterError::NoSteadyWindow(run.plan.flight.scenario.steady_from_s));
    }
    let mut flights = 1;
    let mut fly = |alpha: f64| {
        flights += 1;
        let flown = run.fly(&scaled(run.script(), alpha), Answers::Derived);
        let (rmse_m, ratio, failure) = judge(&flown, ideal_rmse, rmse_ratio_bound);
        progress(&format!("jitter ×{alpha:.4}: {}", failure.map_or_else(|| format!("passes (RMSE ×{ratio:.3})"), |x| format!("fails: {}", x.describe()))));
        (ScaledFlight { factor: alpha, rmse_m, ratio, failure }, flown.digest)
    };
    let (measured, digest) = fly(1.0);
    let mut passes: Option<f64> = None;
    let mut failing: Option<(f64, Failure)> = None;
    match measured.failure {
        None => {
            passes = Some(1.0);
            let mut probe = 2.0f64;
            while failing.is_none() && passes.is_some_and(|p| p < max_factor) {
                let a = probe.min(max_factor);
                match fly(a).0.failure {
                    Some(f) => failing = Some((a, f)),
                    None => passes = Some(a),
                }
                probe *= 2.0;
            }
        }
        Some(f) => {
            failing = Some((1.0, f));
            match fly(0.0).0.failure {
                Some(f) => failing = Some((0.0, f)),
                None => passes = Some(0.0),
            }
        }
    }
    if let (Some(mut lo), Some((mut hi, mut failure))) = (passes, failing) {
        while hi - lo > resolution * lo.max(1e-3) {
            let mid = lo + (hi - lo) / 2.0;
            match fly(mid).0.failure {
                Some(f) => (hi, failure) = (mid, f),
                None => lo = mid,
            }
        }
        (passes, failing) = (Some(lo), Some((hi, failure)));
    }
    Ok(JitterMargin {
        run_dir: run.dir.display().to_string(),
        factor: passes,
        failed_at_factor: failing.map(|f| f.0),
        bound: failing.map(|f| f.1),
        at_measured_ratio: measured.ratio,
        at_measured_failure: measured.failure,
        at_measured_is_the_run: digest == run.file.trajectory_digest,
        ideal_rmse_m: ideal_rmse,
        resolution,
        max_factor,
        flights,
        elapsed_s: started.elapsed().as_secs_f64(),
    })
}

/// The jitter margin's lines of `margin`'s summary.
pub fn summary(j: &JitterMargin) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let x = |v: Option<f64>| v.map_or_else(|| "none".to_owned(), |v| format!("×{v:.3}"));
    let _ = writeln!(out, "  jitter margin    {} (the run's measured lateness scaled; {})", x(j.factor), j.run_dir);
    match (j.failed_at_factor, &j.bound) {
        (Some(at), Some(b)) => {
            let _ = writeln!(out, "    scaled         ×{at:.3} fails ({}); ×{} passes", b.describe(), j.factor.map_or_else(|| "nothing".to_owned(), |f| format!("{f:.3}")));
        }
        _ => {
            let _ = writeln!(out, "    scaled         nothing failed up to ×{}", j.max_factor);
        }
    }
    let verdict = j.at_measured_failure.map_or_else(|| "passes".to_owned(), |f| format!("fails: {}", f.describe()));
    let same = if j.at_measured_is_the_run { "the run's trajectory, bit for bit" } else { "not the run's trajectory bit for bit (the derived answers misjudge a read or a command near its instant)" };
    let _ = writeln!(out, "    as measured    ×1: RMSE ×{:.3} against ideal timing ({:.4} m), {verdict}; {same}", j.at_measured_ratio, j.ideal_rmse_m);
    let _ = writeln!(out, "    search         {} replays in {:.1} s, to {} % of the factor", j.flights, j.elapsed_s, j.resolution * 100.0);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, ScenarioKind};
    use crate::plan::Plan;
    use crate::replay::script_file::ScriptFile;
    use flight::faults::DataFaults;
    use flight::io::NO_CYCLE;
    use flight::script::{Nominal, ScriptState};
    use flight::tasks::BuiltIn;
    use scheduling::ReleaseRecord;

    const US: u64 = 1000;
    const EPOCH: u64 = 1_000_000_000;
    /// Attitude-only frames released 300 µs late (the rest 20 µs late).
    const LATE: [u64; 6] = [1001, 2003, 3007, 4001, 5003, 6001];

    /// A real-time run of a 7 s helix, as its script would have it had every frame been released
    /// 20 µs after its tick (300 µs on [`LATE`]), each task started 5 µs after it could start and
    /// ended 20 µs after its start, each frame ended 5 µs after its last release, and each state
    /// published 10 µs after its tick.
    fn run() -> Run {
        let mut c = Config::default();
        c.scenario.kind = ScenarioKind::Helix;
        c.scenario.duration_s = 7.0;
        let plan = Plan::new(c).unwrap();
        let table = plan.schedule(&BuiltIn).unwrap();
        let minor = u64::from(table.minor_us()) * US;
        let nominal = Nominal { epoch_ns: EPOCH, minor_ns: minor, offset_ns: 0, by_state: true };
        let mut script = TimingScript { nominal: Some(nominal), actuation_delay_ns: (plan.flight.vehicle.actuation_delay_s * 1e9).round() as u64, finished: true, ..TimingScript::default() };
        let mut count = vec![0; table.tasks().len()];
        for frame in 0..=plan.ticks() {
            let release_ns = nominal.of(frame) + if LATE.contains(&frame) { 300 * US } else { 20 * US };
            let mut at = release_ns;
            for &task in table.frame(frame) {
                let start_ns = at + 5 * US;
                at = start_ns + 20 * US;
                let deadline_ns = release_ns + u64::from(table.tasks()[task].deadline_us) * US;
                script.releases.push(ReleaseRecord { task, frame, release: count[task], release_ns, start_ns, end_ns: at, deadline_ns, flags: 0 });
                count[task] += 1;
            }
            script.frame_ends.push((frame, at + 5 * US));
            script.states.push(ScriptState { cycle: frame, published_ns: EPOCH + frame * minor + 10 * US, applied_command_cycle: frame.checked_sub(1).unwrap_or(NO_CYCLE), late_disturbances: 0 });
        }
        let deadlines_us = table.tasks().iter().map(|t| u64::from(t.deadline_us)).collect();
        let flown_by = crate::flown_by::FlownBy::of(&plan, &BuiltIn).unwrap();
        let file = ScriptFile { mode: "realtime".into(), flown_by, trajectory_digest: String::new(), faults: Vec::new(), deadlines_us, span: None, script };
        Run { dir: "(in-process)".into(), plan, file, faults: DataFaults::default(), custom: std::sync::Arc::new(BuiltIn), recorded: None }
    }

    /// The commands the plant did not apply (held the previous) when `script` is flown on derived
    /// answers.
    fn late_commands(run: &Run, script: &TimingScript) -> usize {
        let p = &run.plan;
        let replayed = flight::replay::replay(&p.flight, &BuiltIn, (), DataFaults::default(), script, Answers::Derived, p.realtime.overrun_policy).unwrap();
        let (_, stats, _) = replayed.tasks.into_parts();
        // Every state after the first came by a step, which applied a command or held one.
        assert_eq!(stats.states, p.ticks() + 1);
        (p.ticks() - stats.sensor_to_actuator.count()) as usize
    }

    #[test]
    fn scaling_moves_each_lateness_and_keeps_the_responses_and_tails() {
        let run = run();
        let s = run.script();
        assert_eq!(&scaled(s, 1.0), s, "×1 is the script itself");
        let twice = scaled(s, 2.0);
        let n = s.nominal.unwrap();
        for (a, b) in s.releases.iter().zip(&twice.releases) {
            let due = n.of(a.frame);
            assert_eq!(b.release_ns - due, 2 * (a.release_ns - due), "{a:?}");
            assert_eq!(b.end_ns - b.start_ns, a.end_ns - a.start_ns, "the response is kept: {a:?}");
            assert_eq!(b.deadline_ns - b.release_ns, a.deadline_ns - a.release_ns);
        }
        // The first task of a frame starts 10 µs after its release, each next 10 µs after the
        // one before it ended (its wait, not the one before it's response, doubled).
        for frame in [0, 1, 1001] {
            let rs: Vec<_> = twice.releases.iter().filter(|r| r.frame == frame).collect();
            assert_eq!(rs[0].start_ns, rs[0].release_ns + 10 * US);
            for w in rs.windows(2) {
                assert_eq!(w[1].start_ns, w[0].end_ns + 10 * US, "frame {frame}");
            }
            let &(_, end) = twice.frame_ends.iter().find(|e| e.0 == frame).unwrap();
            assert_eq!(end, rs.last().unwrap().end_ns + 5 * US, "the frame's tail is kept");
        }
        assert!(twice.states.iter().all(|st| st.published_ns == EPOCH + st.cycle * n.minor_ns + 20 * US));
        // Past the next frame's release, a late frame overruns.
        let r = twice.releases.iter().find(|r| r.frame == LATE[0]).unwrap();
        assert_eq!(r.flags, 0, "ends at 645 µs: no overrun");
        let r = scaled(s, 4.0).releases.into_iter().find(|r| r.frame == LATE[0]).unwrap();
        assert_eq!(r.flags, flags::OVERRUN, "ends at 1.26 ms, after frame {}'s release", LATE[0] + 1);
    }

    #[test]
    fn commands_come_late_once_the_scaled_lateness_passes_the_actuation_delay() {
        let run = run();
        let s = run.script();
        // A command counts if its release ended by its state's publication plus 200 µs. On a
        // late frame ×α it ends at 305α + 20 µs after the tick, its state published at 10α: in
        // time up to α = 0.61. The other frames end at 25α + 20, and 30α + 40 behind the
        // position task (one frame in five), against 10α + 200: in time up to α = 12 and 8.
        assert_eq!(late_commands(&run, &scaled(s, 0.5)), 0);
        assert_eq!(late_commands(&run, &scaled(s, 0.6)), 0);
        assert_eq!(late_commands(&run, &scaled(s, 0.65)), LATE.len());
        assert_eq!(late_commands(&run, s), LATE.len());
        assert_eq!(late_commands(&run, &scaled(s, 2.0)), LATE.len());
        // ×7.9 a late frame ends 2.43 ms after its tick: the dispatcher skips the next frame
        // (past its deadline) and runs the one after it late: three commands missed for each.
        assert_eq!(late_commands(&run, &scaled(s, 7.9)), 3 * LATE.len());
        assert!(late_commands(&run, &scaled(s, 8.5)) > 1000);
        let cost = |alpha| run.fly(&scaled(s, alpha), Answers::Derived).cost;
        assert_eq!(cost(0.5), cost(0.6), "the same commands, applied at the same instants");
        assert_ne!(cost(0.6), cost(1.0));
    }

    #[test]
    fn the_jitter_margin_passes_and_one_resolution_above_it_fails() {
        let run = run();
        let m = jitter_margin(&run, 2.0, 0.01, 1024.0, &|_| ()).unwrap();
        let (factor, failed) = (m.factor.unwrap(), m.failed_at_factor.unwrap());
        assert!(factor >= 1.0 && failed > factor && failed <= factor * 1.01, "{m:?}");
        assert!(m.at_measured_failure.is_none() && m.at_measured_ratio < 2.0, "{m:?}");
        let ideal = run.ideal().cost.rmse_steady_m.unwrap().norm;
        let verdict = |alpha: f64| judge(&run.fly(&scaled(run.script(), alpha), Answers::Derived), ideal, 2.0).2;
        assert_eq!(verdict(factor), None, "{m:?}");
        assert!(verdict(factor * 1.01).is_some(), "{m:?}");
        assert_eq!(verdict(failed), m.bound, "{m:?}");
    }
}
