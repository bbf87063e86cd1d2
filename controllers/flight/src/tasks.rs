//! The flight's task set: one list of [`Task`]s (the built-in ones of [`crate::builtin`], then a
//! user's), over one [`FlightIo`], with the monitor after each frame. The same value runs
//! in-process, in lockstep and in real time.
//!
//! The list is the schedule: a task's id in the table is its place in the list, and each
//! release runs that task with the signals it declared ([`crate::signals`]). The built-in flight
//! is the default list: position and attitude, and the estimators where the plan has them; a
//! [`Customisation`] changes a law, the mixer or the position estimator in it, and adds tasks.
//!
//! [`FlightTasks::table`] builds and validates the schedule from every task's release before any
//! work: periods whole numbers of minor frames, deadlines within periods, the budgets fitting
//! their frames, every signal a task reads written by someone, no signal written twice.

use crate::builtin::{AttitudeEstimatorTask, AttitudeTask, PositionEstimatorTask, PositionTask};
use crate::cores::{AttitudeCore, AttitudeLaw, MixerLaw, PositionLaw, Timeline};
use crate::estimation::Estimation;
use crate::failsafe::{Cause, Failsafe};
use crate::faults::DataFaults;
use crate::io::{FlightIo, Seen};
use crate::monitor::{LastOutputs, Monitor};
use crate::plan::{FlightPlan, Release};
use crate::sample::FlightSink;
use crate::shared::Shared;
use crate::signals::{Cx, FrameSignals, Reference, Signal, Signals, Slot, State};
use crate::stats::FlightStats;
use scheduling::{ReleaseRecord, ScheduleError, ScheduleTable, TaskId, TaskSet, TaskSpec};

/// A task: its name, when it is released, the signals it reads and writes (tuples of
/// [`crate::signals`] types: its context gives it those and no others), and its work. `run` is
/// called in the cycle: it must not allocate, lock, log or make system calls.
pub trait Task: Send + 'static {
    type Reads: Signals;
    type Writes: Signals;
    fn name(&self) -> &'static str;
    fn release(&self) -> Release;
    fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>);
    /// What it found, for the run's report (name, value): read after the run.
    fn figures(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
}

/// A [`Task`] with its signal types erased, as the task set holds it.
trait AnyTask: Send {
    fn declared(&self) -> Declared;
    fn slots(&self) -> Vec<Slot>;
    fn run_in(&mut self, signals: FrameSignals<'_>);
    fn name(&self) -> &'static str;
    fn figures(&self) -> Vec<(&'static str, f64)>;
}

impl<T: Task> AnyTask for T {
    fn declared(&self) -> Declared {
        Declared { name: Task::name(self), release: Task::release(self), reads: T::Reads::names(), writes: T::Writes::names() }
    }
    fn slots(&self) -> Vec<Slot> {
        T::Writes::slots()
    }
    #[inline]
    fn run_in(&mut self, signals: FrameSignals<'_>) {
        self.run(&mut Cx::new(signals));
    }
    fn name(&self) -> &'static str {
        Task::name(self)
    }
    fn figures(&self) -> Vec<(&'static str, f64)> {
        Task::figures(self)
    }
}

/// A user's task, as a [`Customisation`] hands it over: `UserTask::new(Health::default())`.
pub struct UserTask(Box<dyn AnyTask>);

impl UserTask {
    pub fn new(task: impl Task) -> Self {
        Self(Box::new(task))
    }
}

impl std::fmt::Debug for UserTask {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("UserTask").field(&self.0.name()).finish()
    }
}

/// What changes in a flight from the built-in one: the user's position law, attitude law, mixer
/// or position estimator in place of the plan's, and tasks of the user's beside them. Given the
/// flight's plan, each makes fresh values for every run.
pub trait Customisation: Send + Sync {
    /// The position law, instead of the plan's NTSMC or SMC (`None`: the plan's).
    fn position_law(&self, _plan: &FlightPlan) -> Option<Box<dyn PositionLaw>> {
        None
    }
    /// The attitude law, instead of the plan's cascade PID (`None`: the plan's).
    fn attitude_law(&self, _plan: &FlightPlan) -> Option<Box<dyn AttitudeLaw>> {
        None
    }
    /// The mixer, instead of the plan's X mixer (`None`: the plan's).
    fn mixer(&self, _plan: &FlightPlan) -> Option<Box<dyn MixerLaw>> {
        None
    }
    /// A task that writes the [`crate::signals::PositionEstimate`] the position task flies on,
    /// instead of the plan's position estimator, or where the plan flies on the truth (`None`:
    /// the plan's, if it has one).
    fn position_estimator(&self, _plan: &FlightPlan) -> Option<UserTask> {
        None
    }
    /// Tasks beside the built-in ones (position and attitude, and the estimators where the plan has them).
    fn tasks(&self, _plan: &FlightPlan) -> Vec<UserTask> {
        Vec::new()
    }
}

/// The built-in flight, unchanged.
#[derive(Debug, Clone, Copy, Default)]
pub struct BuiltIn;

impl Customisation for BuiltIn {}

/// Why a task set cannot be flown.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TaskSetError {
    #[error(transparent)]
    Schedule(#[from] ScheduleError),
    #[error("task `{task}` reads the {signal}, which no task writes")]
    Unwritten { task: &'static str, signal: &'static str },
    #[error("task `{task}` writes the {signal}, which `{writer}` writes already")]
    WrittenTwice { task: &'static str, signal: &'static str, writer: &'static str },
    #[error("task `{task}`: a period of 0: it must be released every minor frame or less often")]
    NoRate { task: &'static str },
}

/// One task's declaration, for the table and its checks: the names of the signals it reads and
/// writes.
#[derive(Clone)]
struct Declared {
    name: &'static str,
    release: Release,
    reads: Vec<&'static str>,
    writes: Vec<&'static str>,
}

/// The declarations of `tasks` as a validated schedule on minor frames of `minor_us`.
fn table_of(minor_us: u32, tasks: &[Declared]) -> Result<ScheduleTable, TaskSetError> {
    let mut writers: Vec<(&'static str, &'static str)> = vec![(State::NAME, "the plant"), (Reference::NAME, "the scenario")];
    for t in tasks {
        for &signal in &t.writes {
            if let Some((_, writer)) = writers.iter().find(|(s, _)| *s == signal) {
                return Err(TaskSetError::WrittenTwice { task: t.name, signal, writer });
            }
            writers.push((signal, t.name));
        }
    }
    for t in tasks {
        if let Some(&signal) = t.reads.iter().find(|s| !writers.iter().any(|(w, _)| w == *s)) {
            return Err(TaskSetError::Unwritten { task: t.name, signal });
        }
        if t.release.period.us(minor_us) == 0 {
            return Err(TaskSetError::NoRate { task: t.name });
        }
    }
    let specs = tasks
        .iter()
        .map(|t| TaskSpec {
            name: t.name,
            period_us: t.release.period.us(minor_us),
            offset_us: 0,
            deadline_us: t.release.deadline_us,
            order: t.release.order,
            budget_us: t.release.budget_us,
        })
        .collect();
    Ok(ScheduleTable::new(minor_us, specs)?)
}

/// The flight's tasks, in the table's order: position, attitude, then the estimators (the
/// attitude estimator where the plan has one, the position estimator where the plan or `custom`
/// has one), then `custom`'s. A task set whose position task flies on an estimate is one where a
/// position estimator is in the list.
fn task_list(plan: &FlightPlan, custom: &dyn Customisation) -> (Vec<Box<dyn AnyTask>>, Laws) {
    let c = &plan.control;
    let users_estimator = custom.position_estimator(plan).map(|t| t.0);
    let builtin_estimator = users_estimator.is_none();
    let position_estimator = users_estimator.or_else(|| plan.estimator.map(|e| Box::new(PositionEstimatorTask { release: e.position_release }) as Box<dyn AnyTask>));
    let law = custom.position_law(plan).unwrap_or_else(|| Box::new(c.position));
    let attitude_law = custom.attitude_law(plan).unwrap_or_else(|| Box::new(c.attitude.clone()));
    let mixer = custom.mixer(plan).unwrap_or_else(|| Box::new(c.mixer));
    let laws = Laws { position: law.name(), attitude: attitude_law.name(), mixer: mixer.name(), builtin_estimator };
    let mut tasks: Vec<Box<dyn AnyTask>> = vec![match position_estimator {
        Some(_) => Box::new(PositionTask::<true> { law, release: c.position_release, input: None }),
        None => Box::new(PositionTask::<false> { law, release: c.position_release, input: None }),
    }];
    let core = AttitudeCore::new(attitude_law, mixer, plan.hover_thrust());
    tasks.push(match plan.estimator {
        Some(_) => Box::new(AttitudeTask::<true> { core, release: c.attitude_release, input: None }),
        None => Box::new(AttitudeTask::<false> { core, release: c.attitude_release, input: None }),
    });
    if let Some(e) = plan.estimator {
        tasks.push(Box::new(AttitudeEstimatorTask { release: e.attitude_release }));
    }
    tasks.extend(position_estimator);
    tasks.extend(custom.tasks(plan).into_iter().map(|t| t.0));
    (tasks, laws)
}

/// The schedule of `plan`'s tasks with `custom`'s changes, validated, without flying anything:
/// what a configuration or a user's task set is checked by before any work.
pub fn schedule_of(plan: &FlightPlan, custom: &dyn Customisation) -> Result<ScheduleTable, TaskSetError> {
    let declared: Vec<Declared> = task_list(plan, custom).0.iter().map(|t| t.declared()).collect();
    table_of(plan.minor_us(), &declared)
}

/// The flight's tasks, what they share, their monitor, and the newest value of every signal
/// they write.
pub struct FlightTasks<S> {
    tasks: Vec<Box<dyn AnyTask>>,
    /// Each task's place among the states.
    seen: Vec<Seen>,
    slots: Vec<Slot>,
    minor_us: u32,
    /// The names of the laws and the mixer flown, for reports.
    laws: Laws,
    shared: Shared,
    disturbance_lost_noted: bool,
    monitor: Monitor<S>,
}

/// The names of what the position and the attitude task fly, and whether the position estimate
/// (where there is one) is the plan's.
#[derive(Debug, Clone, Copy)]
struct Laws {
    position: &'static str,
    attitude: &'static str,
    mixer: &'static str,
    builtin_estimator: bool,
}

impl<S> std::fmt::Debug for FlightTasks<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FlightTasks").field("tasks", &self.tasks.iter().map(|t| t.name()).collect::<Vec<_>>()).field("laws", &self.laws).finish()
    }
}

impl<S: FlightSink> FlightTasks<S> {
    /// The task set of `plan` with `custom`'s changes, recording into `sink`; data faults
    /// `faults`; `count_misses` in real time.
    pub fn new(plan: &FlightPlan, custom: &dyn Customisation, sink: S, faults: DataFaults, count_misses: bool) -> Self {
        let timeline = Timeline { reference: plan.scenario.reference, dt: plan.tick_s };
        let (tasks, laws) = task_list(plan, custom);
        let hover = plan.vehicle.airframe.hover_rotor_speed();
        Self {
            seen: vec![Seen::default(); tasks.len()],
            slots: tasks.iter().flat_map(|t| t.slots()).collect(),
            tasks,
            minor_us: plan.minor_us(),
            laws,
            shared: Shared {
                timeline,
                failsafe: Failsafe::new(plan.failsafe, [hover; 4]),
                faults,
                hover,
                count_misses,
                misses: (0, 0),
                last: LastOutputs::default(),
                stats: FlightStats::default(),
                estimation: plan.estimator.map(|e| Estimation::new(&e, plan.tick_s, plan.scenario.start, laws.builtin_estimator)),
                estimated_state_published_ns: 0,
            },
            disturbance_lost_noted: false,
            monitor: Monitor::new(sink, timeline),
        }
    }

    /// The schedule of every task, validated (see the module header).
    pub fn table(&self) -> Result<ScheduleTable, TaskSetError> {
        let declared: Vec<Declared> = self.tasks.iter().map(|t| t.declared()).collect();
        table_of(self.minor_us, &declared)
    }

    /// The built-in estimators, where the flight has them.
    pub fn estimation(&self) -> Option<&Estimation> {
        self.shared.estimation.as_ref()
    }

    /// The failsafe, as the flight left it.
    pub fn failsafe(&self) -> &Failsafe {
        &self.shared.failsafe
    }

    /// What the flight counted.
    pub fn stats(&self) -> &FlightStats {
        &self.shared.stats
    }

    /// The position law's name.
    pub fn position_law(&self) -> &'static str {
        self.laws.position
    }

    /// The attitude law's name.
    pub fn attitude_law(&self) -> &'static str {
        self.laws.attitude
    }

    /// The mixer's name.
    pub fn mixer(&self) -> &'static str {
        self.laws.mixer
    }

    /// Every task's findings, by task (those with none left out).
    pub fn task_figures(&self) -> Vec<(&'static str, Vec<(&'static str, f64)>)> {
        self.tasks.iter().map(|t| (t.name(), t.figures())).filter(|(_, f)| !f.is_empty()).collect()
    }


    /// The sink, the statistics and the failsafe, once the flight is over.
    pub fn into_parts(self) -> (S, FlightStats, Failsafe) {
        (self.monitor.into_sink(), self.shared.stats, self.shared.failsafe)
    }
}

impl<S: FlightSink, Io: FlightIo> TaskSet<Io> for FlightTasks<S> {
    type Stop = Io::Stop;

    #[inline]
    fn begin_frame(&mut self, frame: u64, io: &mut Io) {
        io.at_frame(frame);
    }

    #[inline]
    fn run(&mut self, task: TaskId, frame: u64, io: &mut Io) {
        let signals = FrameSignals { frame, world: io, seen: &mut self.seen[task], slots: &mut self.slots, shared: &mut self.shared };
        self.tasks[task].run_in(signals);
    }

    fn end_frame(&mut self, frame: u64, io: &mut Io) -> Result<(), Io::Stop> {
        let shared = &mut self.shared;
        self.monitor.drain(io, frame, &shared.last, &mut shared.failsafe, &mut shared.stats);
        if io.checkpoint_due(frame)
            && let Some((states, digest)) = self.monitor.sink().digest_so_far()
        {
            io.checkpoint(frame, states, digest);
        }
        let world = io.end_frame(frame);
        if !self.disturbance_lost_noted
            && let Some(cycle) = io.disturbance_lost_at()
        {
            self.disturbance_lost_noted = true;
            shared.failsafe.raise(Cause::DisturbanceLost, cycle);
        }
        world
    }

    /// A participant lost ends the run: the failsafe's own trip, at the cycle of the loss.
    fn stopped(&mut self, _frame: u64, stop: &Io::Stop, io: &mut Io) {
        if let Some(cycle) = io.lost_at(stop) {
            self.shared.failsafe.raise(Cause::ParticipantLost, cycle);
        }
    }

    #[inline]
    fn timed(&mut self, records: &[ReleaseRecord]) {
        let shared = &mut self.shared;
        if shared.count_misses {
            for r in records {
                if r.late() {
                    shared.misses.0 = shared.misses.0.saturating_add(1);
                } else {
                    shared.misses.1 = shared.misses.1.saturating_add(1);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::{Command, Setpoint};

    fn release(every: u32, order: u8) -> Release {
        Release { period: crate::plan::Period::Frames(every), deadline_us: 500, order, budget_us: 50 }
    }

    fn declared(name: &'static str, every: u32, order: u8, reads: &[&'static str], writes: &[&'static str]) -> Declared {
        Declared { name, release: release(every, order), reads: reads.to_vec(), writes: writes.to_vec() }
    }

    /// The built-in truth-fed pair, as the list declares it.
    fn built_in() -> Vec<Declared> {
        vec![
            declared("position", 5, 10, &[State::NAME, Reference::NAME], &[Setpoint::NAME]),
            declared("attitude", 1, 20, &[State::NAME, Setpoint::NAME], &[Command::NAME]),
        ]
    }
    #[test]
    fn a_third_task_at_its_own_rate_takes_its_place_in_the_frame() {
        let mut tasks = built_in();
        tasks.push(declared("health", 10, 30, &[State::NAME, Command::NAME], &[]));
        let t = table_of(1000, &tasks).unwrap();
        assert_eq!(t.major_us(), 10_000, "lcm of 1, 5 and 10 ms");
        assert_eq!(t.frame(0), &[0, 1, 2], "position, attitude, then health");
        assert_eq!(t.frame(5), &[0, 1]);
        assert_eq!(t.frame(10), &[0, 1, 2]);
    }

    #[test]
    fn signals_nobody_writes_or_two_write_are_refused_before_any_work() {
        let mut tasks = built_in();
        tasks.push(declared("rogue", 1, 30, &[], &[Command::NAME]));
        assert_eq!(table_of(1000, &tasks).unwrap_err().to_string(), "task `rogue` writes the command, which `attitude` writes already");
        let lonely = vec![declared("attitude", 1, 20, &[State::NAME, Setpoint::NAME], &[Command::NAME])];
        assert_eq!(table_of(1000, &lonely).unwrap_err().to_string(), "task `attitude` reads the setpoint, which no task writes");
        let mut tasks = built_in();
        tasks.push(declared("fat", 1, 30, &[], &[]));
        tasks[2].release.budget_us = 950;
        assert!(matches!(table_of(1000, &tasks), Err(TaskSetError::Schedule(ScheduleError::Utilisation { .. } | ScheduleError::FrameOverfull { .. }))));
        let mut tasks = built_in();
        tasks.push(declared("never", 0, 30, &[], &[]));
        assert!(matches!(table_of(1000, &tasks), Err(TaskSetError::NoRate { task: "never", .. })));
    }
}
