//! `[sensors]` and `[estimator]`: the plant's sensors (a preset by name, each value overridable)
//! and what the controllers fly on. The sensors are built here once, so whatever they refuse
//! (a rate or a latency off the tick) is refused before any run, by key.

use super::ConfigError;
use super::checks::{invalid, non_negative, positive};
use crate::config::{Config, EstimatorKind, TriadOverrides};
use controllers::estimator::{AttitudeEstimatorParams, PositionEstimatorParams};
use flight::estimation::PENDING;
use flight::plan::{ESTIMATOR, EstimatorPlan, POSITION_ESTIMATOR, Period, Release};
use plant::sensors::{IMU_PRESETS, POSITION_PRESETS, SensorConfigError, TriadParams, imu_preset, position_preset};
use plant::{Airframe, SensorSettings, SensorSuite, Vec3};

/// Worst-case work for the utilisation check (the benchmarks' order is a microsecond; the
/// position estimator re-predicts up to a period of ticks per fix).
const BUDGET_US: u32 = 50;

/// `triad` with the values `o` sets, each checked, named under `key`; a `range` of 0 is none.
fn overridden(key: &str, mut triad: TriadParams, o: &TriadOverrides) -> Result<TriadParams, ConfigError> {
    let fields: [(&str, Option<f64>, &mut f64); 5] = [
        ("noise_density", o.noise_density, &mut triad.noise_density),
        ("random_walk", o.random_walk, &mut triad.random_walk),
        ("turn_on_bias_sigma", o.turn_on_bias_sigma, &mut triad.turn_on_bias_sigma),
        ("range", o.range, &mut triad.range),
        ("resolution", o.resolution, &mut triad.resolution),
    ];
    for (name, value, slot) in fields {
        if let Some(v) = value {
            *slot = non_negative(&format!("{key}.{name}"), v)?;
        }
    }
    if triad.range == 0.0 {
        triad.range = f64::INFINITY;
    }
    Ok(triad)
}

/// A sensor's refusal, under the key that set what it refused.
fn refused(e: SensorConfigError, c: &Config) -> ConfigError {
    let f = &c.sensors.fix;
    match e {
        SensorConfigError::InvalidParameter { name, value } => {
            // The IMU's names are `gyro.*` and `accel.*`; the position sensor's sit under `fix`.
            let section = if name.starts_with("gyro.") || name.starts_with("accel.") { "sensors" } else { "sensors.fix" };
            invalid(&format!("{section}.{name}"), value, e.to_string())
        }
        SensorConfigError::RateNotWholeTicks { rate_hz, .. } => invalid("sensors.fix.rate_hz", rate_hz, e.to_string()),
        SensorConfigError::LatencyNotWholeTicks { latency_s, .. } => invalid("sensors.fix.latency_s", latency_s, e.to_string()),
        SensorConfigError::LatencyTooLong { .. } => invalid(
            "sensors.fix.latency_s",
            f.latency_s.map_or_else(|| format!("{} (the preset's)", c.sensors.position_preset), |v| v.to_string()),
            format!("{e} (with sensors.fix.rate_hz)"),
        ),
        SensorConfigError::InvalidTick(_) => invalid("schedule.attitude_period_us", c.schedule.attitude_period_us, e.to_string()),
    }
}

/// The sensors of `c` on ticks of `tick_s` (`None`: off), and the position sensor's period in
/// ticks.
pub fn sensors(c: &Config, tick_s: f64) -> Result<Option<(SensorSettings, u64)>, ConfigError> {
    let s = &c.sensors;
    let imu = imu_preset(&s.preset).ok_or_else(|| invalid("sensors.preset", format!("{:?}", s.preset), format!("must be one of {}", IMU_PRESETS.join(", "))))?;
    let mut position = position_preset(&s.position_preset)
        .ok_or_else(|| invalid("sensors.position_preset", format!("{:?}", s.position_preset), format!("must be one of {}", POSITION_PRESETS.join(", "))))?;
    let imu = plant::ImuParams { gyro: overridden("sensors.gyro", imu.gyro, &s.gyro)?, accel: overridden("sensors.accel", imu.accel, &s.accel)? };
    if let Some(rate) = s.fix.rate_hz {
        position.rate_hz = Some(positive("sensors.fix.rate_hz", rate)?);
    }
    if let Some(sigma) = s.fix.position_sigma {
        position.position_sigma = Vec3::repeat(non_negative("sensors.fix.position_sigma", sigma)?);
    }
    if let Some(sigma) = s.fix.velocity_sigma {
        position.velocity_sigma = Some(Vec3::repeat(non_negative("sensors.fix.velocity_sigma", sigma)?));
    }
    if let Some(sigma) = s.fix.heading_sigma {
        position.heading_sigma = Some(non_negative("sensors.fix.heading_sigma", sigma)?);
    }
    if let Some(latency) = s.fix.latency_s {
        position.latency_s = non_negative("sensors.fix.latency_s", latency)?;
    }
    if !s.enabled {
        // Off, nothing is sampled: only the names and values are checked, not their ticks.
        return Ok(None);
    }
    let settings = SensorSettings { imu, position, seed: s.seed };
    let suite = SensorSuite::new(&settings.imu, &settings.position, settings.seed, tick_s).map_err(|e| refused(e, c))?;
    Ok(Some((settings, suite.position().period_ticks())))
}

/// The estimator of `c`, for `sensors` (with the position sensor's period in ticks) on an
/// airframe of `airframe` and ticks of `tick_us` (`None`: the controllers fly on the truth).
pub fn estimator(c: &Config, sensors: Option<&(SensorSettings, u64)>, airframe: &Airframe, tick_us: u32) -> Result<Option<EstimatorPlan>, ConfigError> {
    let e = &c.estimator;
    let kp = positive("estimator.attitude_kp", e.attitude_kp)?;
    let ki = non_negative("estimator.attitude_ki", e.attitude_ki)?;
    let Some((settings, period)) = sensors.filter(|_| e.kind == EstimatorKind::Complementary) else {
        if e.kind == EstimatorKind::Complementary {
            return Err(invalid("estimator.kind", "\"complementary\"", "needs the sensors: set sensors.enabled = true"));
        }
        return Ok(None);
    };
    if *period > PENDING as u64 {
        let rate = settings.position.rate_hz.map_or_else(|| "every tick".to_owned(), |r| format!("{r} Hz"));
        return Err(invalid("sensors.fix.rate_hz", rate, format!("the position estimator keeps at most {PENDING} ticks between fixes")));
    }
    let every = *period as u32;
    let deadline = |key: &str, v: u32, limit: u32| {
        if v == 0 || v > limit { Err(invalid(key, v, format!("must be positive and at most the task's period ({limit} µs)"))) } else { Ok(v) }
    };
    let p = &settings.position;
    let position = PositionEstimatorParams::new(p.position_sigma.map(|s| s.max(1e-4)), p.velocity_sigma.unwrap_or_else(|| Vec3::repeat(1.0)).map(|s| s.max(1e-4)), airframe.gravity);
    Ok(Some(EstimatorPlan {
        attitude: AttitudeEstimatorParams { kp, ki, heading_kp: kp, heading_ki: ki, gravity: airframe.gravity, ..AttitudeEstimatorParams::default() },
        position,
        // Before the position and attitude tasks, so both fly on this frame's estimate.
        attitude_release: Release { period: Period::Frames(1), deadline_us: deadline("estimator.attitude_deadline_us", e.attitude_deadline_us, tick_us)?, order: ESTIMATOR.order(), budget_us: BUDGET_US },
        position_release: Release {
            period: Period::Frames(every),
            deadline_us: deadline("estimator.position_deadline_us", e.position_deadline_us, every * tick_us)?,
            order: POSITION_ESTIMATOR.order(),
            budget_us: BUDGET_US,
        },
    }))
}
