//! `executive margin`: how much worse the timing may get before the flight fails. A timing
//! profile says how late a run was; this says how late it may be. Three figures, each against
//! the flight of the same plan with its own timing (`sim`):
//!
//! * the measured delay margin: the smallest constant extra actuation delay that fails the
//!   flight, bracketed by doubling and bisected ([`measured_delay_margin`]);
//! * the linearised one: the attitude loop's phase margin over its crossover frequency, from its
//!   transfer function at hover ([`linearised`]); the position loop has none to give;
//! * the burst margins: the longest burst of lost attitude frames the flight survives at its worst
//!   phase, the ESCs holding the last command or the rotors given the hover speed
//!   ([`burst_margin`]).
//!
//! With a real-time run's folder (`--from`), a fourth, on that run's plan:
//!
//! * the jitter margin: the largest factor by which the run's measured lateness can be scaled
//!   before the flight fails, its timing script scaled and replayed ([`jitter`]).
//!
//! "Fails" is one bound for all ([`Judge`]): the 3D RMSE over t ≥ `steady_from_s` at least
//! doubled, a failsafe trip, or divergence. Every flight is in-process and in virtual time, so a
//! margin is the same on every machine. See docs/margin.md.

pub mod jitter;

use crate::plan::Plan;
use crate::replay::Run;
use controllers::{AxisGains, Derivative, ErrorStats};
use flight::faults::{DataFault, DataFaults};
use flight::sample::{FlightSink, Sample};
use flight::sim::CommandDelay;
use flight::tasks::Customisation;
use nalgebra::Complex;
use serde::Serialize;
use std::f64::consts::PI;

/// The RMSE ratio against the ideal flight at which a flight fails, unless told otherwise.
pub const RMSE_RATIO_BOUND: f64 = 2.0;

/// Why a flight failed the bound.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "bound", rename_all = "snake_case")]
pub enum Failure {
    /// The 3D RMSE over the steady window was at least twice the ideal flight's.
    RmseDoubled { ratio: f64 },
    /// The failsafe tripped, with its cause, at this attitude cycle.
    FailsafeTrip { cause: &'static str, cycle: u64 },
    /// A state was not finite, or (the failsafe disabled) the failsafe's limits were crossed.
    Diverged { cycle: Option<u64>, why: &'static str },
}

impl Failure {
    pub fn describe(&self) -> String {
        match self {
            Self::RmseDoubled { ratio } => format!("RMSE ×{ratio:.2}"),
            Self::FailsafeTrip { cause, cycle } => format!("failsafe trip ({cause}) at cycle {cycle}"),
            Self::Diverged { cycle: Some(c), why } => format!("diverged ({why}) at cycle {c}"),
            Self::Diverged { cycle: None, why } => format!("diverged ({why})"),
        }
    }
}

/// What a burst does with a lost attitude frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BurstKind {
    /// The command is lost: the ESCs hold the previous one (and time out after
    /// `failsafe.command_timeout_ms`).
    Hold,
    /// The rotors get the hover speed: the linearised loop's zero output.
    Zero,
}

impl BurstKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Hold => "hold",
            Self::Zero => "zero",
        }
    }

    fn fault(self) -> DataFault {
        match self {
            Self::Hold => DataFault::DropCommands,
            Self::Zero => DataFault::HoverCommands,
        }
    }
}

/// What is done to one flight's timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Perturbation {
    /// The plan's own timing.
    None,
    /// A constant extra actuation delay (ns) on every command.
    ExtraDelay { ns: u64 },
    /// `frames` consecutive attitude frames lost from cycle `from`.
    Burst { kind: BurstKind, from: u64, frames: u64 },
}

/// One flight's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Flown {
    /// 3D RMSE over the steady window (m).
    pub rmse_m: f64,
    pub ratio: f64,
    pub failure: Option<Failure>,
}

impl Flown {
    /// A flight of steady 3D RMSE `rmse_m` against the ideal flight's `ideal_rmse_m`: it fails
    /// with `failure`, or else where the ratio is not below `bound` (a NaN ratio, no steady error
    /// to compare, fails too).
    pub fn judged(rmse_m: f64, ideal_rmse_m: f64, bound: f64, failure: Option<Failure>) -> Self {
        let ratio = rmse_m / ideal_rmse_m;
        let within = ratio < bound;
        Self { rmse_m, ratio, failure: failure.or_else(|| (!within).then_some(Failure::RmseDoubled { ratio })) }
    }

    pub fn passes(&self) -> bool {
        self.failure.is_none()
    }

    /// How bad, for picking the worst phase: the ratio, infinite for a failure.
    fn badness(&self) -> f64 {
        if self.passes() { self.ratio } else { f64::INFINITY }
    }
}

/// The error over the steady window, and the first tick whose state was not finite.
struct Judged {
    steady: ErrorStats,
    non_finite_at: Option<u64>,
}

impl FlightSink for Judged {
    fn record(&mut self, s: &Sample<'_>) {
        self.steady.record(s.t, &(s.state.position - s.reference.position));
        if self.non_finite_at.is_none() && !s.state.to_array().iter().all(|v| v.is_finite()) {
            self.non_finite_at = Some(s.tick);
        }
    }
}

/// The 3D RMSE of per-axis RMSEs: √(mean |e|²).
fn rmse_3d(stats: &ErrorStats) -> f64 {
    stats.rmse().map_or(f64::NAN, |r| (r.x * r.x + r.y * r.y + r.z * r.z).sqrt())
}

/// Flies perturbed versions of one plan and judges them against its ideal flight.
pub struct Judge<'a> {
    pub plan: &'a Plan,
    custom: &'a dyn Customisation,
    /// The ideal flight's 3D RMSE over the steady window (m).
    pub ideal_rmse_m: f64,
    /// The RMSE ratio that fails a flight.
    pub rmse_ratio_bound: f64,
}

/// Why no margin can be measured.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MarginError {
    #[error("{0}")]
    Schedule(String),
    #[error("the flight fails with its own timing ({}): there is no margin to measure", .0.describe())]
    IdealFails(Failure),
    #[error("the steady window (t ≥ {0} s) holds no sample: lengthen the flight")]
    NoSteadyWindow(f64),
    #[error("jitter margin: {0}")]
    Jitter(#[from] jitter::JitterError),
}

impl std::fmt::Debug for Judge<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Judge").field("scenario", &self.plan.choices.scenario.name()).field("ideal_rmse_m", &self.ideal_rmse_m).finish()
    }
}

impl<'a> Judge<'a> {
    /// Flies `plan` with its own timing: the reference every other flight is judged against.
    pub fn new(plan: &'a Plan, custom: &'a dyn Customisation) -> Result<Self, MarginError> {
        Self::with_bound(plan, custom, RMSE_RATIO_BOUND)
    }

    /// [`Self::new`], failing flights at `rmse_ratio_bound` times the ideal RMSE (a huge one
    /// leaves only the failsafe and divergence).
    pub fn with_bound(plan: &'a Plan, custom: &'a dyn Customisation, rmse_ratio_bound: f64) -> Result<Self, MarginError> {
        plan.schedule(custom).map_err(|e| MarginError::Schedule(e.to_string()))?;
        let mut judge = Self { plan, custom, ideal_rmse_m: f64::NAN, rmse_ratio_bound };
        let (rmse, failure) = judge.fly(Perturbation::None);
        if let Some(f) = failure {
            return Err(MarginError::IdealFails(f));
        }
        if !(rmse.is_finite() && rmse > 0.0) {
            return Err(MarginError::NoSteadyWindow(plan.flight.scenario.steady_from_s));
        }
        judge.ideal_rmse_m = rmse;
        Ok(judge)
    }

    /// The flight under `p`, judged.
    pub fn flight(&self, p: Perturbation) -> Flown {
        let (rmse_m, failure) = self.fly(p);
        Flown::judged(rmse_m, self.ideal_rmse_m, self.rmse_ratio_bound, failure)
    }

    /// The RMSE of the flight under `p`, and the failure other than the RMSE's, if any.
    fn fly(&self, p: Perturbation) -> (f64, Option<Failure>) {
        let f = &self.plan.flight;
        let (delay, faults) = match p {
            Perturbation::None => (CommandDelay::none(f), DataFaults::default()),
            Perturbation::ExtraDelay { ns } => (CommandDelay::extra(f, ns), DataFaults::default()),
            Perturbation::Burst { kind, from, frames } => (CommandDelay::none(f), DataFaults::new(vec![(kind.fault(), from, from + frames)])),
        };
        let sink = Judged { steady: ErrorStats::new(f.scenario.steady_from_s, f.duration_s()), non_finite_at: None };
        let tasks = flight::simulate_delayed(f, self.custom, sink, faults, delay, &mut ()).expect("the schedule was validated by Judge::new");
        let (sink, _, failsafe) = tasks.into_parts();
        let failure = if let Some(cycle) = sink.non_finite_at {
            Some(Failure::Diverged { cycle: Some(cycle), why: "non-finite state" })
        } else if let Some(t) = failsafe.trip() {
            Some(Failure::FailsafeTrip { cause: t.cause.name(), cycle: t.cycle })
        } else if failsafe.would_have_tripped > 0 {
            Some(Failure::Diverged { cycle: None, why: "beyond the failsafe's limits, failsafe disabled" })
        } else {
            None
        };
        (rmse_3d(&sink.steady), failure)
    }

    /// `ps` flown on up to `threads` threads, in order.
    fn flights(&self, ps: &[Perturbation], threads: usize) -> Vec<Flown> {
        crate::parallel::map(ps, threads, |p| self.flight(*p))
    }
}

/// The edge found by [`first_failure`]: `passes` passed, `fails` failed with `failure`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Edge {
    passes: u64,
    fails: u64,
    failure: Failure,
}

/// Brackets the first failing value by doubling from `start` (0 passes by assumption), then
/// bisects until the bracket is at most `resolution` wide. `None`: nothing up to `max` fails.
/// Assumes a value that fails is followed by no value that passes: where the bound is not
/// monotone, this finds an edge, not necessarily the first.
fn first_failure(start: u64, resolution: u64, max: u64, mut fails: impl FnMut(u64) -> Option<Failure>) -> Option<Edge> {
    let (mut passes, mut probe) = (0, start.max(1));
    let (mut failing, mut failure) = loop {
        if let Some(f) = fails(probe) {
            break (probe, f);
        }
        if probe >= max {
            return None;
        }
        passes = probe;
        probe = (probe * 2).min(max);
    };
    while failing - passes > resolution.max(1) {
        let mid = passes + (failing - passes) / 2;
        match fails(mid) {
            Some(f) => (failing, failure) = (mid, f),
            None => passes = mid,
        }
    }
    Some(Edge { passes, fails: failing, failure })
}

/// The measured delay margin.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DelaySearch {
    /// The smallest extra delay found to fail (ms, on top of the plan's actuation delay), and the
    /// largest found to pass, one resolution below it.
    pub margin_ms: f64,
    pub passes_at_ms: f64,
    /// The verdict at the margin and just below it.
    pub ended_by: Failure,
    pub ratio_below: f64,
    pub flights: u32,
}

/// The measured delay margin to `resolution_ns`, bracketed from 1 ms; `None`: up to `max_ns`
/// nothing fails.
pub fn measured_delay_margin(judge: &Judge<'_>, resolution_ns: u64, max_ns: u64, progress: &(dyn Fn(&str) + Sync)) -> Option<DelaySearch> {
    let mut flights = 0;
    let mut fails = |ns: u64| {
        flights += 1;
        let f = judge.flight(Perturbation::ExtraDelay { ns });
        progress(&format!("delay +{:.3} ms: {}", ns as f64 * 1e-6, verdict(&f)));
        f.failure
    };
    let edge = first_failure(1_000_000, resolution_ns, max_ns, &mut fails)?;
    let below = judge.flight(Perturbation::ExtraDelay { ns: edge.passes });
    Some(DelaySearch { margin_ms: edge.fails as f64 * 1e-6, passes_at_ms: edge.passes as f64 * 1e-6, ended_by: edge.failure, ratio_below: below.ratio, flights: flights + 1 })
}

fn verdict(f: &Flown) -> String {
    f.failure.map_or_else(|| format!("passes (RMSE ×{:.3})", f.ratio), |x| format!("fails: {}", x.describe()))
}

/// How the worst phase of a burst is searched: `phases` start cycles evenly over the flight,
/// then grids each a tenth as fine around the worst so far, down to `finest` cycles (1: every
/// cycle), on `threads` threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhaseSearch {
    pub phases: u64,
    pub finest: u64,
    pub threads: usize,
}

/// One kind's burst flights, each flown once: by (start cycle, frames).
struct BurstFlights<'j, 'a> {
    judge: &'j Judge<'a>,
    kind: BurstKind,
    search: PhaseSearch,
    flown: std::collections::HashMap<(u64, u64), Flown>,
    /// The full searches done: by frames, the worst phase and its flight.
    worst: std::collections::HashMap<u64, (u64, Flown)>,
    flights: u32,
}

impl BurstFlights<'_, '_> {
    /// Bursts of `frames` from each of `from`, flown where not flown already.
    fn fly(&mut self, from: &[u64], frames: u64) -> Vec<Flown> {
        let new: Vec<u64> = from.iter().copied().filter(|&c| !self.flown.contains_key(&(c, frames))).collect();
        let ps: Vec<Perturbation> = new.iter().map(|&c| Perturbation::Burst { kind: self.kind, from: c, frames }).collect();
        self.flights += ps.len() as u32;
        for (c, f) in new.into_iter().zip(self.judge.flights(&ps, self.search.threads)) {
            self.flown.insert((c, frames), f);
        }
        from.iter().map(|c| self.flown[&(*c, frames)]).collect()
    }

    /// The worst start cycle for a burst of `frames`, and its flight. The `hints` (phases where
    /// a longer burst failed, or a shorter one did worst) are flown first: the first of them that
    /// fails ends the search. Else the grid: coarse, and refined down to `finest` cycles where
    /// `refine` (else the coarse grid only, with the hints).
    fn worst_phase(&mut self, frames: u64, hints: &[u64], refine: bool) -> (u64, Flown) {
        if let Some(w) = self.worst.get(&frames) {
            return *w;
        }
        let last = self.judge.plan.ticks().saturating_sub(frames);
        let hints: Vec<u64> = hints.iter().copied().filter(|&c| c <= last).collect();
        if let Some((&c, &f)) = hints.iter().zip(&self.fly(&hints, frames)).find(|(_, f)| !f.passes()) {
            return (c, f);
        }
        let step = (last / self.search.phases.max(1)).max(1);
        let mut best: Option<(u64, Flown)> = None;
        let visit = |this: &mut Self, from: &[u64], best: &mut Option<(u64, Flown)>| {
            for (&c, f) in from.iter().zip(this.fly(from, frames)) {
                // Ties go to the earliest phase, so the search is the same whatever the threads.
                if best.as_ref().is_none_or(|(bc, b)| f.badness() > b.badness() || (f.badness() == b.badness() && c < *bc)) {
                    *best = Some((c, f));
                }
            }
        };
        let mut grid: Vec<u64> = (0..=last).step_by(step as usize).collect();
        grid.extend(hints.iter().filter(|c| *c % step != 0));
        visit(self, &grid, &mut best);
        // Each finer grid a tenth of the last, over one step of it either side of the worst so far.
        let mut span = step;
        while refine && span > self.search.finest {
            let (centre, f) = best.expect("at least one phase was flown");
            if !f.passes() {
                break;
            }
            let fine = (span / 10).max(1);
            let around: Vec<u64> = (centre.saturating_sub(span)..=(centre + span).min(last)).step_by(fine as usize).filter(|&c| c != centre).collect();
            visit(self, &around, &mut best);
            span = fine;
        }
        let w = best.expect("at least one phase was flown");
        if refine {
            self.worst.insert(frames, w);
        }
        w
    }
}

/// The burst margin of one kind.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BurstSearch {
    pub kind: BurstKind,
    /// The longest burst that passed at every phase tried (frames, ms).
    pub margin_frames: u64,
    pub margin_ms: f64,
    /// Where a burst one frame longer failed (cycle, s), and how.
    pub worst_phase_cycle: u64,
    pub worst_phase_s: f64,
    pub ended_by: Failure,
    /// The margin's own burst at its worst phase, and at the phase that failed the next.
    pub worst_ratio_at_margin: f64,
    pub worst_ratio_phase_cycle: u64,
    pub flights: u32,
}

/// The burst margin of `kind`; `None`: a burst of `max_frames` passes everywhere tried.
///
/// The length is bracketed by doubling, each length on the coarse grid only (with the hints);
/// the bracket is then bisected with the full search, refined to `search.finest`, for every
/// length that passes; a length fails as soon as one phase fails it, the phases where the
/// nearest longer burst failed and the nearest shorter one did worst tried first. Where the
/// bracket's lower end, which the doubling passed on the coarse grid only, fails the full
/// search, the bisection goes on below it.
pub fn burst_margin(judge: &Judge<'_>, kind: BurstKind, search: PhaseSearch, max_frames: u64, progress: &(dyn Fn(&str) + Sync)) -> Option<BurstSearch> {
    let mut b = BurstFlights { judge, kind, search, flown: Default::default(), worst: Default::default(), flights: 0 };
    // Lengths known to fail (with where), and the worst phase of lengths known to pass.
    let mut failed: std::collections::BTreeMap<u64, (u64, Failure)> = Default::default();
    let mut passed: std::collections::BTreeMap<u64, u64> = Default::default();
    let mut judge_length = |b: &mut BurstFlights<'_, '_>, frames: u64, refine: bool| {
        let hints: Vec<u64> = failed.range(frames + 1..).next().map(|(_, &(c, _))| c).into_iter().chain(passed.range(..frames).next_back().map(|(_, &c)| c)).collect();
        let (cycle, f) = b.worst_phase(frames, &hints, refine);
        let grid = if refine { "" } else { " (coarse grid)" };
        progress(&format!("{} burst of {frames} frames{grid}: worst at cycle {cycle}: {}", kind.name(), verdict(&f)));
        match f.failure {
            Some(x) => {
                failed.insert(frames, (cycle, x));
            }
            None => {
                passed.insert(frames, cycle);
            }
        }
        f.failure
    };
    // Doubling on the coarse grid, then bisection with the full search.
    let (mut lo, mut hi) = (0, 1);
    loop {
        if judge_length(&mut b, hi, false).is_some() {
            break;
        }
        if hi >= max_frames {
            return None;
        }
        (lo, hi) = (hi, (hi * 2).min(max_frames));
    }
    loop {
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if judge_length(&mut b, mid, true).is_some() { hi = mid } else { lo = mid }
        }
        if lo == 0 || judge_length(&mut b, lo, true).is_none() {
            break;
        }
        (lo, hi) = (0, lo);
    }
    let (mut margin, (phase, mut ended_by)) = (lo, failed[&hi]);
    // The margin must pass at the very phase the next length failed at, which its own grid may
    // have missed; where it does not, that phase ends a shorter burst.
    while margin > 0 {
        match b.fly(&[phase], margin)[0].failure {
            Some(f) => (margin, ended_by) = (margin - 1, f),
            None => break,
        }
    }
    let (ratio_phase, at_margin) = if margin == 0 {
        b.flights += 1;
        (phase, judge.flight(Perturbation::None))
    } else {
        b.worst_phase(margin, &[phase], true)
    };
    let tick_ms = judge.plan.tick_s() * 1e3;
    Some(BurstSearch {
        kind,
        margin_frames: margin,
        margin_ms: margin as f64 * tick_ms,
        worst_phase_cycle: phase,
        worst_phase_s: phase as f64 * judge.plan.tick_s(),
        ended_by,
        worst_ratio_at_margin: at_margin.ratio,
        worst_ratio_phase_cycle: ratio_phase,
        flights: b.flights,
    })
}

/// A loop's gain crossover and what it leaves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopMargin {
    pub crossover_rad_s: f64,
    pub phase_margin_deg: f64,
    /// Phase margin over crossover frequency (ms).
    pub margin_ms: f64,
}

/// The delay margin of the loop gain `l` (ω in rad/s ↦ L(jω)): at each gain crossover found on a
/// logarithmic scan of 10⁻³–10⁵ rad/s, bisected to |L| = 1, the phase margin over the frequency;
/// the least of them. `None`: no crossover, or one with no phase margin (the closed loop is
/// unstable, or at the edge).
pub fn loop_margin(l: impl Fn(f64) -> Complex<f64>) -> Option<LoopMargin> {
    const POINTS: usize = 8000;
    let at = |i: usize| 10f64.powf(-3.0 + 8.0 * i as f64 / POINTS as f64);
    let above = |w: f64| l(w).norm() > 1.0;
    let mut found: Option<LoopMargin> = None;
    for i in 0..POINTS {
        let (mut lo, mut hi) = (at(i), at(i + 1));
        if above(lo) == above(hi) {
            continue;
        }
        let lo_above = above(lo);
        for _ in 0..100 {
            let mid = (lo * hi).sqrt();
            if above(mid) == lo_above { lo = mid } else { hi = mid }
        }
        let w = (lo * hi).sqrt();
        let pm = PI + l(w).arg();
        let pm = if pm > PI { pm - 2.0 * PI } else { pm };
        if pm <= 0.0 {
            return None;
        }
        let m = LoopMargin { crossover_rad_s: w, phase_margin_deg: pm.to_degrees(), margin_ms: pm / w * 1e3 };
        if found.is_none_or(|f| m.margin_ms < f.margin_ms) {
            found = Some(m);
        }
    }
    found
}

/// The attitude loop of one axis at hover, broken at the actuator (small angles; J cancels, since
/// the torque is J times the acceleration command): the angle P `kp` around the rate PID, the
/// motor lag `T_m`, and the double integrator. With the derivative on the error
/// `L = (k_ωp + k_ωi/s + k_ωd·s)(s + k_p) / (s²(T_m s + 1))`; on the measurement the derivative
/// sees only the rate, so `k_ωd·s²` replaces `k_ωd·s·(s + k_p)` in the numerator.
pub fn attitude_loop(g: AxisGains, derivative: Derivative, motor_time_constant: f64) -> impl Fn(f64) -> Complex<f64> {
    move |w| {
        let s = Complex::new(0.0, w);
        let pi = g.kwp + g.kwi / s;
        let numerator = match derivative {
            Derivative::Error => (pi + g.kwd * s) * (s + g.kp),
            Derivative::Measurement => pi * (s + g.kp) + g.kwd * s * s,
        };
        numerator / (s * s * (motor_time_constant * s + 1.0))
    }
}

/// The linearised margins.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Linearised {
    /// The roll loop's margin (`null`: no phase margin, or see `attitude_reason`).
    pub attitude: Option<LoopMargin>,
    /// Why the roll loop was not linearised (`null`: it was).
    pub attitude_reason: Option<&'static str>,
    /// What the discrete loop already spends of it: half a tick of zero-order hold and the plan's
    /// actuation delay (ms).
    pub spent_by_sampling_and_plan_ms: f64,
    /// The position loop has none: why.
    pub position_margin_ms: Option<f64>,
    pub position_reason: &'static str,
}

/// A user's law is flown, but only the built-in ones are linearised here.
const USERS_LAW: &str = "a user's law: its transfer function is not known here (the measured margin is its own)";

/// The linearised margins of `plan` flown with `custom`'s laws.
pub fn linearised(plan: &Plan, custom: &dyn Customisation) -> Linearised {
    let f = &plan.flight;
    let a = &f.control.attitude;
    // The attitude loop linearised is the cascade PID's through the X mixer.
    let users_attitude = custom.attitude_law(f).is_some() || custom.mixer(f).is_some();
    let position_reason = match plan.choices.controller {
        _ if custom.position_law(f).is_some() => USERS_LAW,
        crate::config::ControllerKind::Ntsmc => "the NTSMC has no linearisation at hover (its gain on ė grows without bound as ė → 0), and the SMC's loop, linearised inside the boundary layer, has its dominant roots in the right half plane (docs/reproduction.md): no delay margin",
        crate::config::ControllerKind::Smc => "linearised inside the boundary layer, the loop's dominant roots are in the right half plane (docs/reproduction.md): the linear loop is unstable, so it has no delay margin",
    };
    Linearised {
        attitude: if users_attitude { None } else { loop_margin(attitude_loop(a.gains[0], a.derivative, f.vehicle.airframe.motor_time_constant)) },
        attitude_reason: users_attitude.then_some(USERS_LAW),
        spent_by_sampling_and_plan_ms: (f.tick_s / 2.0 + f.vehicle.actuation_delay_s) * 1e3,
        position_margin_ms: None,
        position_reason,
    }
}

/// The two delay margins side by side (ms; `null`: none found, or none to give).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DelayMargins {
    pub measured: Option<f64>,
    pub linearised: Option<f64>,
}

/// The two burst margins.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bursts {
    pub hold: Option<BurstSearch>,
    pub zero: Option<BurstSearch>,
}

/// The `margin --json` object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MarginReport {
    pub scenario: &'static str,
    pub controller: &'static str,
    pub attitude_controller: &'static str,
    pub boundary: &'static str,
    pub derivative: &'static str,
    pub duration_s: f64,
    pub steady_from_s: f64,
    pub tick_ms: f64,
    pub actuation_delay_ms: f64,
    pub command_timeout_ticks: u64,
    pub ideal_rmse_m: f64,
    pub rmse_ratio_bound: f64,
    pub delay_margin_ms: DelayMargins,
    pub measured_delay: Option<DelaySearch>,
    pub linearised: Linearised,
    pub burst: Bursts,
    /// With `--from RUN_DIR` (`null` without).
    pub jitter_margin: Option<jitter::JitterMargin>,
    pub delay_resolution_ms: f64,
    pub phases: u64,
    pub flights: u32,
    pub elapsed_s: f64,
}

/// How far each search looks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarginSettings {
    pub rmse_ratio_bound: f64,
    pub delay_resolution_ns: u64,
    pub max_delay_ns: u64,
    pub max_burst_frames: u64,
    pub search: PhaseSearch,
    /// The jitter margin's relative resolution, and the largest factor it tries.
    pub jitter_resolution: f64,
    pub max_jitter_factor: f64,
}

/// Every margin of `plan`; with `from` (a run of `plan`), its jitter margin too.
pub fn margins(plan: &Plan, custom: &dyn Customisation, from: Option<&Run>, settings: &MarginSettings, progress: &(dyn Fn(&str) + Sync)) -> Result<MarginReport, MarginError> {
    let started = std::time::Instant::now();
    let judge = Judge::with_bound(plan, custom, settings.rmse_ratio_bound)?;
    progress(&format!("ideal flight: 3D RMSE {:.4} m over t ≥ {} s", judge.ideal_rmse_m, plan.flight.scenario.steady_from_s));
    // The delay and the jitter searches are sequential: each on a core of its own.
    let (measured, jitter) = std::thread::scope(|scope| {
        let jitter = from.map(|run| scope.spawn(move || jitter::jitter_margin(run, settings.rmse_ratio_bound, settings.jitter_resolution, settings.max_jitter_factor, progress)));
        let measured = measured_delay_margin(&judge, settings.delay_resolution_ns, settings.max_delay_ns, progress);
        (measured, jitter.map(|h| h.join().expect("the jitter search panicked")))
    });
    let jitter = jitter.transpose()?;
    let linear = linearised(plan, custom);
    let burst = |kind| burst_margin(&judge, kind, settings.search, settings.max_burst_frames, progress);
    let burst = Bursts { hold: burst(BurstKind::Hold), zero: burst(BurstKind::Zero) };
    let flights = 1 + measured.map_or(0, |m| m.flights) + [burst.hold, burst.zero].iter().flatten().map(|b| b.flights).sum::<u32>() + jitter.as_ref().map_or(0, |j| j.flights);
    let f = &plan.flight;
    Ok(MarginReport {
        scenario: plan.choices.scenario.name(),
        controller: crate::flown_by::position_law_name(plan, custom),
        attitude_controller: crate::flown_by::attitude_law_name(plan, custom),
        boundary: plan.choices.boundary.name(),
        derivative: plan.config.attitude.derivative.name(),
        duration_s: plan.duration_s(),
        steady_from_s: f.scenario.steady_from_s,
        tick_ms: f.tick_s * 1e3,
        actuation_delay_ms: (f.vehicle.actuation_delay_s * 1e9).round() / 1e6,
        command_timeout_ticks: f.vehicle.command_timeout_ticks,
        ideal_rmse_m: judge.ideal_rmse_m,
        rmse_ratio_bound: settings.rmse_ratio_bound,
        delay_margin_ms: DelayMargins { measured: measured.map(|m| m.margin_ms), linearised: linear.attitude.map(|a| a.margin_ms) },
        measured_delay: measured,
        linearised: linear,
        burst,
        jitter_margin: jitter,
        delay_resolution_ms: settings.delay_resolution_ns as f64 / 1e6,
        phases: settings.search.phases,
        flights,
        elapsed_s: started.elapsed().as_secs_f64(),
    })
}

/// The readable summary.
pub fn summary(r: &MarginReport) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(out, "{} | {} ({} boundary) over {} (derivative on the {}) | {} s | timing margins against the plan's own timing", r.scenario, r.controller, r.boundary, r.attitude_controller, r.derivative, r.duration_s);
    let _ = writeln!(out, "  ideal flight     3D RMSE {:.4} m over t ≥ {} s; fails at RMSE ×{}, a failsafe trip or divergence", r.ideal_rmse_m, r.steady_from_s, r.rmse_ratio_bound);
    let ms = |v: Option<f64>| v.map_or_else(|| "none".to_owned(), |v| format!("{v:.2} ms"));
    let _ = writeln!(out, "  delay margin     measured {}  linearised {}  (extra, on top of the plan's {:.3} ms)", ms(r.delay_margin_ms.measured), ms(r.delay_margin_ms.linearised), r.actuation_delay_ms);
    match &r.measured_delay {
        Some(m) => {
            let _ = writeln!(out, "    measured       +{:.2} ms fails ({}); +{:.2} ms passes (RMSE ×{:.3})", m.margin_ms, m.ended_by.describe(), m.passes_at_ms, m.ratio_below);
        }
        None => {
            let _ = writeln!(out, "    measured       nothing failed up to the search's limit");
        }
    }
    match &r.linearised.attitude {
        Some(a) => {
            let _ = writeln!(out, "    linearised     roll loop: crossover {:.2} rad/s, phase margin {:.1}°; sampling and the plan's delay spend {:.2} ms of it", a.crossover_rad_s, a.phase_margin_deg, r.linearised.spent_by_sampling_and_plan_ms);
        }
        None => {
            let _ = writeln!(out, "    linearised     roll loop: {}", r.linearised.attitude_reason.unwrap_or("no phase margin"));
        }
    }
    let _ = writeln!(out, "    position loop  none: {}", r.linearised.position_reason);
    for b in [r.burst.hold, r.burst.zero] {
        let Some(b) = b else { continue };
        let _ = writeln!(
            out,
            "  burst ({:<4})     {} frames ({:.0} ms); {} frames fail at cycle {} (t = {:.3} s): {}; worst at the margin RMSE ×{:.3} (cycle {})",
            b.kind.name(),
            b.margin_frames,
            b.margin_ms,
            b.margin_frames + 1,
            b.worst_phase_cycle,
            b.worst_phase_s,
            b.ended_by.describe(),
            b.worst_ratio_at_margin,
            b.worst_ratio_phase_cycle
        );
    }
    if let Some(j) = &r.jitter_margin {
        out.push_str(&jitter::summary(j));
    }
    let _ = writeln!(out, "  {} flights in {:.1} s ({} phases on the coarse grid, delay to {:.3} ms)", r.flights, r.elapsed_s, r.phases, r.delay_resolution_ms);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, ScenarioKind};
    use flight::sinks::TrajectoryDigest;
    use flight::tasks::BuiltIn;
    use plant::{PlantEngine, PlantState, Vec3};

    /// A short flight of `scenario`, so that a debug test flies it in well under a second.
    fn plan(scenario: ScenarioKind, duration_s: f64) -> Plan {
        let mut c = Config::default();
        c.scenario.kind = scenario;
        c.scenario.duration_s = duration_s;
        Plan::new(c).unwrap()
    }

    fn digest(plan: &Plan, delay: CommandDelay) -> String {
        let tasks = flight::simulate_delayed(&plan.flight, &BuiltIn, TrajectoryDigest::default(), DataFaults::default(), delay, &mut ()).unwrap();
        tasks.into_parts().0.hex()
    }

    /// Every state, and the command sent for it.
    #[derive(Default)]
    struct Recorded {
        states: Vec<PlantState>,
        commands: Vec<[f64; 4]>,
    }

    impl FlightSink for Recorded {
        fn record(&mut self, s: &Sample<'_>) {
            self.states.push(*s.state);
            if let Some(c) = s.control {
                self.commands.push(c.rotor_command);
            }
        }
    }

    #[test]
    fn no_extra_delay_is_the_plain_world_bit_for_bit() {
        let sut = plan(ScenarioKind::Helix, 6.0);
        let f = &sut.flight;
        assert_eq!(CommandDelay::extra(f, 0), CommandDelay::none(f));
        let plain = flight::simulate(f, &BuiltIn, TrajectoryDigest::default(), &mut ()).unwrap().into_parts().0.hex();
        assert_eq!(digest(&sut, CommandDelay::extra(f, 0)), plain);
    }

    #[test]
    fn one_tick_of_delay_applies_the_command_of_the_state_before_last() {
        let sut = plan(ScenarioKind::Helix, 6.0);
        let f = &sut.flight;
        let one_tick = CommandDelay { ticks: 1, into_tick_s: f.vehicle.actuation_delay_s };
        let extra = CommandDelay::extra(f, 1_000_000);
        assert_eq!(extra.ticks, 1);
        assert!((extra.into_tick_s - f.vehicle.actuation_delay_s).abs() < 1e-15);
        assert_ne!(digest(&sut, one_tick), digest(&sut, CommandDelay::none(f)));
        let flown = flight::simulate_delayed(f, &BuiltIn, Recorded::default(), DataFaults::default(), one_tick, &mut ()).unwrap().into_parts().0;
        // By hand: the step to tick n applies the command sent for state n − 2; the first step,
        // the hover command the line was primed with.
        let v = &f.vehicle;
        let mut by_hand = PlantEngine::new(v.airframe, f.scenario.start, v.integration_step_s, f.plant_timing());
        let hover = [v.airframe.hover_rotor_speed(); 4];
        assert_eq!(by_hand.state(), &flown.states[0]);
        for n in 1..=f.ticks {
            let command = if n == 1 { hover } else { flown.commands[n as usize - 2] };
            by_hand.step_to(n, Some(&command), &Vec3::zeros());
            assert_eq!(by_hand.state(), &flown.states[n as usize], "tick {n}");
        }
        assert_eq!(by_hand.esc().timed_out_ticks, 0);
    }

    #[test]
    fn the_measured_delay_margin_sits_where_the_bound_flips() {
        let sut = plan(ScenarioKind::Helix, 8.0);
        let judge = Judge::new(&sut, &BuiltIn).unwrap();
        let m = measured_delay_margin(&judge, 500_000, 1_000_000_000, &|_| ()).expect("some delay fails the flight");
        assert!((m.margin_ms - m.passes_at_ms) <= 0.5 + 1e-9 && m.margin_ms > m.passes_at_ms, "{m:?}");
        let at = |ms: f64| judge.flight(Perturbation::ExtraDelay { ns: (ms * 1e6).round() as u64 });
        assert!(at(m.passes_at_ms).passes(), "{m:?}");
        assert_eq!(at(m.margin_ms).failure, Some(m.ended_by));
    }

    #[test]
    fn the_delay_margin_of_an_integrator_and_of_an_integrator_with_a_lag_are_the_textbooks() {
        // L = 2/s: crossover at 2 rad/s, 90° of phase margin, π/4 s of delay.
        let m = loop_margin(|w| 2.0 / Complex::new(0.0, w)).unwrap();
        assert!((m.crossover_rad_s - 2.0).abs() < 1e-9 && (m.phase_margin_deg - 90.0).abs() < 1e-9);
        assert!((m.margin_ms - 1e3 * PI / 4.0).abs() < 1e-6);
        // L = 1/(s(s + 1)): ω_c² = (√5 − 1)/2, PM = 90° − atan ω_c.
        let m = loop_margin(|w| {
            let s = Complex::new(0.0, w);
            1.0 / (s * (s + 1.0))
        })
        .unwrap();
        let wc = ((5f64.sqrt() - 1.0) / 2.0).sqrt();
        let pm = PI / 2.0 - wc.atan();
        assert!((m.crossover_rad_s - wc).abs() < 1e-9 && (m.margin_ms - 1e3 * pm / wc).abs() < 1e-6, "{m:?}");
        // L = 10/(s(s + 1)(0.5s + 1)): |L| = 10/3 where the phase is −180°: unstable, no margin.
        assert_eq!(
            loop_margin(|w| {
                let s = Complex::new(0.0, w);
                10.0 / (s * (s + 1.0) * (0.5 * s + 1.0))
            }),
            None
        );
    }

    #[test]
    fn the_attitude_loop_with_the_derivative_on_the_error_has_the_more_phase() {
        let g = AxisGains { kp: 4.5, kwp: 6.0, kwi: 0.01, kwd: 0.2 };
        let (error, measurement) = (loop_margin(attitude_loop(g, Derivative::Error, 0.1)).unwrap(), loop_margin(attitude_loop(g, Derivative::Measurement, 0.1)).unwrap());
        // By hand at ω = 7 rad/s (error): ∠(6 − 0.0014j + 1.4j) + ∠(4.5 + 7j) − 180° − ∠(1 + 0.7j)
        // ≈ 13.1° + 57.3° − 180° − 35.0°: a phase margin near 35°.
        assert!((error.crossover_rad_s - 7.0).abs() < 1.0 && (error.phase_margin_deg - 35.0).abs() < 5.0, "{error:?}");
        assert!(measurement.phase_margin_deg < error.phase_margin_deg, "{measurement:?} {error:?}");
    }

    #[test]
    fn a_burst_one_frame_past_the_margin_fails_where_the_margin_passes() {
        let sut = plan(ScenarioKind::Setpoint, 6.0);
        let judge = Judge::new(&sut, &BuiltIn).unwrap();
        let search = PhaseSearch { phases: 3, finest: u64::MAX, threads: 2 };
        let b = burst_margin(&judge, BurstKind::Hold, search, 200, &|_| ()).expect("a long enough hold fails");
        let burst = |frames| judge.flight(Perturbation::Burst { kind: BurstKind::Hold, from: b.worst_phase_cycle, frames });
        assert!(burst(b.margin_frames).passes(), "{b:?}");
        assert_eq!(burst(b.margin_frames + 1).failure, Some(b.ended_by), "{b:?}");
        // Holding past the ESCs' timeout cuts the rotors: the hold's margin is at most it.
        assert!(b.margin_frames <= sut.flight.vehicle.command_timeout_ticks, "{b:?}");
    }

    #[test]
    fn the_refined_burst_search_is_the_same_on_one_thread_and_its_margin_passes_its_own_worst_phase() {
        let sut = plan(ScenarioKind::Setpoint, 6.0);
        let judge = Judge::new(&sut, &BuiltIn).unwrap();
        let search = |threads| PhaseSearch { phases: 4, finest: 100, threads };
        let b = burst_margin(&judge, BurstKind::Zero, search(2), 3000, &|_| ()).expect("a long enough zero burst fails");
        let mut one = burst_margin(&judge, BurstKind::Zero, search(1), 3000, &|_| ()).unwrap();
        one.flights = b.flights;
        assert_eq!(one, b, "the phases and their ties do not depend on the threads");
        let burst = |from, frames| judge.flight(Perturbation::Burst { kind: BurstKind::Zero, from, frames });
        assert!(burst(b.worst_ratio_phase_cycle, b.margin_frames).passes(), "{b:?}");
        assert_eq!(burst(b.worst_ratio_phase_cycle, b.margin_frames).ratio, b.worst_ratio_at_margin);
        assert_eq!(burst(b.worst_phase_cycle, b.margin_frames + 1).failure, Some(b.ended_by), "{b:?}");
    }
}

