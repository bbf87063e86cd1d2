//! From a parsed [`Config`] to a validated [`Plan`]: every check happens here, before anything
//! runs, so the loop itself never fails on configuration.
//!
//! An error names the key (dotted, as in the file) and the offending value.

use crate::config::{ActuationKind, BoundaryKind, Config, ControllerKind, NtsmcAxisConfig, ReleaseKind, ScenarioKind};
use controllers::{
    AttitudeController, AxisGains, Extraction, Mixer, NtsmcAxis, PositionController, PositionLaw, Reference, SmcAxis,
};
use crate::failsafe::FailsafeLimits;
use crate::scheduling::schedule::{ScheduleTable, TaskSpec};
use plant::{Airframe, Vec3};

/// A configuration value that cannot be flown.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid configuration: `{key}` = {value}: {reason}")]
pub struct ConfigError {
    pub key: String,
    pub value: String,
    pub reason: String,
}

fn invalid(key: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> ConfigError {
    ConfigError { key: key.to_owned(), value: value.to_string(), reason: reason.into() }
}

/// A scenario ready to fly.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioPlan {
    pub kind: ScenarioKind,
    pub reference: Reference,
    /// Where the vehicle starts, hovering at rest.
    pub start: Vec3,
    /// Number of attitude ticks in the run.
    pub ticks: u64,
    pub steady_from_s: f64,
    pub settling_band: f64,
}

/// The disturbance as flown: `None` amplitude means disabled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbancePlan {
    pub enabled: bool,
    pub amplitude: f64,
    /// Attitude ticks each draw is held.
    pub hold_ticks: u32,
    pub seed: u64,
}

/// Task ids in the schedule table.
pub const POSITION_TASK: usize = 0;
pub const ATTITUDE_TASK: usize = 1;

/// A validated run: typed parameters, tick counts, and the configuration it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub config: Config,
    pub airframe: Airframe,
    pub integration_step_s: f64,
    /// Attitude period (s): the minor frame and the plant's tick.
    pub tick_s: f64,
    /// Position task period in attitude ticks.
    pub position_every: u32,
    pub controller: ControllerKind,
    pub position: PositionController,
    pub attitude: AttitudeController,
    pub mixer: Mixer,
    pub scenario: ScenarioPlan,
    pub disturbance: DisturbancePlan,
    /// λ per axis when the controller is the SMC.
    pub smc_lambda: [f64; 3],
    /// The static schedule of the position and attitude tasks.
    pub schedule: ScheduleTable,
    /// The failsafe's limits in attitude cycles.
    pub failsafe: FailsafeLimits,
    /// How far into each tick the command computed at its start takes effect (s): the actuation
    /// delay with `plant.actuation = "scheduled"`, 0 with `"latest"` (in `sim` and lockstep).
    pub actuation_delay_s: f64,
}

fn positive(key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(invalid(key, v, "must be a positive number")) }
}

fn non_negative(key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(invalid(key, v, "must be zero or a positive number")) }
}

fn finite(key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() { Ok(v) } else { Err(invalid(key, v, "must be a finite number")) }
}

fn vec3(key: &str, v: [f64; 3], check: fn(&str, f64) -> Result<f64, ConfigError>) -> Result<Vec3, ConfigError> {
    for (i, x) in v.iter().enumerate() {
        check(&format!("{key}[{i}]"), *x)?;
    }
    Ok(Vec3::from(v))
}

fn positive_odd(key: &str, v: i64) -> Result<u32, ConfigError> {
    match u32::try_from(v) {
        Ok(n) if n % 2 == 1 => Ok(n),
        _ => Err(invalid(key, v, "must be a positive odd integer")),
    }
}

fn ntsmc_axis(prefix: &str, c: &NtsmcAxisConfig) -> Result<NtsmcAxis, ConfigError> {
    let key = |k: &str| format!("{prefix}.{k}");
    let p = positive_odd(&key("p"), c.p)?;
    let q = positive_odd(&key("q"), c.q)?;
    let ratio = f64::from(p) / f64::from(q);
    if !(1.0 < ratio && ratio < 2.0) {
        return Err(invalid(&key("p"), format!("{p} (with q = {q}, p/q = {ratio:.4})"), "p/q must lie strictly between 1 and 2"));
    }
    Ok(NtsmcAxis {
        beta: positive(&key("beta"), c.beta)?,
        p,
        q,
        epsilon: positive(&key("epsilon"), c.epsilon)?,
        d: positive(&key("d"), c.d)?,
        eta: positive(&key("eta"), c.eta)?,
    })
}

/// The number of whole `unit`s in `value`, if it is one (to a part in 10⁹).
fn whole_multiple(value: f64, unit: f64) -> Option<u64> {
    let n = (value / unit).round();
    (n >= 1.0 && ((value / unit) - n).abs() < 1e-9 * n.max(1.0)).then_some(n as u64)
}

impl Plan {
    /// Validates `config` into a plan.
    pub fn new(config: Config) -> Result<Self, ConfigError> {
        let v = &config.vehicle;
        let airframe = Airframe {
            mass: positive("vehicle.mass", v.mass)?,
            gravity: positive("vehicle.gravity", v.gravity)?,
            arm_length: positive("vehicle.arm_length", v.arm_length)?,
            thrust_coeff: positive("vehicle.thrust_coeff", v.thrust_coeff)?,
            drag_coeff: positive("vehicle.drag_coeff", v.drag_coeff)?,
            inertia: vec3("vehicle.inertia", v.inertia, positive)?,
            motor_time_constant: positive("vehicle.motor_time_constant", v.motor_time_constant)?,
            rotor_speed_min: non_negative("vehicle.rotor_speed_min", v.rotor_speed_min)?,
            rotor_speed_max: positive("vehicle.rotor_speed_max", v.rotor_speed_max)?,
        };
        if airframe.rotor_speed_max <= airframe.rotor_speed_min {
            return Err(invalid("vehicle.rotor_speed_max", v.rotor_speed_max, "must exceed vehicle.rotor_speed_min"));
        }
        let hover = airframe.hover_rotor_speed();
        if hover >= airframe.rotor_speed_max {
            return Err(invalid(
                "vehicle.rotor_speed_max",
                v.rotor_speed_max,
                format!("must exceed the hover speed sqrt(m g / 4 k_T) = {hover:.1} rad/s"),
            ));
        }

        let s = &config.schedule;
        if s.attitude_period_us == 0 {
            return Err(invalid("schedule.attitude_period_us", 0, "must be a positive number of microseconds"));
        }
        if s.position_period_us == 0 || s.position_period_us % s.attitude_period_us != 0 {
            return Err(invalid(
                "schedule.position_period_us",
                s.position_period_us,
                format!("must be a whole multiple of schedule.attitude_period_us ({})", s.attitude_period_us),
            ));
        }
        let tick_s = f64::from(s.attitude_period_us) * 1e-6;
        let position_every = s.position_period_us / s.attitude_period_us;

        let step = positive("plant.integration_step_s", config.plant.integration_step_s)?;
        if whole_multiple(tick_s, step).is_none() {
            return Err(invalid("plant.integration_step_s", step, format!("must divide the attitude period ({tick_s} s)")));
        }

        let n = &config.ntsmc;
        let ntsmc = [ntsmc_axis("ntsmc.x", &n.x)?, ntsmc_axis("ntsmc.y", &n.y)?, ntsmc_axis("ntsmc.z", &n.z)?];
        let smc_lambda = match config.smc.lambda {
            Some(l) => vec3("smc.lambda", l, positive)?.into(),
            None => ntsmc.map(|a| a.equivalent_smc_lambda()),
        };
        let pc = &config.position;
        let law = match pc.controller {
            ControllerKind::Ntsmc => PositionLaw::Ntsmc(ntsmc),
            ControllerKind::Smc => PositionLaw::Smc(std::array::from_fn(|i| SmcAxis {
                lambda: smc_lambda[i],
                epsilon: ntsmc[i].epsilon,
                d: ntsmc[i].d,
                eta: ntsmc[i].eta,
            })),
        };
        let max_tilt_deg = positive("position.max_tilt_deg", pc.max_tilt_deg)?;
        if max_tilt_deg >= 90.0 {
            return Err(invalid("position.max_tilt_deg", max_tilt_deg, "must be below 90"));
        }
        let thrust_min = non_negative("position.thrust_min", pc.thrust_min)?;
        let thrust_max = positive("position.thrust_max", pc.thrust_max)?;
        let weight = airframe.mass * airframe.gravity;
        if !(thrust_min < weight && weight < thrust_max) {
            return Err(invalid(
                "position.thrust_max",
                format!("{thrust_max} (thrust_min {thrust_min})"),
                format!("the thrust limits must bracket the weight m g = {weight:.3} N"),
            ));
        }
        let position = PositionController {
            law,
            boundary: pc.boundary.function(),
            extraction: Extraction {
                mass: airframe.mass,
                gravity: airframe.gravity,
                max_tilt: max_tilt_deg.to_radians(),
                thrust_min,
                thrust_max,
            },
        };

        let a = &config.attitude;
        let gains = |axis: &str, g: &crate::config::PidAxisConfig| -> Result<AxisGains, ConfigError> {
            let key = |k: &str| format!("attitude.{axis}.{k}");
            Ok(AxisGains {
                kp: non_negative(&key("kp"), g.kp)?,
                kwp: non_negative(&key("kwp"), g.kwp)?,
                kwi: non_negative(&key("kwi"), g.kwi)?,
                kwd: non_negative(&key("kwd"), g.kwd)?,
            })
        };
        let attitude = AttitudeController::new(
            [gains("roll", &a.roll)?, gains("pitch", &a.pitch)?, gains("yaw", &a.yaw)?],
            airframe.inertia,
            non_negative("attitude.integrator_limit", a.integrator_limit)?,
            tick_s,
            a.derivative.reading(),
        );
        let mixer = Mixer {
            arm_length: airframe.arm_length,
            thrust_coeff: airframe.thrust_coeff,
            drag_coeff: airframe.drag_coeff,
            rotor_speed_min: airframe.rotor_speed_min,
            rotor_speed_max: airframe.rotor_speed_max,
        };

        let sc = &config.scenario;
        let duration = positive("scenario.duration_s", sc.duration_s)?;
        if duration > 86_400.0 {
            return Err(invalid("scenario.duration_s", duration, "must be at most one day (86400 s)"));
        }
        let ticks = (duration / tick_s).round() as u64;
        if ticks == 0 {
            return Err(invalid("scenario.duration_s", duration, "must be at least one attitude period"));
        }
        let settling_band = positive("scenario.settling_band", sc.settling_band)?;
        let steady_from_s = non_negative("scenario.steady_from_s", sc.steady_from_s)?;
        let (reference, start) = match sc.kind {
            ScenarioKind::Setpoint => {
                let target = vec3("scenario.setpoint.target", sc.setpoint.target, finite)?;
                let start = vec3("scenario.setpoint.start", sc.setpoint.start, finite)?;
                if target == start {
                    return Err(invalid("scenario.setpoint.target", format!("{target:?}"), "must differ from the start"));
                }
                let yaw = finite("scenario.setpoint.yaw_deg", sc.setpoint.yaw_deg)?.to_radians();
                (Reference::Setpoint { target, yaw }, start)
            }
            ScenarioKind::Helix => {
                let h = &sc.helix;
                let reference = Reference::Helix {
                    radius: non_negative("scenario.helix.radius", h.radius)?,
                    angular_rate: finite("scenario.helix.angular_rate", h.angular_rate)?,
                    climb_rate: finite("scenario.helix.climb_rate", h.climb_rate)?,
                };
                (reference, reference.sample(0.0).position)
            }
        };

        let deadline = |key: &str, v: u32, period: u32| {
            if v == 0 || v > period {
                Err(invalid(key, v, format!("must be positive and at most the task's period ({period} µs)")))
            } else {
                Ok(v)
            }
        };
        let attitude_deadline = deadline("schedule.attitude_deadline_us", s.attitude_deadline_us, s.attitude_period_us)?;
        let position_deadline = deadline("schedule.position_deadline_us", s.position_deadline_us, s.position_period_us)?;
        let r = &config.realtime;
        for (key, p) in [("realtime.priority", r.priority), ("realtime.participant_priority", r.participant_priority)] {
            if !(0..=99).contains(&p) {
                return Err(invalid(key, p, "must be 0 (SCHED_OTHER) or a SCHED_FIFO priority 1-99"));
            }
        }
        for (key, c) in [("realtime.cpu", r.cpu), ("realtime.participant_cpu", r.participant_cpu)] {
            if c < -1 {
                return Err(invalid(key, c, "must be a CPU number, or -1 for no pinning"));
            }
        }
        if r.release_offset_us >= s.attitude_period_us {
            return Err(invalid("realtime.release_offset_us", r.release_offset_us, "must be less than the attitude period"));
        }
        let p = &config.plant;
        let actuation_delay_s = match p.actuation {
            ActuationKind::Latest => 0.0,
            ActuationKind::Scheduled => {
                let d = p.actuation_delay_us;
                if d == 0 || d >= s.attitude_period_us {
                    return Err(invalid(
                        "plant.actuation_delay_us",
                        d,
                        "must be positive and less than the attitude period with plant.actuation = \"scheduled\" (\"latest\" is the undelayed model)",
                    ));
                }
                if s.release == ReleaseKind::Time && r.release_offset_us >= d {
                    return Err(invalid(
                        "realtime.release_offset_us",
                        r.release_offset_us,
                        format!("must be less than plant.actuation_delay_us ({d}) with a time release and scheduled actuation, or every command misses its instant"),
                    ));
                }
                f64::from(d) * 1e-6
            }
        };
        for (key, v) in [("realtime.sensor_margin_us", r.sensor_margin_us), ("realtime.sensor_window_us", r.sensor_window_us)] {
            if v >= s.attitude_period_us {
                return Err(invalid(key, v, "must be less than the attitude period"));
            }
        }
        for (key, v) in [("realtime.spin_us", r.spin_us), ("realtime.participant_spin_us", r.participant_spin_us)] {
            if v >= s.attitude_period_us {
                return Err(invalid(key, v, "must be less than the attitude period"));
            }
        }
        if r.plant_silence_ms == 0 {
            return Err(invalid("realtime.plant_silence_ms", 0, "must be positive"));
        }
        let l = &config.lockstep;
        if l.hand_off_timeout_ms == 0 {
            return Err(invalid("lockstep.hand_off_timeout_ms", 0, "must be positive"));
        }
        if l.join_timeout_ms == 0 {
            return Err(invalid("lockstep.join_timeout_ms", 0, "must be positive"));
        }
        // Budgets are the utilisation check's worst-case execution times: generous multiples of
        // what the benchmarks measure (about 0.1 µs for each step).
        let schedule = ScheduleTable::new(vec![
            TaskSpec {
                name: "position",
                period_us: s.position_period_us,
                offset_us: 0,
                deadline_us: position_deadline,
                order: 0,
                budget_us: 50,
            },
            TaskSpec {
                name: "attitude",
                period_us: s.attitude_period_us,
                offset_us: 0,
                deadline_us: attitude_deadline,
                order: 1,
                budget_us: 50,
            },
        ])
        .map_err(|e| invalid("schedule", format!("{:?}", (s.attitude_period_us, s.position_period_us)), e.to_string()))?;

        let d = &config.disturbance;
        let amplitude = non_negative("disturbance.amplitude", d.amplitude)?;
        let hold = positive("disturbance.hold_s", d.hold_s)?;
        let hold_ticks = whole_multiple(hold, tick_s)
            .and_then(|n| u32::try_from(n).ok())
            .ok_or_else(|| invalid("disturbance.hold_s", hold, format!("must be a whole multiple of the attitude period ({tick_s} s)")))?;

        let f = &config.failsafe;
        let tilt = positive("failsafe.max_tilt_deg", f.max_tilt_deg)?;
        if tilt > 180.0 {
            return Err(invalid("failsafe.max_tilt_deg", tilt, "must be at most 180"));
        }
        let cycles_of_ms = |ms: u32| (u64::from(ms) * 1000).div_ceil(u64::from(s.attitude_period_us));
        if f.descent_ms == 0 {
            return Err(invalid("failsafe.descent_ms", 0, "must be a positive number of milliseconds"));
        }
        for (key, v) in [("failsafe.executive_silence_ms", f.executive_silence_ms), ("failsafe.command_timeout_ms", f.command_timeout_ms)] {
            if v == 0 {
                return Err(invalid(key, v, "must be a positive number of milliseconds"));
            }
        }
        if f.miss_trip > 0 && f.miss_up == 0 {
            return Err(invalid("failsafe.miss_up", 0, "must be positive when failsafe.miss_trip is (0 turns the counter off)"));
        }
        let failsafe = FailsafeLimits {
            enabled: f.enabled,
            stale_cycles: u64::from(f.stale_state_periods),
            min_cos_tilt: tilt.to_radians().cos(),
            miss_up: f.miss_up,
            miss_down: f.miss_down,
            miss_trip: f.miss_trip,
            hold_cycles: cycles_of_ms(f.hold_ms),
            descent_cycles: cycles_of_ms(f.descent_ms),
        };
        Ok(Self {
            airframe,
            integration_step_s: step,
            tick_s,
            position_every,
            controller: pc.controller,
            position,
            attitude,
            mixer,
            scenario: ScenarioPlan { kind: sc.kind, reference, start, ticks, steady_from_s, settling_band },
            disturbance: DisturbancePlan { enabled: d.enabled, amplitude, hold_ticks, seed: d.seed },
            smc_lambda,
            schedule,
            failsafe,
            actuation_delay_s,
            config,
        })
    }

    /// Duration of the run (s).
    pub fn duration_s(&self) -> f64 {
        self.scenario.ticks as f64 * self.tick_s
    }

    pub fn boundary(&self) -> BoundaryKind {
        self.config.position.boundary
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(edit: impl FnOnce(&mut Config)) -> ConfigError {
        let mut c = Config::default();
        edit(&mut c);
        Plan::new(c).unwrap_err()
    }

    #[test]
    fn the_default_is_valid_and_matches_the_tables() {
        let p = Plan::new(Config::default()).unwrap();
        assert_eq!(p.position_every, 5);
        assert_eq!(p.scenario.ticks, 30_000);
        assert_eq!(p.disturbance.hold_ticks, 100);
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
        assert_eq!(p.schedule.frame(0), &[POSITION_TASK, ATTITUDE_TASK]);
        assert_eq!(p.schedule.frame(1), &[ATTITUDE_TASK]);
        assert_eq!(p.schedule.major_us(), 5000);
    }

    #[test]
    fn the_message_names_key_and_value() {
        let e = err(|c| c.vehicle.mass = -2.0).to_string();
        assert_eq!(e, "invalid configuration: `vehicle.mass` = -2: must be a positive number");
    }
}
