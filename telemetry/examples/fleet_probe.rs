//! A probe for `telemetry/benches/fleet.sh`: raw Zenoh puts beside a bench's bridge, and a
//! subscriber that times what reaches it.
//!
//! * `fleet_probe pub --key KEY --seconds S [zenoh flags]`: puts 8 bytes of system time (ns) and
//!   a sequence number on KEY at 1 kHz, on absolute CLOCK_MONOTONIC deadlines, express and
//!   blocking on congestion as the bridge's publishers are.
//! * `fleet_probe sub --key KEYEXPR --seconds S [--raw] [zenoh flags]`: for S seconds, per
//!   vehicle (the key's second segment; `raw` for raw puts), counts the samples, checks their
//!   sequence numbers, and takes each one's latency: system time at receipt minus the sample's
//!   system-time stamp (the CDR header's, or the raw put's). Prints one JSON line.
//!
//! Both ends run on one machine (network namespaces of it), so their system clocks are one.

use clap::{Parser, Subcommand};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use telemetry::{encode, wire, zconf};
use zenoh::Wait;

#[derive(Debug, Parser)]
struct Args {
    #[command(subcommand)]
    role: Role,
}

#[derive(Debug, Subcommand)]
enum Role {
    Pub {
        #[arg(long)]
        key: String,
        #[arg(long)]
        seconds: f64,
        #[command(flatten)]
        zenoh: zconf::ZenohArgs,
    },
    Sub {
        #[arg(long)]
        key: String,
        #[arg(long)]
        seconds: f64,
        /// The samples are raw puts of this probe, not the bridge's CDR.
        #[arg(long)]
        raw: bool,
        #[command(flatten)]
        zenoh: zconf::ZenohArgs,
    },
}

fn system_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

#[derive(Debug, Default)]
struct Vehicle {
    latencies_us: Vec<f64>,
    first_seq: Option<i64>,
    last_seq: Option<i64>,
    out_of_order: u64,
}

fn main() -> Result<(), String> {
    match Args::parse().role {
        Role::Pub { key, seconds, zenoh } => {
            let session = zenoh::open(zenoh.config(zconf::Side::Bridge)?).wait().map_err(|e| e.to_string())?;
            let publisher = session.declare_publisher(key).congestion_control(zenoh::qos::CongestionControl::Block).express(true).wait().map_err(|e| e.to_string())?;
            let start = realtime::time::now_ns() + 100_000_000;
            let n = (seconds * 1000.0) as u64;
            for seq in 0..n {
                realtime::time::sleep_until_ns(start + seq * 1_000_000);
                let mut payload = system_ns().to_le_bytes().to_vec();
                payload.extend(seq.to_le_bytes());
                publisher.put(payload).wait().map_err(|e| e.to_string())?;
            }
            println!("{}", serde_json::json!({ "sent": n }));
            let _ = session.close().wait();
        }
        Role::Sub { key, seconds, raw, zenoh } => {
            let (session, subscriber) = zenoh.subscribe(&key)?;
            println!("probe: ready");
            let until = Instant::now() + Duration::from_secs_f64(seconds);
            let mut vehicles: BTreeMap<String, Vehicle> = BTreeMap::new();
            while Instant::now() < until {
                let Ok(Some(sample)) = subscriber.recv_timeout(Duration::from_millis(50)) else { continue };
                let received = system_ns();
                let payload = sample.payload().to_bytes();
                let (vehicle, stamp, seq) = if raw {
                    let word = |i: usize| payload.get(i * 8..i * 8 + 8).and_then(|b| b.try_into().ok()).map(u64::from_le_bytes);
                    ("raw".to_owned(), word(0), word(1).map(|s| s as i64))
                } else {
                    let vehicle = sample.key_expr().as_str().split('/').nth(1).unwrap_or("?").to_owned();
                    let seq = sample.attachment().and_then(|a| wire::parse_attachment(&a.to_bytes())).map(|a| a.0);
                    (vehicle, encode::header_stamp_ns(&payload), seq)
                };
                let v = vehicles.entry(vehicle).or_default();
                if let Some(stamp) = stamp {
                    v.latencies_us.push(received.saturating_sub(stamp) as f64 / 1000.0);
                }
                if let Some(seq) = seq {
                    if v.last_seq.is_some_and(|l| seq != l + 1) {
                        v.out_of_order += 1;
                    }
                    v.first_seq.get_or_insert(seq);
                    v.last_seq = Some(seq);
                }
            }
            let quantile = |v: &mut Vec<f64>, q: f64| {
                v.sort_by(f64::total_cmp);
                v.get(((v.len() as f64 * q) as usize).min(v.len().saturating_sub(1))).copied()
            };
            let report: serde_json::Map<String, serde_json::Value> = vehicles
                .iter_mut()
                .map(|(name, v)| {
                    let summary = serde_json::json!({
                        "received": v.latencies_us.len(),
                        "first_seq": v.first_seq, "last_seq": v.last_seq, "gaps": v.out_of_order,
                        "latency_us": {"p50": quantile(&mut v.latencies_us, 0.5), "p99": quantile(&mut v.latencies_us, 0.99), "max": v.latencies_us.last()},
                    });
                    (name.clone(), summary)
                })
                .collect();
            println!("{}", serde_json::Value::Object(report));
            let _ = session.close().wait();
        }
    }
    Ok(())
}
