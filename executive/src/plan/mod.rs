//! From a parsed [`Config`] to a validated [`Plan`]: every check happens here, before anything
//! runs, so the loop itself never fails on configuration. One validator per section, each
//! returning its typed sub-plan; the rest of the executive reads only those. `config` stays in the
//! plan only to be written out beside a run's results (`config.toml`).
//!
//! An error names the key (dotted, as in the file) and the offending value.

mod checks;
mod control;
mod realtime;
mod safety;
mod scenario;
mod schedule;
mod sensing;
mod vehicle;

pub use realtime::{LockstepPlan, ParticipantsPlan, RealtimePlan, ReleasePlan};
pub use safety::Guards;
pub use vehicle::airframe;

use crate::config::{ActuationKind, BoundaryKind, Config, ControllerKind, ScenarioKind};
use flight::plan::{ControlPlan, FlightPlan};
use flight::tasks::{Customisation, TaskSetError};

/// A configuration value that cannot be flown.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid configuration: `{key}` = {value}: {reason}")]
pub struct ConfigError {
    pub key: String,
    pub value: String,
    pub reason: String,
}

/// What the configuration chose, by name, for reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Choices {
    pub scenario: ScenarioKind,
    pub controller: ControllerKind,
    pub boundary: BoundaryKind,
    pub actuation: ActuationKind,
}

/// A validated run: the flight, the multi-process run's settings, and the configuration it came
/// from.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// For writing `config.toml` beside a run's results; read nothing else from it.
    pub config: Config,
    pub flight: FlightPlan,
    pub choices: Choices,
    /// λ per axis (the SMC's; for the NTSMC, what the rule gives).
    pub smc_lambda: [f64; 3],
    pub realtime: RealtimePlan,
    pub lockstep: LockstepPlan,
    pub guards: Guards,
}

impl Plan {
    /// Validates `config` into a plan, section by section.
    pub fn new(config: Config) -> Result<Self, ConfigError> {
        let releases = schedule::releases(&config)?;
        let tick_us = releases.tick_us;
        let tick_s = f64::from(tick_us) * 1e-6;
        let vehicle = vehicle::vehicle(&config, tick_us)?;
        let laws = control::laws(&config, &vehicle.airframe, tick_s)?;
        let (scenario, ticks) = scenario::scenario(&config, tick_s)?;
        let delay_us = (config.plant.actuation == ActuationKind::Scheduled).then_some(config.plant.actuation_delay_us);
        let realtime = realtime::realtime(&config, tick_us, delay_us)?;
        let lockstep = realtime::lockstep(&config)?;
        let disturbance = scenario::disturbance(&config, tick_s)?;
        let (failsafe, guards) = safety::failsafe(&config, tick_us)?;
        let sensors = sensing::sensors(&config, tick_s)?;
        let estimator = sensing::estimator(&config, sensors.as_ref(), &vehicle.airframe, tick_us)?;
        let flight = FlightPlan {
            vehicle,
            tick_s,
            ticks,
            scenario,
            control: ControlPlan { position: laws.position, attitude: laws.attitude, mixer: laws.mixer, position_release: releases.position, attitude_release: releases.attitude },
            disturbance,
            failsafe,
            sensors: sensors.map(|(s, _)| s),
            estimator,
        };
        let plan = Self {
            choices: Choices { scenario: config.scenario.kind, controller: config.position.controller, boundary: config.position.boundary, actuation: config.plant.actuation },
            config,
            flight,
            smc_lambda: laws.smc_lambda,
            realtime,
            lockstep,
            guards,
        };
        plan.schedule(&flight::tasks::BuiltIn).map_err(|e| checks::invalid("schedule", format!("{:?}", (tick_us, releases.position.period.us(tick_us))), e.to_string()))?;
        Ok(plan)
    }

    /// The schedule of the built-in tasks and `custom`'s, validated.
    pub fn schedule(&self, custom: &dyn Customisation) -> Result<scheduling::ScheduleTable, TaskSetError> {
        flight::tasks::schedule_of(&self.flight, custom)
    }

    /// Duration of the run (s).
    pub fn duration_s(&self) -> f64 {
        self.flight.duration_s()
    }

    /// The attitude period: the minor frame and the plant's tick (s).
    pub fn tick_s(&self) -> f64 {
        self.flight.tick_s
    }

    pub fn ticks(&self) -> u64 {
        self.flight.ticks
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flight::plan::Period;

    fn err(edit: impl FnOnce(&mut Config)) -> ConfigError {
        let mut c = Config::default();
        edit(&mut c);
        Plan::new(c).unwrap_err()
    }

    #[test]
    fn the_default_is_valid_and_matches_the_tables() {
        let p = Plan::new(Config::default()).unwrap();
        assert_eq!(p.flight.control.position_release.period.frames(p.flight.minor_us()), 5);
        assert_eq!(p.flight.ticks, 30_000);
        assert_eq!(p.flight.disturbance.hold.hold_ticks(), 100);
        assert!((p.smc_lambda[0] - 1.086).abs() < 1e-3 && (p.smc_lambda[2] - 1.798).abs() < 1e-3);
    }

    #[test]
    fn even_p_is_refused_by_key() {
        let e = err(|c| c.ntsmc.x.p = 14);
        assert_eq!((e.key.as_str(), e.value.as_str()), ("ntsmc.x.p", "14"));
    }

    #[test]
    fn even_or_negative_q_is_refused() {
        assert_eq!(err(|c| c.ntsmc.z.q = 10).key, "ntsmc.z.q");
        assert_eq!(err(|c| c.ntsmc.z.q = -11).key, "ntsmc.z.q");
    }

    #[test]
    fn ratio_outside_one_to_two_is_refused() {
        let e = err(|c| {
            c.ntsmc.y.p = 27;
            c.ntsmc.y.q = 13
        });
        assert_eq!(e.key, "ntsmc.y.p");
        assert!(e.reason.contains("between 1 and 2"));
        assert_eq!(err(|c| c.ntsmc.y.p = 13).key, "ntsmc.y.p", "p/q = 1 is refused too");
    }

    #[test]
    fn non_positive_physics_is_refused() {
        assert_eq!(err(|c| c.vehicle.mass = -1.5).key, "vehicle.mass");
        assert_eq!(err(|c| c.vehicle.inertia[2] = 0.0).key, "vehicle.inertia[2]");
        assert_eq!(err(|c| c.vehicle.motor_time_constant = f64::NAN).key, "vehicle.motor_time_constant");
        assert_eq!(err(|c| c.ntsmc.x.beta = 0.0).key, "ntsmc.x.beta");
        assert_eq!(err(|c| c.ntsmc.z.d = -5.0).key, "ntsmc.z.d");
        assert_eq!(err(|c| c.ntsmc.z.epsilon = 0.0).key, "ntsmc.z.epsilon");
        assert_eq!(err(|c| c.ntsmc.z.eta = 0.0).key, "ntsmc.z.eta");
    }

    #[test]
    fn rates_must_nest() {
        assert_eq!(err(|c| c.schedule.position_period_us = 4500).key, "schedule.position_period_us");
        assert_eq!(err(|c| c.plant.integration_step_s = 0.0003).key, "plant.integration_step_s");
        assert_eq!(err(|c| c.disturbance.hold_s = 0.1005).key, "disturbance.hold_s");
        assert!(Plan::new({
            let mut c = Config::default();
            c.plant.integration_step_s = 0.00025;
            c
        })
        .is_ok());
    }

    #[test]
    fn limits_must_make_sense() {
        assert_eq!(err(|c| c.vehicle.rotor_speed_max = 500.0).key, "vehicle.rotor_speed_max");
        assert_eq!(err(|c| c.position.thrust_max = 10.0).key, "position.thrust_max");
        assert_eq!(err(|c| c.position.max_tilt_deg = 95.0).key, "position.max_tilt_deg");
        assert_eq!(err(|c| c.scenario.duration_s = 0.0).key, "scenario.duration_s");
    }

    #[test]
    fn real_time_settings_are_checked() {
        assert_eq!(err(|c| c.realtime.priority = 120).key, "realtime.priority");
        assert_eq!(err(|c| c.realtime.cpu = -3).key, "realtime.cpu");
        assert_eq!(err(|c| c.realtime.release_offset_us = 1000).key, "realtime.release_offset_us");
        assert_eq!(err(|c| c.schedule.attitude_deadline_us = 1500).key, "schedule.attitude_deadline_us");
        assert_eq!(err(|c| c.lockstep.hand_off_timeout_ms = 0).key, "lockstep.hand_off_timeout_ms");
    }

    #[test]
    fn the_schedule_is_built_with_position_first() {
        let p = Plan::new(Config::default()).unwrap();
        let t = p.schedule(&flight::tasks::BuiltIn).unwrap();
        let (position, attitude) = (t.task_id("position").unwrap(), t.task_id("attitude").unwrap());
        assert_eq!(t.frame(0), &[position, attitude]);
        assert_eq!(t.frame(1), &[attitude]);
        assert_eq!(t.major_us(), 5000);
    }

    #[test]
    fn optional_settings_are_options_not_sentinels() {
        let mut c = Config::default();
        c.realtime.cpu = -1;
        c.realtime.participant_priority = 0;
        let p = Plan::new(c).unwrap();
        assert_eq!((p.realtime.dispatcher.cpu, p.realtime.participants.priority), (None, None));
        assert_eq!((p.realtime.participants.cpu, p.realtime.dispatcher.fifo), (Some(0), Some(80)));
    }

    #[test]
    fn sensors_are_off_by_default_and_checked_by_key() {
        let p = Plan::new(Config::default()).unwrap();
        assert_eq!((p.flight.sensors, p.flight.estimator), (None, None));
        assert_eq!(err(|c| c.sensors.preset = "iris".into()).to_string(), "invalid configuration: `sensors.preset` = \"iris\": must be one of ideal, px4-iris, icm-42688-p");
        assert_eq!(err(|c| c.sensors.position_preset = "gps".into()).key, "sensors.position_preset");
        assert_eq!(err(|c| c.sensors.gyro.noise_density = Some(-1.0)).key, "sensors.gyro.noise_density");
        let on = |c: &mut Config| c.sensors.enabled = true;
        assert_eq!(err(|c| (on(c), c.sensors.fix.rate_hz = Some(300.0)).1).key, "sensors.fix.rate_hz", "not a whole number of 1 ms ticks");
        assert_eq!(err(|c| (on(c), c.sensors.fix.latency_s = Some(0.0015)).1).key, "sensors.fix.latency_s");
        assert_eq!(err(|c| (on(c), c.sensors.gyro.range = Some(f64::NAN)).1).key, "sensors.gyro.range");
        let e = err(|c| {
            c.sensors.fix.rate_hz = Some(2.0);
            c.sensors.enabled = true;
            c.estimator.kind = crate::config::EstimatorKind::Complementary;
        });
        assert_eq!((e.key.as_str(), e.reason.as_str()), ("sensors.fix.rate_hz", "the position estimator keeps at most 256 ticks between fixes"), "500 ticks between fixes");
        let e = err(|c| c.estimator.kind = crate::config::EstimatorKind::Complementary);
        assert_eq!((e.key.as_str(), e.reason.as_str()), ("estimator.kind", "needs the sensors: set sensors.enabled = true"));
        assert_eq!(err(|c| c.estimator.attitude_kp = 0.0).key, "estimator.attitude_kp");
    }

    #[test]
    fn the_estimator_runs_at_the_imu_and_the_position_sensor_rates() {
        let mut c = Config::default();
        c.sensors.enabled = true;
        c.sensors.gyro.noise_density = Some(0.0);
        c.estimator.kind = crate::config::EstimatorKind::Complementary;
        let p = Plan::new(c.clone()).unwrap();
        assert_eq!(p.flight.sensors.unwrap().imu.gyro.noise_density, 0.0, "an override replaces the preset's value");
        assert_eq!(p.flight.sensors.unwrap().imu.gyro.random_walk, 3.8785e-5, "and leaves the others");
        let e = p.flight.estimator.unwrap();
        assert_eq!((e.attitude_release.period, e.position_release.period), (Period::Frames(1), Period::Frames(10)), "1 kHz and the mocap's 100 Hz");
        c.estimator.attitude_deadline_us = 1001;
        assert_eq!(Plan::new(c).unwrap_err().key, "estimator.attitude_deadline_us");
    }

    #[test]
    fn the_message_names_key_and_value() {
        let e = err(|c| c.vehicle.mass = -2.0).to_string();
        assert_eq!(e, "invalid configuration: `vehicle.mass` = -2: must be a positive number");
    }
}
