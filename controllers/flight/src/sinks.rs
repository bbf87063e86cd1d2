//! The sinks a run reports into: the trajectory digest, the flight metrics and the trace that
//! plots are drawn from. Each sizes itself before the first tick and allocates nothing after.

use crate::{
    failsafe::Action,
    plan::FlightPlan,
    sample::{FlightSink, Sample},
};
use controllers::{AxisError, ErrorStats, SettlingTracker};
use plant::{PlantState, Vec3};
use sha2::{Digest, Sha256};

/// SHA-256 over the little-endian bytes of the plant state ([`PlantState::to_array`]) at every
/// tick, the initial and the final state included: two runs with equal digests flew the same
/// trajectory bit for bit.
#[derive(Debug, Clone, Default)]
pub struct TrajectoryDigest {
    hasher: Sha256,
    states: u64,
}

impl TrajectoryDigest {
    #[inline]
    pub fn push(&mut self, state: &PlantState) {
        for v in state.to_array() {
            self.hasher.update(v.to_le_bytes());
        }
        self.states += 1;
    }

    /// Lower-case hex of the digest so far.
    pub fn hex(&self) -> String {
        hex::encode(self.hasher.clone().finalize())
    }

    /// States hashed so far.
    pub fn states(&self) -> u64 {
        self.states
    }
}

impl FlightSink for TrajectoryDigest {
    fn record(&mut self, sample: &Sample<'_>) {
        self.push(sample.state);
    }
    fn digest_so_far(&self) -> Option<(u64, [u8; 32])> {
        Some((self.states, self.hasher.clone().finalize().into()))
    }
}

/// Settling time (set-point) and error statistics (whole run and steady window), sampled at
/// every tick against the reference at that tick.
#[derive(Debug, Clone)]
pub struct FlightMetrics {
    pub settling: Option<SettlingTracker>,
    pub whole: ErrorStats,
    pub steady: ErrorStats,
}

impl FlightMetrics {
    pub fn new(plan: &FlightPlan) -> Self {
        let settling = match plan.scenario.reference {
            controllers::Reference::Setpoint { target, .. } => {
                Some(SettlingTracker::new(target - plan.scenario.start, plan.scenario.settling_band))
            }
            controllers::Reference::Helix { .. } => None,
        };
        let end = plan.duration_s();
        Self { settling, whole: ErrorStats::new(0.0, end), steady: ErrorStats::new(plan.scenario.steady_from_s, end) }
    }
}

impl FlightSink for FlightMetrics {
    fn record(&mut self, sample: &Sample<'_>) {
        let error = sample.state.position - sample.reference.position;
        if let Some(s) = &mut self.settling {
            s.record(sample.t, &error);
        }
        self.whole.record(sample.t, &error);
        self.steady.record(sample.t, &error);
    }
}

/// One row of the trace, taken on every position tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    pub t: f64,
    pub position: Vec3,
    pub reference: Vec3,
    pub sliding: Vec3,
    pub thrust: f64,
    /// Commanded roll, pitch (rad).
    pub roll_cmd: f64,
    pub pitch_cmd: f64,
    /// The rotor speeds sent at this tick (rad/s), and what the failsafe did with them.
    pub rotor_cmd: [f64; 4],
    pub failsafe: Option<Action>,
    /// The true attitude and body rates, what the IMU read (`None`: no sensors) and what the
    /// estimators believed (`None`: no estimator).
    pub attitude: nalgebra::UnitQuaternion<f64>,
    pub body_rates: Vec3,
    pub imu: Option<plant::sensors::ImuSample>,
    pub estimate: Option<crate::estimation::Estimate>,
}

/// The run at the position rate, for plots and CSV. Capacity is reserved up front, and rows are
/// kept only up to it, so the trace never allocates in the cycle: `Trace::default()` (none
/// reserved) is the trace off, and keeps nothing.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    pub rows: Vec<TraceRow>,
}

impl Trace {
    pub fn for_plan(plan: &FlightPlan) -> Self {
        Self { rows: Vec::with_capacity((plan.ticks / u64::from(plan.control.position_release.period.frames(plan.minor_us())) + 2) as usize) }
    }
}

impl FlightSink for Trace {
    fn record(&mut self, sample: &Sample<'_>) {
        if self.rows.len() < self.rows.capacity()
            && let Some(row) = TraceRow::of(sample)
        {
            self.rows.push(row);
        }
    }
}

impl TraceRow {
    /// The row of `sample`, if it is a position tick's (the position task ran on its state).
    #[inline]
    pub fn of(sample: &Sample<'_>) -> Option<Self> {
        let control = sample.control?;
        let out = control.position?;
        Some(Self {
            t: sample.t,
            position: sample.state.position,
            reference: sample.reference.position,
            sliding: out.sliding,
            thrust: out.setpoint.thrust,
            roll_cmd: out.setpoint.roll,
            pitch_cmd: out.setpoint.pitch,
            rotor_cmd: control.rotor_command,
            failsafe: control.failsafe,
            attitude: sample.state.attitude,
            body_rates: sample.state.body_rates,
            imu: sample.sensors.map(|s| s.imu),
            estimate: sample.estimate.copied(),
        })
    }
}

/// Converts a per-axis result to a plain triple.
pub fn axes(a: AxisError<f64>) -> [f64; 3] {
    [a.x, a.y, a.z]
}
