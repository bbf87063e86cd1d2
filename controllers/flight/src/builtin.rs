//! The built-in tasks, each a [`Task`] like a user's, declaring the signals it reads and writes:
//!
//! | task | reads | writes |
//! |---|---|---|
//! | `position` | state, reference (and the position estimate, where one is written) | setpoint |
//! | `attitude` | state, setpoint (and the estimate, where the plan has one) | command |
//! | `estimator` | state, reference | estimate |
//! | `position-estimator` | state, estimate | position estimate |
//!
//! Beyond their signals they put out what leaves the flight through [`Shared`]: the position
//! task publishes its output, the attitude task's mix passes the failsafe's guard to the
//! rotors, the estimators publish their belief and share the ring between them.
//!
//! A task that flies on an estimate or on the truth is one type with two declarations
//! (`ESTIMATED`), so what it reads is fixed when the task set is made.

use crate::cores::{AttitudeCore, PositionLaw};
use crate::estimation::{attitude_view, position_view};
use crate::io::StateSample;
use crate::plan::Release;
use crate::signals::{Command, Cx, Estimate, PositionEstimate, Reference, Setpoint, State};
use crate::tasks::Task;
use controllers::{AttitudeSetpoint, RefSample};
use plant::PlantState;

/// The position task: the position law on the newest state (or, with nothing new, the last one
/// again), the reference at that state's tick; the setpoint for the attitude task.
pub struct PositionTask<const ESTIMATED: bool> {
    pub(crate) law: Box<dyn PositionLaw>,
    pub(crate) release: Release,
    pub(crate) input: Option<StateSample>,
}

impl<const ESTIMATED: bool> PositionTask<ESTIMATED> {
    /// The newest state, kept; `None` where none has come or it cannot be flown on (the last
    /// setpoint stays in force, and the attitude task's failsafe check reports it).
    fn input(&mut self, new: Option<StateSample>) -> Option<StateSample> {
        if new.is_some() {
            self.input = new;
        }
        self.input.filter(|s| s.flight_values().iter().chain(&s.attitude_xyzw()).all(|v| v.is_finite()))
    }

    /// The law's step on `input`, flown as `state`, published: the setpoint to write.
    fn step<R, W>(&mut self, cx: &mut Cx<'_, R, W>, input: StateSample, state: PlantState, reference: RefSample) -> AttitudeSetpoint {
        let output = self.law.step(&state, &reference);
        let (shared, world) = cx.shared();
        shared.publish_position(world, &input, output, reference);
        output.setpoint
    }
}

impl Task for PositionTask<false> {
    type Reads = (State, Reference);
    type Writes = (Setpoint,);
    fn name(&self) -> &'static str {
        "position"
    }
    fn release(&self) -> Release {
        self.release
    }
    #[inline]
    fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
        let Some(input) = self.input(cx.read(State)) else { return };
        let reference = cx.reference_at(input.cycle);
        let setpoint = self.step(cx, input, input.state, reference);
        cx.write(Setpoint, setpoint);
    }
}

impl Task for PositionTask<true> {
    type Reads = (State, Reference, PositionEstimate);
    type Writes = (Setpoint,);
    fn name(&self) -> &'static str {
        "position"
    }
    fn release(&self) -> Release {
        self.release
    }
    #[inline]
    fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
        let Some(input) = self.input(cx.read(State)) else { return };
        let reference = cx.reference_at(input.cycle);
        let state = position_view(&input.state, input.cycle, cx.read(PositionEstimate), cx.tick_s());
        let setpoint = self.step(cx, input, state, reference);
        cx.write(Setpoint, setpoint);
    }
}

/// The attitude task: the attitude law and the mixer on the newest state and setpoint, the mix
/// through the failsafe to the rotors.
pub struct AttitudeTask<const ESTIMATED: bool> {
    pub(crate) core: AttitudeCore,
    pub(crate) release: Release,
    pub(crate) input: Option<StateSample>,
}

impl<const ESTIMATED: bool> AttitudeTask<ESTIMATED> {
    /// The newest state and setpoint taken, the miss counter fed: the input to fly on, if any.
    fn take<R, W>(&mut self, cx: &mut Cx<'_, R, W>, new: Option<StateSample>, setpoint: Option<AttitudeSetpoint>) -> Option<StateSample> {
        let frame = cx.frame();
        let (shared, _) = cx.shared();
        match new {
            Some(s) => self.input = Some(s),
            None => shared.stats.stale_inputs += 1,
        }
        if let Some(sp) = setpoint {
            self.core.set_setpoint(sp);
        }
        shared.feed_misses(frame);
        self.input
    }

    /// The command for `input`, flown as `state`, sent through the guard: the rotor speeds that
    /// left, to write.
    fn send<R, W>(&mut self, cx: &mut Cx<'_, R, W>, input: StateSample, flyable: bool, state: PlantState) -> [f64; 4] {
        let mix = flyable.then(|| self.core.step(&state));
        let frame = cx.frame();
        let (shared, world) = cx.shared();
        shared.send_command(world, frame, &input, mix, *self.core.setpoint())
    }
}

impl Task for AttitudeTask<false> {
    type Reads = (State, Setpoint);
    type Writes = (Command,);
    fn name(&self) -> &'static str {
        "attitude"
    }
    fn release(&self) -> Release {
        self.release
    }
    #[inline]
    fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
        let (new, setpoint) = (cx.read(State), cx.read(Setpoint));
        let Some(input) = self.take(cx, new, setpoint) else { return };
        let frame = cx.frame();
        let flyable = cx.shared().0.admit(frame, &input);
        let sent = self.send(cx, input, flyable, input.state);
        cx.write(Command, sent);
    }
}

impl Task for AttitudeTask<true> {
    type Reads = (State, Setpoint, Estimate);
    type Writes = (Command,);
    fn name(&self) -> &'static str {
        "attitude"
    }
    fn release(&self) -> Release {
        self.release
    }
    #[inline]
    fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
        let (new, setpoint) = (cx.read(State), cx.read(Setpoint));
        let Some(input) = self.take(cx, new, setpoint) else { return };
        let frame = cx.frame();
        let flyable = cx.shared().0.admit(frame, &input);
        let state = attitude_view(&input.state, cx.read(Estimate));
        let sent = self.send(cx, input, flyable, state);
        cx.write(Command, sent);
    }
}

/// The attitude estimator: the Mahony filter on each new IMU sample.
pub struct AttitudeEstimatorTask {
    pub(crate) release: Release,
}

impl Task for AttitudeEstimatorTask {
    type Reads = (State, Reference);
    type Writes = (Estimate,);
    fn name(&self) -> &'static str {
        "estimator"
    }
    fn release(&self) -> Release {
        self.release
    }
    #[inline]
    fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
        let new = cx.read(State);
        // The acceleration the vehicle is meant to have: the reference's at the state's tick.
        // Not the position law's command (it grows with the error it corrects, and an attitude
        // error then feeds itself) nor the position estimate's (it comes from this very
        // attitude).
        let meant = new.map(|s| cx.reference_at(s.cycle).acceleration);
        let (shared, world) = cx.shared();
        let before = shared.last.estimate;
        if let (Some(s), Some(estimation)) = (new, shared.estimation.as_mut()) {
            estimation.attitude_step(&s, meant);
            shared.last.estimate = estimation.estimate();
            if shared.last.estimate.map(|e| e.attitude_cycle) != before.map(|e| e.attitude_cycle) {
                shared.estimated_state_published_ns = s.published_ns;
            }
        }
        shared.publish_estimate(world, before);
        if let Some(e) = shared.last.estimate.filter(|e| Some(*e) != before) {
            cx.write(Estimate, e);
        }
    }
}

/// The position estimator: the Kalman filter over every tick the attitude estimator kept.
pub struct PositionEstimatorTask {
    pub(crate) release: Release,
}

impl Task for PositionEstimatorTask {
    type Reads = (State, Estimate);
    type Writes = (PositionEstimate,);
    fn name(&self) -> &'static str {
        "position-estimator"
    }
    fn release(&self) -> Release {
        self.release
    }
    #[inline]
    fn run(&mut self, cx: &mut Cx<'_, Self::Reads, Self::Writes>) {
        let (shared, world) = cx.shared();
        let before = shared.last.estimate;
        if let Some(estimation) = shared.estimation.as_mut() {
            estimation.position_step();
            shared.last.estimate = estimation.estimate();
        }
        shared.publish_estimate(world, before);
        if let Some(belief) = shared.last.estimate.filter(|e| Some(*e) != before).and_then(|e| e.position_belief()) {
            cx.write(PositionEstimate, belief);
        }
    }
}
