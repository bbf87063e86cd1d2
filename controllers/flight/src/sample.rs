//! One observation of a flight, as the sinks receive it: the state at a tick, the reference at
//! that tick, and what the controllers and the failsafe did with the state. Built in one place,
//! the monitor ([`crate::monitor`]), whichever way the flight is run.

use crate::estimation::Estimate;
use crate::failsafe::Action;
use controllers::{AttitudeSetpoint, PositionOutput, RefSample};
use plant::sensors::SensorReadings;
use plant::{PlantState, Vec3};

/// What the controllers did on one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Control {
    /// The position task's output, on the ticks where it ran.
    pub position: Option<PositionOutput>,
    /// The setpoint the attitude task flew (the latest position output).
    pub setpoint: AttitudeSetpoint,
    /// The rotor speeds sent (rad/s), whether the mixer saturated, and what the failsafe did
    /// with the computed command (`None`: it passed it through).
    pub rotor_command: [f64; 4],
    pub mixer_saturated: bool,
    pub failsafe: Option<Action>,
    /// Disturbance acceleration in force over this tick (m/s², NED).
    pub disturbance: Vec3,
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
    /// What the sensors read at this state, and the estimators' belief after its frame (`None`:
    /// no sensors, no estimator).
    pub sensors: Option<&'a SensorReadings>,
    pub estimate: Option<&'a Estimate>,
}

/// Receives every sample of a run, in order. Implementations must not allocate per sample.
pub trait FlightSink {
    fn record(&mut self, sample: &Sample<'_>);
    /// The trajectory digest so far, and the states it hashed, where this sink keeps one.
    fn digest_so_far(&self) -> Option<(u64, [u8; 32])> {
        None
    }
}

impl<A: FlightSink, B: FlightSink> FlightSink for (A, B) {
    fn record(&mut self, sample: &Sample<'_>) {
        self.0.record(sample);
        self.1.record(sample);
    }
    fn digest_so_far(&self) -> Option<(u64, [u8; 32])> {
        self.0.digest_so_far().or_else(|| self.1.digest_so_far())
    }
}

impl<S: FlightSink + ?Sized> FlightSink for &mut S {
    fn record(&mut self, sample: &Sample<'_>) {
        (**self).record(sample);
    }
    fn digest_so_far(&self) -> Option<(u64, [u8; 32])> {
        (**self).digest_so_far()
    }
}

/// A sink that may be left out (`None`: it sees nothing).
impl<S: FlightSink> FlightSink for Option<S> {
    fn record(&mut self, sample: &Sample<'_>) {
        if let Some(s) = self {
            s.record(sample);
        }
    }
}

/// A sink that keeps nothing.
impl FlightSink for () {
    fn record(&mut self, _: &Sample<'_>) {}
}
