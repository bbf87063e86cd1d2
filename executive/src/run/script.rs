//! The run's timing script, put together after the cycle from the logs the cycle filled
//! (the releases and frame ends the dispatcher timed, what the world answered the tasks, the
//! states the monitor saw, the late releases' causes): what `executive replay` flies again.

use super::causes::Causes;
use super::io::AnswerLogs;
use crate::plan::{Plan, ReleasePlan};
use flight::monitor::StateSeen;
use flight::script::{LateEvent, Nominal, ScriptState, TimingScript};
use scheduling::bounded_log::BoundedLog;
use scheduling::{ReleaseRecord, ScheduleTable};

/// What the cycle logged, for the script.
#[derive(Debug)]
pub struct Logged<'a> {
    pub releases: &'a BoundedLog<ReleaseRecord>,
    pub frame_ends: &'a BoundedLog<(u64, u64)>,
    pub answers: &'a AnswerLogs,
    pub states: &'a BoundedLog<StateSeen>,
    pub causes: Option<&'a Causes>,
}

/// The script of a run of `plan` on `table`: real time from `epoch_ns` (`None`: lockstep).
/// `lost` are the cycles the disturbance generator and the plant were lost at, if they were.
pub fn script_of(plan: &Plan, table: &ScheduleTable, epoch_ns: Option<u64>, logged: &Logged<'_>, finished: bool, lost: (Option<u64>, Option<u64>), states_unrecorded: u64) -> TimingScript {
    let minor_ns = u64::from(table.minor_us()) * 1000;
    let (offset_ns, by_state) = match plan.realtime.release {
        ReleasePlan::Time { offset_ns } => (offset_ns, false),
        ReleasePlan::Sensor { .. } => (0, true),
    };
    let (causes, late) = logged.causes.map_or_else(Default::default, |c| late_events(c, table));
    TimingScript {
        nominal: epoch_ns.map(|epoch_ns| Nominal { epoch_ns, minor_ns, offset_ns, by_state }),
        actuation_delay_ns: (plan.flight.vehicle.actuation_delay_s * 1e9).round() as u64,
        disturbance_lost_at: lost.0,
        plant_lost_at: lost.1,
        finished,
        releases: logged.releases.entries().to_vec(),
        frame_ends: logged.frame_ends.entries().to_vec(),
        reads: logged.answers.reads.entries().to_vec(),
        drained: logged.answers.drained.entries().to_vec(),
        commands: logged.answers.commands.entries().to_vec(),
        states: logged.states.entries().iter().map(ScriptState::from).collect(),
        causes,
        late,
        not_kept: logged.releases.dropped + logged.frame_ends.dropped + logged.answers.not_kept() + logged.states.dropped,
        states_unrecorded,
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
