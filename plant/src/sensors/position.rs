//! An external position sensor — motion capture or GNSS-like — at its own rate, with white noise
//! and a latency.
//!
//! It samples on ticks that are multiples of its period (`cycle % period_ticks == 0`) and the
//! sample taken at tick `k` becomes available at tick `k + latency_ticks`, stamped with its
//! sampling tick and time, so an estimator can fuse it where it belongs in the past. Rate and
//! latency are given in physical units and must be whole numbers of ticks: the configuration is
//! refused rather than rounded.
//!
//! Outputs per sample: position (m, NED) with per-axis white noise; optionally velocity (m/s,
//! NED) and heading (yaw, rad, as mocap gives a full pose and GNSS does not). Draw order per
//! sample, from the sensor's own stream: position x, y, z, velocity x, y, z, heading — all seven
//! whatever is enabled.
//!
//! No allocation: samples in flight wait in a [`DelayLine`] of [`MAX_IN_FLIGHT`] slots, so the
//! latency must stay below `MAX_IN_FLIGHT` sample periods (at 100 Hz under 160 ms, at 10 Hz under
//! 1.6 s); a longer one is refused when the sensor is built.

use super::{
    delay::DelayLine,
    error::{SensorConfigError, non_negative, whole_ticks},
    noise::{Gaussian, Stream},
};
use crate::{PlantState, Vec3};
use std::f64::consts::PI;

/// Slots of the latency queue: the most samples a sensor can have taken and not yet delivered.
pub const MAX_IN_FLIGHT: usize = 16;

/// Parameters of a position sensor. The default is ideal: a sample every tick, no noise, no
/// latency, velocity and heading outputs exact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionSensorParams {
    /// Samples per second; `None` samples every tick. `1/rate_hz` must be whole ticks.
    pub rate_hz: Option<f64>,
    /// White-noise σ of the position, per axis (m, NED).
    pub position_sigma: Vec3,
    /// White-noise σ of the velocity output, per axis (m/s, NED); `None`: no velocity output.
    pub velocity_sigma: Option<Vec3>,
    /// White-noise σ of the heading output (rad); `None`: no heading output.
    pub heading_sigma: Option<f64>,
    /// From sampling to availability (s), whole ticks.
    pub latency_s: f64,
}

impl Default for PositionSensorParams {
    fn default() -> Self {
        Self {
            rate_hz: None,
            position_sigma: Vec3::zeros(),
            velocity_sigma: Some(Vec3::zeros()),
            heading_sigma: Some(0.0),
            latency_s: 0.0,
        }
    }
}

/// One position measurement, as delivered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionSample {
    /// Tick at which it was sampled (not the tick it was delivered).
    pub cycle: u64,
    /// Sampling time `cycle · dt` (s).
    pub time: f64,
    /// Measured position (m, NED).
    pub position: Vec3,
    /// Measured velocity (m/s, NED), where the sensor has it.
    pub velocity: Option<Vec3>,
    /// Measured heading, Z-Y-X yaw in `(−π, π]` (rad), where the sensor has it.
    pub heading: Option<f64>,
}

/// A position sensor sampling the plant's state.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionSensor {
    dt: f64,
    period_ticks: u64,
    latency_ticks: u64,
    position_sigma: Vec3,
    velocity_sigma: Option<Vec3>,
    heading_sigma: Option<f64>,
    rng: Gaussian,
    queue: DelayLine<PositionSample, MAX_IN_FLIGHT>,
}

impl PositionSensor {
    /// A sensor on a tick of `dt` seconds, its noise from the position stream of run seed `seed`.
    pub fn new(params: &PositionSensorParams, seed: u64, dt: f64) -> Result<Self, SensorConfigError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SensorConfigError::InvalidTick(dt));
        }
        let period_ticks = match params.rate_hz {
            None => 1,
            Some(rate_hz) => match whole_ticks(1.0 / rate_hz, dt) {
                Some(n) if rate_hz > 0.0 && n >= 1 => n,
                _ => return Err(SensorConfigError::RateNotWholeTicks { rate_hz, dt }),
            },
        };
        non_negative("latency_s", params.latency_s)?;
        let latency_ticks = whole_ticks(params.latency_s, dt)
            .ok_or(SensorConfigError::LatencyNotWholeTicks { latency_s: params.latency_s, dt })?;
        // Samples taken at ticks k − latency … k are in the queue at once: latency/period + 1.
        if latency_ticks / period_ticks + 1 > MAX_IN_FLIGHT as u64 {
            return Err(SensorConfigError::LatencyTooLong { latency_ticks, period_ticks, max_in_flight: MAX_IN_FLIGHT });
        }
        for (name, v) in [("position_sigma.x", params.position_sigma.x), ("position_sigma.y", params.position_sigma.y), ("position_sigma.z", params.position_sigma.z)] {
            non_negative(name, v)?;
        }
        if let Some(s) = params.velocity_sigma {
            for (name, v) in [("velocity_sigma.x", s.x), ("velocity_sigma.y", s.y), ("velocity_sigma.z", s.z)] {
                non_negative(name, v)?;
            }
        }
        if let Some(s) = params.heading_sigma {
            non_negative("heading_sigma", s)?;
        }
        Ok(Self {
            dt,
            period_ticks,
            latency_ticks,
            position_sigma: params.position_sigma,
            velocity_sigma: params.velocity_sigma,
            heading_sigma: params.heading_sigma,
            rng: Gaussian::for_stream(seed, Stream::Position),
            queue: DelayLine::new(),
        })
    }

    /// One tick: samples `truth` if `cycle` is a sampling tick, and returns the sample that
    /// becomes available at `cycle`, if any. Call once per tick, in order, with the true state at
    /// that tick. (Were ticks skipped, samples due would come out one per call, oldest first.)
    #[inline]
    pub fn step(&mut self, cycle: u64, truth: &PlantState) -> Option<PositionSample> {
        if cycle % self.period_ticks == 0 {
            let sample = self.measure(cycle, truth);
            // Cannot be full: `new` sized the latency against the queue.
            let pushed = self.queue.push(cycle + self.latency_ticks, sample);
            debug_assert!(pushed.is_ok(), "latency queue sized at construction");
        }
        self.queue.pop_due(cycle)
    }

    fn measure(&mut self, cycle: u64, truth: &PlantState) -> PositionSample {
        let mut n = [0.0; 7];
        for v in &mut n {
            *v = self.rng.draw();
        }
        let position = truth.position + self.position_sigma.component_mul(&Vec3::new(n[0], n[1], n[2]));
        let velocity = self.velocity_sigma.map(|s| truth.velocity + s.component_mul(&Vec3::new(n[3], n[4], n[5])));
        let heading = self.heading_sigma.map(|s| wrap_angle(yaw(truth) + s * n[6]));
        PositionSample { cycle, time: cycle as f64 * self.dt, position, velocity, heading }
    }

    /// Ticks between samples.
    pub fn period_ticks(&self) -> u64 {
        self.period_ticks
    }

    /// Ticks from sampling to availability.
    pub fn latency_ticks(&self) -> u64 {
        self.latency_ticks
    }
}

/// Z-Y-X yaw of the body→world attitude.
fn yaw(s: &PlantState) -> f64 {
    let q = s.attitude;
    (2.0 * (q.w * q.k + q.i * q.j)).atan2(1.0 - 2.0 * (q.j * q.j + q.k * q.k))
}

/// An angle in `(−π, π]`.
fn wrap_angle(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w == -PI { PI } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Airframe, sensors::presets::position_preset};
    use nalgebra::UnitQuaternion;
    use proptest::prelude::*;

    const DT: f64 = 1e-3;

    fn moving(cycle: u64) -> PlantState {
        let mut s = PlantState::hovering_at(Vec3::zeros(), &Airframe::default());
        let t = cycle as f64 * DT;
        s.velocity = Vec3::new(1.0, -2.0, 0.5);
        s.position = s.velocity * t;
        s.attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3 * t);
        s
    }

    #[test]
    fn the_ideal_sensor_delivers_the_truth_every_tick_at_once() {
        let mut sut = PositionSensor::new(&PositionSensorParams::default(), 0, DT).unwrap();
        for k in 0..50 {
            let s = sut.step(k, &moving(k)).expect("every tick");
            assert_eq!((s.cycle, s.position, s.velocity), (k, moving(k).position, Some(moving(k).velocity)));
            assert!((s.heading.unwrap() - 0.3 * k as f64 * DT).abs() < 1e-12);
        }
    }

    #[test]
    fn samples_come_only_every_period_and_exactly_latency_ticks_late() {
        // 100 Hz with 30 ms latency on a 1 kHz tick: sampled at 0, 10, 20, …, delivered at +30.
        let p = PositionSensorParams { rate_hz: Some(100.0), latency_s: 0.03, ..Default::default() };
        let mut sut = PositionSensor::new(&p, 0, DT).unwrap();
        assert_eq!((sut.period_ticks(), sut.latency_ticks()), (10, 30));
        let mut delivered = 0;
        for k in 0..2000u64 {
            match sut.step(k, &moving(k)) {
                Some(s) => {
                    assert_eq!(k, s.cycle + 30, "delivered exactly 30 ticks after sampling");
                    assert_eq!(s.cycle % 10, 0, "sampled on the 100 Hz grid");
                    assert_eq!(s.position, moving(s.cycle).position, "carries the truth of its sampling tick");
                    assert!((s.time - s.cycle as f64 * DT).abs() < 1e-15);
                    delivered += 1;
                }
                None => assert!(k < 30 || (k - 30) % 10 != 0, "nothing missing at {k}"),
            }
        }
        assert_eq!(delivered, (2000 - 30 - 1) / 10 + 1);
    }

    #[test]
    fn the_presets_have_their_stated_timing_and_noise() {
        let mocap = PositionSensor::new(&position_preset("mocap").unwrap(), 0, DT).unwrap();
        assert_eq!((mocap.period_ticks(), mocap.latency_ticks()), (10, 1));
        let mut gnss = PositionSensor::new(&position_preset("gnss").unwrap(), 3, DT).unwrap();
        assert_eq!((gnss.period_ticks(), gnss.latency_ticks()), (100, 100));
        let truth = moving(0);
        let (mut n, mut sum_sq) = (0u32, Vec3::zeros());
        for k in 0..2_000_000u64 {
            if let Some(s) = gnss.step(k, &truth) {
                assert!(s.heading.is_none() && s.velocity.is_some());
                let e = s.position - truth.position;
                sum_sq += e.component_mul(&e);
                n += 1;
            }
        }
        let sigma = (sum_sq / f64::from(n)).map(f64::sqrt);
        assert!(sigma.iter().all(|s| (s - 0.5).abs() < 0.02), "{sigma:?} over {n} samples");
    }

    #[test]
    fn same_seed_same_samples() {
        let p = position_preset("gnss").unwrap();
        let (mut a, mut b) = (PositionSensor::new(&p, 4, DT).unwrap(), PositionSensor::new(&p, 4, DT).unwrap());
        for k in 0..5000 {
            assert_eq!(a.step(k, &moving(k)), b.step(k, &moving(k)));
        }
    }

    #[test]
    fn configurations_off_the_tick_grid_or_beyond_the_queue_are_refused() {
        let p = |rate: f64, latency: f64| PositionSensorParams { rate_hz: Some(rate), latency_s: latency, ..Default::default() };
        assert!(matches!(PositionSensor::new(&p(300.0, 0.0), 0, DT), Err(SensorConfigError::RateNotWholeTicks { .. })));
        assert!(matches!(PositionSensor::new(&p(2000.0, 0.0), 0, DT), Err(SensorConfigError::RateNotWholeTicks { .. })));
        assert!(matches!(PositionSensor::new(&p(100.0, 0.0105), 0, DT), Err(SensorConfigError::LatencyNotWholeTicks { .. })));
        // 16 slots at 100 Hz: up to 159 ms in flight.
        assert!(PositionSensor::new(&p(100.0, 0.159), 0, DT).is_ok());
        assert!(matches!(PositionSensor::new(&p(100.0, 0.160), 0, DT), Err(SensorConfigError::LatencyTooLong { .. })));
    }

    proptest! {
        /// Any rate and latency the queue can hold: every sample arrives, once, exactly on time.
        #[test]
        fn every_sample_arrives_once_exactly_on_time(period in 1u64..50, latency in 0u64..400) {
            prop_assume!(latency / period < MAX_IN_FLIGHT as u64);
            let p = PositionSensorParams { rate_hz: Some(1.0 / (period as f64 * DT)), latency_s: latency as f64 * DT, ..Default::default() };
            let mut sut = PositionSensor::new(&p, 0, DT).unwrap();
            let mut next = 0u64;
            for k in 0..3000u64 {
                if let Some(s) = sut.step(k, &moving(k)) {
                    prop_assert_eq!(s.cycle, next);
                    prop_assert_eq!(k, s.cycle + latency);
                    next += period;
                }
            }
            prop_assert!(next + latency + period > 2999);
        }
    }
}
