//! The command line: arguments are parsed into a validated [`Plan`] before any work starts, and
//! every failure becomes an exit code and a message (2: bad input, 1: could not finish).

use crate::{
    compare,
    doctor,
    flown_by::FlownBy,
    config::{Config, ControllerKind, DEFAULT_TOML, ScenarioKind},
    jitter,
    run::{Mode, RunOptions, report::{RunReport, summary as run_summary}, telemetry_children::TelemetryOptions},
    run_folder::RunFolder,
    flight_record::{RECORD_DIR, RecordHeader},
    sim::SimReport,
    plan::Plan,
    plots::{Labelled, write_run_plots},
    plant_replay::{ReplayError, replay},
    reproduce::{ReproduceError, reproduce, tables},
    sim::{simulate_custom, summary},
};
use clap::{Args, Parser, Subcommand};
use flight::sinks::Trace;
use flight::tasks::Customisation;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Debug, Parser)]
#[command(name = "executive", version, about = "Quadrotor control executive: NTSMC/SMC position, cascade-PID attitude, deterministic schedule")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Fly one scenario in-process, in lockstep virtual time, and report its metrics.
    Sim(SimArgs),
    /// Fly one scenario across processes (plant, disturbance generator, executive) over
    /// iceoryx2, in lockstep or in real time, timing every release.
    Run(Box<RunArgs>),
    /// Both experiments of the paper for both controllers and both boundary functions, with the
    /// SMC's λ sweep; prints Tables 4 and 5 beside the paper's values.
    Reproduce(ReproduceArgs),
    /// A bare absolute-sleep loop at the attitude period with the dispatcher's real-time
    /// settings: the wake-up latency this machine gives any periodic thread.
    Baseline(BaselineArgs),
    /// The flight's timing margins, in virtual time: the extra actuation delay it takes (measured
    /// and from the attitude loop's transfer function) and the longest bursts of lost attitude
    /// frames it survives at its worst phase.
    Margin(MarginArgs),
    /// Drive the plant open loop from a CSV of rotor speed commands and write its states.
    PlantReplay(ReplayArgs),
    /// What a run's timing cost its flight: fly the run (its folder, `executive run --out`) again
    /// in virtual time on its timing script, check the digest, and compare with ideal timing,
    /// in all and by cause.
    Replay(RunReplayArgs),
    /// Two runs side by side: per task and figure A, B and B/A (the reports' `report.json`, or
    /// the run folders holding them).
    Compare(CompareArgs),
    /// How often will it miss? Refit the tails of a finished real-time run's release latency and
    /// response time (its folder, `executive run --out`), with another threshold or other bounds.
    Tail(TailArgs),
    /// Is this machine ready for real-time runs? Each item pass / warn / fail, with its evidence
    /// and the fix; exit code 1 when a must-have fails.
    Doctor(DoctorArgs),
    /// Show the configuration.
    Config(ConfigArgs),
    /// The answering side of the round trip that `baseline` and lockstep runs measure (started
    /// by them, tied to their life).
    #[command(hide = true)]
    Echo(EchoArgs),
    /// The flight recorder of a run with `--out` (started by it, tied to its life): writes the
    /// cycle's record into the run folder's `record/`.
    #[command(hide = true)]
    FlightRecorder(FlightRecorderArgs),
}

#[derive(Debug, Args)]
pub struct FlightRecorderArgs {
    #[arg(long)]
    pub run: String,
    #[arg(long)]
    pub dir: PathBuf,
}

#[derive(Debug, Args)]
pub struct EchoArgs {
    #[arg(long)]
    pub run: String,
}

/// What to fly: shared by `sim` and `run`.
#[derive(Debug, Args)]
pub struct FlightArgs {
    #[arg(long, value_enum)]
    pub scenario: Option<ScenarioKind>,
    #[arg(long, value_enum)]
    pub controller: Option<ControllerKind>,
    /// Inject the seeded random disturbance.
    #[arg(long)]
    pub disturbance: bool,
    /// Seed of the disturbance generator.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Duration of the run (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// TOML configuration file (see `executive config --print-default`).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub flight: FlightArgs,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Write report.json, config.toml, trace.csv and plots to this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct MarginArgs {
    #[command(flatten)]
    pub flight: FlightArgs,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Resolution of the measured delay margin (ms).
    #[arg(long, default_value_t = 0.1)]
    pub resolution_ms: f64,
    /// Burst start phases on the coarse grid over the flight (refined around the worst).
    #[arg(long, default_value_t = 60)]
    pub phases: u64,
    /// A flight fails when its RMSE over the steady window reaches this many times the ideal
    /// flight's (a failsafe trip or divergence fails it too).
    #[arg(long, default_value_t = crate::margin::RMSE_RATIO_BOUND)]
    pub rmse_ratio: f64,
    /// A real-time run's folder (`executive run --out DIR`): its plan is the one measured, and
    /// its jitter margin is found too (the factor its measured lateness can be scaled by);
    /// margin.json is written there.
    #[arg(long, value_name = "RUN_DIR")]
    pub from: Option<PathBuf>,
    /// The jitter margin's resolution, relative to the factor.
    #[arg(long, default_value_t = 0.01)]
    pub jitter_resolution: f64,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// Lockstep virtual time, or real time on CLOCK_MONOTONIC.
    #[arg(long, value_enum, default_value_t = Mode::Realtime)]
    pub mode: Mode,
    #[command(flatten)]
    pub flight: FlightArgs,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Write report.json, config.toml, trace.csv, plots, a cyclictest-style histogram.txt and
    /// jitter.svg to this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Name of the run (its service prefix); participants started by hand join it with
    /// `plant --run NAME` and `disturbance --run NAME`.
    #[arg(long)]
    pub run: Option<String>,
    /// Do not start the participants; wait for ones started by hand.
    #[arg(long)]
    pub attach: bool,
    /// Start the telemetry bridge: the run is republished on Zenoh for remote subscribers.
    #[arg(long)]
    pub telemetry: bool,
    /// Record the run's telemetry to this MCAP file (starts the bridge too).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Loopback endpoint the bridge listens on when no Zenoh flag below says otherwise.
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    pub telemetry_endpoint: String,
    #[command(flatten)]
    pub zenoh: crate::run::telemetry_children::ZenohFlags,
    /// ROS domain id of the telemetry: the first segment of every key.
    #[arg(long, default_value_t = 0)]
    pub domain: u32,
    /// This bench's vehicle namespace: the second segment of every key (`0/quad0/**`).
    #[arg(long, default_value = "quad0")]
    pub namespace: String,
    /// Start the run only once this many Zenoh subscribers (besides the recorder and the
    /// Foxglove view) are connected, so they see it from the first sample.
    #[arg(long, default_value_t = 0)]
    pub telemetry_wait_peers: usize,
    /// Serve a Foxglove WebSocket live view of the run on this loopback port, e.g. 8765 (starts
    /// the bridge too); open `ws://localhost:PORT` in Foxglove.
    #[arg(long, value_name = "PORT")]
    pub foxglove: Option<u16>,
    /// Inject a fault (repeatable): nan-state, nan-command, drop-commands, freeze-plant,
    /// freeze-disturbance (for DURATION s, or to the end), kill-plant, kill-disturbance,
    /// kill-bridge, at SECONDS of run time.
    #[arg(long = "fault", value_name = "KIND@SECONDS[:DURATION]")]
    pub faults: Vec<crate::run::faults::FaultSpec>,
}

#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Write report.md, report.json and plots to this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the report as one JSON object instead of the tables.
    #[arg(long)]
    pub json: bool,
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct BaselineArgs {
    /// How long to run (s).
    #[arg(long, default_value_t = 5.0)]
    pub duration: f64,
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// Input CSV with the header `t,om1,om2,om3,om4`.
    #[arg(long)]
    pub commands: PathBuf,
    /// Output CSV of plant states.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct RunReplayArgs {
    /// The run's folder (`executive run --out DIR`), holding config.toml and timing-script.bin.
    pub run_dir: PathBuf,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Search this many placements of the run's late timing over the flight for the worst, and
    /// write it as a run folder (`--worst-out`).
    #[arg(long, value_name = "N")]
    pub worst: Option<u64>,
    /// Seed of the worst-case search.
    #[arg(long, default_value_t = 1, requires = "worst")]
    pub seed: u64,
    /// Where the worst timing goes (default: RUN_DIR/worst).
    #[arg(long, value_name = "DIR", requires = "worst")]
    pub worst_out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The first run: its report.json or its folder (`executive run --out`).
    pub a: PathBuf,
    /// The second run, compared against the first.
    pub b: PathBuf,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write compare.svg, the two attitude release latency histograms overlaid, to this folder
    /// (needs each run's histogram.txt beside its report).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct TailArgs {
    /// The run's folder (`executive run --out`): its report.json, releases.csv and histograms.csv.
    pub run_dir: PathBuf,
    /// Fix the threshold (µs) instead of the rule's (the 95th percentile, or lower for 100
    /// exceedances).
    #[arg(long)]
    pub threshold_us: Option<f64>,
    /// A bound (µs) to give the chance of exceeding, beside each task's deadline (repeatable;
    /// default 2000).
    #[arg(long = "bound-us")]
    pub bounds_us: Vec<f64>,
    /// Write tail.svg and one tail-<task>-<figure>.svg per fit to this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object (task → its two fits) instead of the summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct DoctorArgs {
    /// TOML configuration file: its real-time CPUs and priority are what is checked.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print one JSON object instead of the list.
    #[arg(long)]
    pub json: bool,
    /// Remove the iceoryx2 resources dead runs left behind.
    #[arg(long)]
    pub clean: bool,
}

#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// Print the full default configuration as commented TOML.
    #[arg(long, required = true)]
    pub print_default: bool,
}

/// A failure, with the exit code it maps to.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad input: configuration, arguments, input files. Exit code 2.
    #[error("{0}")]
    Input(String),
    /// The work could not be finished (output could not be written). Exit code 1.
    #[error("{0}")]
    Failed(String),
}

impl CliError {
    pub fn exit_code(&self) -> i32 {
        match self {
            Self::Input(_) => 2,
            Self::Failed(_) => 1,
        }
    }
}

fn load_config(path: Option<&Path>) -> Result<Config, CliError> {
    match path {
        Some(p) => Config::from_file(p).map_err(|e| CliError::Input(e.to_string())),
        None => Ok(Config::default()),
    }
}

fn failed(path: &Path, e: impl std::fmt::Display) -> CliError {
    CliError::Failed(format!("cannot write {}: {e}", path.display()))
}

fn write_file(path: &Path, text: &str) -> Result<(), CliError> {
    std::fs::write(path, text).map_err(|e| failed(path, e))
}

/// The configuration with the command line's overrides, validated.
fn plan_of(args: &FlightArgs) -> Result<Plan, CliError> {
    let mut config = load_config(args.config.as_deref())?;
    if let Some(s) = args.scenario {
        config.scenario.kind = s;
    }
    if let Some(c) = args.controller {
        config.position.controller = c;
    }
    if args.disturbance {
        config.disturbance.enabled = true;
    }
    if let Some(seed) = args.seed {
        config.disturbance.seed = seed;
    }
    if let Some(d) = args.duration {
        config.scenario.duration_s = d;
    }
    Plan::new(config).map_err(|e| CliError::Input(e.to_string()))
}

/// Writes report.json and config.toml.
fn write_report(dir: &Path, plan: &Plan, json: &str) -> Result<(), CliError> {
    std::fs::create_dir_all(dir).map_err(|e| failed(dir, e))?;
    write_file(&dir.join("report.json"), &format!("{json}\n"))?;
    write_file(&dir.join("config.toml"), &plan.config.to_toml())
}

fn write_plots(dir: &Path, r: &SimReport, trace: &Trace) -> Result<(), CliError> {
    let title = format!("{} / {} ({})", r.scenario, r.controller, r.boundary);
    write_run_plots(dir, r.scenario, &title, &[Labelled { label: r.controller, trace }]).map_err(|e| CliError::Failed(format!("cannot draw a plot: {e}")))?;
    Ok(())
}

fn run_sim(args: SimArgs, custom: &dyn Customisation) -> Result<i32, CliError> {
    let plan = plan_of(&args.flight)?;
    plan.schedule(custom).map_err(|e| CliError::Input(e.to_string()))?;
    let folder = begin_folder(args.out.as_deref(), "sim", "sim", &plan)?;
    finish_folder(folder, fly_sim(&args, &plan, custom))
}

/// A flight simulated, reported and its outputs written (its trace streamed into trace.csv).
fn fly_sim(args: &SimArgs, plan: &Plan, custom: &dyn Customisation) -> Result<i32, CliError> {
    let report = match &args.out {
        Some(dir) => crate::sim::simulate_to_csv(plan, custom, &dir.join("trace.csv")).map_err(CliError::Failed)?,
        None => simulate_custom(plan, custom, false).map_err(|e| CliError::Input(e.to_string()))?.report,
    };
    let json = serde_json::to_string(&report).expect("report serialises");
    if args.json {
        println!("{json}");
    } else {
        print!("{}", summary(&report));
    }
    if let Some(dir) = &args.out {
        write_report(dir, plan, &json)?;
        let csv = dir.join("trace.csv");
        let plotted = crate::plots::plotted_rows(&csv, plan.duration_s()).map_err(|e| CliError::Failed(format!("cannot read {}: {e}", csv.display())))?;
        write_plots(dir, &report, &plotted)?;
        if !args.json {
            println!("  wrote report.json, config.toml, trace.csv and plots to {}", dir.display());
        }
    }
    Ok(0)
}

/// The run folder `dir` (if the run has one) begun: its config.toml and a manifest that says the
/// run is flying, before the first tick.
fn begin_folder(dir: Option<&Path>, command: &str, mode: &str, plan: &Plan) -> Result<Option<RunFolder>, CliError> {
    dir.map(|d| RunFolder::begin(d, &crate::flown_by::this_program(), command, mode, plan.duration_s(), &plan.config.to_toml()).map_err(|e| failed(d, e))).transpose()
}

/// The run's folder marked complete, or failed with the run's error; the run's result passed on.
fn finish_folder(folder: Option<RunFolder>, result: Result<i32, CliError>) -> Result<i32, CliError> {
    let Some(folder) = folder else { return result };
    let dir = folder.dir().to_owned();
    let ended = match &result {
        Ok(_) => folder.complete(),
        Err(e) => folder.fail(&e.to_string()),
    };
    match (result, ended) {
        (Ok(_), Err(e)) => Err(failed(&dir.join(crate::run_folder::MANIFEST_FILE), e)),
        (result, _) => result,
    }
}

fn run_run(args: RunArgs, custom: Arc<dyn Customisation>) -> Result<i32, CliError> {
    let plan = plan_of(&args.flight)?;
    let flown_by = FlownBy::of(&plan, custom.as_ref()).map_err(|e| CliError::Input(e.to_string()))?;
    let faults = args
        .faults
        .iter()
        .map(|f| crate::run::faults::Fault::of(f, plan.tick_s(), plan.ticks()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(CliError::Input)?;
    let telemetry = (args.telemetry || args.record.is_some() || args.foxglove.is_some())
        .then(|| TelemetryOptions {
            endpoint: args.telemetry_endpoint.clone(),
            zenoh: args.zenoh.clone(),
            domain: args.domain,
            namespace: args.namespace.clone(),
            record: args.record.clone(),
            foxglove_port: args.foxglove,
            wait_peers: args.telemetry_wait_peers,
        });
    let opts = RunOptions { mode: args.mode, run: args.run.clone(), attach: args.attach, progress: !args.json, telemetry, faults, record_dir: None };
    if !args.json {
        realtime::diag!(
            "executive: {} run of {} s ({} / {} over {}), starting plant and disturbance ...",
            args.mode.name(),
            plan.duration_s(),
            plan.choices.scenario.name(),
            flown_by.position_law,
            flown_by.attitude_law,
        );
    }
    let readiness = doctor::examine(&doctor::ThisMachine, &doctor_target(&plan), &bus::Bus::dead_nodes(false));
    realtime::diag!("executive: {}", readiness.one_line());
    let folder = begin_folder(args.out.as_deref(), "run", args.mode.name(), &plan)?;
    finish_folder(folder, fly_run(&args, &plan, custom, &opts, flown_by, readiness))
}

/// A run flown, reported and its outputs written.
fn fly_run(args: &RunArgs, plan: &Plan, custom: Arc<dyn Customisation>, opts: &RunOptions, flown_by: FlownBy, readiness: doctor::Readiness) -> Result<i32, CliError> {
    let mut opts = opts.clone();
    if let Some(dir) = &args.out {
        let deadlines_us = plan.schedule(custom.as_ref()).map_err(|e| CliError::Input(e.to_string()))?.tasks().iter().map(|t| u64::from(t.deadline_us)).collect();
        let header = RecordHeader { mode: args.mode.name().to_owned(), flown_by: flown_by.clone(), faults: opts.faults.clone(), deadlines_us };
        header.write(dir).map_err(|e| failed(&dir.join(RECORD_DIR), e))?;
        opts.record_dir = Some(dir.join(RECORD_DIR));
    }
    let mut outcome = crate::run::run(plan, custom, &opts).map_err(|e| CliError::Failed(e.to_string()))?;
    let mut report = RunReport::new(plan, &outcome);
    report.readiness = Some(readiness);
    report.flown_by = Some(flown_by.clone());
    report.telemetry = outcome.finish_telemetry(&serde_json::to_string(&report).expect("report serialises"));
    let json = serde_json::to_string(&report).expect("report serialises");
    if args.json {
        println!("{json}");
    } else {
        print!("{}", run_summary(&report));
    }
    if let Some(dir) = &args.out {
        write_report(dir, plan, &json)?;
        let csv = dir.join("trace.csv");
        crate::flight_record::concat_trace(&dir.join(RECORD_DIR), &csv).map_err(|e| failed(&csv, e))?;
        let plotted = crate::plots::plotted_rows(&csv, plan.duration_s()).map_err(|e| CliError::Failed(format!("cannot read {}: {e}", csv.display())))?;
        write_plots(dir, &report.flight, &plotted)?;
        jitter::write_histogram(&dir.join("histogram.txt"), &outcome.dispatch.timing, &outcome.dispatch.table)
            .map_err(|e| failed(&dir.join("histogram.txt"), e))?;
        jitter::write_plot(&dir.join("jitter.svg"), &outcome.dispatch.timing, &outcome.dispatch.table)
            .map_err(|e| CliError::Failed(format!("cannot draw jitter.svg: {e}")))?;
        if let Some(tails) = report.timing.tasks.0.iter().map(|(name, t)| Some(((*name).to_owned(), t.tail.clone()?))).collect::<Option<Vec<_>>>() {
            let d = &outcome.dispatch;
            crate::run::tail::write_releases(&dir.join("releases.csv"), &d.table, &d.series).map_err(|e| failed(&dir.join("releases.csv"), e))?;
            crate::run::tail::write_histograms(&dir.join("histograms.csv"), &d.table, &d.timing).map_err(|e| failed(&dir.join("histograms.csv"), e))?;
            let samples = crate::run::tail::samples_of(&d.table, &d.series, &d.timing);
            crate::run::tail::write_plots(dir, &samples, &tails).map_err(|e| failed(dir, e))?;
        }
        if let Some(script) = &outcome.dispatch.script {
            let path = dir.join(crate::replay::SCRIPT_FILE);
            let file = crate::replay::script_file::ScriptFile { mode: args.mode.name().to_owned(), flown_by, trajectory_digest: report.flight.trajectory_digest.clone(), faults: outcome.dispatch.faults.clone(), deadlines_us: outcome.dispatch.table.tasks().iter().map(|t| u64::from(t.deadline_us)).collect(), span: outcome.dispatch.record_span.map(|c| crate::replay::script_file::Span { through_frame: c.frame, digest: hex::encode(c.digest) }), script: script.clone() };
            file.write(&path).map_err(|e| CliError::Failed(e.to_string()))?;
            // The script holds the whole record now.
            let record = dir.join(RECORD_DIR);
            std::fs::remove_dir_all(&record).map_err(|e| failed(&record, e))?;
        }
        let timeline = dir.join("trace.json");
        let script = outcome.dispatch.script.as_ref().expect("a run with --out keeps its timing script");
        let kept = crate::run::timeline::write_trace_json(&timeline, &outcome.dispatch, script).map_err(|e| failed(&timeline, e))?;
        if kept.releases_not_kept > 0 {
            realtime::diag!("executive: trace.json holds the first {} releases; {} more were not kept", kept.releases, kept.releases_not_kept);
        }
        if !args.json {
            println!("  wrote report.json, config.toml, trace.csv, plots, histogram.txt, jitter.svg, trace.json, timing-script.bin and (real time) releases.csv, histograms.csv and tail.svg to {}", dir.display());
        }
    }
    Ok(report.exit_code())
}

fn run_run_replay(args: RunReplayArgs, custom: Arc<dyn Customisation>) -> Result<i32, CliError> {
    if let Some(n) = args.worst {
        if n == 0 {
            return Err(CliError::Input("--worst 0: search at least one placement".into()));
        }
        let run = crate::replay::Run::load(&args.run_dir, custom).map_err(|e| CliError::Input(e.to_string()))?;
        let out = args.worst_out.clone().unwrap_or_else(|| args.run_dir.join("worst"));
        let report = crate::replay::worst::worst(&run, n, args.seed, &out, &mut |step| realtime::diag!("replay --worst: {step} ...")).map_err(CliError::Input)?;
        if args.json {
            println!("{}", serde_json::to_string(&report).expect("report serialises"));
        } else {
            print!("{}", crate::replay::worst::summary(&report));
        }
        return Ok(0);
    }
    let report = crate::replay::replay_run(&args.run_dir, custom, true, |step| realtime::diag!("replay: {step} ...")).map_err(|e| CliError::Input(e.to_string()))?;
    if args.json {
        println!("{}", serde_json::to_string(&report).expect("report serialises"));
    } else {
        print!("{}", crate::replay::summary(&report));
    }
    Ok(0)
}

fn run_margin(args: MarginArgs, custom: Arc<dyn Customisation>) -> Result<i32, CliError> {
    use crate::margin::{MarginError, MarginSettings, PhaseSearch, margins, summary};
    if !(args.resolution_ms.is_finite() && args.resolution_ms >= 0.001 && args.resolution_ms <= 100.0) {
        return Err(CliError::Input(format!("--resolution-ms {}: must be between 0.001 and 100 ms", args.resolution_ms)));
    }
    if !(1..=100_000).contains(&args.phases) {
        return Err(CliError::Input(format!("--phases {}: must be between 1 and 100000", args.phases)));
    }
    if !(args.rmse_ratio.is_finite() && args.rmse_ratio > 1.0) {
        return Err(CliError::Input(format!("--rmse-ratio {}: must be a number above 1", args.rmse_ratio)));
    }
    if !(args.jitter_resolution.is_finite() && args.jitter_resolution >= 1e-4 && args.jitter_resolution <= 1.0) {
        return Err(CliError::Input(format!("--jitter-resolution {}: must be between 0.0001 and 1", args.jitter_resolution)));
    }
    let run = match &args.from {
        Some(dir) => {
            let f = &args.flight;
            let clash: Vec<&str> = [(f.config.is_some(), "--config"), (f.scenario.is_some(), "--scenario"), (f.controller.is_some(), "--controller"), (f.disturbance, "--disturbance"), (f.seed.is_some(), "--seed"), (f.duration.is_some(), "--duration")]
                .into_iter()
                .filter_map(|(given, name)| given.then_some(name))
                .collect();
            if !clash.is_empty() {
                return Err(CliError::Input(format!("--from {} takes the run's own plan (its config.toml): {} cannot be given with it", dir.display(), clash.join(", "))));
            }
            let run = crate::replay::Run::load(dir, custom.clone()).map_err(|e| CliError::Input(e.to_string()))?;
            if run.script().nominal.is_none() {
                return Err(CliError::Input(format!("--from {}: {}", dir.display(), crate::margin::jitter::JitterError::Lockstep)));
            }
            Some(run)
        }
        None => None,
    };
    let owned;
    let plan = match &run {
        Some(r) => &r.plan,
        None => {
            owned = plan_of(&args.flight)?;
            &owned
        }
    };
    let threads = crate::parallel::cores();
    let settings = MarginSettings {
        rmse_ratio_bound: args.rmse_ratio,
        delay_resolution_ns: (args.resolution_ms * 1e6).round() as u64,
        max_delay_ns: 1_000_000_000,
        max_burst_frames: plan.ticks() / 2,
        search: PhaseSearch { phases: args.phases, finest: 1, threads },
        jitter_resolution: args.jitter_resolution,
        max_jitter_factor: 1024.0,
    };
    let report = margins(plan, custom.as_ref(), run.as_ref(), &settings, &|step| realtime::diag!("margin: {step}")).map_err(|e| match e {
        MarginError::Schedule(_) => CliError::Input(e.to_string()),
        _ => CliError::Failed(e.to_string()),
    })?;
    let json = serde_json::to_string(&report).expect("report serialises");
    if let Some(dir) = &args.from {
        write_file(&dir.join("margin.json"), &format!("{json}\n"))?;
    }
    if args.json {
        println!("{json}");
    } else {
        print!("{}", summary(&report));
    }
    Ok(0)
}

fn run_reproduce(args: ReproduceArgs) -> Result<i32, CliError> {
    let config = load_config(args.config.as_deref())?;
    let started = std::time::Instant::now();
    let report = reproduce(&config, args.out.as_deref(), |step| realtime::diag!("reproduce: {step} ...")).map_err(|e| match e {
        ReproduceError::Config(c) => CliError::Input(c.to_string()),
        other => CliError::Failed(other.to_string()),
    })?;
    if args.json {
        println!("{}", serde_json::to_string(&report).expect("report serialises"));
    } else {
        print!("{}", tables(&report));
    }
    realtime::diag!("reproduce: {} runs in {:.2} s", 3 * 6 + 2 * report.smc_lambda_sweep.len() + 4 * report.readings.len(), started.elapsed().as_secs_f64());
    if let Some(dir) = &args.out {
        realtime::diag!("reproduce: wrote report.md, report.json, config.toml and plots to {}", dir.display());
    }
    Ok(0)
}

fn run_replay(args: ReplayArgs) -> Result<i32, CliError> {
    let plan = Plan::new(load_config(args.config.as_deref())?).map_err(|e| CliError::Input(e.to_string()))?;
    let input = std::fs::File::open(&args.commands)
        .map_err(|e| CliError::Input(format!("cannot read {}: {e}", args.commands.display())))?;
    let output = std::fs::File::create(&args.out).map_err(|e| failed(&args.out, e))?;
    let rows = replay(
        &plan,
        BufReader::new(input),
        &args.commands.display().to_string(),
        BufWriter::new(output),
        &args.out.display().to_string(),
    )
    .map_err(|e| match e {
        ReplayError::Input { .. } => CliError::Input(e.to_string()),
        ReplayError::Io { .. } => CliError::Failed(e.to_string()),
    })?;
    realtime::diag!("plant-replay: wrote {rows} states to {}", args.out.display());
    Ok(0)
}

fn run_baseline(args: BaselineArgs) -> Result<i32, CliError> {
    let plan = Plan::new(load_config(args.config.as_deref())?).map_err(|e| CliError::Input(e.to_string()))?;
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= 3600.0) {
        return Err(CliError::Input(format!("--duration {}: must be between 0 and 3600 s", args.duration)));
    }
    let cycles = (args.duration / plan.tick_s()).round().max(1.0) as u64;
    let r = crate::baseline::baseline(&plan, cycles);
    if args.json {
        println!("{}", serde_json::to_string(&r).expect("report serialises"));
    } else {
        let d = r.latency_us;
        let cpu = r.cpu.map_or_else(|| "any CPU".to_owned(), |c| format!("CPU {c}"));
        println!("bare clock_nanosleep loop: {} cycles of {} µs, {} {} on {cpu}", r.cycles, r.period_us, r.policy, r.priority);
        println!("  wake-up latency (µs)  min {:.1}  avg {:.1}  p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}", d.min, d.avg, d.p50, d.p99, d.p999, d.max);
        println!("  wake-ups later than one period: {}", r.over_one_period);
        match (&r.round_trip_us, &r.round_trip_error) {
            (Some(d), _) => println!("  iceoryx2 round trip to another process (µs, busy-polling)  min {:.2}  p50 {:.2}  p99 {:.2}  max {:.1}", d.min, d.p50, d.p99, d.max),
            (None, e) => println!("  iceoryx2 round trip: not measured: {}", e.as_deref().unwrap_or("?")),
        }
    }
    Ok(0)
}

fn run_tail(args: TailArgs) -> Result<i32, CliError> {
    use crate::run::tail;
    crate::run_folder::check_complete(&args.run_dir).map_err(CliError::Input)?;
    let report_path = args.run_dir.join("report.json");
    let text = std::fs::read_to_string(&report_path).map_err(|e| CliError::Input(format!("cannot read {}: {e} (a run folder of `executive run --out`?)", report_path.display())))?;
    let report: serde_json::Value = serde_json::from_str(&text).map_err(|e| CliError::Input(format!("{} is not JSON: {e}", report_path.display())))?;
    for (what, v) in args.threshold_us.iter().map(|t| ("--threshold-us", t)).chain(args.bounds_us.iter().map(|b| ("--bound-us", b))) {
        if !(v.is_finite() && *v > 0.0) {
            return Err(CliError::Input(format!("{what} {v}: must be a positive number of microseconds")));
        }
    }
    let samples = tail::samples_from_folder(&args.run_dir, &report).map_err(CliError::Input)?;
    let settings = tail::FitSettings { threshold_us: args.threshold_us, bounds_us: if args.bounds_us.is_empty() { tail::FitSettings::default().bounds_us } else { args.bounds_us.clone() } };
    let tails: Vec<(String, tail::TaskTail)> = samples.iter().map(|s| (s.name.clone(), tail::tail_of(s, &settings))).collect();
    if args.json {
        let object: serde_json::Map<String, serde_json::Value> = tails.iter().map(|(n, t)| (n.clone(), serde_json::to_value(t).expect("a tail serialises"))).collect();
        println!("{}", serde_json::Value::Object(object));
    } else {
        let mut out = String::new();
        for (name, t) in &tails {
            for (figure, fit) in [("release latency", &t.release_latency_us), ("response", &t.response_us)] {
                match fit {
                    tail::Fit::Fitted(r) => out.extend(timing_tail::summary(name, figure, r).lines().map(|l| format!("{l}\n"))),
                    tail::Fit::NotFitted { error } => out.push_str(&format!("{name} {figure} tail: not fitted: {error}\n")),
                }
            }
        }
        print!("{out}");
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).map_err(|e| failed(dir, e))?;
        tail::write_plots(dir, &samples, &tails).map_err(|e| failed(dir, e))?;
        realtime::diag!("tail: wrote tail.svg and one tail-<task>-<figure>.svg per fit to {}", dir.display());
    }
    Ok(0)
}

fn run_compare(args: CompareArgs, custom: &Arc<dyn Customisation>) -> Result<i32, CliError> {
    let a = compare::Side::load("A", &args.a, custom).map_err(CliError::Input)?;
    let b = compare::Side::load("B", &args.b, custom).map_err(CliError::Input)?;
    let plot = match &args.out {
        Some(dir) => Some(compare::write_plot(dir, &a, &b).map_err(CliError::Input)?),
        None => None,
    };
    let c = compare::compare(&a, &b);
    if args.json {
        println!("{}", serde_json::to_string(&c).expect("comparison serialises"));
    } else {
        print!("{}", compare::table(&c));
    }
    if let Some(path) = plot {
        realtime::diag!("compare: wrote {}", path.display());
    }
    Ok(0)
}

/// What `doctor` checks for a plan: the CPUs its real-time threads are pinned to, and their
/// priority.
pub fn doctor_target(plan: &Plan) -> doctor::Target {
    let r = &plan.realtime;
    let mut cpus: Vec<usize> = [r.dispatcher.cpu, r.participants.cpu].into_iter().flatten().collect();
    cpus.sort_unstable();
    cpus.dedup();
    doctor::Target { cpus, priority: r.dispatcher.fifo.max(r.participants.priority).unwrap_or(0) }
}

fn run_doctor(args: DoctorArgs) -> Result<i32, CliError> {
    let plan = Plan::new(load_config(args.config.as_deref())?).map_err(|e| CliError::Input(e.to_string()))?;
    let dead = bus::Bus::dead_nodes(args.clean);
    if args.clean && !dead.is_empty() {
        realtime::diag!("doctor: removed what {} dead node(s) left: {}", dead.len(), dead.join(", "));
    }
    let readiness = doctor::examine(&doctor::ThisMachine, &doctor_target(&plan), if args.clean { &[] } else { &dead });
    if args.json {
        println!("{}", serde_json::to_string(&readiness).expect("readiness serialises"));
    } else {
        print!("{}", doctor::text(&readiness));
    }
    Ok(if readiness.fail > 0 { 1 } else { 0 })
}

/// Runs the parsed command line, with `custom`'s changes to the flight (a user's position law and
/// tasks; [`flight::tasks::BuiltIn`] for none); returns the exit code.
pub fn run(cli: Cli, custom: Arc<dyn Customisation>) -> Result<i32, CliError> {
    match cli.command {
        Command::Sim(a) => run_sim(a, custom.as_ref()),
        Command::Run(a) => run_run(*a, custom),
        Command::Reproduce(a) => run_reproduce(a),
        Command::Baseline(a) => run_baseline(a),
        Command::Margin(a) => run_margin(a, custom),
        Command::PlantReplay(a) => run_replay(a),
        Command::Replay(a) => run_run_replay(a, custom),
        Command::Compare(a) => run_compare(a, &custom),
        Command::Tail(a) => run_tail(a),
        Command::Doctor(a) => run_doctor(a),
        Command::Config(_) => {
            print!("{DEFAULT_TOML}");
            Ok(0)
        }
        Command::Echo(a) => crate::round_trip::echo(&a.run).map(|()| 0).map_err(CliError::Failed),
        Command::FlightRecorder(a) => crate::flight_record::writer::record(&a.run, &a.dir).map(|()| 0).map_err(CliError::Failed),
    }
}

/// The `executive` command line as a program: parses the arguments, runs them with `custom`'s
/// changes to the flight, and exits with the code the outcome maps to. Programs call it through
/// [`crate::program!`], which installs the cycle allocator first: the `executive` binary with
/// `BuiltIn`, a user's own (`executive/examples/`) with its laws and tasks, every subcommand
/// with them.
pub fn main_with(custom: Arc<dyn Customisation>) -> ! {
    realtime::signals::quiet_on_closed_pipe();
    let cli = Cli::parse();
    match run(cli, custom) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            realtime::diag!("executive: error: {e}");
            std::process::exit(e.exit_code());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_well_formed() {
        // clap checks names, shorts and ids for clashes only when the parser is built: a clash
        // would otherwise panic at the first `executive` started.
        Cli::command().debug_assert();
    }

    #[test]
    fn a_run_takes_zenohs_own_flags_and_its_vehicle_namespace() {
        let cli = Cli::try_parse_from(["executive", "run", "--telemetry", "-m", "client", "-e", "tcp/10.0.0.1:7447", "--domain", "3", "--namespace", "quad1"]).unwrap();
        let Command::Run(run) = cli.command else { panic!("a run") };
        assert_eq!((run.zenoh.mode.as_deref(), run.zenoh.connect.as_slice(), run.domain, run.namespace.as_str()), (Some("client"), &["tcp/10.0.0.1:7447".to_owned()][..], 3, "quad1"));
        assert!(Cli::try_parse_from(["executive", "run", "-m", "router"]).is_err(), "a bench's bridge is a peer or a client");
    }
}
