//! The estimator tasks' work: what the controllers fly on when `[estimator] kind =
//! "complementary"` instead of the plant's true state. Two tasks, two rates:
//!
//! * the attitude estimator, at the IMU's rate (every tick), released before the attitude task
//!   of its frame: the Mahony filter on the newest state's IMU sample (the accelerometer's
//!   reference acceleration the reference trajectory's, the heading from the position sensor's
//!   fixes where it gives one). Each tick's IMU sample, the attitude estimate and the
//!   fix that arrived on it wait in a fixed ring for
//! * the position estimator, at the position sensor's rate: it steps the Kalman filter over
//!   every tick waiting, so each fix is fused at the tick it was sampled on.
//!
//! The controllers then read [`attitude_view`] and [`position_view`]:
//! the state with its attitude and body rates, or its position and velocity, replaced by the
//! estimate. Between two position-estimator runs the position is carried forward on the
//! estimated velocity to the state's tick. The failsafe still checks the state as it came (a
//! bench's guard, not the vehicle's). Nothing here allocates after [`Estimation::new`].

use crate::io::StateSample;
use crate::plan::EstimatorPlan;
use controllers::estimator::{AttitudeEstimator, AttitudeInput, PositionEstimator, PositionFix, PositionInput};
use nalgebra::UnitQuaternion;
use plant::{PlantState, Vec3};

/// Ticks the ring holds between two position-estimator runs: a longer period is refused by the
/// plan.
pub const PENDING: usize = 256;

/// One tick as the position estimator takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pending {
    cycle: u64,
    accel: Vec3,
    attitude: UnitQuaternion<f64>,
    fix: Option<PositionFix>,
}

/// What the estimators believe, with the tick each belief is of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub attitude_cycle: u64,
    pub attitude: UnitQuaternion<f64>,
    /// Body rates less the estimated gyro bias (rad/s).
    pub rates: Vec3,
    /// `None` until the position estimator first ran.
    pub position_cycle: Option<u64>,
    pub position: Vec3,
    pub velocity: Vec3,
}

/// Both estimators, the ring between them and the newest estimate.
#[derive(Debug, Clone)]
pub struct Estimation {
    attitude: AttitudeEstimator,
    position: Box<PositionEstimator>,
    dt: f64,
    pending: [Pending; PENDING],
    len: usize,
    last_imu: Option<u64>,
    last_heading: Option<u64>,
    /// The newest tick the position estimator stepped to.
    last_position: Option<u64>,
    estimate: Option<Estimate>,
    /// Whether the built-in position estimator takes the ring (not where a user's replaces it).
    feeds_position: bool,
    /// Fixes fused, refused, and ticks lost because the ring was full (none where the plan's
    /// checks held).
    pub fixes_applied: u64,
    pub fixes_rejected: u64,
    pub ticks_dropped: u64,
}

impl Estimation {
    /// Estimators of `plan` on ticks of `dt` seconds, the position filter starting at `start`;
    /// `feeds_position`: the built-in position estimator steps on the ticks the attitude
    /// estimator keeps (false: a user's estimator is in its place, and no tick is kept).
    pub fn new(plan: &EstimatorPlan, dt: f64, start: Vec3, feeds_position: bool) -> Self {
        let blank = Pending { cycle: 0, accel: Vec3::zeros(), attitude: UnitQuaternion::identity(), fix: None };
        Self {
            attitude: AttitudeEstimator::new(plan.attitude),
            position: Box::new(PositionEstimator::new(plan.position, start, Vec3::zeros())),
            dt,
            pending: [blank; PENDING],
            len: 0,
            last_imu: None,
            last_heading: None,
            last_position: None,
            estimate: None,
            feeds_position,
            fixes_applied: 0,
            fixes_rejected: 0,
            ticks_dropped: 0,
        }
    }

    /// The attitude estimator's step on `sample`'s IMU reading, if it carries one newer than the
    /// last; `reference_acceleration` the acceleration the vehicle is meant to have (NED).
    pub fn attitude_step(&mut self, sample: &StateSample, reference_acceleration: Option<Vec3>) {
        let Some(readings) = sample.sensors else { return };
        let imu = readings.imu;
        if self.last_imu.is_some_and(|c| c >= imu.cycle) {
            return;
        }
        let gap = self.last_imu.map_or(1, |c| imu.cycle - c);
        self.last_imu = Some(imu.cycle);
        if let Some(heading) = readings.position.and_then(|f| f.heading) {
            let interval = self.last_heading.map_or(0.0, |c| (imu.cycle - c) as f64 * self.dt);
            self.attitude.correct_heading(heading, interval);
            self.last_heading = Some(imu.cycle);
        }
        let e = self.attitude.step(&AttitudeInput { gyro: imu.gyro, accel: imu.accel, reference_acceleration }, gap as f64 * self.dt);
        let fix = readings.position.map(|p| PositionFix { cycle: p.cycle, position: p.position, velocity: p.velocity });
        if self.feeds_position {
            if self.len < PENDING {
                self.pending[self.len] = Pending { cycle: imu.cycle, accel: imu.accel, attitude: e.attitude, fix };
                self.len += 1;
            } else {
                self.ticks_dropped += 1;
            }
        }
        let (position_cycle, position, velocity) = self.estimate.map_or((None, Vec3::zeros(), Vec3::zeros()), |p| (p.position_cycle, p.position, p.velocity));
        self.estimate = Some(Estimate { attitude_cycle: imu.cycle, attitude: e.attitude, rates: e.rates, position_cycle, position, velocity });
    }

    /// The position estimator's step over every tick waiting.
    pub fn position_step(&mut self) {
        for i in 0..self.len {
            let p = self.pending[i];
            let dt = self.last_position.map_or(self.dt, |c| (p.cycle - c) as f64 * self.dt);
            let out = self.position.step(&PositionInput { cycle: p.cycle, accel: p.accel, attitude: p.attitude, fix: p.fix }, dt);
            match out.fix {
                controllers::estimator::FixOutcome::Applied { .. } => self.fixes_applied += 1,
                controllers::estimator::FixOutcome::Rejected(_) => self.fixes_rejected += 1,
                controllers::estimator::FixOutcome::NoFix => {}
            }
            self.last_position = Some(p.cycle);
        }
        let stepped = std::mem::take(&mut self.len) > 0;
        if let (true, Some(cycle), Some(e)) = (stepped, self.last_position, self.estimate.as_mut()) {
            let p = self.position.estimate();
            (e.position_cycle, e.position, e.velocity) = (Some(cycle), p.position, p.velocity);
        }
    }

    /// The newest estimate (`None` before the first IMU sample).
    pub fn estimate(&self) -> Option<Estimate> {
        self.estimate
    }
}

/// A position and velocity estimate, of tick `cycle`: what the position task flies on, written by
/// the plan's position estimator or by a user's in its place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionBelief {
    pub cycle: u64,
    pub position: Vec3,
    pub velocity: Vec3,
}

impl Estimate {
    /// Its position part, once the position estimator has run.
    pub fn position_belief(&self) -> Option<PositionBelief> {
        self.position_cycle.map(|cycle| PositionBelief { cycle, position: self.position, velocity: self.velocity })
    }
}

/// `state` as the attitude task flies it: the estimated attitude and rates (none yet: the state).
pub fn attitude_view(state: &PlantState, estimate: Option<Estimate>) -> PlantState {
    match estimate {
        Some(e) => PlantState { attitude: e.attitude, body_rates: e.rates, ..*state },
        None => *state,
    }
}

/// `state` of tick `cycle` as the position task flies it, on ticks of `dt` seconds: the estimated
/// position, carried forward on the estimated velocity to `cycle`, and the estimated velocity
/// (none yet: the state).
pub fn position_view(state: &PlantState, cycle: u64, belief: Option<PositionBelief>, dt: f64) -> PlantState {
    match belief {
        Some(PositionBelief { cycle: at, position, velocity }) => {
            let ahead = cycle.saturating_sub(at) as f64 * dt;
            PlantState { position: position + velocity * ahead, velocity, ..*state }
        }
        None => *state,
    }
}
