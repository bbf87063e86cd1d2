//! `record --out FILE.mcap`: records a run's telemetry from Zenoh into an MCAP file with `ros2msg`
//! schemas and CDR messages, as ROS 2 bags are, so Foxglove, PlotJuggler and the Python `mcap`
//! readers open it. Messages are logged at their header stamp (system time), so recordings of
//! several benches play on one time axis. With `--namespace '*'` it records every vehicle of the
//! domain into one file, each topic under its vehicle's namespace (`/quad1/plant/pose`); it then
//! ends when every vehicle it saw has stopped. It ends after the run's `stopped` event, after
//! `--duration`, or on SIGINT/SIGTERM, and prints one JSON line of counts on stdout. A vehicle
//! heard and then silent for `--silence` seconds without its `stopped` event counts as gone (see
//! [`telemetry::vehicles`]): the recorder says so, and ends once every vehicle has stopped or
//! gone.

use clap::Parser;
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use telemetry::vehicles::{self, Vehicles};
use telemetry::{encode, schema, wire, zconf};
use zenoh::Wait;

#[derive(Debug, Parser)]
#[command(name = "record", about = "Record a run's telemetry from Zenoh into an MCAP file")]
struct Args {
    #[arg(long)]
    out: PathBuf,
    /// Stop after this many seconds (default: at the run's `stopped` event).
    #[arg(long)]
    duration: Option<f64>,
    /// A vehicle heard and then silent this long (s) without a `stopped` event counts as gone.
    #[arg(long, default_value_t = vehicles::DEFAULT_SILENCE_S)]
    silence: f64,
    #[command(flatten)]
    scope: wire::Scope,
    #[command(flatten)]
    zenoh: zconf::ZenohArgs,
}

fn run(args: &Args) -> Result<serde_json::Value, String> {
    let limit = args.duration.map(|d| realtime::time::checked_seconds("--duration", d)).transpose()?;
    let silence = vehicles::silence_bound(args.silence)?;
    let stop = telemetry::stop_on_signals()?;
    let file = std::fs::File::create(&args.out).map_err(|e| format!("cannot write {}: {e}", args.out.display()))?;
    let mut mcap = mcap::WriteOptions::new()
        .compression(None)
        .profile("ros2")
        .create(BufWriter::new(file))
        .map_err(|e| format!("{}: {e}", args.out.display()))?;
    let mut schemas: BTreeMap<&'static str, u16> = BTreeMap::new();
    for t in schema::TOPICS {
        let text = schema::msg_schema(t.ros_type).expect("every topic has a schema");
        schemas.insert(t.name, mcap.add_schema(t.ros_type, "ros2msg", text.as_bytes()).map_err(|e| e.to_string())?);
    }
    // One channel per vehicle and topic, added when its first message comes; for one vehicle,
    // all of them up front (a recording of a run lists every topic, however quiet).
    let mut channels: BTreeMap<(String, &'static str), (u16, u64)> = BTreeMap::new();
    let add_channel = |mcap: &mut mcap::Writer<BufWriter<std::fs::File>>, ns: &str, topic: &'static str| -> Result<(u16, u64), String> {
        mcap.add_channel(schemas[topic], &wire::ros_topic(ns, topic), "cdr", &BTreeMap::new()).map(|c| (c, 0)).map_err(|e| e.to_string())
    };
    if !args.scope.is_fleet() {
        for t in schema::TOPICS {
            let channel = add_channel(&mut mcap, &args.scope.namespace, t.name)?;
            channels.insert((args.scope.namespace.trim_matches('/').to_owned(), t.name), channel);
        }
    }
    let (session, subscriber) = args.zenoh.subscribe(&args.scope.selector("**"))?;
    telemetry::print_line("record: ready");
    let started = Instant::now();
    let mut stop_at: Option<Instant> = limit.and_then(|d| started.checked_add(d));
    let mut vehicles = Vehicles::new(silence);
    loop {
        if stop.load(Ordering::Relaxed) || stop_at.is_some_and(|t| Instant::now() >= t) {
            break;
        }
        for gone in vehicles.fell_silent(Instant::now()) {
            realtime::diag!("record: warning: {gone} fell silent: nothing for {:?} and no `stopped` event; counted as gone", vehicles.silence());
        }
        if stop_at.is_none() && vehicles.all_ended() {
            // Give the samples still in flight a moment to arrive.
            stop_at = Some(Instant::now() + Duration::from_millis(300));
        }
        let Ok(Some(sample)) = subscriber.recv_timeout(Duration::from_millis(50)) else { continue };
        let Some(key) = args.scope.parse_key(sample.key_expr().as_str()) else { continue };
        let Some(topic) = schema::topic(key.topic).map(|t| t.name) else { continue };
        let (channel, count) = match channels.entry((key.namespace.to_owned(), topic)) {
            std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::btree_map::Entry::Vacant(e) => e.insert(add_channel(&mut mcap, key.namespace, topic)?),
        };
        let payload = sample.payload().to_bytes();
        let attachment = sample.attachment().and_then(|a| wire::parse_attachment(&a.to_bytes()));
        let received = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
        let stamp = encode::header_stamp_ns(&payload).unwrap_or(received);
        let header = mcap::records::MessageHeader { channel_id: *channel, sequence: attachment.map_or(*count, |a| a.0 as u64) as u32, log_time: stamp, publish_time: stamp };
        mcap.write_to_known_channel(&header, &payload).map_err(|e| e.to_string())?;
        *count += 1;
        if topic == "events" && encode::is_stop_event(&payload) {
            vehicles.stopped(key.namespace, Instant::now());
        } else if vehicles.heard(key.namespace, Instant::now()) {
            realtime::diag!("record: {} is heard again", key.namespace);
        }
    }
    mcap.finish().map_err(|e| e.to_string())?;
    let _ = session.close().wait();
    // Per topic; for several vehicles, per vehicle and topic.
    let recorded: serde_json::Map<String, serde_json::Value> = channels
        .iter()
        .map(|((ns, topic), (_, n))| (if args.scope.is_fleet() { format!("{ns}/{topic}") } else { (*topic).to_owned() }, (*n).into()))
        .collect();
    let total: u64 = channels.values().map(|(_, n)| n).sum();
    Ok(serde_json::json!({
        "file": args.out.display().to_string(),
        "recorded_total": total,
        "recorded": recorded,
        "vehicles": vehicles.names().collect::<Vec<_>>(),
        "ended": vehicles.endings(),
        "gone": vehicles.gone(),
    }))
}

fn main() {
    match run(&Args::parse()) {
        Ok(report) => telemetry::print_line(&report.to_string()),
        Err(e) => {
            realtime::diag!("record: error: {e}");
            std::process::exit(1);
        }
    }
}
