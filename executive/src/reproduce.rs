//! `executive reproduce`: the paper's two experiments for both controllers and both boundary
//! functions, the SMC's λ sweep, Tables 4 and 5 as measured beside the paper's claims, what
//! each reading the paper leaves open does to them (flown the other way, one at a time), and
//! both tables again flown on noisy sensors through the estimators, with the estimators' error.
//!
//! The paper's numbers appear only in the `paper` columns, labelled as claims; nothing here is
//! tuned towards them.

use crate::{
    config::{ActuationKind, BoundaryKind, Config, ControllerKind, DerivativeKind, EstimatorKind, ScenarioKind},
    plan::{ConfigError, Plan},
    plots::{Labelled, write_run_plots},
    sim::{Settling, SimOutcome, SimReport, Xyz, simulate},
};
use serde::Serialize;
use std::fmt::Write;
use std::path::Path;

/// The paper's claimed results (docs/reproduction.md, "The paper's claims").
pub mod paper {
    /// Table 4, set-point settling time (s): x, y, z, total.
    pub const SETTLING_NTSMC: [f64; 4] = [6.2, 6.1, 5.8, 6.2];
    pub const SETTLING_SMC: [f64; 4] = [10.3, 10.5, 9.9, 10.5];
    /// Table 5, NTSMC on the helix (m): x, y, z.
    pub const RMSE_CLEAN: [f64; 3] = [0.032, 0.029, 0.041];
    pub const RMSE_DISTURBED: [f64; 3] = [0.128, 0.121, 0.145];
    pub const MAX_ERR_DISTURBED: [f64; 3] = [0.142, 0.138, 0.150];
}

/// Multiples of the rule's λ that the sweep flies.
pub const LAMBDA_SCALES: [f64; 5] = [0.5, 0.75, 1.0, 1.5, 2.0];

#[derive(Debug, Clone, Serialize)]
pub struct ByController<T> {
    pub ntsmc: T,
    pub smc: T,
}

#[derive(Debug, Clone, Serialize)]
pub struct CleanDisturbed<T> {
    pub clean: T,
    pub disturbed: T,
}

/// Both experiments for both controllers with one boundary function.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentSet {
    pub boundary: &'static str,
    pub setpoint: ByController<SimReport>,
    pub helix: ByController<CleanDisturbed<SimReport>>,
}

#[derive(Debug, Clone, Serialize)]
pub struct LambdaPoint {
    pub scale: f64,
    pub lambda: Xyz,
    pub setpoint: SimReport,
    pub helix_disturbed: SimReport,
}

#[derive(Debug, Clone, Serialize)]
pub struct PaperValues {
    pub settling_s: ByController<[f64; 4]>,
    pub helix_ntsmc_rmse_clean_m: [f64; 3],
    pub helix_ntsmc_rmse_disturbed_m: [f64; 3],
    pub helix_ntsmc_max_err_disturbed_m: [f64; 3],
}

/// One reading the paper leaves open, taken as configured or changed alone: the NTSMC's
/// headline figures with it.
#[derive(Debug, Clone, Serialize)]
pub struct ReadingEffect {
    /// "as configured", or the one setting changed.
    pub reading: String,
    /// Set-point settling (configured boundary).
    pub setpoint_settling_s: Settling,
    /// Clean helix RMSE over the whole run (configured boundary).
    pub helix_rmse_m: Xyz,
    /// 3D RMSE over t ≥ steady_from_s: clean with the configured boundary, clean and disturbed
    /// with the other one.
    pub helix_rmse_3d_steady_m: f64,
    pub helix_rmse_3d_steady_alternate_m: f64,
    pub helix_disturbed_rmse_3d_steady_alternate_m: f64,
}

/// The estimators' own error over a flight, from `steady_from_s` on, at the position task's
/// ticks: the angle between the true and the estimated attitude, and the position the position
/// task flew on (the estimate carried forward to the tick) against the true one. NaN (`null`)
/// where no estimate came from `steady_from_s` on.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EstimatorError {
    pub attitude_rms_deg: f64,
    pub attitude_max_deg: f64,
    pub position_rms_m: f64,
}

/// Tables 4 and 5 flown on the sensors and through the estimators (`[sensors]` as configured,
/// enabled; the complementary estimator), with the estimators' error on each helix.
#[derive(Debug, Clone, Serialize)]
pub struct OnSensors {
    pub imu_preset: String,
    pub position_preset: String,
    pub setpoint: ByController<SimReport>,
    pub helix: ByController<CleanDisturbed<SimReport>>,
    pub estimator_error: ByController<CleanDisturbed<EstimatorError>>,
}

/// The `reproduce --json` object. The top-level `setpoint` and `helix` use the configured
/// boundary function; `alternate_boundary` repeats them with the other one.
#[derive(Debug, Clone, Serialize)]
pub struct ReproduceReport {
    pub boundary: &'static str,
    /// The rate PID's derivative reading of the main tables (`attitude.derivative`).
    pub derivative: &'static str,
    pub setpoint: ByController<SimReport>,
    pub helix: ByController<CleanDisturbed<SimReport>>,
    pub alternate_boundary: ExperimentSet,
    pub smc_lambda_sweep: Vec<LambdaPoint>,
    pub readings: Vec<ReadingEffect>,
    pub on_sensors: OnSensors,
    pub paper: PaperValues,
}

/// Traces of the configured boundary's runs, for plots.
struct Traces {
    setpoint: ByController<SimOutcome>,
    helix: ByController<CleanDisturbed<SimOutcome>>,
}

fn variant(base: &Config, boundary: BoundaryKind, controller: ControllerKind, scenario: ScenarioKind, disturbed: bool) -> Config {
    let mut c = base.clone();
    c.position.boundary = boundary;
    c.position.controller = controller;
    c.scenario.kind = scenario;
    c.disturbance.enabled = disturbed;
    c
}

fn fly(config: Config, with_trace: bool) -> Result<SimOutcome, ConfigError> {
    Ok(simulate(&Plan::new(config)?, with_trace))
}

fn experiment_set(base: &Config, boundary: BoundaryKind, with_trace: bool) -> Result<Traces, ConfigError> {
    let run = |c, s, d| fly(variant(base, boundary, c, s, d), with_trace);
    use ControllerKind::{Ntsmc, Smc};
    use ScenarioKind::{Helix, Setpoint};
    Ok(Traces {
        setpoint: ByController { ntsmc: run(Ntsmc, Setpoint, false)?, smc: run(Smc, Setpoint, false)? },
        helix: ByController {
            ntsmc: CleanDisturbed { clean: run(Ntsmc, Helix, false)?, disturbed: run(Ntsmc, Helix, true)? },
            smc: CleanDisturbed { clean: run(Smc, Helix, false)?, disturbed: run(Smc, Helix, true)? },
        },
    })
}

fn reports(t: &Traces) -> (ByController<SimReport>, ByController<CleanDisturbed<SimReport>>) {
    let cd = |x: &CleanDisturbed<SimOutcome>| CleanDisturbed { clean: x.clean.report.clone(), disturbed: x.disturbed.report.clone() };
    (
        ByController { ntsmc: t.setpoint.ntsmc.report.clone(), smc: t.setpoint.smc.report.clone() },
        ByController { ntsmc: cd(&t.helix.ntsmc), smc: cd(&t.helix.smc) },
    )
}

/// The readings the paper leaves open that an independent implementation took the other way,
/// each applied alone to `base`: the rate PID's derivative, the integrator's clamp, a thrust
/// limit of 95 % of what the rotors can give; and this project's own, the actuation delay.
fn reading_variants(base: &Config) -> Vec<(String, Config)> {
    let mut out = vec![("as configured".to_owned(), base.clone())];
    let mut c = base.clone();
    c.attitude.derivative = match base.attitude.derivative {
        DerivativeKind::Error => DerivativeKind::Measurement,
        DerivativeKind::Measurement => DerivativeKind::Error,
    };
    out.push((format!("attitude.derivative = \"{}\"", c.attitude.derivative.name()), c));
    let mut c = base.clone();
    c.attitude.integrator_limit = f64::MAX;
    out.push(("attitude.integrator_limit unbounded".to_owned(), c));
    let mut c = base.clone();
    let v = &base.vehicle;
    c.position.thrust_max = 0.95 * 4.0 * v.thrust_coeff * v.rotor_speed_max * v.rotor_speed_max;
    out.push((format!("position.thrust_max = {:.2} N (95 % of 4 k_T Ω_max²)", c.position.thrust_max), c));
    let mut c = base.clone();
    c.plant.actuation = match base.plant.actuation {
        ActuationKind::Scheduled => ActuationKind::Latest,
        ActuationKind::Latest => ActuationKind::Scheduled,
    };
    out.push((format!("plant.actuation = \"{}\"", c.plant.actuation.name()), c));
    out
}

fn rmse_3d(r: &SimReport) -> f64 {
    r.metrics.rmse_steady_m.map_or(f64::NAN, |e| (e.x * e.x + e.y * e.y + e.z * e.z).sqrt())
}

fn reading_effect(reading: String, config: &Config) -> Result<ReadingEffect, ConfigError> {
    let (primary, other) = (config.position.boundary, config.position.boundary.other());
    let run = |b, s, d| fly(variant(config, b, ControllerKind::Ntsmc, s, d), false).map(|o| o.report);
    let setpoint = run(primary, ScenarioKind::Setpoint, false)?;
    let helix = run(primary, ScenarioKind::Helix, false)?;
    Ok(ReadingEffect {
        reading,
        setpoint_settling_s: setpoint.metrics.settling_s.expect("set-point runs report settling"),
        helix_rmse_m: helix.metrics.rmse_m.expect("helix runs report RMSE"),
        helix_rmse_3d_steady_m: rmse_3d(&helix),
        helix_rmse_3d_steady_alternate_m: rmse_3d(&run(other, ScenarioKind::Helix, false)?),
        helix_disturbed_rmse_3d_steady_alternate_m: rmse_3d(&run(other, ScenarioKind::Helix, true)?),
    })
}

/// `base` flown on its sensors through the complementary estimator.
fn sensed(base: &Config) -> Config {
    let mut c = base.clone();
    c.sensors.enabled = true;
    c.estimator.kind = EstimatorKind::Complementary;
    c
}

fn estimator_error(outcome: &SimOutcome, from_s: f64, tick_s: f64) -> EstimatorError {
    let (mut n, mut attitude_sq, mut attitude_max, mut position_sq) = (0.0, 0.0, 0.0f64, 0.0);
    for row in outcome.trace.iter().flat_map(|t| &t.rows).filter(|r| r.t >= from_s) {
        let Some(e) = row.estimate else { continue };
        let angle = row.attitude.angle_to(&e.attitude).to_degrees();
        let ahead = e.position_cycle.map_or(0.0, |c| row.t - c as f64 * tick_s);
        n += 1.0;
        attitude_sq += angle * angle;
        attitude_max = attitude_max.max(angle);
        position_sq += (e.position + e.velocity * ahead - row.position).norm_squared();
    }
    EstimatorError { attitude_rms_deg: (attitude_sq / n).sqrt(), attitude_max_deg: attitude_max, position_rms_m: (position_sq / n).sqrt() }
}

fn on_sensors(base: &Config) -> Result<OnSensors, ConfigError> {
    let config = sensed(base);
    let plan = Plan::new(config.clone())?;
    let traces = experiment_set(&config, base.position.boundary, true)?;
    let (setpoint, helix) = reports(&traces);
    let error = |o: &CleanDisturbed<SimOutcome>| {
        let e = |o: &SimOutcome| estimator_error(o, plan.flight.scenario.steady_from_s, plan.tick_s());
        CleanDisturbed { clean: e(&o.clean), disturbed: e(&o.disturbed) }
    };
    Ok(OnSensors {
        imu_preset: config.sensors.preset.clone(),
        position_preset: config.sensors.position_preset.clone(),
        setpoint,
        helix,
        estimator_error: ByController { ntsmc: error(&traces.helix.ntsmc), smc: error(&traces.helix.smc) },
    })
}

/// Runs everything. `progress` hears one line per group of runs.
fn run_all(base: &Config, mut progress: impl FnMut(&str)) -> Result<(ReproduceReport, Traces), ConfigError> {
    let primary = base.position.boundary;
    progress(&format!("experiments with the {} boundary", primary.function().name()));
    let traces = experiment_set(base, primary, true)?;
    let other = primary.other();
    progress(&format!("experiments with the {} boundary", other.function().name()));
    let alt = experiment_set(base, other, false)?;
    let (alt_setpoint, alt_helix) = reports(&alt);

    progress("SMC λ sweep");
    let rule = Plan::new(variant(base, primary, ControllerKind::Smc, ScenarioKind::Setpoint, false))?.smc_lambda;
    let mut sweep = Vec::with_capacity(LAMBDA_SCALES.len());
    for scale in LAMBDA_SCALES {
        let lambda = rule.map(|l| l * scale);
        let with_lambda = |s, d| {
            let mut c = variant(base, primary, ControllerKind::Smc, s, d);
            c.smc.lambda = Some(lambda);
            fly(c, false).map(|o| o.report)
        };
        sweep.push(LambdaPoint {
            scale,
            lambda: Xyz::from(lambda),
            setpoint: with_lambda(ScenarioKind::Setpoint, false)?,
            helix_disturbed: with_lambda(ScenarioKind::Helix, true)?,
        });
    }
    progress("the readings, one at a time");
    let readings = reading_variants(base).into_iter().map(|(name, c)| reading_effect(name, &c)).collect::<Result<Vec<_>, _>>()?;
    progress("both experiments on the sensors, through the estimators");
    let on_sensors = on_sensors(base)?;
    let (setpoint, helix) = reports(&traces);
    let report = ReproduceReport {
        boundary: primary.function().name(),
        derivative: base.attitude.derivative.name(),
        setpoint,
        helix,
        alternate_boundary: ExperimentSet { boundary: other.function().name(), setpoint: alt_setpoint, helix: alt_helix },
        smc_lambda_sweep: sweep,
        readings,
        on_sensors,
        paper: PaperValues {
            settling_s: ByController { ntsmc: paper::SETTLING_NTSMC, smc: paper::SETTLING_SMC },
            helix_ntsmc_rmse_clean_m: paper::RMSE_CLEAN,
            helix_ntsmc_rmse_disturbed_m: paper::RMSE_DISTURBED,
            helix_ntsmc_max_err_disturbed_m: paper::MAX_ERR_DISTURBED,
        },
    };
    Ok((report, traces))
}

fn cell(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_owned(), |v| format!("{v:.2}"))
}

fn settling_row(label: &str, r: &SimReport) -> String {
    let s = r.metrics.settling_s.expect("set-point runs report settling");
    format!("| {label} | {} | {} | {} | {} |\n", cell(s.x), cell(s.y), cell(s.z), cell(s.total))
}

fn paper_settling_row(label: &str, v: [f64; 4]) -> String {
    format!("| {label} | {} | {} | {} | {} |\n", v[0], v[1], v[2], v[3])
}

fn xyz(v: Option<Xyz>) -> [f64; 3] {
    v.map_or([f64::NAN; 3], |v| [v.x, v.y, v.z])
}

/// Table 4 and Table 5 as Markdown, measured beside the paper.
pub fn tables(r: &ReproduceReport) -> String {
    let (b, ob) = (r.boundary, r.alternate_boundary.boundary);
    let mut t = String::new();
    t.push_str("Table 4: set-point settling time (s), 5 % band, no disturbance\n\n");
    t.push_str("| run | x | y | z | total |\n|---|---|---|---|---|\n");
    t.push_str(&settling_row(&format!("NTSMC, measured ({b})"), &r.setpoint.ntsmc));
    t.push_str(&settling_row(&format!("NTSMC, measured ({ob})"), &r.alternate_boundary.setpoint.ntsmc));
    t.push_str(&paper_settling_row("NTSMC, paper", r.paper.settling_s.ntsmc));
    t.push_str(&settling_row(&format!("SMC, measured ({b})"), &r.setpoint.smc));
    t.push_str(&settling_row(&format!("SMC, measured ({ob})"), &r.alternate_boundary.setpoint.smc));
    t.push_str(&paper_settling_row("SMC, paper", r.paper.settling_s.smc));

    t.push_str("\nTable 5: helix tracking (m), the paper reports the NTSMC only; measured over the whole 30 s run and over t ≥ 5 s\n\n");
    t.push_str("| run | axis | RMSE clean | RMSE disturbed | max error disturbed |\n|---|---|---|---|---|\n");
    let mut rows = |label: &str, h: &CleanDisturbed<SimReport>| {
        let m = (&h.clean.metrics, &h.disturbed.metrics);
        let whole = (xyz(m.0.rmse_m), xyz(m.1.rmse_m), xyz(m.1.max_err_m));
        let steady = (xyz(m.0.rmse_steady_m), xyz(m.1.rmse_steady_m), xyz(m.1.max_err_steady_m));
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            let _ = writeln!(t, "| {label}, whole run | {axis} | {:.3} | {:.3} | {:.3} |", whole.0[i], whole.1[i], whole.2[i]);
        }
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            let _ = writeln!(t, "| {label}, t ≥ 5 s | {axis} | {:.3} | {:.3} | {:.3} |", steady.0[i], steady.1[i], steady.2[i]);
        }
    };
    rows(&format!("NTSMC ({b})"), &r.helix.ntsmc);
    rows(&format!("NTSMC ({ob})"), &r.alternate_boundary.helix.ntsmc);
    rows(&format!("SMC ({b})"), &r.helix.smc);
    rows(&format!("SMC ({ob})"), &r.alternate_boundary.helix.smc);
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        let p = &r.paper;
        let _ = writeln!(
            t,
            "| NTSMC, paper | {axis} | {} | {} | {} |",
            p.helix_ntsmc_rmse_clean_m[i], p.helix_ntsmc_rmse_disturbed_m[i], p.helix_ntsmc_max_err_disturbed_m[i]
        );
    }

    t.push_str("\nSMC λ sweep (multiples of λ = β^(q/p)): set-point settling (s) and disturbed-helix RMSE over t ≥ 5 s (m)\n\n");
    t.push_str("| scale | λ x, y, z | settling x | y | z | total | RMSE x | y | z |\n|---|---|---|---|---|---|---|---|---|\n");
    for p in &r.smc_lambda_sweep {
        let s = p.setpoint.metrics.settling_s.expect("set-point runs report settling");
        let e = xyz(p.helix_disturbed.metrics.rmse_steady_m);
        let _ = writeln!(
            t,
            "| {} | {:.3}, {:.3}, {:.3} | {} | {} | {} | {} | {:.3} | {:.3} | {:.3} |",
            p.scale, p.lambda.x, p.lambda.y, p.lambda.z, cell(s.x), cell(s.y), cell(s.z), cell(s.total), e[0], e[1], e[2]
        );
    }

    let _ = writeln!(
        t,
        "\nThe readings, one at a time (NTSMC; the main tables take the derivative on the rate {}): set-point settling x / y / z (s) and clean-helix RMSE over the whole run x / y / z (m) with the {b} boundary; helix 3D RMSE over t ≥ 5 s (m)\n",
        r.derivative
    );
    let _ = writeln!(t, "| reading | settling x / y / z | helix RMSE x / y / z | 3D RMSE, {b} | 3D RMSE, {ob} | 3D RMSE, {ob}, disturbed |");
    t.push_str("|---|---|---|---|---|---|\n");
    for e in &r.readings {
        let (s, h) = (&e.setpoint_settling_s, &e.helix_rmse_m);
        let _ = writeln!(
            t,
            "| {} | {} / {} / {} | {:.3} / {:.3} / {:.3} | {:.3} | {:.3} | {:.3} |",
            e.reading,
            cell(s.x),
            cell(s.y),
            cell(s.z),
            h.x,
            h.y,
            h.z,
            e.helix_rmse_3d_steady_m,
            e.helix_rmse_3d_steady_alternate_m,
            e.helix_disturbed_rmse_3d_steady_alternate_m
        );
    }
    sensed_tables(&mut t, r);
    t
}

/// Tables 4 and 5 on the sensors beside the truth-fed ones (configured boundary).
fn sensed_tables(t: &mut String, r: &ReproduceReport) {
    let s = &r.on_sensors;
    let _ = writeln!(
        t,
        "\nOn the sensors (IMU `{}`, position sensor `{}`) through the estimators, beside the truth ({} boundary)\n",
        s.imu_preset, s.position_preset, r.boundary
    );
    t.push_str("Table 4 on the sensors: set-point settling time (s)\n\n| run | x | y | z | total |\n|---|---|---|---|---|\n");
    t.push_str(&settling_row("NTSMC, truth", &r.setpoint.ntsmc));
    t.push_str(&settling_row("NTSMC, estimate", &s.setpoint.ntsmc));
    t.push_str(&settling_row("SMC, truth", &r.setpoint.smc));
    t.push_str(&settling_row("SMC, estimate", &s.setpoint.smc));
    t.push_str("\nTable 5 on the sensors: helix RMSE over t ≥ 5 s (m), and the estimators' own error there (attitude RMS / max, °; position RMS, mm)\n\n");
    t.push_str("| run | RMSE x | y | z | 3D | estimator attitude | estimator position |\n|---|---|---|---|---|---|---|\n");
    let mut row = |label: &str, flown: &SimReport, error: Option<&EstimatorError>| {
        let e = xyz(flown.metrics.rmse_steady_m);
        let est = error.map_or_else(|| "— | —".to_owned(), |x| format!("{:.2} / {:.2} | {:.2}", x.attitude_rms_deg, x.attitude_max_deg, x.position_rms_m * 1e3));
        let _ = writeln!(t, "| {label} | {:.4} | {:.4} | {:.4} | {:.4} | {est} |", e[0], e[1], e[2], rmse_3d(flown));
    };
    for (name, truth, sensed, error) in [("NTSMC", &r.helix.ntsmc, &s.helix.ntsmc, &s.estimator_error.ntsmc), ("SMC", &r.helix.smc, &s.helix.smc, &s.estimator_error.smc)] {
        row(&format!("{name}, truth"), &truth.clean, None);
        row(&format!("{name}, estimate"), &sensed.clean, Some(&error.clean));
        row(&format!("{name}, truth, disturbed"), &truth.disturbed, None);
        row(&format!("{name}, estimate, disturbed"), &sensed.disturbed, Some(&error.disturbed));
    }
}

/// Errors of a `reproduce` run.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("cannot write {path}: {source}")]
    Write { path: String, source: std::io::Error },
    #[error("cannot draw a plot: {0}")]
    Plot(String),
}

/// Runs everything; with `out`, writes `report.md`, `report.json` and the plots there.
pub fn reproduce(base: &Config, out: Option<&Path>, progress: impl FnMut(&str)) -> Result<ReproduceReport, ReproduceError> {
    let (report, traces) = run_all(base, progress)?;
    if let Some(dir) = out {
        let write = |name: &str, text: &str| {
            let path = dir.join(name);
            std::fs::write(&path, text).map_err(|source| ReproduceError::Write { path: path.display().to_string(), source })
        };
        std::fs::create_dir_all(dir).map_err(|source| ReproduceError::Write { path: dir.display().to_string(), source })?;
        let pair = |a: &SimOutcome, b: &SimOutcome| -> [(String, flight::sinks::Trace); 2] {
            [
                ("NTSMC".to_owned(), a.trace.clone().unwrap_or_default()),
                ("SMC".to_owned(), b.trace.clone().unwrap_or_default()),
            ]
        };
        let b = report.boundary;
        for (stem, title, runs) in [
            ("setpoint", format!("Set-point [5, 5, -5] m ({b})"), pair(&traces.setpoint.ntsmc, &traces.setpoint.smc)),
            ("helix_clean", format!("Helix, no disturbance ({b})"), pair(&traces.helix.ntsmc.clean, &traces.helix.smc.clean)),
            (
                "helix_disturbed",
                format!("Helix, disturbance ±{} m/s² ({b})", base.disturbance.amplitude),
                pair(&traces.helix.ntsmc.disturbed, &traces.helix.smc.disturbed),
            ),
        ] {
            let labelled: Vec<Labelled<'_>> = runs.iter().map(|(l, t)| Labelled { label: l, trace: t }).collect();
            write_run_plots(dir, stem, &title, &labelled).map_err(ReproduceError::Plot)?;
        }
        write("report.json", &(serde_json::to_string_pretty(&report).expect("report serialises") + "\n"))?;
        write("report.md", &markdown(&report, base))?;
        write("config.toml", &base.to_toml())?;
    }
    Ok(report)
}

fn markdown(r: &ReproduceReport, base: &Config) -> String {
    let mut md = String::from("# Reproduction of the seed paper's Tables 4 and 5\n\n");
    md.push_str("Produced by `executive reproduce`: in-process lockstep runs at 1 kHz attitude / 200 Hz position, ");
    let _ = writeln!(
        md,
        "RK4 plant with a {} s step, disturbance seed {}. The paper's columns are its claims, not measurements.\n",
        base.plant.integration_step_s, base.disturbance.seed
    );
    md.push_str(&tables(r));
    md.push_str("\n## Readings taken (docs/reproduction.md, \"The readings\")\n\n");
    md.push_str("- `sig(x, a) = sgn(x)|x|^a` for every signed power; θ_c from `atan2`, clipped `asin` for φ_c.\n");
    let _ = writeln!(
        md,
        "- Boundary function of the main tables: `{}`; the other one is in the rows marked `({})`.",
        r.boundary, r.alternate_boundary.boundary
    );
    md.push_str("- SMC: `s = ė + λe`, `U = p̈_c − λė − (D+η)φ(s)` with NTSMC's D, η, ε; λ = β^(q/p) unless swept.\n");
    let (d, v) = (&base.disturbance, &base.vehicle);
    let _ = writeln!(md, "- Disturbance: uniform acceleration in ±{} m/s² per axis, held {} s, seed {}.", d.amplitude, d.hold_s, d.seed);
    let _ = writeln!(
        md,
        "- Rate PID outputs angular acceleration; torque = J · output; its derivative acts on the rate {}. Rotor speeds {}–{} rad/s; T_m = {} s.",
        r.derivative, v.rotor_speed_min, v.rotor_speed_max, v.motor_time_constant
    );
    md.push_str("- Settling: last exit from the ±5 % band of each axis's step; total = the latest axis.\n");
    md.push_str("\n## Plots\n\n");
    for stem in ["setpoint", "helix_clean", "helix_disturbed"] {
        let _ = writeln!(
            md,
            "- {stem}: [trajectory]({stem}_trajectory.svg), [error]({stem}_error.svg), [sliding]({stem}_sliding.svg), [commands]({stem}_commands.svg)"
        );
    }
    md.push_str("\n## Configuration\n\n```toml\n");
    md.push_str(&base.to_toml());
    md.push_str("```\n");
    md
}
