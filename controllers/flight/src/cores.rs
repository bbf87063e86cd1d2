//! The control cores the tasks delegate to, fed the same values whichever way the flight runs:
//! the position law (the reference at the state's time, then the law), and the attitude core
//! (the attitude law on the latest setpoint, then the mixer).
//!
//! The laws and the mixer are traits, so a user's own replaces the built-in NTSMC/SMC, the
//! cascade PID or the X mixer without touching the task set: the position law takes the state
//! and the reference and returns the setpoint for the attitude task; the attitude law takes the
//! state and that setpoint and returns the body torque; the mixer shares the thrust and the
//! torque among the rotors.

use controllers::{AttitudeController, AttitudeSetpoint, Mixer, MixerOutput, PositionController, PositionOutput, RefSample, Reference, Vec3};
use plant::PlantState;

/// A position controller: the state and the reference in, the attitude setpoint (and what it
/// came from) out. Called at the position task's rate; no I/O, no clock, no allocation.
pub trait PositionLaw: Send {
    /// Its name in reports.
    fn name(&self) -> &'static str;
    fn step(&mut self, state: &PlantState, reference: &RefSample) -> PositionOutput;
}

impl PositionLaw for PositionController {
    fn name(&self) -> &'static str {
        match self.law {
            controllers::PositionLaw::Ntsmc(_) => "ntsmc",
            controllers::PositionLaw::Smc(_) => "smc",
        }
    }

    #[inline]
    fn step(&mut self, state: &PlantState, reference: &RefSample) -> PositionOutput {
        PositionController::step(self, &state.position, &state.velocity, reference)
    }
}

/// An attitude controller: the state and the setpoint in, the body torque (N·m, body FRD) out.
/// Called at the attitude task's rate; no I/O, no clock, no allocation. `saturated`: the last mix
/// saturated a rotor (a law with integrators holds them).
pub trait AttitudeLaw: Send {
    /// Its name in reports.
    fn name(&self) -> &'static str;
    fn step(&mut self, state: &PlantState, setpoint: &AttitudeSetpoint, saturated: bool) -> Vec3;
}

impl AttitudeLaw for AttitudeController {
    fn name(&self) -> &'static str {
        "cascade-pid"
    }

    #[inline]
    fn step(&mut self, state: &PlantState, setpoint: &AttitudeSetpoint, saturated: bool) -> Vec3 {
        AttitudeController::step(self, &state.attitude, &state.body_rates, setpoint, !saturated)
    }
}

/// A mixer: the collective thrust (N) and the body torque (N·m, body FRD) in, the four rotor
/// speeds (rad/s) out, and whether it had to saturate one. Called by the attitude task after its
/// law; no I/O, no clock, no allocation.
pub trait MixerLaw: Send {
    /// Its name in reports.
    fn name(&self) -> &'static str;
    fn mix(&mut self, thrust: f64, torque: &Vec3) -> MixerOutput;
}

impl MixerLaw for Mixer {
    fn name(&self) -> &'static str {
        "x-quad"
    }

    #[inline]
    fn mix(&mut self, thrust: f64, torque: &Vec3) -> MixerOutput {
        Mixer::mix(self, thrust, torque)
    }
}

/// The run time of each cycle and the reference at it: the one formula every way of running uses.
#[derive(Debug, Clone, Copy)]
pub struct Timeline {
    pub reference: Reference,
    pub dt: f64,
}

impl Timeline {
    /// Run time of cycle `cycle`.
    #[inline]
    pub fn time_of(&self, cycle: u64) -> f64 {
        cycle as f64 * self.dt
    }

    #[inline]
    pub fn reference_at(&self, cycle: u64) -> RefSample {
        self.reference.sample(self.time_of(cycle))
    }
}

/// The attitude task's computation: the attitude law on the latest setpoint, then the mixer.
/// Holds whether the last mix saturated (which freezes the cascade PID's integrators).
pub struct AttitudeCore {
    attitude: Box<dyn AttitudeLaw>,
    mixer: Box<dyn MixerLaw>,
    setpoint: AttitudeSetpoint,
    saturated: bool,
}

impl std::fmt::Debug for AttitudeCore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AttitudeCore").field("law", &self.attitude.name()).field("mixer", &self.mixer.name()).field("setpoint", &self.setpoint).finish()
    }
}

impl AttitudeCore {
    /// Hovering (the setpoint `hover_thrust`, level) until the first position step, which runs
    /// on tick 0.
    pub fn new(attitude: Box<dyn AttitudeLaw>, mixer: Box<dyn MixerLaw>, hover_thrust: f64) -> Self {
        Self { attitude, mixer, setpoint: AttitudeSetpoint { thrust: hover_thrust, ..Default::default() }, saturated: false }
    }

    #[inline]
    pub fn set_setpoint(&mut self, setpoint: AttitudeSetpoint) {
        self.setpoint = setpoint;
    }

    pub fn setpoint(&self) -> &AttitudeSetpoint {
        &self.setpoint
    }

    /// The attitude law's name.
    pub fn law(&self) -> &'static str {
        self.attitude.name()
    }

    /// The mixer's name.
    pub fn mixer(&self) -> &'static str {
        self.mixer.name()
    }

    #[inline]
    pub fn step(&mut self, state: &PlantState) -> MixerOutput {
        let torque = self.attitude.step(state, &self.setpoint, self.saturated);
        let mix = self.mixer.mix(self.setpoint.thrust, &torque);
        self.saturated = mix.saturated;
        mix
    }
}
