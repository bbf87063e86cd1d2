//! What a flight needs to be flown, typed and validated by whoever built it (the executive's
//! plan): the vehicle, the tick, the scenario, the control laws, the disturbance, the built-in
//! tasks' timing and the failsafe's limits. Plain values: no configuration format reaches here.

use crate::failsafe::FailsafeLimits;
use controllers::estimator::{AttitudeEstimatorParams, PositionEstimatorParams};
use controllers::{AttitudeController, Mixer, PositionController, Reference};
use plant::{Airframe, DisturbanceHold, PlantTiming, SensorSettings, Vec3};

/// The vehicle and how the plant is stepped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehiclePlan {
    pub airframe: Airframe,
    /// Longest internal RK4 step (s).
    pub integration_step_s: f64,
    /// How far into each tick the command computed at its start takes effect (s; 0: at once).
    pub actuation_delay_s: f64,
    /// Ticks without a fresh command after which the ESCs cut the rotors.
    pub command_timeout_ticks: u64,
}

/// The scenario: the reference flown, where the vehicle starts, and how the flight is judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenarioPlan {
    pub reference: Reference,
    /// Where the vehicle starts, hovering at rest (NED).
    pub start: Vec3,
    /// Start of the "steady" window for RMSE and maximum error (s).
    pub steady_from_s: f64,
    /// Settling band as a fraction of each axis's step (set-point scenarios).
    pub settling_band: f64,
}

/// The disturbance as flown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbancePlan {
    pub enabled: bool,
    /// Uniform in ±amplitude on each axis (m/s²).
    pub amplitude: f64,
    pub seed: u64,
    pub hold: DisturbanceHold,
}

/// When a task is released: every `period`, due `deadline_us` after its release, at `order`
/// among the tasks of its frame (lower first), with `budget_us` of worst-case work for the
/// utilisation check. A user's task is written `Release::every_us(10_000, 1_000).after(ATTITUDE)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Release {
    pub period: Period,
    pub deadline_us: u32,
    pub order: u8,
    pub budget_us: u32,
}

/// How often a task is released: every so many minor frames, or every so many microseconds
/// (a whole number of minor frames, or the task set is refused naming the task).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Period {
    Frames(u32),
    Us(u32),
}

impl Period {
    /// The period in microseconds, on minor frames of `minor_us`.
    pub fn us(self, minor_us: u32) -> u32 {
        match self {
            Self::Frames(n) => n.saturating_mul(minor_us),
            Self::Us(us) => us,
        }
    }

    /// The period in minor frames of `minor_us` (rounded down; at least 1).
    pub fn frames(self, minor_us: u32) -> u32 {
        (self.us(minor_us) / minor_us.max(1)).max(1)
    }
}

/// A built-in task's place in its frame, for a user's task to be placed before or after it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Anchor(u8);

impl Anchor {
    pub const fn order(self) -> u8 {
        self.0
    }
}

// Ten apart, so that right before or after one never lands on another.
/// The attitude estimator: first in its frame.
pub const ESTIMATOR: Anchor = Anchor(10);
/// The position estimator: after the attitude estimator.
pub const POSITION_ESTIMATOR: Anchor = Anchor(20);
/// The position task: after the estimators, before attitude.
pub const POSITION: Anchor = Anchor(30);
/// The attitude task: after position.
pub const ATTITUDE: Anchor = Anchor(40);

impl Release {
    /// A user's task: every `period_us`, due `deadline_us` after each release, after the attitude
    /// task (tasks at one place run in the order the customisation gives them), with a budget
    /// of 50 µs of worst-case work until [`Release::budget_us`] says otherwise.
    pub const fn every_us(period_us: u32, deadline_us: u32) -> Self {
        Self { period: Period::Us(period_us), deadline_us, order: ATTITUDE.0 + 1, budget_us: 50 }
    }

    /// Right after `anchor` in its frame.
    pub const fn after(self, anchor: Anchor) -> Self {
        Self { order: anchor.0 + 1, ..self }
    }

    /// Right before `anchor` in its frame.
    pub const fn before(self, anchor: Anchor) -> Self {
        Self { order: anchor.0 - 1, ..self }
    }

    pub const fn budget_us(self, budget_us: u32) -> Self {
        Self { budget_us, ..self }
    }
}

/// The control laws and the built-in tasks' releases.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlPlan {
    pub position: PositionController,
    pub attitude: AttitudeController,
    pub mixer: Mixer,
    pub position_release: Release,
    pub attitude_release: Release,
}

/// The estimator tasks: the attitude filter at the IMU's rate (every tick), released before the
/// attitude task, and the position/velocity filter at the position sensor's rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorPlan {
    pub attitude: AttitudeEstimatorParams,
    pub position: PositionEstimatorParams,
    pub attitude_release: Release,
    pub position_release: Release,
}

/// A flight, ready to fly.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightPlan {
    pub vehicle: VehiclePlan,
    /// The minor frame and the plant's tick (s), and the number of ticks flown.
    pub tick_s: f64,
    pub ticks: u64,
    pub scenario: ScenarioPlan,
    pub control: ControlPlan,
    pub disturbance: DisturbancePlan,
    pub failsafe: FailsafeLimits,
    /// The plant's sensors (`None`: none, the truth-fed flight as before them).
    pub sensors: Option<SensorSettings>,
    /// The estimator the controllers fly on (`None`: they fly on the true state).
    pub estimator: Option<EstimatorPlan>,
}

impl FlightPlan {
    /// The minor frame (µs).
    pub fn minor_us(&self) -> u32 {
        (self.tick_s * 1e6).round() as u32
    }

    /// Duration of the flight (s).
    pub fn duration_s(&self) -> f64 {
        self.ticks as f64 * self.tick_s
    }

    pub fn plant_timing(&self) -> PlantTiming {
        PlantTiming { dt: self.tick_s, actuation_delay_s: self.vehicle.actuation_delay_s, command_timeout_ticks: self.vehicle.command_timeout_ticks }
    }

    /// The thrust that holds the vehicle in the air (N): the attitude task's setpoint until the
    /// first position step.
    pub fn hover_thrust(&self) -> f64 {
        self.vehicle.airframe.mass * self.vehicle.airframe.gravity
    }
}
