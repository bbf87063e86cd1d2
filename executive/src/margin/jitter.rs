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
        let tick = nominal.epoch_ns + s.cycle * nominal.minor_ns;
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
    let ratio = rmse / ideal;
    let failure = if let Some(d) = &f.divergence {
        Some(Failure::Diverged { cycle: Some(d.cycle), why: "the replay could not follow its script" })
    } else if let Some(t) = f.failsafe {
        Some(Failure::FailsafeTrip { cause: t.cause, cycle: t.cycle })
    } else if !rmse.is_finite() {
        Some(Failure::Diverged { cycle: None, why: "non-finite state" })
    } else {
        // A NaN ratio fails too.
        (!(ratio < bound)).then_some(Failure::RmseDoubled { ratio })
    };
    (rmse, ratio, failure)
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
