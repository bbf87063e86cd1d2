//! `record --out FILE.mcap`: records a run's telemetry from Zenoh into an MCAP file with `ros2msg`
//! schemas and CDR messages, as ROS 2 bags are, so Foxglove, PlotJuggler and the Python `mcap`
//! readers open it. It ends after the run's `stopped` event, after `--duration`, or on
//! SIGINT/SIGTERM, and prints one JSON line of counts on stdout.

use clap::Parser;
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use telemetry::{schema, wire, zconf};
use zenoh::Wait;

#[derive(Debug, Parser)]
#[command(name = "record", about = "Record a run's telemetry from Zenoh into an MCAP file")]
struct Args {
    #[arg(long)]
    out: PathBuf,
    /// Stop after this many seconds (default: at the run's `stopped` event).
    #[arg(long)]
    duration: Option<f64>,
    #[command(flatten)]
    scope: wire::Scope,
    #[command(flatten)]
    zenoh: zconf::ZenohArgs,
}

fn run(args: &Args) -> Result<serde_json::Value, String> {
    let limit = args.duration.map(|d| bus::time::checked_seconds("--duration", d)).transpose()?;
    let stop = telemetry::stop_on_signals()?;
    let file = std::fs::File::create(&args.out).map_err(|e| format!("cannot write {}: {e}", args.out.display()))?;
    let mut mcap = mcap::WriteOptions::new()
        .compression(None)
        .profile("ros2")
        .create(BufWriter::new(file))
        .map_err(|e| format!("{}: {e}", args.out.display()))?;
    let mut channels: BTreeMap<&'static str, (u16, u64)> = BTreeMap::new();
    for t in schema::TOPICS {
        let text = schema::msg_schema(t.ros_type).expect("every topic has a schema");
        let schema_id = mcap.add_schema(t.ros_type, "ros2msg", text.as_bytes()).map_err(|e| e.to_string())?;
        let channel = mcap.add_channel(schema_id, &args.scope.ros_topic(t.name), "cdr", &BTreeMap::new()).map_err(|e| e.to_string())?;
        channels.insert(t.name, (channel, 0));
    }
    let (session, subscriber) = args.zenoh.subscribe(&args.scope.selector("**"))?;
    telemetry::print_line("record: ready");
    let started = Instant::now();
    let mut stop_at: Option<Instant> = limit.and_then(|d| started.checked_add(d));
    loop {
        if stop.load(Ordering::Relaxed) || stop_at.is_some_and(|t| Instant::now() >= t) {
            break;
        }
        let Ok(Some(sample)) = subscriber.recv_timeout(Duration::from_millis(50)) else { continue };
        let Some((topic, _)) = args.scope.parse_key(sample.key_expr().as_str()) else { continue };
        let Some((channel, count)) = schema::topic(topic).and_then(|t| channels.get_mut(t.name)) else { continue };
        let attachment = sample.attachment().and_then(|a| wire::parse_attachment(&a.to_bytes()));
        let log_time = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
        let header = mcap::records::MessageHeader {
            channel_id: *channel,
            sequence: attachment.map_or(*count, |a| a.0 as u64) as u32,
            log_time,
            publish_time: attachment.map_or(log_time, |a| a.1 as u64),
        };
        mcap.write_to_known_channel(&header, &sample.payload().to_bytes()).map_err(|e| e.to_string())?;
        *count += 1;
        if topic == "events" && stop_at.is_none() && telemetry::encode::is_stop_event(&sample.payload().to_bytes()) {
            // Give the samples still in flight a moment to arrive.
            stop_at = Some(Instant::now() + Duration::from_millis(300));
        }
    }
    mcap.finish().map_err(|e| e.to_string())?;
    let _ = session.close().wait();
    let recorded: serde_json::Map<String, serde_json::Value> = channels.iter().map(|(k, (_, n))| ((*k).to_owned(), (*n).into())).collect();
    let total: u64 = channels.values().map(|(_, n)| n).sum();
    Ok(serde_json::json!({ "file": args.out.display().to_string(), "recorded_total": total, "recorded": recorded }))
}

fn main() {
    match run(&Args::parse()) {
        Ok(report) => telemetry::print_line(&report.to_string()),
        Err(e) => {
            bus::diag!("record: error: {e}");
            std::process::exit(1);
        }
    }
}
