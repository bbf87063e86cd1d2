//! `top`: a live terminal view of every task's timing, refreshed once a second from the run's
//! 1 Hz timing summaries on Zenoh, as `top` does for processes. With `--namespace '*'`, every
//! vehicle of the domain: per vehicle and task, with each vehicle's failsafe state and whether
//! its run goes on, stopped, or fell silent (`--silence` seconds without a summary or an event,
//! and no `stopped` event: its last samples never came).

use clap::Parser;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use telemetry::vehicles::{self, Ended, Vehicles};
use telemetry::{cdr::Reader, wire, zconf};
use zenoh::Wait;

#[derive(Debug, Parser)]
#[command(name = "top", about = "Live view of a run's task timing (rate, last, p50, p99, max, misses)")]
struct Args {
    #[command(flatten)]
    scope: wire::Scope,
    /// Print this many refreshes and exit (default: until Ctrl-C).
    #[arg(long)]
    iterations: Option<u64>,
    /// A vehicle heard and then silent this long (s) without a `stopped` event is shown as gone.
    #[arg(long, default_value_t = vehicles::DEFAULT_SILENCE_S)]
    silence: f64,
    #[command(flatten)]
    zenoh: zconf::ZenohArgs,
}

/// The fields of a `quadexec_msgs/msg/TimingSummary` the view shows.
#[derive(Debug, Clone, Default)]
struct Row {
    releases: u64,
    rate_hz: f64,
    last_us: f64,
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
    max_exec_us: f64,
    misses: u64,
    skipped: u64,
    total_releases: u64,
    total_misses: u64,
}

fn parse(cdr: &[u8]) -> Option<(String, Row)> {
    let mut r = Reader::new(cdr).ok()?;
    r.i32().ok()?;
    r.u32().ok()?;
    r.string().ok()?;
    let task = r.string().ok()?.to_owned();
    let releases = r.u64().ok()?;
    let (rate_hz, last_us, p50_us, p99_us, max_us, max_exec_us) = (r.f64().ok()?, r.f64().ok()?, r.f64().ok()?, r.f64().ok()?, r.f64().ok()?, r.f64().ok()?);
    let (misses, _overruns, skipped, total_releases, total_misses) = (r.u64().ok()?, r.u64().ok()?, r.u64().ok()?, r.u64().ok()?, r.u64().ok()?);
    Some((task, Row { releases, rate_hz, last_us, p50_us, p99_us, max_us, max_exec_us, misses, skipped, total_releases, total_misses }))
}

/// What the view shows: by (vehicle, task) the latest summary; per vehicle its failsafe state and
/// last event; the last event of all; and whom it has heard.
struct View {
    rows: BTreeMap<(String, String), Row>,
    vehicles: BTreeMap<String, (String, String)>,
    status: String,
    heard: Vehicles,
}

impl View {
    fn summary(&mut self, vehicle: &str, task: String, row: Row) {
        self.vehicles.entry(vehicle.to_owned()).or_insert_with(|| ("ok".into(), String::new()));
        self.heard.heard(vehicle, Instant::now());
        self.rows.insert((vehicle.to_owned(), task), row);
    }

    fn event(&mut self, vehicle: &str, line: &str) {
        self.status = line.chars().take(100).collect();
        let v = self.vehicles.entry(vehicle.to_owned()).or_insert_with(|| ("ok".into(), String::new()));
        if line.contains(" kind=failsafe") {
            v.0 = "TRIPPED".into();
        }
        v.1 = self.status.clone();
        if line.contains(" kind=stopped") {
            self.heard.stopped(vehicle, Instant::now());
        } else {
            self.heard.heard(vehicle, Instant::now());
        }
    }

    /// One screen, as top draws it: the screen cleared and the cursor homed first.
    fn draw(&self, selector: &str, fleet: bool) {
        print!("\x1b[2J\x1b[H");
        println!("quadexec top - {selector}");
        if fleet {
            println!("{} vehicles", self.vehicles.len());
            for (ns, (failsafe, last)) in &self.vehicles {
                let run = match self.heard.ended(ns) {
                    None => "running".to_owned(),
                    Some(Ended::Stopped) => "stopped".to_owned(),
                    Some(Ended::Silent) => format!("SILENT {:?}, no stop event", self.heard.silence()),
                };
                println!("  {ns:<10} failsafe {failsafe:<8} {run:<10} last event: {last}");
            }
            println!();
        } else {
            let gone = if self.heard.gone().is_empty() { String::new() } else { format!(" (SILENT {:?}, no stop event)", self.heard.silence()) };
            println!("last event: {}{gone}\n", self.status);
        }
        let vehicle_column = |ns: &str| if fleet { format!("{ns:<10} ") } else { String::new() };
        println!("{}{:<18} {:>9} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>7} {:>12}", vehicle_column("VEHICLE"), "TASK", "RATE Hz", "REL/s", "LAST µs", "P50 µs", "P99 µs", "MAX µs", "EXEC µs", "MISSES", "TOTAL MISS");
        for ((ns, task), r) in &self.rows {
            println!(
                "{}{task:<18} {:>9.1} {:>8} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>7} {:>5}/{:<6}",
                vehicle_column(ns),
                r.rate_hz,
                r.releases,
                r.last_us,
                r.p50_us,
                r.p99_us,
                r.max_us,
                r.max_exec_us,
                r.misses + r.skipped,
                r.total_misses,
                r.total_releases
            );
        }
    }
}

fn run(args: &Args) -> Result<(), String> {
    let heard = Vehicles::new(vehicles::silence_bound(args.silence)?);
    let selector = args.scope.selector("timing/summary/**");
    let (session, subscriber) = args.zenoh.subscribe(&selector)?;
    let events = session.declare_subscriber(args.scope.selector("events/**")).wait().map_err(|e| e.to_string())?;
    let mut view = View { rows: BTreeMap::new(), vehicles: BTreeMap::new(), status: String::from("waiting for a run"), heard };
    let mut refreshes = 0;
    let mut next = Instant::now();
    loop {
        while let Ok(Some(s)) = subscriber.try_recv() {
            if let Some(k) = args.scope.parse_key(s.key_expr().as_str())
                && let Some((task, row)) = parse(&s.payload().to_bytes())
            {
                view.summary(k.namespace, task, row);
            }
        }
        while let Ok(Some(e)) = events.try_recv() {
            if let Some(k) = args.scope.parse_key(e.key_expr().as_str())
                && let Ok(line) = telemetry::encode::describe(&k.ros_type, &e.payload().to_bytes())
            {
                view.event(k.namespace, &line);
            }
        }
        view.heard.fell_silent(Instant::now());
        if Instant::now() >= next {
            view.draw(&selector, args.scope.is_fleet());
            refreshes += 1;
            if args.iterations.is_some_and(|n| refreshes >= n) {
                break;
            }
            next += Duration::from_secs(1);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = session.close().wait();
    Ok(())
}

fn main() {
    if let Err(e) = run(&Args::parse()) {
        realtime::diag!("top: error: {e}");
        std::process::exit(1);
    }
}
