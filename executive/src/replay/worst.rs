//! `replay RUN_DIR --worst N`: the worst a run's measured timing could have done to its flight.
//! The run's late timing, cut into episodes ([`TimingScript::episodes`]: its late, overrun and
//! skipped releases, late commands and late states, with their instants), is placed again over
//! an otherwise on-time flight ([`TimingScript::with_placed`]): the same episodes, the same
//! lengths and latencies, at other frames. N placements are flown (the run's own, then to three
//! quarters of N at random starts, then hill-climbing from the worst by moving one episode at a
//! time), on every core, on
//! answers derived from the instants; the worst is the one that trips the failsafe, or else
//! raises the 3D RMSE most, unless the run's own script (which also holds what was off outside
//! its episodes) did worse: then that is the worst, its episodes where they were. It is written as a run folder of its own (its timing script, flown
//! on recorded answers, gives the cost reported bit for bit; its `trace.json` opens in
//! Perfetto's UI).

use super::cost::Cost;
use super::script_file::ScriptFile;
use super::{Run, SCRIPT_FILE, Trip};
use crate::run::timeline::Timeline;
use flight::monitor::StateSeen;
use flight::replay::Answers;
use flight::script::{Episode, TimingScript};
use serde::Serialize;
use std::path::Path;

/// Episodes within this many frames of each other are one.
const EPISODE_GAP: u64 = 2;

/// The search's seeded stream: the same placements from the same seed on every machine.
#[derive(Debug, Clone)]
struct Stream(plant::Xoshiro256StarStar);

impl Stream {
    /// Uniform in `0..n` (n ≥ 1; the modulo's bias is below 1e-14 for the frames of a run).
    fn below(&mut self, n: u64) -> u64 {
        self.0.next_u64() % n.max(1)
    }
}

/// Where each episode starts.
type Placement = Vec<u64>;

/// How bad a flight is: a failsafe trip, then the 3D RMSE.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
struct Badness(bool, f64);

impl Badness {
    fn of(f: &super::Flown) -> Self {
        Self(f.failsafe.is_some() || f.divergence.is_some(), f.cost.rmse_m.norm)
    }
}

/// The search over placements (see the module header).
struct Search<'a> {
    run: &'a Run,
    source: &'a TimingScript,
    baseline: TimingScript,
    episodes: Vec<Episode>,
    ticks: u64,
}

impl Search<'_> {
    fn script(&self, at: &Placement) -> TimingScript {
        let placed: Vec<(Episode, u64)> = self.episodes.iter().copied().zip(at.iter().copied()).collect();
        self.baseline.with_placed(self.source, &placed)
    }

    fn badness(&self, at: &Placement) -> Badness {
        Badness::of(&self.run.fly(&self.script(at), Answers::Derived))
    }

    /// Random starts, each episode clear of those placed before it where it can be.
    fn random(&self, s: &mut Stream) -> Placement {
        let mut at: Placement = Vec::with_capacity(self.episodes.len());
        for e in &self.episodes {
            let span = self.ticks.saturating_sub(e.len()).max(1);
            let clear = |f: u64, at: &Placement| self.episodes.iter().zip(at).all(|(o, &g)| f + e.len() + EPISODE_GAP <= g || g + o.len() + EPISODE_GAP <= f);
            let mut f = s.below(span);
            for _ in 0..20 {
                if clear(f, &at) {
                    break;
                }
                f = s.below(span);
            }
            at.push(f);
        }
        at
    }

    /// `at` with one episode moved by up to 200 frames.
    fn nudged(&self, at: &Placement, s: &mut Stream) -> Placement {
        let mut out = at.clone();
        let i = s.below(out.len() as u64) as usize;
        let span = self.ticks.saturating_sub(self.episodes[i].len());
        let by = 1 + s.below(200);
        out[i] = if s.below(2) == 0 { out[i].saturating_sub(by) } else { (out[i] + by).min(span) };
        out
    }

    /// Flies `candidates` on `threads` threads; the worst of them.
    fn worst_of(&self, candidates: Vec<Placement>, threads: usize) -> (Badness, Placement) {
        let badness = crate::parallel::map(&candidates, threads, |p| self.badness(p));
        badness.into_iter().zip(candidates).max_by(|a, b| a.0.partial_cmp(&b.0).unwrap_or(std::cmp::Ordering::Equal)).expect("at least one candidate")
    }
}

/// An episode of the run and where the worst placement put it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Placed {
    pub from_frame: u64,
    pub frames: u64,
    pub at_frame: u64,
}

/// The `replay --worst` object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorstReport {
    pub run_dir: String,
    pub flown_by: crate::flown_by::FlownBy,
    pub evaluations: u64,
    pub threads: usize,
    pub seed: u64,
    pub episodes: u64,
    pub frames_off: u64,
    pub ideal: Cost,
    /// The run's own placement, flown on derived answers.
    pub measured: Cost,
    pub worst: Cost,
    pub worst_failsafe: Option<Trip>,
    pub worst_digest: String,
    pub placement: Vec<Placed>,
    /// Where the worst timing was written, and whether its script, flown on recorded answers,
    /// gives the same trajectory (and so the cost reported).
    pub out_dir: String,
    pub replays_bit_for_bit: bool,
    pub wall_s: f64,
}

/// Searches `evaluations` placements of `run`'s episodes (see the module header), from `seed`;
/// writes the worst to `out`.
pub fn worst(run: &Run, evaluations: u64, seed: u64, out: &Path, progress: &mut dyn FnMut(&str)) -> Result<WorstReport, String> {
    let started = std::time::Instant::now();
    let source = run.script();
    if source.nominal.is_none() {
        return Err("--worst needs a real-time run: a lockstep run has no timing to move".into());
    }
    let table = run.plan.schedule(run.custom.as_ref()).map_err(|e| e.to_string())?;
    let major = (table.major_us() / table.minor_us()) as u64;
    let frames: Vec<&[usize]> = (0..major).map(|f| table.frame(f)).collect();
    let ticks = run.plan.ticks();
    let episodes = source.episodes(EPISODE_GAP);
    if episodes.is_empty() {
        return Err(format!("{}: the run's timing was never off (no late, overrun or skipped release, no late command or state): nothing to place", run.dir.display()));
    }
    let deadlines: Vec<u64> = table.tasks().iter().map(|t| u64::from(t.deadline_us) * 1000).collect();
    let search = Search { run, source, baseline: source.on_time(ticks, &frames, &deadlines), episodes, ticks };
    let threads = crate::parallel::cores();
    let mut stream = Stream(plant::Xoshiro256StarStar::seed_from_u64(seed));
    let randoms = (evaluations * 3 / 4).max(1);
    progress(&format!("{} episodes ({} frames) placed {randoms} times at random, on {threads} threads", search.episodes.len(), search.episodes.iter().map(Episode::len).sum::<u64>()));
    // The run's own placement among them.
    let own_placement: Placement = search.episodes.iter().map(|e| e.from).collect();
    let candidates: Vec<Placement> = std::iter::once(own_placement.clone()).chain((1..randoms).map(|_| search.random(&mut stream))).collect();
    let (mut bad, mut at) = search.worst_of(candidates, threads);
    let mut flown = randoms;
    progress(&format!("hill-climbing from the worst ({}{:.4} m) for {} more", if bad.0 { "failsafe, " } else { "" }, bad.1, evaluations.saturating_sub(flown)));
    while flown < evaluations {
        let batch = (evaluations - flown).min(threads as u64 * 4);
        let (b, p) = search.worst_of((0..batch).map(|_| search.nudged(&at, &mut stream)).collect(), threads);
        if b > bad {
            (bad, at) = (b, p);
        }
        flown += batch;
    }
    // The run's own placement over on-time timing drops what was off outside its episodes; the
    // run's own script is a candidate too, so the worst is never better than what did happen.
    let measured = run.fly(source, Answers::Derived);
    let own_is_worst = Badness::of(&measured) > bad;
    if own_is_worst {
        at = own_placement;
    }
    let worst = if own_is_worst { run.fly(source, Answers::Derived) } else { run.fly(&search.script(&at), Answers::Derived) };
    let answered = worst.answered.clone().expect("a derived flight says what it did");
    let replayed = run.fly(&answered, Answers::Recorded);
    write_out(run, out, &answered, &worst.digest, &table).map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    Ok(WorstReport {
        run_dir: run.dir.display().to_string(),
        flown_by: run.file.flown_by.clone(),
        evaluations: flown,
        threads,
        seed,
        episodes: search.episodes.len() as u64,
        frames_off: search.episodes.iter().map(Episode::len).sum(),
        ideal: run.ideal().cost,
        measured: measured.cost,
        worst: worst.cost,
        worst_failsafe: worst.failsafe,
        worst_digest: worst.digest.clone(),
        placement: search.episodes.iter().zip(&at).map(|(e, &a)| Placed { from_frame: e.from, frames: e.len(), at_frame: a }).collect(),
        out_dir: out.display().to_string(),
        replays_bit_for_bit: replayed.digest == worst.digest,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// The worst timing as a run folder: its configuration, its timing script, its `trace.json`.
fn write_out(run: &Run, out: &Path, script: &TimingScript, digest: &str, table: &scheduling::ScheduleTable) -> std::io::Result<()> {
    std::fs::create_dir_all(out)?;
    std::fs::copy(run.dir.join("config.toml"), out.join("config.toml"))?;
    let file = ScriptFile { mode: format!("{} (worst placement)", run.file.mode), flown_by: run.file.flown_by.clone(), trajectory_digest: digest.to_owned(), faults: run.file.faults.clone(), deadlines_us: run.file.deadlines_us.clone(), span: None, script: script.clone() };
    std::fs::write(out.join(SCRIPT_FILE), file.to_bytes())?;
    let states: Vec<StateSeen> = script.states.iter().map(StateSeen::from).collect();
    Timeline { releases: &script.releases, states: &states, tasks: table.tasks(), late: &[], pids: (1, 2) }.write(&out.join("trace.json"), (0, 0))?;
    Ok(())
}

/// `--worst`'s summary for a terminal.
pub fn summary(r: &WorstReport) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(out, "worst placement of {}'s timing (flown by `{}`: {})", r.run_dir, r.flown_by.program, r.flown_by.describe());
    let _ = writeln!(out, "  {} episodes, {} frames off, {} placements flown on {} threads in {:.1} s (seed {})", r.episodes, r.frames_off, r.evaluations, r.threads, r.wall_s, r.seed);
    let _ = writeln!(out, "  3D RMSE: ideal {:.6} m | as measured {:.6} m | worst {:.6} m ({:+.3e} m over ideal)", r.ideal.rmse_m.norm, r.measured.rmse_m.norm, r.worst.rmse_m.norm, r.worst.rmse_m.norm - r.ideal.rmse_m.norm);
    let _ = writeln!(out, "  max error 3D: ideal {:.4} m | worst {:.4} m", r.ideal.max_err_m.norm, r.worst.max_err_m.norm);
    if let Some(t) = &r.worst_failsafe {
        let _ = writeln!(out, "  the worst placement trips the failsafe: {} at cycle {}", t.cause, t.cycle);
    }
    let mut longest: Vec<&Placed> = r.placement.iter().collect();
    longest.sort_by_key(|p| std::cmp::Reverse(p.frames));
    for p in longest.iter().take(5) {
        let _ = writeln!(out, "  episode of {} frames from frame {} placed at frame {}", p.frames, p.from_frame, p.at_frame);
    }
    let _ = writeln!(out, "  wrote {} (timing-script.bin, config.toml, trace.json): `executive replay {}` flies it again{}", r.out_dir, r.out_dir, if r.replays_bit_for_bit { ", bit for bit" } else { " (NOT bit for bit: a defect)" });
    out
}
