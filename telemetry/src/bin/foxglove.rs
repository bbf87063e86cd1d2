//! `foxglove [--port 8765]`: a Foxglove WebSocket live view of a run. It subscribes to the run's
//! telemetry on Zenoh and serves every topic as a channel of the Foxglove WebSocket protocol
//! ([`telemetry::foxglove_ws`]), with the same topic names, `ros2msg` schemas and CDR messages
//! as the MCAP recordings, so a layout made on a recording works live. Open Foxglove (or
//! Lichtblick), "Open connection", Foxglove WebSocket, `ws://localhost:8765`.
//!
//! A viewer that falls behind loses its oldest messages (`--backlog` per viewer, counted); the
//! run and the bridge never wait for it. Serves run after run until SIGINT/SIGTERM,
//! `--duration`, or (with `--exit-after-run`, as `executive run --foxglove` starts it) the run's
//! `stopped` event, or its silence for `--silence` seconds once heard (its `stopped` event lost);
//! then prints one JSON line of counts.

use clap::Parser;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use telemetry::vehicles::{self, Vehicles};
use telemetry::{encode, foxglove_ws, schema, wire, zconf};
use zenoh::Wait;

#[derive(Debug, Parser)]
#[command(name = "foxglove", about = "Serve a run's telemetry from Zenoh to Foxglove over its WebSocket protocol")]
struct Args {
    /// Port of the WebSocket server.
    #[arg(long, default_value_t = 8765)]
    port: u16,
    /// Address the WebSocket server binds; 0.0.0.0 serves other machines too.
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// Messages queued per viewer before its oldest are dropped.
    #[arg(long, default_value_t = 8192)]
    backlog: usize,
    /// Stop after this many seconds (default: until SIGINT/SIGTERM).
    #[arg(long)]
    duration: Option<f64>,
    /// Stop after the run's `stopped` event (or its silence, see `--silence`).
    #[arg(long)]
    exit_after_run: bool,
    /// With `--exit-after-run`: a run heard and then silent this long (s) without a `stopped`
    /// event counts as ended.
    #[arg(long, default_value_t = vehicles::DEFAULT_SILENCE_S)]
    silence: f64,
    #[command(flatten)]
    scope: wire::Scope,
    #[command(flatten)]
    zenoh: zconf::ZenohArgs,
}

fn run(args: &Args) -> Result<serde_json::Value, String> {
    let limit = args.duration.map(|d| realtime::time::checked_seconds("--duration", d)).transpose()?;
    let mut vehicle = Vehicles::new(vehicles::silence_bound(args.silence)?);
    if args.scope.is_fleet() {
        return Err("--namespace '*': the Foxglove view shows one vehicle; give its namespace (record takes every vehicle)".into());
    }
    let stop = telemetry::stop_on_signals()?;
    let channels: Vec<foxglove_ws::Channel> = schema::TOPICS
        .iter()
        .map(|t| foxglove_ws::Channel {
            topic: wire::ros_topic(&args.scope.namespace, t.name),
            encoding: "cdr".into(),
            schema_name: t.ros_type.into(),
            schema: schema::msg_schema(t.ros_type).expect("every topic has a schema"),
            schema_encoding: "ros2msg".into(),
        })
        .collect();
    let server = foxglove_ws::Server::start(&args.host, args.port, channels, args.backlog)?;
    let (session, subscriber) = args.zenoh.subscribe(&args.scope.selector("**"))?;
    let mut forwarded = [0u64; schema::TOPICS.len()];
    let server_port = server.port();
    realtime::diag!("foxglove: open ws://{}:{server_port} in Foxglove (Open connection, Foxglove WebSocket)", args.host);
    telemetry::print_line("foxglove: ready");
    let mut stop_at = limit.and_then(|d| Instant::now().checked_add(d));
    while !stop.load(Ordering::Relaxed) && stop_at.is_none_or(|t| Instant::now() < t) {
        if args.exit_after_run && stop_at.is_none() && !vehicle.fell_silent(Instant::now()).is_empty() {
            realtime::diag!("foxglove: warning: the run fell silent: nothing for {:?} and no `stopped` event; ending", vehicle.silence());
            break;
        }
        let Ok(Some(sample)) = subscriber.recv_timeout(Duration::from_millis(50)) else { continue };
        let Some(wire::ParsedKey { topic, namespace, .. }) = args.scope.parse_key(sample.key_expr().as_str()) else { continue };
        vehicle.heard(namespace, Instant::now());
        let Some(channel) = schema::TOPICS.iter().position(|t| t.name == topic) else { continue };
        let payload = sample.payload().to_bytes();
        // The header's system time, so views of several benches share one time axis.
        let log_time = encode::header_stamp_ns(&payload).unwrap_or_else(|| SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64));
        server.publish(channel, log_time, &payload);
        forwarded[channel] += 1;
        if args.exit_after_run && topic == "events" && encode::is_stop_event(&payload) {
            // Give the samples still in flight a moment to arrive.
            stop_at = Some(Instant::now() + Duration::from_millis(300));
        }
    }
    let stats = server.stats();
    server.stop();
    let _ = session.close().wait();
    let per_topic: serde_json::Map<String, serde_json::Value> = schema::TOPICS.iter().zip(forwarded).map(|(t, n)| (t.name.to_owned(), n.into())).collect();
    Ok(serde_json::json!({
        "port": server_port,
        "viewers": stats.clients_served,
        "dropped_for_slow_viewers": stats.dropped,
        "forwarded_total": forwarded.iter().sum::<u64>(),
        "forwarded": per_topic,
        "ended": vehicle.endings(),
    }))
}

fn main() {
    match run(&Args::parse()) {
        Ok(report) => telemetry::print_line(&report.to_string()),
        Err(e) => {
            realtime::diag!("foxglove: error: {e}");
            std::process::exit(1);
        }
    }
}
