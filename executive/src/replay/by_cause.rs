//! The cost of the timing, by cause: the run's cause table says why each late release was late;
//! here the run is flown again with one cause's late releases put on time
//! ([`TimingScript::with_on_time`]), one cause at a time, and what each accounts for is the cost
//! it takes away. The figure split is the 3D RMSE over the whole run.
//!
//! Putting a release on time changes what follows it (the command it sends comes in time, the
//! frames its overrun skipped run), and the exact script only says what did happen. So these
//! flights take the world's answers from the instants ([`Answers::Derived`]), and so does the
//! reference they are measured from: the run's own script flown the same way (its digest is
//! reported beside the exact replay's; where the two differ, the derived answers misjudged a
//! read or a command near its instant). The total splits, exactly, into
//!
//! * each cause's share: derived(script) − derived(script with that cause's releases on time);
//! * what no cause explains: derived(every explained release on time) − ideal; late commands
//!   whose release was within the cause table's threshold, late disturbance draws, the plant's
//!   own late states;
//! * the interaction: the rest, what the causes do together that none does alone (a frame late
//!   for two reasons is on time only when both are removed), said, not hidden.

use super::{Run, cost::Cost};
use flight::replay::Answers;
use flight::script::{LateEvent, TimingScript};
use serde::Serialize;

/// One cause's part of the cost.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CauseCost {
    pub cause: String,
    pub events: u64,
    /// How much lower the 3D RMSE is with its late releases on time (m).
    pub delta_rmse_m: f64,
    /// Its part of the total (`null` where the timing cost nothing).
    pub share: Option<f64>,
}

/// The cost by cause (see the module header).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ByCause {
    /// The figure split.
    pub figure: &'static str,
    /// The run's script flown on derived answers: its 3D RMSE and digest.
    pub derived_rmse_m: f64,
    pub derived_digest: String,
    /// derived − ideal: what is split.
    pub total_m: f64,
    pub causes: Vec<CauseCost>,
    pub unexplained_m: f64,
    pub interaction_m: f64,
}

fn rmse(c: &Cost) -> f64 {
    c.rmse_m.norm
}

/// Flies every script of `scripts` on derived answers, on every core; their costs and digests in order.
fn fly_all(run: &Run, scripts: &[TimingScript]) -> Vec<(Cost, String)> {
    crate::parallel::map(scripts, crate::parallel::cores(), |script| {
        let flown = run.fly(script, Answers::Derived);
        (flown.cost, flown.digest)
    })
}

/// The cost by cause of `run`, against the ideal flight's `ideal`.
pub fn by_cause(run: &Run, ideal: &Cost) -> ByCause {
    let script = run.script();
    let events_of = |cause: usize| script.late.iter().filter(|l| usize::from(l.cause) == cause).copied().collect::<Vec<LateEvent>>();
    let mut scripts = vec![script.clone(), script.with_on_time(&script.late)];
    scripts.extend((0..script.causes.len()).map(|c| script.with_on_time(&events_of(c))));
    let flown = fly_all(run, &scripts);
    let (base, all_on_time) = (&flown[0], &flown[1]);
    let total = rmse(&base.0) - rmse(ideal);
    let causes: Vec<CauseCost> = script
        .causes
        .iter()
        .zip(&flown[2..])
        .enumerate()
        .map(|(i, (cause, (cost, _)))| {
            let delta = rmse(&base.0) - rmse(cost);
            CauseCost { cause: cause.clone(), events: events_of(i).len() as u64, delta_rmse_m: delta, share: (total != 0.0).then(|| delta / total) }
        })
        .collect();
    let unexplained = rmse(&all_on_time.0) - rmse(ideal);
    let interaction = total - unexplained - causes.iter().map(|c| c.delta_rmse_m).sum::<f64>();
    ByCause { figure: "rmse_m.3d", derived_rmse_m: rmse(&base.0), derived_digest: base.1.clone(), total_m: total, causes, unexplained_m: unexplained, interaction_m: interaction }
}

/// The cost by cause for a terminal.
pub fn summary(b: &ByCause) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(out, "  cost by cause (3D RMSE, m; flown on answers derived from the instants: {:+.3e} m over ideal)", b.total_m);
    for c in &b.causes {
        let share = c.share.map_or_else(|| "-".to_owned(), |s| format!("{:.1} %", 100.0 * s));
        let _ = writeln!(out, "    {:<50} {:>6} late  {:>+12.3e}  {share:>8}", c.cause, c.events, c.delta_rmse_m);
    }
    let _ = writeln!(out, "    {:<50} {:>6}       {:>+12.3e}", "explained by no cause", "", b.unexplained_m);
    let _ = writeln!(out, "    {:<50} {:>6}       {:>+12.3e}", "interaction (the causes together)", "", b.interaction_m);
    out
}
