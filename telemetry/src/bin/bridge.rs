//! `bridge`: republishes a run's iceoryx2 samples on Zenoh, as CDR with ROS 2 types, under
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

use bus::watch::ExecutiveWatch;
use bus::msg::{
    AttitudeSetpointMsg, ControlMsg, DisturbanceMsg, EVENT_TEXT, PlantStateMsg, ReferenceMsg, RotorCommandMsg, RunEventMsg, TaskTimingMsg,
    TimingSummaryMsg, event,
};
use bus::port::Sub;
use realtime::time::now_ns;
use bus::{Bus, RunId, Topic};
use clap::Parser;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use telemetry::{encode, schema, wire, zconf};
use zenoh::Wait;

#[derive(Debug, Parser)]
#[command(name = "bridge", about = "Republish a run's telemetry from iceoryx2 on Zenoh (CDR, ROS 2 types, rmw_zenoh keys)")]
struct Args {
    /// The run to bridge (as given to `executive run --run`).
    #[arg(long)]
    run: String,
    #[command(flatten)]
    scope: wire::Scope,
    /// Before reading any sample, wait (up to 10 s) until this many Zenoh peers are connected and
    /// a subscriber matches the plant pose, so recorders and viewers started first miss nothing.
    #[arg(long, default_value_t = 0)]
    wait_for_peers: usize,
    /// End the run's telemetry when the executive has been silent this long (ms): it died, or
    /// is frozen.
    #[arg(long, default_value_t = 1000)]
    executive_silence_ms: u32,
    #[command(flatten)]
    zenoh: zconf::ZenohArgs,
}

/// Counts of one topic.
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    published: u64,
    dropped: u64,
    last_seq: Option<u64>,
}

impl Counts {
    /// Notes source sequence number `seq`; a gap is a drop. Every topic's numbers start at 0,
    /// so samples gone before the first one read count too.
    fn saw(&mut self, seq: u64) {
        let expected = self.last_seq.map_or(0, |last| last + 1);
        self.dropped += seq.saturating_sub(expected);
        self.last_seq = Some(seq);
    }
}

struct Out {
    publisher: zenoh::pubsub::Publisher<'static>,
    counts: Counts,
}

/// When the next plant state is due, from the stamps of the last two: the bridge sleeps until
/// just after it instead of polling at a fixed rate, so a state waits for the bridge a few
/// microseconds, not half a poll period on average.
#[derive(Debug, Default, Clone, Copy)]
struct Cadence {
    last_ns: Option<u64>,
    period_ns: Option<u64>,
}

impl Cadence {
    /// How long after the state is due the bridge wakes.
    const MARGIN_NS: u64 = 10_000;
    /// How long it sleeps while a due state is late (up to a period), and otherwise with nothing
    /// to expect (no cadence yet, or the states stopped): the poll of old.
    const RETRY_NS: u64 = 20_000;
    const IDLE_NS: u64 = 500_000;

    fn saw(&mut self, published_ns: u64) {
        if let Some(last) = self.last_ns {
            let d = published_ns.saturating_sub(last);
            if (100_000..=10_000_000).contains(&d) {
                self.period_ns = Some(d);
            }
        }
        self.last_ns = Some(published_ns);
    }

    /// The CLOCK_MONOTONIC instant to sleep until, at `now_ns`, with nothing queued.
    fn wake_at(&self, now_ns: u64) -> u64 {
        let (Some(last), Some(period)) = (self.last_ns, self.period_ns) else { return now_ns + Self::IDLE_NS };
        let due = last + period + Self::MARGIN_NS;
        match now_ns.checked_sub(due) {
            None => due.min(now_ns + Self::IDLE_NS.max(period)),
            Some(late) if late < period => now_ns + Self::RETRY_NS,
            Some(_) => now_ns + Self::IDLE_NS,
        }
    }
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

/// A client's link to its router: whether one is connected, how often it was lost and came
/// back (and when: seconds since the bridge got ready), and the samples put while none was
/// connected (they went nowhere).
#[derive(Debug)]
struct Link {
    up: bool,
    lost: u64,
    reconnected: u64,
    undelivered: u64,
    since: Instant,
    lost_at_s: Vec<f64>,
    reconnected_at_s: Vec<f64>,
}

impl Link {
    const CHECK_EVERY: Duration = Duration::from_millis(50);

    fn new(up: bool) -> Self {
        Self { up, lost: 0, reconnected: 0, undelivered: 0, since: Instant::now(), lost_at_s: Vec::new(), reconnected_at_s: Vec::new() }
    }

    fn check(&mut self, routers: usize) {
        let up = routers > 0;
        let at = self.since.elapsed().as_secs_f64();
        if self.up && !up {
            self.lost += 1;
            self.lost_at_s.push(at);
            realtime::diag!("bridge: warning: lost the Zenoh router {at:.3} s in; counting what is not delivered until it is back");
        } else if !self.up && up && self.lost > 0 {
            self.reconnected += 1;
            self.reconnected_at_s.push(at);
            realtime::diag!("bridge: reconnected to the Zenoh router {at:.3} s in ({} samples not delivered meanwhile)", self.undelivered);
        }
        self.up = up;
    }

    fn report(&self) -> serde_json::Value {
        serde_json::json!({
            "lost": self.lost, "reconnected": self.reconnected, "undelivered": self.undelivered, "up_at_end": self.up,
            "lost_at_s": self.lost_at_s, "reconnected_at_s": self.reconnected_at_s,
        })
    }
}

/// How far behind the run the bridge published: the age of each plant state when it was put.
/// Zenoh's push-back (a slow router or station) shows here first, then as drops.
#[derive(Debug, Default, Clone, Copy)]
struct Lag {
    max_ns: u64,
    /// States put more than [`Lag::LATE_NS`] after they were published.
    late: u64,
    last_ns: u64,
}

impl Lag {
    const LATE_NS: u64 = 100_000_000;

    fn saw(&mut self, age_ns: u64) {
        self.max_ns = self.max_ns.max(age_ns);
        self.late += u64::from(age_ns > Self::LATE_NS);
        self.last_ns = age_ns;
    }

    fn report(&self) -> serde_json::Value {
        let ms = |ns: u64| (ns as f64 / 1e3).round() / 1e3;
        serde_json::json!({ "max_ms": ms(self.max_ns), "at_end_ms": ms(self.last_ns), "states_over_100_ms": self.late })
    }
}

/// The longest the bridge waits, at the end, for what it put to leave (see [`flush`]).
const FLUSH_TIMEOUT: Duration = Duration::from_secs(5);

/// What the flush before closing found.
#[derive(Debug, Clone, Copy)]
struct Flushed {
    /// As a client: whether everything put reached the router (`false` too with no router
    /// connected). `None` for a peer: its subscribers read it directly, with nothing between.
    done: Option<bool>,
    waited_ms: u64,
}

/// As a client, waits up to `timeout` until everything put so far has reached the router: a
/// query nobody answers, sent after the last sample. The router handles a link's messages in
/// order and answers such a query with its final reply once it has routed every sample before
/// it; then the session may close, whatever becomes of the connection. (A peer's query would go
/// to no one and come back at once, proving nothing; so would a client's with no router.)
fn flush(session: &zenoh::Session, link: Option<&Link>, key: &str, timeout: Duration) -> Flushed {
    let started = Instant::now();
    let Some(link) = link else { return Flushed { done: None, waited_ms: 0 } };
    if !link.up {
        return Flushed { done: Some(false), waited_ms: 0 };
    }
    let done = match session.get(key).timeout(timeout).wait() {
        Ok(replies) => {
            let mut timed_out = false;
            while let Ok(reply) = replies.recv() {
                timed_out |= reply.result().is_err_and(|e| e.payload().try_to_string().is_ok_and(|t| t.contains("Timeout")));
            }
            !timed_out
        }
        Err(_) => false,
    };
    Flushed { done: Some(done), waited_ms: started.elapsed().as_millis() as u64 }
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
        timing: bus.subscriber(Topic::TaskTiming)?,
        summary: bus.subscriber(Topic::TimingSummary)?,
        events: bus.subscriber(Topic::RunEvent)?,
    })
}

/// Moves everything queued to Zenoh; returns (samples moved, whether the run stopped).
fn pump(b: &mut Bridge, inp: &Inputs, buf: &mut [u8]) -> (u64, bool) {
    let (pose, twist, reference, setpoint, command, disturbance, timing, summary, events) = (
        Bridge::index("plant/pose"),
        Bridge::index("plant/twist"),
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

fn run(args: &Args) -> Result<serde_json::Value, String> {
    let stop = telemetry::stop_on_signals()?;
    let run = RunId::new(&args.run).map_err(|e| e.to_string())?;
    let bus = Bus::new(&run, bus::TELEMETRY_ROLE).map_err(|e| e.to_string())?;
    let inputs = open_inputs(&bus).map_err(|e| e.to_string())?;
    let control = bus.subscriber::<ControlMsg>(Topic::Control).map_err(|e| e.to_string())?;
    let config = args.zenoh.config(zconf::Side::Bridge)?;
    let client = zconf::is_client(&config);
    let session = zenoh::open(config).wait().map_err(|e| format!("cannot open the Zenoh session: {e}"))?;
    let mut outs = Vec::new();
    for t in schema::TOPICS {
        let key = args.scope.key(t.name, t.ros_type);
        let publisher = session
            .declare_publisher(key.clone())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            // Not express: a sample still goes out at once while the link is idle, and samples
            // batch only while the link is busy. Express (one write per sample, even under
            // push-back) left a loaded router behind by seconds (see docs/telemetry.md).
            .express(false)
            .wait()
            .map_err(|e| format!("cannot publish on {key}: {e}"))?;
        outs.push(Out { publisher, counts: Counts::default() });
    }
    let routers = || session.info().routers_zid().wait().count();
    let link = client.then(|| Link::new(routers() > 0));
    let mut bridge = Bridge { cadence: Cadence::default(), lag: Lag::default(), outs, gid: session.zid().to_le_bytes(), attachment: Vec::with_capacity(128), failures: 0, clock: encode::SystemClock::measure(), link };
    if args.wait_for_peers > 0 {
        let started = Instant::now();
        let pose = &bridge.outs[Bridge::index("plant/pose")].publisher;
        // A client reaches its subscribers through the router, not as peers.
        let ready = || {
            (client || session.info().peers_zid().wait().count() >= args.wait_for_peers)
                && pose.matching_status().wait().map(|m| m.matching()).unwrap_or(false)
        };
        while !ready() {
            if started.elapsed() > Duration::from_secs(10) || stop.load(Ordering::Relaxed) {
                return Err(format!("fewer than {} Zenoh subscribers connected within 10 s", args.wait_for_peers));
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        // Declarations travel just behind the connections: give the last ones a moment.
        std::thread::sleep(Duration::from_millis(200));
    }
    // Sleeps end on time to the microsecond, not the 50 µs of a normal thread's timer slack: the
    // bridge wakes for each state just after it is due.
    let _ = realtime::setup::set_timer_slack(1_000);
    telemetry::print_line("bridge: ready");
    let mut buf = vec![0u8; EVENT_TEXT + 1024];
    // Watched from the first word heard: a bridge may be started before its run.
    let mut watch: Option<ExecutiveWatch> = None;
    let mut executive_lost = false;
    let mut link_checked = Instant::now();
    loop {
        if let Some(link) = bridge.link.as_mut().filter(|_| link_checked.elapsed() >= Link::CHECK_EVERY) {
            link.check(routers());
            link_checked = Instant::now();
        }
        let (moved, stopped) = pump(&mut bridge, &inputs, &mut buf);
        if stopped || stop.load(Ordering::Relaxed) {
            break;
        }
        if bus::port::latest(&control).is_some() {
            watch.get_or_insert_with(|| ExecutiveWatch::new(args.executive_silence_ms)).heard(now_ns());
        }
        if watch.is_some_and(|w| w.silent(now_ns())) {
            let events = Bridge::index("events");
            let seq = bridge.outs[events].counts.last_seq.map_or(0, |s| s + 1);
            let text = format!(r#"{{"executive_lost":"no heartbeat for {} ms: the executive died or is frozen"}}"#, args.executive_silence_ms);
            let event = RunEventMsg::new(seq, event::STOPPED, None, &text);
            bridge.put(events, encode::run_event(&mut buf, bridge.clock, &event), seq, event.published_ns);
            realtime::diag!("bridge: warning: the executive of run `{run}` went silent; ending its telemetry");
            executive_lost = true;
            break;
        }
        if moved == 0 {
            realtime::time::sleep_until_ns(bridge.cadence.wake_at(now_ns()));
        }
    }
    let mut published = serde_json::Map::new();
    let mut dropped = serde_json::Map::new();
    for (t, o) in schema::TOPICS.iter().zip(&bridge.outs) {
        published.insert(t.name.to_owned(), o.counts.published.into());
        dropped.insert(t.name.to_owned(), o.counts.dropped.into());
    }
    let total = |m: &serde_json::Map<String, serde_json::Value>| m.values().filter_map(serde_json::Value::as_u64).sum::<u64>();
    if let Some(link) = bridge.link.as_mut() {
        link.check(routers());
    }
    let flushed = flush(&session, bridge.link.as_ref(), &args.scope.selector("bridge/flush"), FLUSH_TIMEOUT);
    if flushed.done == Some(false) {
        realtime::diag!("bridge: warning: what was put last did not reach a router (none connected, or none answered within {FLUSH_TIMEOUT:?}): the last samples may be lost");
    }
    let report = serde_json::json!({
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
    });
    drop(bridge);
    let _ = session.close().wait();
    Ok(report)
}

fn main() {
    let args = Args::parse();
    match run(&args) {
        Ok(report) => telemetry::print_line(&report.to_string()),
        Err(e) => {
            realtime::diag!("bridge: error: {e}");
            std::process::exit(1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Cadence, Counts};

    #[test]
    fn a_gap_is_a_drop_and_so_are_the_samples_before_the_first_one_read() {
        let mut c = Counts::default();
        for seq in [3, 4, 7, 8] {
            c.saw(seq);
        }
        assert_eq!(c.dropped, 3 + 2);
    }

    #[test]
    fn the_bridge_wakes_just_after_the_next_state_is_due() {
        let mut c = Cadence::default();
        assert_eq!(c.wake_at(1_000), 1_000 + Cadence::IDLE_NS, "no cadence yet: the poll of old");
        c.saw(10_000_000);
        c.saw(11_000_000);
        assert_eq!(c.wake_at(11_100_000), 12_000_000 + Cadence::MARGIN_NS);
        assert_eq!(c.wake_at(12_050_000), 12_050_000 + Cadence::RETRY_NS, "a due state late: retry soon");
        assert_eq!(c.wake_at(14_000_000), 14_000_000 + Cadence::IDLE_NS, "the states stopped: back to the poll");
        c.saw(11_000_050);
        assert_eq!(c.wake_at(11_100_000), 12_000_050 + Cadence::MARGIN_NS, "a gap under 100 µs is no period");
    }
}
