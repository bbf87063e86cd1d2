//! `echo [TOPIC]`: prints a run's telemetry from Zenoh, one decoded sample per line. With
//! `--namespace '*'`, every vehicle of the domain, each line led by the vehicle's namespace. A
//! vehicle heard and then silent for `--silence` seconds without its `stopped` event is reported
//! on stderr as gone (its last samples never came).
//!
//! Lines go out through a buffer that is flushed whenever no sample is waiting: a station may
//! print tens of thousands of samples a second, and a write per line would make the printing,
//! not Zenoh, what falls behind.

use clap::Parser;
use std::sync::atomic::Ordering;
use std::time::Duration;
use std::io::Write;
use std::time::Instant;
use telemetry::vehicles::{self, Vehicles};
use telemetry::{encode, wire, zconf};
use zenoh::Wait;

#[derive(Debug, Parser)]
#[command(name = "echo", about = "Print a run's telemetry from Zenoh, one decoded sample per line")]
struct Args {
    /// Topic below the namespace (e.g. plant/pose, timing/summary); all topics when absent.
    topic: Option<String>,
    #[command(flatten)]
    scope: wire::Scope,
    /// Exit after this many samples.
    #[arg(long)]
    count: Option<u64>,
    /// A vehicle heard and then silent this long (s) without a `stopped` event is reported gone.
    #[arg(long, default_value_t = vehicles::DEFAULT_SILENCE_S)]
    silence: f64,
    #[command(flatten)]
    zenoh: zconf::ZenohArgs,
}

fn run(args: &Args) -> Result<(), String> {
    let selector = match &args.topic {
        Some(t) => args.scope.selector(&format!("{}/*/*", t.trim_matches('/'))),
        None => args.scope.selector("**"),
    };
    let mut vehicles = Vehicles::new(vehicles::silence_bound(args.silence)?);
    let (session, subscriber) = args.zenoh.subscribe(&selector)?;
    let stop = telemetry::stop_on_signals()?;
    realtime::diag!("echo: listening on {selector}");
    let mut seen = 0;
    let mut out = std::io::BufWriter::with_capacity(1 << 16, std::io::stdout().lock());
    let written = |r: std::io::Result<()>| r.map_err(|e| format!("cannot write to stdout: {e}"));
    while !stop.load(Ordering::Relaxed) {
        for gone in vehicles.fell_silent(Instant::now()) {
            realtime::diag!("echo: warning: {gone} fell silent: nothing for {:?} and no `stopped` event", vehicles.silence());
        }
        let sample = match subscriber.try_recv() {
            Ok(Some(s)) => s,
            _ => {
                written(out.flush())?;
                let Ok(Some(s)) = subscriber.recv_timeout(Duration::from_millis(50)) else { continue };
                s
            }
        };
        let key = sample.key_expr().as_str();
        let payload = sample.payload().to_bytes();
        let seq = sample.attachment().and_then(|a| wire::parse_attachment(&a.to_bytes())).map_or(-1, |a| a.0);
        let line = match args.scope.parse_key(key) {
            Some(k) => {
                if k.topic == "events" && encode::is_stop_event(&payload) {
                    vehicles.stopped(k.namespace, Instant::now());
                } else if vehicles.heard(k.namespace, Instant::now()) {
                    realtime::diag!("echo: {} is heard again", k.namespace);
                }
                let topic = if args.scope.is_fleet() { format!("{}/{}", k.namespace, k.topic) } else { k.topic.to_owned() };
                match encode::describe(&k.ros_type, &payload) {
                    Ok(text) => format!("{topic} seq={seq} {text}"),
                    Err(e) => format!("{topic} seq={seq} ({e})"),
                }
            }
            None => format!("{key} ({} bytes)", payload.len()),
        };
        written(writeln!(out, "{line}"))?;
        seen += 1;
        if args.count.is_some_and(|n| seen >= n) {
            break;
        }
    }
    written(out.flush())?;
    let _ = session.close().wait();
    Ok(())
}

fn main() {
    if let Err(e) = run(&Args::parse()) {
        realtime::diag!("echo: error: {e}");
        std::process::exit(1);
    }
}
