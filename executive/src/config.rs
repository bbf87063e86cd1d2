//! The configuration file: one TOML document covering Tables 1–3, limits, rates, scenario and
//! disturbance.
//!
//! This module only parses: unknown keys are refused, missing keys take the defaults below, and
//! nothing is checked beyond types. [`crate::plan`] turns a `Config` into a validated plan.
//! The defaults are written twice, here and in `default.toml` (the commented file that
//! `executive config --print-default` prints); a test keeps the two equal.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// The commented default configuration, as `config --print-default` prints it.
pub const DEFAULT_TOML: &str = include_str!("default.toml");

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    pub vehicle: VehicleConfig,
    pub plant: PlantConfig,
    pub schedule: ScheduleConfig,
    pub position: PositionConfig,
    pub ntsmc: NtsmcConfig,
    pub smc: SmcConfig,
    pub attitude: AttitudeConfig,
    pub scenario: ScenarioConfig,
    pub disturbance: DisturbanceConfig,
    pub realtime: RealtimeConfig,
    pub lockstep: LockstepConfig,
    pub failsafe: FailsafeConfig,
    pub sensors: SensorsConfig,
    pub estimator: EstimatorConfig,
}

/// Table 1, plus the rotor limits the paper leaves out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleConfig {
    pub mass: f64,
    pub gravity: f64,
    pub arm_length: f64,
    pub thrust_coeff: f64,
    pub drag_coeff: f64,
    pub inertia: [f64; 3],
    pub motor_time_constant: f64,
    pub rotor_speed_min: f64,
    pub rotor_speed_max: f64,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        let a = plant::Airframe::default();
        Self {
            mass: a.mass,
            gravity: a.gravity,
            arm_length: a.arm_length,
            thrust_coeff: a.thrust_coeff,
            drag_coeff: a.drag_coeff,
            inertia: a.inertia.into(),
            motor_time_constant: a.motor_time_constant,
            rotor_speed_min: a.rotor_speed_min,
            rotor_speed_max: a.rotor_speed_max,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    /// Longest internal RK4 step (s); must divide the attitude period.
    pub integration_step_s: f64,
    pub actuation: ActuationKind,
    /// `scheduled`: the command computed from the state of tick k takes effect this long after
    /// tick k (µs), in every mode; below the attitude period.
    pub actuation_delay_us: u32,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self { integration_step_s: 0.001, actuation: ActuationKind::Scheduled, actuation_delay_us: 200 }
    }
}

/// When the plant applies a rotor command (`plant.actuation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActuationKind {
    /// Command k at tick k + `actuation_delay_us`, in every mode: a real-time run whose commands
    /// all come in time flies exactly what `sim` and lockstep fly. A command that misses its
    /// instant is not applied (the previous one holds) and counted.
    Scheduled,
    /// The newest command at each tick: at once over the tick in `sim` and lockstep, one tick
    /// late in real time (the behaviour before `scheduled`).
    Latest,
}

impl ActuationKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Scheduled => "scheduled",
            Self::Latest => "latest",
        }
    }
}

/// What releases a real-time frame (`schedule.release`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReleaseKind {
    /// The clock: frame k at the plant's tick k + `realtime.release_offset_us`.
    Time,
    /// The plant's state k arriving (looked for from `realtime.sensor_margin_us` before tick k,
    /// for up to `realtime.sensor_window_us` after it).
    Sensor,
}

impl ReleaseKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Time => "time",
            Self::Sensor => "sensor",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScheduleConfig {
    /// Attitude task period (µs): the minor frame and the plant's tick.
    pub attitude_period_us: u32,
    /// Position task period (µs): a whole multiple of the attitude period.
    pub position_period_us: u32,
    /// Relative deadlines (µs). In real time the rotor command must reach the plant before its
    /// next tick, one period after the state it was computed from.
    pub attitude_deadline_us: u32,
    pub position_deadline_us: u32,
    /// Real time: what releases a frame.
    pub release: ReleaseKind,
}

impl Default for ScheduleConfig {
    fn default() -> Self {
        Self { attitude_period_us: 1000, position_period_us: 5000, attitude_deadline_us: 500, position_deadline_us: 500, release: ReleaseKind::Sensor }
    }
}

/// Real-time set-up of `executive run --mode realtime`. Each step is reported as granted or
/// refused; a refusal degrades with a warning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RealtimeConfig {
    /// SCHED_FIFO priority of the executive's dispatcher thread, 1–99 (0: stay SCHED_OTHER).
    pub priority: i32,
    /// CPU the dispatcher is pinned to (−1: not pinned).
    pub cpu: i32,
    /// The same for the plant and the disturbance generator.
    pub participant_priority: i32,
    pub participant_cpu: i32,
    /// mlockall every process of the run.
    pub lock_memory: bool,
    /// Hold /dev/cpu_dma_latency at 0 during the run (keeps the CPUs out of deep idle).
    pub cpu_dma_latency: bool,
    /// Finish each sleep with a spin of this many µs (0: sleep only): the dispatcher's (time
    /// release), and the plant's to each tick.
    pub spin_us: u32,
    pub participant_spin_us: u32,
    /// Time release: the executive's frames start this long after the plant's ticks (µs), so
    /// each frame finds the state of its own cycle.
    pub release_offset_us: u32,
    /// Sensor release: the dispatcher sleeps until this long before the state is due, then
    /// polls for it, spinning (µs); a state not there this long after it was due is a miss.
    pub sensor_margin_us: u32,
    pub sensor_window_us: u32,
    pub overrun_policy: OverrunPolicyKind,
    /// Real time: a plant that publishes nothing new for this long is declared lost (ms). A dead
    /// plant is noticed sooner, by the supervisor; this catches one that hangs. It is well above
    /// the VM's stalls of several milliseconds.
    pub plant_silence_ms: u32,
    /// Sample, beside the cycle, what can make a release late, and give each late release its
    /// likeliest cause (needs the dispatcher pinned: `cpu` ≥ 0).
    pub cause_sampler: bool,
    /// A release that starts later than this after it was released is explained (µs; 0: later
    /// than its task's deadline).
    pub late_threshold_us: u32,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            priority: 80,
            cpu: 1,
            participant_priority: 80,
            participant_cpu: 0,
            lock_memory: true,
            cpu_dma_latency: true,
            spin_us: 0,
            participant_spin_us: 0,
            release_offset_us: 500,
            sensor_margin_us: 50,
            sensor_window_us: 500,
            overrun_policy: OverrunPolicyKind::Skip,
            plant_silence_ms: 250,
            cause_sampler: true,
            late_threshold_us: 0,
        }
    }
}

/// What the dispatcher does when a frame runs past the next frame's release
/// (`realtime.overrun_policy`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OverrunPolicyKind {
    /// Skip the frames that can meet no deadline; run late those that still can.
    Skip,
    /// Run every release, late, and count it.
    RunLate,
}

impl OverrunPolicyKind {
    pub fn policy(self) -> scheduling::OverrunPolicy {
        match self {
            Self::Skip => scheduling::OverrunPolicy::Skip,
            Self::RunLate => scheduling::OverrunPolicy::RunLate,
        }
    }
}

/// The failsafe of `executive run` ([`crate::failsafe`]): what trips it and how it acts, and the
/// participants' own guards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FailsafeConfig {
    /// Off: the checks still run and count, but never act.
    pub enabled: bool,
    /// Real time: a state older than this many attitude periods trips it.
    pub stale_state_periods: u32,
    /// A tilt beyond this (degrees from level) cuts the rotors at once.
    pub max_tilt_deg: f64,
    /// Up/down deadline-miss counter (real time): each missed or skipped release adds `miss_up`,
    /// each on-time one takes `miss_down` away; reaching `miss_trip` trips it.
    pub miss_up: u32,
    pub miss_down: u32,
    pub miss_trip: u32,
    /// Actions, in increasing severity: hold the last good command this long (ms), then ramp the
    /// thrust to zero over `descent_ms`, then rotors off.
    pub hold_ms: u32,
    pub descent_ms: u32,
    /// A participant that hears nothing from the executive for this long leaves the run (ms).
    pub executive_silence_ms: u32,
    /// The plant's ESCs cut the rotors when no command came for this long (ms).
    pub command_timeout_ms: u32,
    /// Real time: a disturbance generator that publishes nothing for this many hold periods is
    /// lost.
    pub disturbance_silence_periods: u32,
}

impl Default for FailsafeConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            stale_state_periods: 20,
            max_tilt_deg: 60.0,
            miss_up: 2,
            miss_down: 1,
            miss_trip: 100,
            hold_ms: 100,
            descent_ms: 2000,
            executive_silence_ms: 500,
            command_timeout_ms: 50,
            disturbance_silence_periods: 5,
        }
    }
}

/// Hand-off limits of multi-process runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LockstepConfig {
    /// Lockstep: longest wait for a participant's sample in one tick (ms).
    pub hand_off_timeout_ms: u32,
    /// Both modes: longest wait for the participants to join (ms).
    pub join_timeout_ms: u32,
}

impl Default for LockstepConfig {
    fn default() -> Self {
        Self { hand_off_timeout_ms: 2000, join_timeout_ms: 10_000 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    Ntsmc,
    Smc,
}

impl ControllerKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Ntsmc => "ntsmc",
            Self::Smc => "smc",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoundaryKind {
    /// The paper's, exactly as written (discontinuous at |s| = ε).
    Sigmoid,
    /// Continuous saturation `clamp(s/ε, −1, 1)`.
    Saturation,
}

impl BoundaryKind {
    pub fn name(self) -> &'static str {
        self.function().name()
    }

    pub fn function(self) -> controllers::BoundaryFunction {
        match self {
            Self::Sigmoid => controllers::BoundaryFunction::PaperSigmoid,
            Self::Saturation => controllers::BoundaryFunction::Saturation,
        }
    }

    pub fn other(self) -> Self {
        match self {
            Self::Sigmoid => Self::Saturation,
            Self::Saturation => Self::Sigmoid,
        }
    }
}

/// The position task: which law, which boundary function, and the extraction's limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PositionConfig {
    pub controller: ControllerKind,
    pub boundary: BoundaryKind,
    pub max_tilt_deg: f64,
    pub thrust_min: f64,
    pub thrust_max: f64,
}

impl Default for PositionConfig {
    fn default() -> Self {
        Self {
            controller: ControllerKind::Ntsmc,
            boundary: BoundaryKind::Saturation,
            max_tilt_deg: 35.0,
            thrust_min: 1.0,
            thrust_max: 36.0,
        }
    }
}

/// One row of Table 2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NtsmcAxisConfig {
    pub beta: f64,
    pub p: i64,
    pub q: i64,
    pub epsilon: f64,
    pub d: f64,
    pub eta: f64,
}

/// Table 2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NtsmcConfig {
    pub x: NtsmcAxisConfig,
    pub y: NtsmcAxisConfig,
    pub z: NtsmcAxisConfig,
}

impl Default for NtsmcConfig {
    fn default() -> Self {
        let xy = NtsmcAxisConfig { beta: 1.1, p: 15, q: 13, epsilon: 0.2, d: 1.0, eta: 0.01 };
        Self { x: xy.clone(), y: xy, z: NtsmcAxisConfig { beta: 2.0, p: 13, q: 11, epsilon: 0.1, d: 5.0, eta: 0.01 } }
    }
}

/// The SMC baseline shares D, η and ε with `[ntsmc]`; only λ is its own.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SmcConfig {
    /// λ per axis (x, y, z). Absent: `λ = β^(q/p)` from `[ntsmc]`, the slope with the same
    /// on-surface speed at |e| = 1 m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lambda: Option<[f64; 3]>,
}

/// One row of Table 3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidAxisConfig {
    pub kp: f64,
    pub kwp: f64,
    pub kwi: f64,
    pub kwd: f64,
}

/// Table 3 and the anti-windup bound.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AttitudeConfig {
    pub derivative: DerivativeKind,
    pub integrator_limit: f64,
    pub roll: PidAxisConfig,
    pub pitch: PidAxisConfig,
    pub yaw: PidAxisConfig,
}

impl Default for AttitudeConfig {
    fn default() -> Self {
        let rp = PidAxisConfig { kp: 4.5, kwp: 6.0, kwi: 0.01, kwd: 0.2 };
        Self {
            derivative: DerivativeKind::Error,
            integrator_limit: 0.5,
            roll: rp.clone(),
            pitch: rp,
            yaw: PidAxisConfig { kp: 1.0, kwp: 2.0, kwi: 0.0, kwd: 0.01 },
        }
    }
}

/// What the rate PID's derivative acts on (`attitude.derivative`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DerivativeKind {
    /// The rate error, as a PID is written.
    Error,
    /// The measured rate only (PX4's rate controller).
    Measurement,
}

impl DerivativeKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Error => "error",
            Self::Measurement => "measurement",
        }
    }

    pub fn reading(self) -> controllers::Derivative {
        match self {
            Self::Error => controllers::Derivative::Error,
            Self::Measurement => controllers::Derivative::Measurement,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ScenarioKind {
    Setpoint,
    Helix,
}

impl ScenarioKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Setpoint => "setpoint",
            Self::Helix => "helix",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScenarioConfig {
    pub kind: ScenarioKind,
    pub duration_s: f64,
    /// Start of the "steady" window for RMSE and maximum error (s).
    pub steady_from_s: f64,
    /// Settling band as a fraction of each axis's step.
    pub settling_band: f64,
    pub setpoint: SetpointConfig,
    pub helix: HelixConfig,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        Self {
            kind: ScenarioKind::Setpoint,
            duration_s: 30.0,
            steady_from_s: 5.0,
            settling_band: 0.05,
            setpoint: SetpointConfig::default(),
            helix: HelixConfig::default(),
        }
    }
}

/// Start hovering at `start`, fly to `target` (NED), hold `yaw_deg`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SetpointConfig {
    pub start: [f64; 3],
    pub target: [f64; 3],
    pub yaw_deg: f64,
}

impl Default for SetpointConfig {
    fn default() -> Self {
        Self { start: [0.0; 3], target: [5.0, 5.0, -5.0], yaw_deg: 0.0 }
    }
}

/// `x = r sin(ωt)`, `y = r cos(ωt)`, `z = −c t`; the vehicle starts hovering at the reference's
/// start point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HelixConfig {
    pub radius: f64,
    pub angular_rate: f64,
    pub climb_rate: f64,
}

impl Default for HelixConfig {
    fn default() -> Self {
        Self { radius: 2.0, angular_rate: 0.5, climb_rate: 2.0 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DisturbanceConfig {
    pub enabled: bool,
    /// Uniform in ±amplitude (m/s²) on each axis.
    pub amplitude: f64,
    /// How long each draw is held (s); a whole multiple of the attitude period.
    pub hold_s: f64,
    pub seed: u64,
}

impl Default for DisturbanceConfig {
    fn default() -> Self {
        Self { enabled: false, amplitude: 0.5, hold_s: 0.1, seed: 1 }
    }
}

/// `[sensors]`: the plant's IMU and position sensor. Off, the plant publishes only its true
/// state and every flight is the one before sensors existed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorsConfig {
    pub enabled: bool,
    /// The IMU's figures by name (`plant::sensors::IMU_PRESETS`); `[sensors.gyro]` and
    /// `[sensors.accel]` override them value by value.
    pub preset: String,
    /// The position sensor's by name (`plant::sensors::POSITION_PRESETS`); `[sensors.fix]`
    /// overrides them.
    pub position_preset: String,
    /// Seed of every sensor's noise (each sensor draws from its own stream of it).
    pub seed: u64,
    pub gyro: TriadOverrides,
    pub accel: TriadOverrides,
    pub fix: FixOverrides,
}

impl Default for SensorsConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            preset: "px4-iris".into(),
            position_preset: "mocap".into(),
            seed: 1,
            gyro: TriadOverrides::default(),
            accel: TriadOverrides::default(),
            fix: FixOverrides::default(),
        }
    }
}

/// Values of one IMU triad that replace its preset's (absent: the preset's). Units: rad/s for the
/// gyroscope, m/s² for the accelerometer; `range` and `resolution` 0 mean none.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TriadOverrides {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_density: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub random_walk: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turn_on_bias_sigma: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub range: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resolution: Option<f64>,
}

/// Values of the position sensor that replace its preset's (absent: the preset's).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FixOverrides {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position_sigma: Option<f64>,
    /// σ of a velocity output (m/s per axis) or a heading output (rad); either set turns that
    /// output on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity_sigma: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heading_sigma: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latency_s: Option<f64>,
}

/// What the controllers fly on (`estimator.kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EstimatorKind {
    /// The plant's true state.
    Truth,
    /// The estimator tasks' estimate from the sensors (needs `sensors.enabled`).
    Complementary,
}

impl EstimatorKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Truth => "truth",
            Self::Complementary => "complementary",
        }
    }
}

/// `[estimator]`: the estimator tasks and their gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorConfig {
    pub kind: EstimatorKind,
    /// The attitude filter's proportional and integral gains (rad/s, rad/s² per rad).
    pub attitude_kp: f64,
    pub attitude_ki: f64,
    /// Relative deadlines of the attitude estimator and the position estimator (µs).
    pub attitude_deadline_us: u32,
    pub position_deadline_us: u32,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        let g = controllers::estimator::AttitudeEstimatorParams::default();
        Self { kind: EstimatorKind::Truth, attitude_kp: g.kp, attitude_ki: g.ki, attitude_deadline_us: 300, position_deadline_us: 300 }
    }
}

/// A configuration file that could not be read or parsed.
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    #[error("cannot read config file {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("config file {path}: {message}")]
    Parse { path: String, message: String },
}

impl Config {
    /// Parses TOML text; `origin` names the source in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigFileError> {
        toml::from_str(text).map_err(|e| ConfigFileError::Parse { path: origin.to_owned(), message: e.to_string() })
    }

    pub fn from_file(path: &Path) -> Result<Self, ConfigFileError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Read { path: shown.clone(), source })?;
        Self::from_toml(&text, &shown)
    }

    /// The configuration as TOML (the effective one a run used, for its output folder).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("every config value has a TOML form")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_commented_default_file_is_the_default() {
        assert_eq!(Config::from_toml(DEFAULT_TOML, "default.toml").unwrap(), Config::default());
    }

    #[test]
    fn serialised_config_parses_back_to_itself() {
        let mut c = Config::default();
        c.smc.lambda = Some([1.0, 2.0, 3.0]);
        assert_eq!(Config::from_toml(&c.to_toml(), "x").unwrap(), c);
    }

    #[test]
    fn a_partial_file_takes_defaults_for_the_rest() {
        let c = Config::from_toml("[vehicle]\nmass = 2.0\n", "x").unwrap();
        assert_eq!(c.vehicle.mass, 2.0);
        assert_eq!(c.vehicle.gravity, 9.8);
        assert_eq!(c.ntsmc, NtsmcConfig::default());
    }

    #[test]
    fn unknown_keys_are_refused_by_name() {
        let e = Config::from_toml("[vehicle]\nmas = 2.0\n", "x").unwrap_err().to_string();
        assert!(e.contains("mas"), "{e}");
        let e = Config::from_toml("[ntsmc.x]\nbeta = 1.0\np = 15\nq = 13\nepsilon = 0.2\nd = 1.0\neta = 0.1\ngain = 3\n", "x")
            .unwrap_err()
            .to_string();
        assert!(e.contains("gain"), "{e}");
    }
}
