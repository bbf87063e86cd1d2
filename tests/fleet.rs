//! Several benches on one Zenoh router, watched and recorded from a station, each "machine" a
//! network namespace of its own: a router namespace running a real Zenoh router (the official
//! Python client in router mode), two bench namespaces each running a real-time `executive run
//! --telemetry` as a client of it under its own vehicle namespace, and a station namespace where
//! `echo` and `record` take every vehicle. The namespaces hang off a bridge in a namespace of their
//! own, on private addresses; nothing reaches the machine's own interfaces, and everything is
//! removed when the test ends, failed or not. Root only: they say they skipped otherwise, or fail
//! with `QUADEXEC_REQUIRE_ROOT=1` (see [`system_tests::require_root`]).

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use system_tests::*;

/// The hosts of a lab, in address order (.1, .2, ...).
const HOSTS: [&str; 4] = ["router", "bench0", "bench1", "station"];

/// A lab of network namespaces joined by a bridge; removed (with every process in it) on drop.
struct Lab {
    tag: String,
    subnet: String,
}

/// A process of the lab, killed and reaped when it goes out of scope.
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("ip (iproute2) runs");
    assert!(out.status.success(), "ip {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr));
}

impl Lab {
    fn new() -> Self {
        // Unique per test process, short enough for interface names (15 characters).
        let n = std::process::id() % 200;
        let lab = Lab { tag: format!("qx{n}"), subnet: format!("10.213.{n}") };
        ip(&["netns", "add", &lab.ns("switch")]);
        ip(&["-n", &lab.ns("switch"), "link", "add", "br0", "type", "bridge"]);
        ip(&["-n", &lab.ns("switch"), "link", "set", "br0", "up"]);
        for (i, host) in HOSTS.iter().enumerate() {
            let ns = lab.ns(host);
            let (inside, outside) = (format!("{}h{i}", lab.tag), format!("{}s{i}", lab.tag));
            ip(&["netns", "add", &ns]);
            ip(&["link", "add", "name", &inside, "netns", &ns, "type", "veth", "peer", "name", &outside, "netns", &lab.ns("switch")]);
            ip(&["-n", &lab.ns("switch"), "link", "set", &outside, "master", "br0", "up"]);
            ip(&["-n", &ns, "addr", "add", &format!("{}/24", lab.addr(host)), "dev", &inside]);
            ip(&["-n", &ns, "link", "set", &inside, "up"]);
            ip(&["-n", &ns, "link", "set", "lo", "up"]);
        }
        lab
    }

    fn ns(&self, host: &str) -> String {
        format!("{}-{host}", self.tag)
    }

    fn addr(&self, host: &str) -> String {
        let i = HOSTS.iter().position(|h| *h == host).expect("a lab host") + 1;
        format!("{}.{i}", self.subnet)
    }

    fn router_endpoint(&self) -> String {
        format!("tcp/{}:7447", self.addr("router"))
    }

    /// `program args` inside `host`'s namespace.
    fn command(&self, host: &str, program: &Path, args: &[&str]) -> Command {
        let mut c = started("ip");
        c.args(["netns", "exec", &self.ns(host)]).arg(program).args(args);
        c
    }

    /// Starts the router in its namespace and waits until it listens.
    fn start_router(&self) -> Reaped {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("python").join("router.py");
        let mut router = self.command("router", provision::python(), &[script.to_str().unwrap(), &self.router_endpoint()]).stdout(Stdio::piped()).spawn().expect("the router starts");
        let mut line = String::new();
        BufReader::new(router.stdout.take().unwrap()).read_line(&mut line).unwrap();
        assert_eq!(line.trim(), "router: ready");
        Reaped(router)
    }
}

impl Drop for Lab {
    fn drop(&mut self) {
        for host in HOSTS.iter().chain(&["switch"]) {
            let ns = self.ns(host);
            if let Ok(out) = Command::new("ip").args(["netns", "pids", &ns]).output() {
                for pid in String::from_utf8_lossy(&out.stdout).split_whitespace() {
                    let _ = Command::new("kill").args(["-KILL", pid]).status();
                }
            }
            let _ = Command::new("ip").args(["netns", "del", &ns]).status();
        }
    }
}

/// Whether this machine can make a lab: root, and iproute2's `ip`. A test that cannot says it
/// skipped, or fails under `QUADEXEC_REQUIRE_ROOT=1`.
fn can_make_a_lab() -> bool {
    require_root("network namespaces (ip netns) for the lab's machines")
        && require(Command::new("ip").arg("-V").output().is_ok(), "no iproute2", "needs iproute2's `ip` for the lab's network namespaces")
}

/// A real-time run on `host` as a client of the lab's router, vehicle `namespace`.
fn bench(lab: &Lab, host: &str, namespace: &str, seconds: &str, config: &str) -> Child {
    let run = run_name(&format!("fleet-{namespace}"));
    let args = [
        "run", "--duration", seconds, "--json", "--run", &run, "--config", config, "--telemetry", "-m", "client", "-e", &lab.router_endpoint(),
        "--namespace", namespace, "--telemetry-wait-peers", "1",
    ];
    lab.command(host, &bin("executive"), &args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("executive starts")
}

/// Waits until `file` holds a line starting with each of `prefixes`; returns its text.
fn await_lines(file: &Path, prefixes: &[&str], timeout: Duration) -> String {
    let deadline = Instant::now() + timeout;
    loop {
        let text = std::fs::read_to_string(file).unwrap_or_default();
        if prefixes.iter().all(|p| text.lines().any(|l| l.starts_with(p))) || Instant::now() > deadline {
            return text;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn finish(child: Child, timeout: Duration) -> Output {
    let (out, took) = wait_for(child, timeout);
    assert!(took < timeout, "took {took:?}");
    out
}

/// `echo` lines `<vehicle>/<topic> seq=<n> ...` of one vehicle and topic: their sequence numbers.
fn sequences(echo: &str, vehicle_topic: &str) -> Vec<u64> {
    echo.lines()
        .filter(|l| l.starts_with(&format!("{vehicle_topic} ")))
        .filter_map(|l| l.split_whitespace().nth(1)?.strip_prefix("seq=")?.parse().ok())
        .collect()
}

#[test]
fn a_station_sees_and_records_every_sample_of_two_benches_through_a_router() {
    if !can_make_a_lab() {
        return;
    }
    let _machine = exclusive();
    let lab = Lab::new();
    let dir = temp_dir("fleet");
    let _router = lab.start_router();
    let station = ["-m", "client", "-e", &lab.router_endpoint(), "--namespace", "*"];
    let echo_file = dir.join("echo.txt");
    let _echo = Reaped(lab.command("station", &bin("echo"), &station).stdout(std::fs::File::create(&echo_file).unwrap()).stderr(Stdio::null()).spawn().unwrap());
    let mcap = dir.join("fleet.mcap");
    let mut record = lab
        .command("station", &bin("record"), &[&station[..], &["--out", mcap.to_str().unwrap()]].concat())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut record_out = BufReader::new(record.stdout.take().unwrap());
    let mut line = String::new();
    record_out.read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "record: ready");

    let top_file = dir.join("top.txt");
    let top = lab.command("station", &bin("top"), &[&station[..], &["--iterations", "7"]].concat()).stdout(std::fs::File::create(&top_file).unwrap()).stderr(Stdio::null()).spawn().unwrap();
    let config = config_file("fleet-config", FAILSAFE_OFF);
    let benches = [bench(&lab, "bench0", "quad0", "5", &config), bench(&lab, "bench1", "quad1", "5", &config)];
    let reports: Vec<serde_json::Value> = benches
        .into_iter()
        .map(|b| {
            let out = finish(b, Duration::from_secs(60));
            assert!(out.status.success(), "{}", failure(&out));
            json(&out)
        })
        .collect();
    // The recorder ends once both vehicles have stopped (or fell silent: then it says so).
    let deadline = Instant::now() + Duration::from_secs(30);
    while record.try_wait().unwrap().is_none() {
        assert!(Instant::now() < deadline, "the recorder did not end after both runs stopped");
        std::thread::sleep(Duration::from_millis(100));
    }
    let mut recorded = String::new();
    record_out.read_line(&mut recorded).unwrap();
    let recorded: serde_json::Value = serde_json::from_str(&recorded).expect("the recorder's counts");
    let echo = await_lines(&echo_file, &["quad0/events seq=3 ", "quad1/events seq=3 "], Duration::from_secs(10));

    // Whether this machine carried the lab, as the same run measured it: each bridge says how
    // far it fell behind the run, what its queues dropped, and whether its last samples reached
    // the router. Where it did, every sample arrives; where it did not, the shortfall is
    // counted and reported, and still nothing is lost past the bridge.
    let shortfall: Vec<String> = ["quad0", "quad1"]
        .iter()
        .zip(&reports)
        .filter_map(|(vehicle, r)| {
            let b = &r["telemetry"]["bridge"];
            let carried = b["dropped_total"] == 0 && b["lag"]["states_over_100_ms"] == 0 && b["flush"]["done"] == true;
            (!carried).then(|| format!("{vehicle}: dropped {} lag {} flush {}", b["dropped_total"], b["lag"], b["flush"]))
        })
        .collect();
    if !shortfall.is_empty() {
        eprintln!("this machine did not carry the lab (checked: the shortfall is counted and reported): {shortfall:?}");
    }
    for (vehicle, r) in ["quad0", "quad1"].iter().zip(&reports) {
        let bridge = &r["telemetry"]["bridge"];
        assert_eq!(bridge["link"]["undelivered"], 0, "{vehicle}: {bridge}");
        assert_eq!(bridge["flush"]["done"], true, "{vehicle}: what the bridge put last reached the router: {bridge}");
        assert_eq!(recorded["ended"][vehicle], "stopped", "{vehicle}: {recorded}");
        for topic in ["plant/pose", "timing/task"] {
            let published = bridge["published"][topic].as_u64().unwrap();
            let dropped = bridge["dropped"][topic].as_u64().unwrap();
            let not_forwarded = r["telemetry"]["not_forwarded"][topic].as_u64().unwrap_or(0);
            let produced = r["telemetry"]["produced"][topic].as_u64().unwrap();
            assert!(produced >= if topic == "plant/pose" { 4900 } else { 6000 }, "{vehicle} {topic}: {produced}");
            // The executive counts the states up to the newest it saw; the plant may publish a
            // few more before STOP reaches it, and the bridge forwards those too.
            let accounted = published + dropped + not_forwarded;
            let every = if topic == "plant/pose" { accounted >= produced } else { accounted == produced };
            assert!(every, "{vehicle} {topic}: every sample published, or counted where it was lost ({accounted} of {produced}): {}", r["telemetry"]);
            let seen = sequences(&echo, &format!("{vehicle}/{topic}"));
            assert_eq!(seen.len() as u64, published, "echo saw every {vehicle} {topic} published ({:?} ... {:?})", seen.first(), seen.last());
            assert!(seen.windows(2).all(|w| w[0] < w[1]), "{vehicle} {topic}: in order");
            assert_eq!(recorded["recorded"][format!("{vehicle}/{topic}")].as_u64(), Some(published), "{recorded}");
            if shortfall.is_empty() {
                assert_eq!((dropped, not_forwarded), (0, 0));
                assert!(seen.iter().enumerate().all(|(i, s)| *s == i as u64), "{vehicle} {topic}: every sample, contiguous from 0");
            }
        }
    }
    // top's last screen: both vehicles, each with its two tasks and its failsafe state.
    let (_, _) = wait_for(top, Duration::from_secs(20));
    let screens = std::fs::read_to_string(&top_file).unwrap();
    let last = screens.rsplit("\x1b[2J\x1b[H").next().unwrap_or("");
    assert!(last.contains("2 vehicles"), "{last}");
    for vehicle in ["quad0", "quad1"] {
        assert!(last.lines().any(|l| l.trim_start().starts_with(vehicle) && l.contains("failsafe ok")), "{vehicle}'s failsafe state: {last}");
        for task in ["attitude", "position"] {
            assert!(last.lines().any(|l| l.starts_with(vehicle) && l.contains(task)), "{vehicle} {task}: {last}");
        }
    }
    // The Python readers decode one file holding both vehicles, on one time axis: system time,
    // the two runs' poses overlapping.
    let read = started(provision::python()).arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("python").join("read_mcap.py")).arg(&mcap).output().unwrap();
    assert!(read.status.success(), "{}", String::from_utf8_lossy(&read.stderr));
    let m: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    let now_ns = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as f64;
    let span = |topic: &str| (num(&m["times"][topic][0]), num(&m["times"][topic][1]));
    let (a, b) = (span("/quad0/plant/pose"), span("/quad1/plant/pose"));
    assert_eq!((num(&m["counts"]["/quad0/plant/pose"]), num(&m["counts"]["/quad1/plant/pose"])), (num(&reports[0]["telemetry"]["bridge"]["published"]["plant/pose"]), num(&reports[1]["telemetry"]["bridge"]["published"]["plant/pose"])));
    assert!(a.0 < b.1 && b.0 < a.1, "the two runs overlap in time: {a:?} {b:?}");
    assert!((now_ns - a.1).abs() < 120e9, "stamps are system time: {} s from now", (now_ns - a.1) / 1e9);
}

#[test]
fn a_router_restart_mid_run_leaves_the_loop_alone_and_the_bridge_reconnects_counting_the_loss() {
    if !can_make_a_lab() {
        return;
    }
    let _machine = exclusive();
    let lab = Lab::new();
    let before = bare_loop_baseline().0;
    let router = lab.start_router();
    let station = ["-m", "client", "-e", &lab.router_endpoint(), "--namespace", "quad0", "plant/pose"];
    let dir = temp_dir("fleet-restart");
    let echo_file = dir.join("echo.txt");
    let _echo = Reaped(lab.command("station", &bin("echo"), &station).stdout(std::fs::File::create(&echo_file).unwrap()).stderr(Stdio::null()).spawn().unwrap());
    let config = config_file("fleet-restart-config", FAILSAFE_OFF);
    let mut run = bench(&lab, "bench0", "quad0", "8", &config);
    // The bench's iceoryx2 is in /tmp and /dev/shm, shared by every network namespace: the
    // test watches its flight from here.
    let run_id = run_name("fleet-quad0");
    await_process("plant", &run_id, Duration::from_secs(30));
    let mut watch = RunWatch::open(&run_id);
    // The router goes once two seconds of flight have reached the station through it, and comes
    // back after two seconds more of flight without it.
    let reached = |text: &str| text.lines().filter_map(|l| l.split_whitespace().nth(1)?.strip_prefix("seq=")?.parse::<u64>().ok()).any(|s| s >= 2000);
    // A bench that ended first (its bridge found no subscriber within 10 s, say) says why.
    let deadline = Instant::now() + Duration::from_secs(30);
    while !reached(&std::fs::read_to_string(&echo_file).unwrap_or_default()) {
        if run.try_wait().unwrap().is_some() || Instant::now() > deadline {
            let out = finish(run, Duration::from_secs(20));
            panic!("the station never saw pose 2000 of quad0; the bench: {}", failure(&out));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(router);
    let gone_at = watch.cycle().expect("the plant publishes");
    watch.await_cycle(gone_at + 2000, Duration::from_secs(20));
    drop(watch);
    let _router = lab.start_router();
    let out = finish(run, Duration::from_secs(60));
    assert!(out.status.success(), "{}", failure(&out));
    let after = bare_loop_baseline().0;
    let r = json(&out);
    let link = &r["telemetry"]["bridge"]["link"];
    assert_eq!((link["lost"].as_u64(), link["reconnected"].as_u64(), &link["up_at_end"]), (Some(1), Some(1), &serde_json::Value::Bool(true)), "{link}");
    let undelivered = link["undelivered"].as_u64().unwrap();
    assert!(undelivered > 1000, "two seconds without the router lose thousands of samples, counted: {link}");
    // The station saw poses again after the router came back, and the gap is the loss.
    let echo = std::fs::read_to_string(&echo_file).unwrap();
    let seen: Vec<u64> = echo.lines().filter_map(|l| l.split_whitespace().nth(1)?.strip_prefix("seq=")?.parse().ok()).collect();
    let published = r["telemetry"]["bridge"]["published"]["plant/pose"].as_u64().unwrap();
    assert!(seen.last().is_some_and(|s| *s + 100 >= published), "poses reached the station after the restart: last {:?} of {published}", seen.last());
    assert!((seen.len() as u64) < published, "and some were lost meanwhile");
    // The loop never noticed: the stalled-bridge test's bound, against bare-loop baselines.
    let a = &r["timing"]["attitude"];
    assert!(num(&a["releases"]) >= 7990.0, "{a}");
    let p99 = num(&a["release_latency_us"]["p99"]);
    let bound = (3.0 * before.max(after) + 100.0).clamp(300.0, 2000.0);
    eprintln!("router restart: attitude p99 {p99} µs (bound {bound}); link {link}; station saw {} of {published} poses", seen.len());
    assert!(p99 <= bound, "attitude p99 {p99} µs over the bound {bound} µs (baselines {before}, {after})");
}
