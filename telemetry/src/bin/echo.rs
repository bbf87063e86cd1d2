//! `echo [TOPIC]`: prints a run's telemetry from Zenoh, one decoded sample per line. With
//! `--namespace '*'`, every vehicle of the domain, each line led by the vehicle's namespace.

use clap::Parser;
use std::sync::atomic::Ordering;
use std::time::Duration;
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
    #[command(flatten)]
    zenoh: zconf::ZenohArgs,
}

fn run(args: &Args) -> Result<(), String> {
    let selector = match &args.topic {
        Some(t) => args.scope.selector(&format!("{}/*/*", t.trim_matches('/'))),
        None => args.scope.selector("**"),
    };
    let (session, subscriber) = args.zenoh.subscribe(&selector)?;
    let stop = telemetry::stop_on_signals()?;
    bus::diag!("echo: listening on {selector}");
    let mut seen = 0;
    while !stop.load(Ordering::Relaxed) {
        let Ok(Some(sample)) = subscriber.recv_timeout(Duration::from_millis(50)) else { continue };
        let key = sample.key_expr().as_str();
        let payload = sample.payload().to_bytes();
        let seq = sample.attachment().and_then(|a| wire::parse_attachment(&a.to_bytes())).map_or(-1, |a| a.0);
        let line = match args.scope.parse_key(key) {
            Some(k) => {
                let topic = if args.scope.is_fleet() { format!("{}/{}", k.namespace, k.topic) } else { k.topic.to_owned() };
                match encode::describe(&k.ros_type, &payload) {
                    Ok(text) => format!("{topic} seq={seq} {text}"),
                    Err(e) => format!("{topic} seq={seq} ({e})"),
                }
            }
            None => format!("{key} ({} bytes)", payload.len()),
        };
        println!("{line}");
        seen += 1;
        if args.count.is_some_and(|n| seen >= n) {
            break;
        }
    }
    let _ = session.close().wait();
    Ok(())
}

fn main() {
    if let Err(e) = run(&Args::parse()) {
        bus::diag!("echo: error: {e}");
        std::process::exit(1);
    }
}
