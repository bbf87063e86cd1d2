//! The bridge: republishes a run's iceoryx2 samples on Zenoh, as CDR with ROS 2 types, under
//! rmw_zenoh's key layout (`<domain>/<namespace>/<topic>/<type>/<hash>`).
//!
//! It is a separate process and never in the real-time path: it reads the run's bounded iceoryx2
//! queues, so if it is slow, stalls or dies the run does not notice; the oldest samples are then
//! dropped. Every topic carries a source sequence number, so every drop is counted (here, from
//! the gaps) and visible downstream (in the attachment's sequence numbers). It ends after the
//! run's `stopped` event, on SIGINT/SIGTERM/SIGHUP, or when the executive's heartbeat stops (it
//! died or froze): then it passes on a `stopped` event of its own, `{"executive_lost": ...}`, so
//! recorders and viewers downstream end too. It prints one JSON line of counts on stdout.
//!
//! Header stamps are system time (CLOCK_MONOTONIC moved by the offset measured at the start,
//! in the report as `system_minus_monotonic_ns`); the attachment keeps CLOCK_MONOTONIC. As a
//! Zenoh client of a router, it watches the link: samples put while no router was connected are
//! counted as undelivered (`link`, with when the link went and came back), and Zenoh reconnects
//! by itself when the router is back.
//!
//! Where the path downstream cannot carry the run (a slow router or station), Zenoh pushes back:
//! each put waits, the bridge falls behind the run (`lag`, the age of each state when it went
//! out) and the oldest samples go from its iceoryx2 queues (counted as dropped). Before it
//! closes its session it flushes (see [`flush`]): a TCP connection closed with a backlog still
//! queued may be reset, and the backlog, the `stopped` event last of all, with it.

mod cadence;
mod link;

pub use cadence::Cadence;
pub use link::{FLUSH_TIMEOUT, Flushed, Lag, Link, flush};

use crate::{encode, schema, wire, zconf};
use bus::watch::ExecutiveWatch;
use bus::msg::{
    AttitudeSetpointMsg, ControlMsg, DisturbanceMsg, EVENT_TEXT, EstimateMsg, PlantStateMsg, ReferenceMsg, RotorCommandMsg, RunEventMsg, TaskTimingMsg,
    TimingSummaryMsg, event,
};
use bus::port::Sub;
use realtime::time::now_ns;
use bus::{Bus, RunId, Topic};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// What to bridge, and how (the `bridge` binary's arguments).
#[derive(Debug, clap::Args)]
pub struct Options {
    /// The run to bridge (as given to `executive run --run`).
    #[arg(long)]
    pub run: String,
    #[command(flatten)]
    pub scope: wire::Scope,
    /// Before reading any sample, wait (up to 10 s) until this many Zenoh peers are connected and
    /// a subscriber matches the plant pose, so recorders and viewers started first miss nothing.
    #[arg(long, default_value_t = 0)]
    pub wait_for_peers: usize,
    /// End the run's telemetry when the executive has been silent this long (ms): it died, or
    /// is frozen.
    #[arg(long, default_value_t = 1000)]
    pub executive_silence_ms: u32,
    #[command(flatten)]
    pub zenoh: zconf::ZenohArgs,
}

/// Counts of one topic.
#[derive(Debug, Default, Clone, Copy)]
pub struct Counts {
    published: u64,
    dropped: u64,
    last_seq: Option<u64>,
}

impl Counts {
    /// Notes source sequence number `seq`; a gap is a drop. Every topic's numbers start at 0,
    /// so samples gone before the first one read count too.
    pub fn saw(&mut self, seq: u64) {
        let expected = self.last_seq.map_or(0, |last| last + 1);
        self.dropped += seq.saturating_sub(expected);
        self.last_seq = Some(seq);
    }
}

struct Out {
    publisher: zenoh::pubsub::Publisher<'static>,
    counts: Counts,
}

struct Bridge {
    cadence: Cadence,
    lag: Lag,
    outs: Vec<Out>,
    gid: [u8; 16],
    attachment: Vec<u8>,
    failures: u64,
    clock: encode::SystemClock,
    /// As a router's client: its link to the router.
    link: Option<Link>,
}

impl Bridge {
    fn index(name: &str) -> usize {
        schema::TOPICS.iter().position(|t| t.name == name).expect("known topic")
    }

    fn put(&mut self, topic: usize, payload: Option<&[u8]>, seq: u64, stamp_ns: u64) {
        let Some(payload) = payload else {
            self.failures += 1;
            return;
        };
        wire::attachment(&mut self.attachment, seq as i64, stamp_ns as i64, &self.gid);
        if let Some(link) = self.link.as_mut().filter(|l| !l.up) {
            link.undelivered += 1;
        }
        let out = &mut self.outs[topic];
        match out.publisher.put(payload.to_vec()).attachment(self.attachment.clone()).wait() {
            Ok(()) => out.counts.published += 1,
            Err(_) => self.failures += 1,
        }
    }
}

struct Inputs {
    state: Sub<PlantStateMsg>,
    reference: Sub<ReferenceMsg>,
    setpoint: Sub<AttitudeSetpointMsg>,
    command: Sub<RotorCommandMsg>,
    disturbance: Sub<DisturbanceMsg>,
    estimate: Sub<EstimateMsg>,
    timing: Sub<TaskTimingMsg>,
    summary: Sub<TimingSummaryMsg>,
    events: Sub<RunEventMsg>,
}

fn open_inputs(bus: &Bus) -> Result<Inputs, bus::BusError> {
    Ok(Inputs {
        state: bus.subscriber(Topic::PlantState)?,
        reference: bus.subscriber(Topic::Reference)?,
        setpoint: bus.subscriber(Topic::AttitudeSetpoint)?,
        command: bus.subscriber(Topic::RotorCommand)?,
        disturbance: bus.subscriber(Topic::Disturbance)?,
        estimate: bus.subscriber(Topic::Estimate)?,
        timing: bus.subscriber(Topic::TaskTiming)?,
        summary: bus.subscriber(Topic::TimingSummary)?,
        events: bus.subscriber(Topic::RunEvent)?,
    })
}

/// Moves everything queued to Zenoh; returns (samples moved, whether the run stopped).
fn pump(b: &mut Bridge, inp: &Inputs, buf: &mut [u8]) -> (u64, bool) {
    let (pose, twist, imu, estimate_pose, estimate_twist) =
        (Bridge::index("plant/pose"), Bridge::index("plant/twist"), Bridge::index("sensors/imu"), Bridge::index("estimate/pose"), Bridge::index("estimate/twist"));
    let (reference, setpoint, command, disturbance, timing, summary, events) = (
        Bridge::index("reference/pose"),
        Bridge::index("control/attitude_setpoint"),
        Bridge::index("control/rotor_command"),
        Bridge::index("disturbance"),
        Bridge::index("timing/task"),
        Bridge::index("timing/summary"),
        Bridge::index("events"),
    );
    let mut moved = 0;
    let mut stopped = false;
    while let Ok(Some(s)) = inp.state.receive() {
        b.cadence.saw(s.published_ns);
        b.lag.saw(now_ns().saturating_sub(s.published_ns));
        b.outs[pose].counts.saw(s.cycle);
        b.outs[twist].counts.saw(s.cycle);
        b.put(pose, encode::plant_pose(buf, b.clock, &s), s.cycle, s.published_ns);
        b.put(twist, encode::plant_twist(buf, b.clock, &s), s.cycle, s.published_ns);
        if s.sensors.flags & bus::msg::sensors::IMU != 0 {
            b.outs[imu].counts.saw(s.cycle);
            b.put(imu, encode::imu(buf, b.clock, &s), s.cycle, s.published_ns);
        }
        moved += 1;
    }
    while let Ok(Some(e)) = inp.estimate.receive() {
        b.outs[estimate_pose].counts.saw(e.seq);
        b.outs[estimate_twist].counts.saw(e.seq);
        b.put(estimate_pose, encode::estimate_pose(buf, b.clock, &e), e.seq, e.state_published_ns);
        b.put(estimate_twist, encode::estimate_twist(buf, b.clock, &e), e.seq, e.state_published_ns);
        moved += 1;
    }
    while let Ok(Some(r)) = inp.reference.receive() {
        b.outs[reference].counts.saw(r.seq);
        b.put(reference, encode::reference_pose(buf, b.clock, &r), r.seq, r.state_published_ns);
        moved += 1;
    }
    while let Ok(Some(a)) = inp.setpoint.receive() {
        b.outs[setpoint].counts.saw(a.seq);
        b.put(setpoint, encode::attitude_setpoint(buf, b.clock, &a, a.published_ns), a.seq, a.published_ns);
        moved += 1;
    }
    while let Ok(Some(c)) = inp.command.receive() {
        b.outs[command].counts.saw(c.seq);
        b.put(command, encode::rotor_command(buf, b.clock, &c), c.seq, c.published_ns);
        moved += 1;
    }
    while let Ok(Some(d)) = inp.disturbance.receive() {
        b.outs[disturbance].counts.saw(d.seq);
        b.put(disturbance, encode::disturbance(buf, b.clock, &d), d.seq, d.published_ns);
        moved += 1;
    }
    while let Ok(Some(t)) = inp.timing.receive() {
        b.outs[timing].counts.saw(t.seq);
        b.put(timing, encode::task_timing(buf, b.clock, &t), t.seq, t.release_ns);
        moved += 1;
    }
    while let Ok(Some(s)) = inp.summary.receive() {
        b.outs[summary].counts.saw(s.seq);
        b.put(summary, encode::timing_summary(buf, b.clock, &s), s.seq, s.window_end_ns);
        moved += 1;
    }
    while let Ok(Some(e)) = inp.events.receive() {
        b.outs[events].counts.saw(e.seq);
        b.put(events, encode::run_event(buf, b.clock, &e), e.seq, e.published_ns);
        stopped |= e.kind == event::STOPPED;
        moved += 1;
    }
    (moved, stopped)
}

/// The publishers of every topic under `scope`, blocking (never dropping) when Zenoh pushes back.
fn declare_outs(session: &zenoh::Session, scope: &wire::Scope) -> Result<Vec<Out>, String> {
    schema::TOPICS
        .iter()
        .map(|t| {
            let key = scope.key(t.name, t.ros_type);
            let publisher = session
                .declare_publisher(key.clone())
                .congestion_control(zenoh::qos::CongestionControl::Block)
                // Not express: a sample still goes out at once while the link is idle, and samples
                // batch only while the link is busy. Express (one write per sample, even under
                // push-back) left a loaded router behind by seconds (see docs/telemetry.md).
                .express(false)
                .wait()
                .map_err(|e| format!("cannot publish on {key}: {e}"))?;
            Ok(Out { publisher, counts: Counts::default() })
        })
        .collect()
}

/// Waits (up to 10 s) until `peers` Zenoh subscribers are connected and one matches the plant
/// pose, so recorders and viewers started first miss nothing.
fn await_subscribers(session: &zenoh::Session, bridge: &Bridge, client: bool, peers: usize, stop: &AtomicBool) -> Result<(), String> {
    let started = Instant::now();
    let pose = &bridge.outs[Bridge::index("plant/pose")].publisher;
    // A client reaches its subscribers through the router, not as peers.
    let ready = || (client || session.info().peers_zid().wait().count() >= peers) && pose.matching_status().wait().map(|m| m.matching()).unwrap_or(false);
    while !ready() {
        if started.elapsed() > Duration::from_secs(10) || stop.load(Ordering::Relaxed) {
            return Err(format!("fewer than {peers} Zenoh subscribers connected within 10 s"));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    // Declarations travel just behind the connections: give the last ones a moment.
    std::thread::sleep(Duration::from_millis(200));
    Ok(())
}

/// Moves the run's samples to Zenoh until its `stopped` event, a signal, or the executive's
/// silence; returns whether the executive went silent (then a `stopped` event of the bridge's own
/// has gone out in its place).
fn forward(session: &zenoh::Session, bridge: &mut Bridge, inputs: &Inputs, control: &Sub<ControlMsg>, options: &Options, stop: &AtomicBool) -> bool {
    let routers = || session.info().routers_zid().wait().count();
    let mut buf = vec![0u8; EVENT_TEXT + 1024];
    // Watched from the first word heard: a bridge may be started before its run.
    let mut watch: Option<ExecutiveWatch> = None;
    let mut link_checked = Instant::now();
    loop {
        if let Some(link) = bridge.link.as_mut().filter(|_| link_checked.elapsed() >= Link::CHECK_EVERY) {
            link.check(routers());
            link_checked = Instant::now();
        }
        let (moved, stopped) = pump(bridge, inputs, &mut buf);
        if stopped || stop.load(Ordering::Relaxed) {
            return false;
        }
        if bus::port::latest(control).is_some() {
            watch.get_or_insert_with(|| ExecutiveWatch::new(options.executive_silence_ms)).heard(now_ns());
        }
        if watch.is_some_and(|w| w.silent(now_ns())) {
            let events = Bridge::index("events");
            let seq = bridge.outs[events].counts.last_seq.map_or(0, |s| s + 1);
            let text = format!(r#"{{"executive_lost":"no heartbeat for {} ms: the executive died or is frozen"}}"#, options.executive_silence_ms);
            let event = RunEventMsg::new(seq, event::STOPPED, None, &text);
            bridge.put(events, encode::run_event(&mut buf, bridge.clock, &event), seq, event.published_ns);
            realtime::diag!("bridge: warning: the executive of run `{}` went silent; ending its telemetry", options.run);
            return true;
        }
        if moved == 0 {
            realtime::time::sleep_until_ns(bridge.cadence.wake_at(now_ns()));
        }
    }
}

/// The bridge's closing JSON line: per topic what it published and dropped, and how the path
/// downstream held.
fn report(bridge: &Bridge, executive_lost: bool, flushed: Flushed) -> serde_json::Value {
    let mut published = serde_json::Map::new();
    let mut dropped = serde_json::Map::new();
    for (t, o) in schema::TOPICS.iter().zip(&bridge.outs) {
        published.insert(t.name.to_owned(), o.counts.published.into());
        dropped.insert(t.name.to_owned(), o.counts.dropped.into());
    }
    let total = |m: &serde_json::Map<String, serde_json::Value>| m.values().filter_map(serde_json::Value::as_u64).sum::<u64>();
    serde_json::json!({
        "published_total": total(&published),
        "dropped_total": total(&dropped),
        "encode_or_send_failures": bridge.failures,
        "executive_lost": executive_lost,
        "system_minus_monotonic_ns": bridge.clock.offset_ns,
        "link": bridge.link.as_ref().map(Link::report),
        "lag": bridge.lag.report(),
        "flush": serde_json::json!({ "done": flushed.done, "waited_ms": flushed.waited_ms }),
        "published": published,
        "dropped": dropped,
    })
}

/// Bridges the run of `options` until it stops; returns the closing JSON line. Prints
/// `bridge: ready` on stdout once the run may start.
pub fn run(options: &Options, stop: &Arc<AtomicBool>) -> Result<serde_json::Value, String> {
    let run = RunId::new(&options.run).map_err(|e| e.to_string())?;
    let bus = Bus::new(&run, bus::TELEMETRY_ROLE).map_err(|e| e.to_string())?;
    let inputs = open_inputs(&bus).map_err(|e| e.to_string())?;
    let control = bus.subscriber::<ControlMsg>(Topic::Control).map_err(|e| e.to_string())?;
    let config = options.zenoh.config(zconf::Side::Bridge)?;
    let client = zconf::is_client(&config);
    let session = zenoh::open(config).wait().map_err(|e| format!("cannot open the Zenoh session: {e}"))?;
    let outs = declare_outs(&session, &options.scope)?;
    let routers = || session.info().routers_zid().wait().count();
    let link = client.then(|| Link::new(routers() > 0));
    let mut bridge = Bridge { cadence: Cadence::default(), lag: Lag::default(), outs, gid: session.zid().to_le_bytes(), attachment: Vec::with_capacity(128), failures: 0, clock: encode::SystemClock::measure(), link };
    if options.wait_for_peers > 0 {
        await_subscribers(&session, &bridge, client, options.wait_for_peers, stop)?;
    }
    // Sleeps end on time to the microsecond, not the 50 µs of a normal thread's timer slack: the
    // bridge wakes for each state just after it is due.
    let _ = realtime::setup::set_timer_slack(1_000);
    crate::print_line("bridge: ready");
    let executive_lost = forward(&session, &mut bridge, &inputs, &control, options, stop);
    if let Some(link) = bridge.link.as_mut() {
        link.check(routers());
    }
    let flushed = flush(&session, bridge.link.as_ref(), &options.scope.selector("bridge/flush"), FLUSH_TIMEOUT);
    if flushed.done == Some(false) {
        realtime::diag!("bridge: warning: what was put last did not reach a router (none connected, or none answered within {FLUSH_TIMEOUT:?}): the last samples may be lost");
    }
    let report = report(&bridge, executive_lost, flushed);
    drop(bridge);
    let _ = session.close().wait();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::Counts;

    #[test]
    fn a_gap_is_a_drop_and_so_are_the_samples_before_the_first_one_read() {
        let mut c = Counts::default();
        for seq in [3, 4, 7, 8] {
            c.saw(seq);
        }
        assert_eq!(c.dropped, 3 + 2);
    }

}
