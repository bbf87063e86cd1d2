//! The run's timing script, put together after the cycle: its header from the run's own state
//! (how its frames were due, the losses, the late releases' causes), its logs from the flight
//! recorder's record ([`super::recorder::into_script`]). What `executive replay` flies again.

use super::causes::Causes;
use crate::plan::{Plan, ReleasePlan};
use flight::script::{LateEvent, Nominal, TimingScript};
use scheduling::ScheduleTable;

/// The script's header of a run of `plan` on `table`: real time from `epoch_ns` (`None`:
/// lockstep). `lost` are the cycles the disturbance generator and the plant were lost at, if
/// they were; `causes` the late releases' causes, where the run found them.
pub fn script_header(plan: &Plan, table: &ScheduleTable, epoch_ns: Option<u64>, causes: Option<&Causes>, lost: (Option<u64>, Option<u64>), states_unrecorded: u64) -> TimingScript {
    let minor_ns = u64::from(table.minor_us()) * 1000;
    let (offset_ns, by_state) = match plan.realtime.release {
        ReleasePlan::Time { offset_ns } => (offset_ns, false),
        ReleasePlan::Sensor { .. } => (0, true),
    };
    let (causes, late) = causes.map_or_else(Default::default, |c| late_events(c, table));
    TimingScript {
        nominal: epoch_ns.map(|epoch_ns| Nominal { epoch_ns, minor_ns, offset_ns, by_state }),
        actuation_delay_ns: (plan.flight.vehicle.actuation_delay_s * 1e9).round() as u64,
        disturbance_lost_at: lost.0,
        plant_lost_at: lost.1,
        causes,
        late,
        states_unrecorded,
        ..TimingScript::default()
    }
}

/// The causes' names, and each late release with its cause's index.
fn late_events(c: &Causes, table: &ScheduleTable) -> (Vec<String>, Vec<LateEvent>) {
    let mut names: Vec<String> = Vec::new();
    let mut late = Vec::with_capacity(c.each.len());
    for l in &c.each {
        let cause = names.iter().position(|n| *n == l.cause).unwrap_or_else(|| {
            names.push(l.cause.clone());
            names.len() - 1
        });
        if let Some(task) = table.tasks().iter().position(|t| t.name == l.task) {
            late.push(LateEvent { frame: l.frame, task, cause: cause as u16 });
        }
    }
    (names, late)
}
