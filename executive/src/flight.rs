//! The in-process lockstep loop: the reference answer.
//!
//! One tick is one attitude period. Its order, written once here, is what every other way of
//! running (the multi-process executive included) must reproduce bit for bit:
//!
//! 1. on a disturbance tick, draw the next disturbance (held until the next draw);
//! 2. read the plant state at `t = n·dt` and sample the reference at `t`;
//! 3. on a position tick, run the position task (it runs before attitude, so attitude uses the
//!    fresh setpoint);
//! 4. run the attitude task and the mixer;
//! 5. report the tick to the sink;
//! 6. integrate the plant over `dt` with the disturbance held and the rotor command taking
//!    effect `actuation_delay_s` into the tick (the previous one holds until then; 0 with
//!    `plant.actuation = "latest"`).
//!
//! After the last tick the sink sees the final state. No wall clock enters; nothing allocates.

use crate::failsafe::Action;
use crate::plan::Plan;
use controllers::{
    AttitudeController, AttitudeSetpoint, Mixer, MixerOutput, PositionController, PositionOutput, RefSample, Reference,
};
use plant::{DisturbanceModel, PlantState, Quadrotor, Vec3};

/// What the controllers did on one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Control {
    /// The position task's output, on the ticks where it ran.
    pub position: Option<PositionOutput>,
    /// The setpoint the attitude task flew (the latest position output).
    pub setpoint: AttitudeSetpoint,
    pub rotor_command: [f64; 4],
    pub mixer_saturated: bool,
    /// Disturbance acceleration held over this tick (m/s², NED).
    pub disturbance: Vec3,
    /// What the failsafe did with this tick's command (a multi-process run's; never in-process).
    pub failsafe: Option<Action>,
}

/// One observation of the run: the state at `t`, and (except after the last tick) what the
/// controllers did with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<'a> {
    pub tick: u64,
    pub t: f64,
    pub state: &'a PlantState,
    pub reference: &'a RefSample,
    pub control: Option<&'a Control>,
}

/// Receives every sample of a run, in order. Implementations must not allocate per sample.
pub trait FlightSink {
    fn record(&mut self, sample: &Sample<'_>);
}

impl<A: FlightSink, B: FlightSink> FlightSink for (A, B) {
    fn record(&mut self, sample: &Sample<'_>) {
        self.0.record(sample);
        self.1.record(sample);
    }
}

impl<S: FlightSink + ?Sized> FlightSink for &mut S {
    fn record(&mut self, sample: &Sample<'_>) {
        (**self).record(sample);
    }
}

/// The position task's computation: the reference at the state's time, then the law.
#[derive(Debug, Clone)]
pub struct PositionCore {
    controller: PositionController,
    reference: Reference,
    dt: f64,
}

impl PositionCore {
    pub fn new(plan: &Plan) -> Self {
        Self { controller: plan.position, reference: plan.scenario.reference, dt: plan.tick_s }
    }

    /// Run time of cycle `cycle`, the one formula every way of running uses.
    #[inline]
    pub fn time_of(&self, cycle: u64) -> f64 {
        cycle as f64 * self.dt
    }

    #[inline]
    pub fn reference_at(&self, cycle: u64) -> RefSample {
        self.reference.sample(self.time_of(cycle))
    }

    #[inline]
    pub fn step(&self, state: &PlantState, reference: &RefSample) -> PositionOutput {
        self.controller.step(&state.position, &state.velocity, reference)
    }
}

/// The attitude task's computation: cascade PID on the latest setpoint, then the mixer. Holds
/// the integrators and whether the last mix saturated (which freezes them).
#[derive(Debug, Clone)]
pub struct AttitudeCore {
    attitude: AttitudeController,
    mixer: Mixer,
    setpoint: AttitudeSetpoint,
    saturated: bool,
}

impl AttitudeCore {
    pub fn new(plan: &Plan) -> Self {
        Self {
            attitude: plan.attitude.clone(),
            mixer: plan.mixer,
            // Hover until the first position step (which runs on tick 0).
            setpoint: AttitudeSetpoint { thrust: plan.airframe.mass * plan.airframe.gravity, ..Default::default() },
            saturated: false,
        }
    }

    #[inline]
    pub fn set_setpoint(&mut self, setpoint: AttitudeSetpoint) {
        self.setpoint = setpoint;
    }

    pub fn setpoint(&self) -> &AttitudeSetpoint {
        &self.setpoint
    }

    #[inline]
    pub fn step(&mut self, state: &PlantState) -> MixerOutput {
        let torque = self.attitude.step(&state.attitude, &state.body_rates, &self.setpoint, !self.saturated);
        let mix = self.mixer.mix(self.setpoint.thrust, &torque);
        self.saturated = mix.saturated;
        mix
    }
}

/// A run in progress.
#[derive(Debug, Clone)]
pub struct Flight {
    position: PositionCore,
    attitude: AttitudeCore,
    plant: Quadrotor,
    disturbance: Option<DisturbanceModel>,
    held_disturbance: Vec3,
    /// The command in force at the start of the tick (the previous tick's), until the actuation
    /// delay has passed; the plant's ESCs start at hover, as the plant process's do.
    applied: [f64; 4],
    actuation_delay_s: f64,
    tick: u64,
    ticks: u64,
    dt: f64,
    position_every: u64,
    disturbance_every: u64,
}

impl Flight {
    pub fn new(plan: &Plan) -> Self {
        let start = PlantState::hovering_at(plan.scenario.start, &plan.airframe);
        let d = &plan.disturbance;
        Self {
            position: PositionCore::new(plan),
            attitude: AttitudeCore::new(plan),
            plant: Quadrotor::new(plan.airframe, start, plan.integration_step_s),
            disturbance: d.enabled.then(|| DisturbanceModel::new(d.seed, d.amplitude)),
            held_disturbance: Vec3::zeros(),
            applied: [plan.airframe.hover_rotor_speed(); 4],
            actuation_delay_s: plan.actuation_delay_s,
            tick: 0,
            ticks: plan.scenario.ticks,
            dt: plan.tick_s,
            position_every: u64::from(plan.position_every),
            disturbance_every: u64::from(d.hold_ticks),
        }
    }

    /// Ticks run so far.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    pub fn is_done(&self) -> bool {
        self.tick >= self.ticks
    }

    pub fn state(&self) -> &PlantState {
        self.plant.state()
    }

    /// Runs one tick (steps 1–6 of the module header). Returns false once the run is over.
    pub fn step(&mut self, sink: &mut impl FlightSink) -> bool {
        if self.is_done() {
            return false;
        }
        let n = self.tick;
        if let Some(model) = &mut self.disturbance
            && n % self.disturbance_every == 0
        {
            self.held_disturbance = model.draw();
        }
        let t = self.position.time_of(n);
        let state = *self.plant.state();
        let reference = self.position.reference_at(n);
        let position = (n % self.position_every == 0).then(|| self.position.step(&state, &reference));
        if let Some(out) = &position {
            self.attitude.set_setpoint(out.setpoint);
        }
        let mix = self.attitude.step(&state);
        let control = Control {
            position,
            setpoint: *self.attitude.setpoint(),
            rotor_command: mix.rotor_speeds,
            mixer_saturated: mix.saturated,
            disturbance: self.held_disturbance,
            failsafe: None,
        };
        sink.record(&Sample { tick: n, t, state: &state, reference: &reference, control: Some(&control) });
        self.plant.step_switching(&self.applied, &mix.rotor_speeds, &self.held_disturbance, self.actuation_delay_s, self.dt);
        self.applied = mix.rotor_speeds;
        self.tick += 1;
        if self.is_done() {
            let reference = self.position.reference_at(self.tick);
            let t = self.position.time_of(self.tick);
            sink.record(&Sample { tick: self.tick, t, state: self.plant.state(), reference: &reference, control: None });
        }
        true
    }

    /// Runs to the end.
    pub fn run(&mut self, sink: &mut impl FlightSink) {
        while self.step(sink) {}
    }
}
