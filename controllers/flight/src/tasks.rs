//! The flight's task set: the position task, the attitude task and any tasks of the user's, over
//! one [`FlightIo`], with the failsafe between the attitude core and the rotors and the monitor
//! after each frame. The same value runs in-process, in lockstep and in real time.
//!
//! * The position task reads the newest state and the reference at its time, runs the position
//!   law (the built-in NTSMC/SMC, or a user's [`PositionLaw`]) and publishes the setpoint.
//! * The attitude task reads the newest state and the newest setpoint, runs the cascade PID and
//!   the mixer, passes the command through the [`Failsafe`] (so a NaN never reaches a rotor) and
//!   sends it.
//! * With an estimator in the plan, the estimator tasks ([`crate::estimation`]) run first in
//!   their frames: the attitude estimator every tick, the position estimator at the position
//!   sensor's rate; the position and attitude tasks then fly on the estimate, not the truth.
//! * A user's [`Task`] runs at its own rate (a whole number of minor frames), at its place in the
//!   frame, and reads and writes the signals it declared ([`crate::signals`]).
//!
//! [`FlightTasks::table`] builds and validates the schedule from every task's release before any
//! work: periods whole numbers of minor frames, deadlines within periods, the budgets fitting
//! their frames, every signal a task reads written by someone, no signal written twice.

use crate::cores::{AttitudeCore, AttitudeLaw, PositionLaw, Timeline};
use crate::estimation::Estimation;
use crate::failsafe::{Cause, Failsafe};
use crate::faults::{DataFault, DataFaults};
use crate::io::{CommandSample, FlightIo, Seen, SetpointSample, StateSample};
use crate::monitor::{LastOutputs, Monitor, SentCommand, StateSeen};
use crate::plan::{FlightPlan, Release};
use crate::sample::FlightSink;
use crate::signals::{Command, Cx, Estimate, FrameSignals, PositionEstimate, Reference, Setpoint, Signal, Signals, Slot, State};
use crate::stats::FlightStats;
use controllers::AttitudeSetpoint;
use scheduling::bounded_log::BoundedLog;
use scheduling::{ReleaseRecord, ScheduleError, ScheduleTable, TaskId, TaskSet, TaskSpec};

/// Task ids of the built-in tasks in the schedule table; a user's tasks follow.
pub const POSITION_TASK: TaskId = 0;
pub const ATTITUDE_TASK: TaskId = 1;
/// With an estimator in the plan: the attitude and the position estimator; a user's tasks follow.
pub const ESTIMATOR_TASK: TaskId = 2;
pub const POSITION_ESTIMATOR_TASK: TaskId = 3;

/// A user's own task: its name, when it is released, the signals it reads and writes (tuples of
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

/// What changes in a flight from the built-in one: a position law of the user's, an attitude
/// law of the user's, and tasks of the user's. Given the flight's plan, each makes fresh values
/// for every run.
pub trait Customisation: Send + Sync {
    /// The position law, instead of the plan's NTSMC or SMC (`None`: the plan's).
    fn position_law(&self, _plan: &FlightPlan) -> Option<Box<dyn PositionLaw>> {
        None
    }
    /// The attitude law, instead of the plan's cascade PID (`None`: the plan's).
    fn attitude_law(&self, _plan: &FlightPlan) -> Option<Box<dyn AttitudeLaw>> {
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

/// The built-in tasks' declarations, from their releases: position and attitude, then the
/// estimators' where there are.
fn built_in(position: Release, attitude: Release, estimators: Option<(Release, Release)>) -> Vec<Declared> {
    let estimated = estimators.is_some();
    let mut tasks = vec![
        Declared {
            name: "position",
            release: position,
            reads: if estimated { <(State, Reference, PositionEstimate)>::names() } else { <(State, Reference)>::names() },
            writes: <(Setpoint,)>::names(),
        },
        Declared {
            name: "attitude",
            release: attitude,
            reads: if estimated { <(State, Setpoint, Estimate)>::names() } else { <(State, Setpoint)>::names() },
            writes: <(Command,)>::names(),
        },
    ];
    if let Some((attitude, position)) = estimators {
        tasks.push(Declared { name: "estimator", release: attitude, reads: <(State, Reference)>::names(), writes: <(Estimate,)>::names() });
        tasks.push(Declared { name: "position-estimator", release: position, reads: <(State, Estimate)>::names(), writes: <(PositionEstimate,)>::names() });
    }
    tasks
}

/// The estimators' releases in `plan`, if it has an estimator.
fn estimator_releases(plan: &FlightPlan) -> Option<(Release, Release)> {
    plan.estimator.map(|e| (e.attitude_release, e.position_release))
}

/// The schedule of `plan`'s built-in tasks and `custom`'s, validated, without flying anything:
/// what a configuration or a user's task set is checked by before any work.
pub fn schedule_of(plan: &FlightPlan, custom: &dyn Customisation) -> Result<ScheduleTable, TaskSetError> {
    let c = &plan.control;
    let mut declared = built_in(c.position_release, c.attitude_release, estimator_releases(plan));
    declared.extend(custom.tasks(plan).iter().map(|t| t.0.declared()));
    table_of(plan.minor_us(), &declared)
}

/// The flight's tasks, their failsafe and monitor, and what they counted.
pub struct FlightTasks<S> {
    position: Box<dyn PositionLaw>,
    timeline: Timeline,
    attitude: AttitudeCore,
    user: Vec<UserTask>,
    user_seen: Vec<Seen>,
    /// The newest value of each signal a user's task writes.
    user_signals: Vec<Slot>,
    position_release: Release,
    attitude_release: Release,
    estimators: Option<(Release, Release)>,
    /// The estimators' state: `Some` exactly where `estimators` is.
    estimation: Option<Estimation>,
    estimator_seen: Seen,
    /// When the plant published the state the attitude estimator last stepped on.
    estimated_state_published_ns: u64,
    minor_us: u32,
    pub failsafe: Failsafe,
    faults: DataFaults,
    /// The rotor speed that holds the vehicle's weight (rad/s): what [`DataFault::HoverCommands`]
    /// sends.
    hover: f64,
    /// Real time: each release's timing feeds the failsafe's miss counter (never in virtual time,
    /// where wall time must not change the flight).
    count_misses: bool,
    misses: (u32, u32),
    position_input: Option<StateSample>,
    attitude_input: Option<StateSample>,
    /// The position task's newest setpoint, not yet taken by the attitude task: handed over in
    /// the task set, not through the world (which only publishes it), so no transport is on the
    /// path between the two tasks.
    new_setpoint: Option<AttitudeSetpoint>,
    position_seen: Seen,
    attitude_seen: Seen,
    last: LastOutputs,
    disturbance_lost_noted: bool,
    monitor: Monitor<S>,
    pub stats: FlightStats,
}

impl<S> std::fmt::Debug for FlightTasks<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FlightTasks").field("position", &self.position.name()).field("user_tasks", &self.user.len()).finish()
    }
}

impl<S: FlightSink> FlightTasks<S> {
    /// The task set of `plan` with `custom`'s changes, recording into `sink`; data faults
    /// `faults`; `count_misses` in real time.
    pub fn new(plan: &FlightPlan, custom: &dyn Customisation, sink: S, faults: DataFaults, count_misses: bool) -> Self {
        let timeline = Timeline { reference: plan.scenario.reference, dt: plan.tick_s };
        let user = custom.tasks(plan);
        let hover = plan.vehicle.airframe.hover_rotor_speed();
        Self {
            position: custom.position_law(plan).unwrap_or_else(|| Box::new(plan.control.position)),
            timeline,
            attitude: AttitudeCore::new(custom.attitude_law(plan).unwrap_or_else(|| Box::new(plan.control.attitude.clone())), plan.control.mixer, plan.hover_thrust()),
            user_seen: vec![Seen::default(); user.len()],
            user_signals: user.iter().flat_map(|t| t.0.slots()).collect(),
            user,
            position_release: plan.control.position_release,
            attitude_release: plan.control.attitude_release,
            estimators: estimator_releases(plan),
            estimation: plan.estimator.map(|e| Estimation::new(&e, plan.tick_s, plan.scenario.start)),
            estimator_seen: Seen::default(),
            estimated_state_published_ns: 0,
            minor_us: plan.minor_us(),
            failsafe: Failsafe::new(plan.failsafe, [hover; 4]),
            faults,
            hover,
            count_misses,
            misses: (0, 0),
            position_input: None,
            new_setpoint: None,
            attitude_input: None,
            position_seen: Seen::default(),
            attitude_seen: Seen::default(),
            last: LastOutputs::default(),
            disturbance_lost_noted: false,
            monitor: Monitor::new(sink, timeline),
            stats: FlightStats::default(),
        }
    }

    /// The schedule of every task, validated (see the module header).
    pub fn table(&self) -> Result<ScheduleTable, TaskSetError> {
        let mut declared = built_in(self.position_release, self.attitude_release, self.estimators);
        declared.extend(self.user.iter().map(|t| t.0.declared()));
        table_of(self.minor_us, &declared)
    }

    /// The estimators, where the flight has them.
    pub fn estimation(&self) -> Option<&Estimation> {
        self.estimation.as_ref()
    }

    /// How many of the table's tasks are built in (a user's follow).
    fn built_ins(&self) -> usize {
        if self.estimators.is_some() { 4 } else { 2 }
    }

    /// The position law's name.
    pub fn position_law(&self) -> &'static str {
        self.position.name()
    }

    /// The attitude law's name.
    pub fn attitude_law(&self) -> &'static str {
        self.attitude.law()
    }

    /// The user's tasks' findings, by task.
    pub fn task_figures(&self) -> Vec<(&'static str, Vec<(&'static str, f64)>)> {
        self.user.iter().map(|t| (t.0.name(), t.0.figures())).collect()
    }

    /// Keeps the first `capacity` states the monitor sees, for a run's trace.
    pub fn keep_states(&mut self, capacity: usize) {
        self.monitor.keep_states(capacity);
    }

    /// The sink, the statistics and the states kept, once the flight is over.
    pub fn into_parts(self) -> (S, FlightStats, Failsafe, BoundedLog<StateSeen>) {
        let (sink, states) = self.monitor.into_parts();
        (sink, self.stats, self.failsafe, states)
    }

    /// `s` as a task reads it at `frame`: with a NaN in its position where that fault acts.
    fn input(&self, mut s: StateSample, frame: u64) -> StateSample {
        if self.faults.active(DataFault::NanState, frame) {
            s.state.position.x = f64::NAN;
        }
        s
    }

    fn run_position<Io: FlightIo>(&mut self, frame: u64, io: &mut Io) {
        if let Some(s) = io.newest_state(&mut self.position_seen) {
            self.position_input = Some(self.input(s, frame));
        }
        let Some(input) = self.position_input else { return };
        // A state that cannot be flown on leaves the last setpoint in force; the attitude task's
        // failsafe check reports it.
        if !input.flight_values().iter().chain(&input.attitude_xyzw()).all(|v| v.is_finite()) {
            return;
        }
        let reference = self.timeline.reference_at(input.cycle);
        let state = self.estimation.as_ref().map_or(input.state, |e| e.position_view(&input.state, input.cycle));
        let output = self.position.step(&state, &reference);
        let seq = self.stats.position_outputs;
        self.stats.position_outputs += 1;
        let sample = SetpointSample { seq, cycle: input.cycle, time_ns: input.time_ns, state_published_ns: input.published_ns, published_ns: io.now_ns(), output, reference };
        if !io.publish_setpoint(&sample) {
            self.stats.send_failures += 1;
        }
        self.new_setpoint = Some(output.setpoint);
        self.last.position = Some((input.cycle, output));
    }

    fn run_attitude<Io: FlightIo>(&mut self, frame: u64, io: &mut Io) {
        match io.newest_state(&mut self.attitude_seen) {
            Some(s) => self.attitude_input = Some(self.input(s, frame)),
            None => self.stats.stale_inputs += 1,
        }
        if let Some(sp) = self.new_setpoint.take() {
            self.attitude.set_setpoint(sp);
        }
        let (missed, on_time) = std::mem::take(&mut self.misses);
        for _ in 0..missed {
            self.failsafe.note_release(true, frame);
        }
        for _ in 0..on_time {
            self.failsafe.note_release(false, frame);
        }
        let Some(input) = self.attitude_input else { return };
        let flyable = self.failsafe.check_state(frame, input.cycle, &input.flight_values(), input.attitude_xyzw());
        let state = self.estimation.as_ref().map_or(input.state, |e| e.attitude_view(&input.state));
        let mut mix = flyable.then(|| self.attitude.step(&state));
        if let Some(m) = &mut mix
            && self.faults.active(DataFault::NanCommand, frame)
        {
            m.rotor_speeds = [f64::NAN; 4];
        }
        let mut rotor_speeds = self.failsafe.command(frame, mix.map(|m| m.rotor_speeds));
        if self.faults.active(DataFault::HoverCommands, frame) && self.failsafe.acting().is_none() {
            rotor_speeds = [self.hover; 4];
        }
        let saturated = mix.is_some_and(|m| m.saturated);
        if self.failsafe.trip().is_some() {
            self.stats.failsafe_commands += 1;
        }
        if !rotor_speeds.iter().all(|w| w.is_finite()) {
            self.stats.non_finite_commands_sent += 1;
        }
        let published_ns = io.now_ns();
        self.stats.state_to_command.record(published_ns.saturating_sub(input.published_ns));
        let command = CommandSample { seq: self.stats.commands, cycle: input.cycle, state_published_ns: input.published_ns, published_ns, rotor_speeds, saturated };
        if !self.faults.active(DataFault::DropCommands, frame) {
            self.stats.commands += 1;
            if !io.send_command(&command) {
                self.stats.send_failures += 1;
            }
        }
        self.last.command = Some(SentCommand { cycle: input.cycle, rotor_speeds, saturated, setpoint: *self.attitude.setpoint(), failsafe: self.failsafe.acting() });
    }

    fn run_estimator<Io: FlightIo>(&mut self, task: TaskId, frame: u64, io: &mut Io) {
        let before = self.last.estimate;
        if task == POSITION_ESTIMATOR_TASK {
            if let Some(estimation) = self.estimation.as_mut() {
                estimation.position_step();
                self.last.estimate = estimation.estimate();
            }
        } else if let Some(s) = io.newest_state(&mut self.estimator_seen) {
            let s = self.input(s, frame);
            // The acceleration the vehicle is meant to have: the reference's at the state's tick.
            // Not the position law's command (it grows with the error it corrects, and an
            // attitude error then feeds itself) nor the position estimate's (it comes from this
            // very attitude).
            let meant = self.timeline.reference_at(s.cycle).acceleration;
            if let Some(estimation) = self.estimation.as_mut() {
                estimation.attitude_step(&s, Some(meant));
                self.last.estimate = estimation.estimate();
            }
            if self.last.estimate.map(|e| e.attitude_cycle) != before.map(|e| e.attitude_cycle) {
                self.estimated_state_published_ns = s.published_ns;
            }
        }
        if let Some(e) = self.last.estimate.filter(|e| Some(*e) != before) {
            io.publish_estimate(&e, self.estimated_state_published_ns);
        }
    }

    fn run_user<Io: FlightIo>(&mut self, index: usize, frame: u64, io: &mut Io) {
        let signals = FrameSignals {
            frame,
            t: self.timeline.time_of(frame),
            states: io,
            seen: &mut self.user_seen[index],
            reference: self.timeline.reference_at(frame),
            setpoint: *self.attitude.setpoint(),
            command: self.last.command.map(|c| c.rotor_speeds),
            estimate: self.last.estimate,
            slots: &mut self.user_signals,
        };
        self.user[index].0.run_in(signals);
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
        match task {
            POSITION_TASK => self.run_position(frame, io),
            ATTITUDE_TASK => self.run_attitude(frame, io),
            ESTIMATOR_TASK | POSITION_ESTIMATOR_TASK if self.estimators.is_some() => self.run_estimator(task, frame, io),
            user => self.run_user(user - self.built_ins(), frame, io),
        }
    }

    fn end_frame(&mut self, frame: u64, io: &mut Io) -> Result<(), Io::Stop> {
        self.monitor.drain(io, frame, &self.last, &mut self.failsafe, &mut self.stats);
        let world = io.end_frame(frame);
        if !self.disturbance_lost_noted
            && let Some(cycle) = io.disturbance_lost_at()
        {
            self.disturbance_lost_noted = true;
            self.failsafe.raise(Cause::DisturbanceLost, cycle);
        }
        world
    }

    /// A participant lost ends the run: the failsafe's own trip, at the cycle of the loss.
    fn stopped(&mut self, _frame: u64, stop: &Io::Stop, io: &mut Io) {
        if let Some(cycle) = io.lost_at(stop) {
            self.failsafe.raise(Cause::ParticipantLost, cycle);
        }
    }

    #[inline]
    fn timed(&mut self, records: &[ReleaseRecord]) {
        if self.count_misses {
            for r in records {
                if r.late() {
                    self.misses.0 = self.misses.0.saturating_add(1);
                } else {
                    self.misses.1 = self.misses.1.saturating_add(1);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn release(every: u32, order: u8) -> Release {
        Release { period: crate::plan::Period::Frames(every), deadline_us: 500, order, budget_us: 50 }
    }

    fn declared(name: &'static str, every: u32, order: u8, reads: &[&'static str], writes: &[&'static str]) -> Declared {
        Declared { name, release: release(every, order), reads: reads.to_vec(), writes: writes.to_vec() }
    }

    fn built_in() -> Vec<Declared> {
        super::built_in(release(5, 10), release(1, 20), None)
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
