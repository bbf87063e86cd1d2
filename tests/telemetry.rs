//! End-to-end tests of the telemetry path: a real-time run republished on Zenoh by the bridge,
//! read by the `echo` tool, the recorder, the official Python clients, and a Foxglove WebSocket
//! viewer built from the Foxglove app's own libraries. One at a time.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};
use system_tests::*;

/// A loopback port of its own for each test (and each test process).
fn endpoint(test: u16) -> String {
    format!("tcp/127.0.0.1:{}", 20_000 + (std::process::id() % 2_000) as u16 * 8 + test)
}

/// Lines `<topic> seq=<n> ...` of `echo`'s output, per topic, in arrival order.
fn sequences(echo_output: &str, topic: &str) -> Vec<u64> {
    echo_output
        .lines()
        .filter(|l| l.starts_with(&format!("{topic} ")))
        .filter_map(|l| l.split_whitespace().nth(1)?.strip_prefix("seq=")?.parse().ok())
        .collect()
}

fn contiguous(seqs: &[u64]) -> bool {
    seqs.iter().enumerate().all(|(i, s)| *s == i as u64)
}

fn python(script: &str, args: &[&str]) -> Command {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("python").join(script);
    let mut c = started(provision::python());
    c.arg(path).args(args);
    c
}

#[test]
fn every_state_and_timing_sample_of_a_10_s_run_reaches_a_zenoh_subscriber_and_the_recording() {
    let _machine = exclusive();
    let dir = temp_dir("telemetry-e2e");
    let ep = endpoint(0);
    let mcap = dir.join("run.mcap");
    // echo's output goes to a file: a pipe nobody reads would fill and stall it.
    let echo_file = dir.join("echo.txt");
    let echo = started(bin("echo"))
        .args(["-e", &ep])
        .stdout(std::fs::File::create(&echo_file).unwrap())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let top_file = dir.join("top.txt");
    let top = started(bin("top"))
        .args(["-e", &ep, "--iterations", "8"])
        .stdout(std::fs::File::create(&top_file).unwrap())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Flown on the IMU and the estimators: the truth and the belief both go out.
    let config = config_file("telemetry-config", &format!("{FAILSAFE_OFF}[sensors]\nenabled = true\n[estimator]\nkind = \"complementary\"\n"));
    let out = executive(&[
        "run", "--mode", "realtime", "--duration", "10", "--json", "--run", &run_name("telemetry"), "--config", &config,
        "--record", mcap.to_str().unwrap(), "--telemetry-endpoint", &ep, "--telemetry-wait-peers", "2",
    ]);
    assert!(out.status.success(), "{}", failure(&out));
    let r = json(&out);
    let t = &r["telemetry"];
    let tasks = ["attitude", "position", "estimator", "position-estimator"];
    let releases: u64 = tasks.iter().map(|task| r["timing"][task]["releases"].as_u64().unwrap()).sum();
    // echo writes out whatever it holds whenever no sample is waiting: wait until its file shows
    // the run's end, every pose the bridge published and a timing sample per release (or give
    // up after 10 s, and let the assertions below say what is missing).
    let published_poses = t["bridge"]["published"]["plant/pose"].as_u64().expect("the bridge's count of poses");
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        let text = std::fs::read_to_string(&echo_file).unwrap_or_default();
        let stopped = text.lines().any(|l| l.contains("events seq=") && l.contains("kind=stopped"));
        let estimates = t["bridge"]["published"]["estimate/pose"].as_u64().unwrap_or(0);
        if stopped
            && sequences(&text, "plant/pose").len() as u64 >= published_poses
            && sequences(&text, "sensors/imu").len() as u64 >= published_poses
            && sequences(&text, "estimate/pose").len() as u64 >= estimates
            && sequences(&text, "timing/task").len() as u64 >= releases
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    signal(echo.id(), "INT");
    wait_for(echo, Duration::from_secs(10));
    let echoed = std::fs::read_to_string(&echo_file).unwrap();
    assert!(releases >= 23_000, "{releases} releases in 10 s");

    let poses = sequences(&echoed, "plant/pose");
    let timing = sequences(&echoed, "timing/task");
    assert!(contiguous(&poses), "pose sequence numbers are contiguous from 0 ({} samples)", poses.len());
    assert!(contiguous(&timing), "timing sequence numbers are contiguous from 0 ({} samples)", timing.len());
    assert_eq!(timing.len() as u64, releases, "one timing sample per release");
    assert!(poses.len() >= 10_000, "{} states", poses.len());
    assert_eq!(t["dropped"], 0, "{}", t["bridge"]["dropped"]);
    assert_eq!(t["bridge"]["published"]["plant/pose"], poses.len() as u64);
    assert_eq!(t["recorder"]["recorded"]["plant/pose"], poses.len() as u64);
    assert_eq!(t["recorder"]["recorded"]["timing/task"], releases);
    // The IMU sample of every state, and the estimators' belief after every frame.
    let (imu, estimates) = (sequences(&echoed, "sensors/imu"), sequences(&echoed, "estimate/pose"));
    assert!(contiguous(&imu) && imu.len() == poses.len(), "an IMU sample with each of the {} states: {} came", poses.len(), imu.len());
    assert!(contiguous(&estimates) && estimates.len() as u64 == t["produced"]["estimate/pose"].as_u64().unwrap(), "every estimate the executive sent: {} came of {}", estimates.len(), t["produced"]);
    assert!(estimates.len() as f64 > num(&r["timing"]["estimator"]["releases"]) / 2.0, "about one per frame: {}", estimates.len());
    assert!(echoed.lines().any(|l| l.starts_with("sensors/imu ") && l.contains(" gyro=[") && l.contains(" accel=[")), "the IMU decodes");
    for topic in ["sensors/imu", "estimate/pose", "estimate/twist"] {
        assert_eq!(t["recorder"]["recorded"][topic], t["bridge"]["published"][topic], "{topic}");
    }
    assert_eq!(t["published"], t["recorded"]);
    assert!(echoed.contains("events seq=") && echoed.contains("kind=stopped"), "the stop event came through");
    wait_for(top, Duration::from_secs(20));
    let screen = std::fs::read_to_string(&top_file).unwrap();
    let last = screen.rsplit("quadexec top").next().unwrap();
    assert!(tasks.iter().all(|task| last.contains(task)) && last.contains("P99"), "top shows every task:\n{last}");

    // The Python MCAP readers decode the recording: same counts.
    let py = python("read_mcap.py", &[mcap.to_str().unwrap()]).output().expect("the test environment's python runs");
    assert!(py.status.success(), "{}", String::from_utf8_lossy(&py.stderr));
    let m: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();
    assert_eq!(m["counts"]["/quad0/plant/pose"], poses.len() as u64);
    assert_eq!(m["counts"]["/quad0/timing/task"], releases);
    assert_eq!(m["counts"]["/quad0/sensors/imu"], imu.len() as u64);
    assert_eq!(m["counts"]["/quad0/estimate/pose"], estimates.len() as u64);
    assert_eq!(m["encodings"][0], serde_json::json!(["ros2msg", "cdr"]));
    assert_eq!(m["pose"]["frame_id"], "ned");
}

#[test]
fn a_python_zenoh_subscriber_receives_and_decodes_state_samples() {
    let _machine = exclusive();
    let ep = endpoint(1);
    let mut sub = python("subscribe_pose.py", &[&ep, "quad0", "--expect-stdin"]).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("the test environment's python runs");
    let config = config_file("python-config", FAILSAFE_OFF);
    let out = executive(&[
        "run", "--mode", "realtime", "--duration", "3", "--json", "--run", &run_name("python"), "--config", &config,
        "--telemetry", "--telemetry-endpoint", &ep, "--telemetry-wait-peers", "1",
    ]);
    assert!(out.status.success(), "{}", failure(&out));
    let published = json(&out)["telemetry"]["bridge"]["published"]["plant/pose"].as_u64().unwrap();
    // After the `stopped` event the subscriber takes poses until it has as many as the bridge
    // published (or 10 s): no fixed wait for those still on their way.
    writeln!(sub.stdin.take().expect("stdin is piped"), "{published}").expect("the subscriber reads its count");
    let started = std::time::Instant::now();
    while sub.try_wait().unwrap().is_none() {
        assert!(started.elapsed() < Duration::from_secs(30), "the Python subscriber did not finish");
        std::thread::sleep(Duration::from_millis(20));
    }
    let py = sub.wait_with_output().unwrap();
    assert!(py.status.success(), "{}", String::from_utf8_lossy(&py.stderr));
    let text = String::from_utf8_lossy(&py.stdout);
    let summary: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert_eq!(summary["stopped"], true);
    assert_eq!(summary["contiguous"], true);
    assert_eq!(summary["first_seq"], 0);
    assert_eq!(summary["poses"], published);
    assert_eq!(summary["last"]["frame_id"], "ned");
    let z = summary["last"]["position"][2].as_f64().unwrap();
    assert!(z < -0.5, "the vehicle climbed towards −5 m (NED): z = {z}");
}

/// One run whose bridge is frozen for 1.5 s of its 6, between two bare-loop baselines: the
/// attitude task's release latency p99 and its bound (µs).
fn stalled_bridge_trial(attempt: u32) -> (f64, f64) {
    let ep = endpoint(2);
    let before = bare_loop_baseline().0;
    let run = run_name(&format!("stall{attempt}"));
    let config = config_file(&format!("stall-config{attempt}"), FAILSAFE_OFF);
    let child = spawn_executive(&["run", "--mode", "realtime", "--duration", "6", "--json", "--run", &run, "--config", &config, "--telemetry", "--telemetry-endpoint", &ep]);
    await_process("plant", &run, Duration::from_secs(15));
    let mut watch = RunWatch::open(&run);
    let frozen_at = watch.await_cycle(1500, Duration::from_secs(20));
    // Freeze the bridge, the run's iceoryx2 reader (started before the participants), for 1.5 s
    // of flight as the plant's states count it: its bounded queues overflow (512 states, about
    // 1300 timing records) and drop their oldest samples; the run must not notice.
    let bridge = *pids_of("bridge", &run).first().expect("the bridge runs");
    signal(bridge, "STOP");
    watch.await_cycle(frozen_at + 1500, Duration::from_secs(20));
    signal(bridge, "CONT");
    drop(watch);
    let (out, took) = wait_for(child, Duration::from_secs(30));
    assert!(out.status.success(), "{}", failure(&out));
    assert!(took < Duration::from_secs(20), "{took:?}");
    let after = bare_loop_baseline().0;
    let r = json(&out);
    assert_eq!(r["aborted"], serde_json::Value::Null);
    let a = &r["timing"]["attitude"];
    // A writer blocked by the frozen reader would skip most of those 1.5 s.
    assert!(num(&a["releases"]) >= 5990.0);
    let t = &r["telemetry"];
    assert!(t["dropped"].as_u64().expect("the bridge reported") > 0, "drops were counted: {t}");
    assert!(t["bridge"]["dropped"]["plant/pose"].as_u64().unwrap() > 0);
    assert!(t["bridge"]["dropped"]["timing/task"].as_u64().unwrap() > 0);
    let p99 = num(&a["release_latency_us"]["p99"]);
    // The jitter test's bound, with a floor of 300 µs for a quiet baseline.
    let bound = (3.0 * before.max(after) + 100.0).max(300.0);
    eprintln!("trial {attempt}: stalled bridge: attitude p99 {p99} µs (bound {bound}); telemetry {t}");
    (p99, bound)
}

#[test]
fn a_stalled_bridge_costs_the_run_nothing_and_its_drops_are_counted() {
    let _machine = exclusive();
    // Timing as the jitter test bounds it: against bare-loop baselines measured around the run,
    // under a 2 ms cap, up to three trials (a sensor-released frame waits on the plant's wake-up
    // too, and this VM has windows where every wake-up is late). A reader that blocked the run
    // fails all three.
    let mut trials = Vec::new();
    for attempt in 1..=3 {
        let (p99, bound) = stalled_bridge_trial(attempt);
        trials.push((p99, bound));
        if p99 <= bound && p99 <= 2000.0 {
            return;
        }
    }
    panic!("three trials out of bounds (attitude p99, bound; µs): {trials:?}");
}

/// A loopback port for a Foxglove WebSocket server of its own, per test and test process.
fn ws_port(test: u16) -> u16 {
    40_000 + (std::process::id() % 2_000) as u16 * 4 + test
}

/// `node tests/node/<script> <args>`, stdin and stdout piped, with the project's Node packages.
fn node(script: &str, args: &[&str]) -> Child {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("node").join(script);
    started(provision::node()).arg(path).args(args).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("node runs")
}

/// The lines a child prints on stdout, as they come.
fn lines_of(child: &mut Child) -> Receiver<String> {
    let stdout = child.stdout.take().expect("stdout is piped");
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    rx
}

/// Waits for the line `want`; panics with `hint` if it does not come within `timeout`.
fn expect_line(lines: &Receiver<String>, want: &str, timeout: Duration, hint: &str) {
    let deadline = Instant::now() + timeout;
    while let Ok(line) = lines.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
        if line.trim() == want {
            return;
        }
    }
    panic!("no `{want}` line within {timeout:?}: {hint}");
}

#[test]
fn a_foxglove_websocket_viewer_receives_and_decodes_every_pose() {
    let _machine = exclusive();
    let ep = endpoint(3);
    let port = ws_port(0).to_string();
    let mut view = started(bin("foxglove"))
        .args(["-e", &ep, "--port", &port, "--exit-after-run"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let view_lines = lines_of(&mut view);
    expect_line(&view_lines, "foxglove: ready", Duration::from_secs(10), "the foxglove tool did not start");
    // The viewer uses the Foxglove app's own protocol client and CDR reader.
    let mut viewer = node("foxglove_subscribe.mjs", &[&format!("ws://127.0.0.1:{port}"), "/quad0/plant/pose,/quad0/events,/quad0/timing/summary,/quad0/sensors/imu,/quad0/estimate/pose", "--expect-stdin"]);
    let viewer_lines = lines_of(&mut viewer);
    expect_line(&viewer_lines, "subscribed", Duration::from_secs(20), "the viewer did not subscribe");
    let config = config_file("foxglove-config", &format!("{FAILSAFE_OFF}[sensors]\nenabled = true\n[estimator]\nkind = \"complementary\"\n"));
    let out = executive(&[
        "run", "--mode", "realtime", "--duration", "3", "--json", "--run", &run_name("foxglove"), "--config", &config,
        "--telemetry", "--telemetry-endpoint", &ep, "--telemetry-wait-peers", "1",
    ]);
    assert!(out.status.success(), "{}", failure(&out));
    let published = &json(&out)["telemetry"]["bridge"]["published"];
    // After the `stopped` event the viewer takes messages until it has as many as the bridge
    // published (or 10 s): no fixed wait for those still on their way.
    let want = serde_json::json!({
        "/quad0/plant/pose": published["plant/pose"],
        "/quad0/timing/summary": published["timing/summary"],
        "/quad0/sensors/imu": published["sensors/imu"],
        "/quad0/estimate/pose": published["estimate/pose"],
    });
    writeln!(viewer.stdin.take().expect("stdin is piped"), "{want}").expect("the viewer reads its counts");
    let summary: serde_json::Value = serde_json::from_str(&viewer_lines.recv_timeout(Duration::from_secs(30)).expect("the viewer reports")).unwrap();
    let (viewer_out, _) = wait_for(viewer, Duration::from_secs(10));
    assert!(viewer_out.status.success(), "{}", String::from_utf8_lossy(&viewer_out.stderr));
    assert_eq!(summary["stopped"], true, "{summary}");
    assert_eq!(summary["decode_errors"], 0);
    assert_eq!(summary["counts"]["/quad0/plant/pose"], published["plant/pose"], "every pose reached the viewer");
    assert_eq!(summary["counts"]["/quad0/timing/summary"], published["timing/summary"]);
    assert!(num(&published["sensors/imu"]) > 2_000.0 && num(&published["estimate/pose"]) > 2_000.0, "{published}");
    for topic in ["sensors/imu", "estimate/pose"] {
        assert_eq!(summary["counts"][format!("/quad0/{topic}")], published[topic], "the truth's IMU and the belief reach the viewer, decoded");
    }
    assert_eq!(summary["stamps_increase"], true);
    let channels = summary["channels"].as_array().unwrap();
    assert_eq!(channels.len(), 12);
    assert!(channels.iter().all(|c| c["encoding"] == "cdr" && c["schemaEncoding"] == "ros2msg"), "{channels:?}");
    assert_eq!(summary["last_pose"]["frame_id"], "ned");
    // The IMU as sensor_msgs/Imu defines it: no orientation, the accelerometer's specific force
    // in the body frame (about −g along its z at the end of the climb).
    let imu = &summary["last_imu"];
    assert_eq!((imu["frame_id"].as_str(), num(&imu["orientation_covariance"][0])), (Some("body_frd"), -1.0), "{imu}");
    let fz = num(&imu["linear_acceleration"]["z"]);
    assert!((-12.0..-7.5).contains(&fz), "specific force along body z {fz} m/s²: {imu}");
    let z = summary["last_pose"]["position"]["z"].as_f64().unwrap();
    assert!(z < -0.5, "the vehicle climbed towards −5 m (NED): z = {z}");
    let (_, _) = wait_for(view, Duration::from_secs(10));
    let report: serde_json::Value = serde_json::from_str(&view_lines.recv_timeout(Duration::from_secs(1)).expect("the tool reports")).unwrap();
    assert_eq!(report["viewers"], 1);
    assert_eq!(report["dropped_for_slow_viewers"], 0);
    assert_eq!(report["forwarded"]["plant/pose"], published["plant/pose"]);
}

#[test]
fn executive_run_foxglove_starts_the_live_view_and_reports_what_it_served() {
    let _machine = exclusive();
    let port = ws_port(1).to_string();
    let out = executive(&[
        "run", "--mode", "lockstep", "--duration", "2", "--json", "--run", &run_name("foxglove-run"),
        "--foxglove", &port, "--telemetry-endpoint", &endpoint(4),
    ]);
    assert!(out.status.success(), "{}", failure(&out));
    let t = &json(&out)["telemetry"];
    assert_eq!(t["foxglove"]["port"].as_u64(), Some(ws_port(1) as u64));
    assert!(t["published"].as_u64().unwrap() > 2_000, "{t}");
    assert_eq!(t["forwarded_to_foxglove"], t["published"], "the view saw everything the bridge published");
}

/// Waits until `file` holds a line that starts with `prefix`.
fn await_line(file: &Path, prefix: &str, timeout: Duration) {
    let started = Instant::now();
    while !std::fs::read_to_string(file).unwrap_or_default().lines().any(|l| l.starts_with(prefix)) {
        assert!(started.elapsed() < timeout, "no line `{prefix}…` in {} within {timeout:?}", file.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_recorder_whose_vehicle_falls_silent_ends_and_says_so_and_the_bench_reports_what_it_could_not_deliver() {
    let _machine = exclusive();
    let dir = temp_dir("silent-vehicle");
    let ep = endpoint(5);
    let mut router = python("router.py", &[&ep]).stdout(Stdio::piped()).spawn().expect("the test environment's python runs");
    let mut ready = String::new();
    BufReader::new(router.stdout.take().unwrap()).read_line(&mut ready).unwrap();
    assert_eq!(ready.trim(), "router: ready");
    let station = ["-m", "client", "-e", &ep, "--namespace", "*"];
    let echo_file = dir.join("echo.txt");
    let echo = started(bin("echo")).args(station).arg("plant/pose").stdout(std::fs::File::create(&echo_file).unwrap()).stderr(Stdio::null()).spawn().unwrap();
    let mcap = dir.join("silent.mcap");
    let mut record = started(bin("record"))
        .args(station)
        .args(["--silence", "2", "--out", mcap.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut record_out = BufReader::new(record.stdout.take().unwrap());
    let mut line = String::new();
    record_out.read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "record: ready");
    let config = config_file("silent-config", FAILSAFE_OFF);
    let run = run_name("silent");
    let bench = spawn_executive(&["run", "--duration", "6", "--json", "--run", &run, "--config", &config, "--telemetry", "-m", "client", "-e", &ep, "--telemetry-wait-peers", "2"]);
    // A second of flight reached the station; then the router goes, and the station hears nothing
    // more: no `stopped` event will ever come.
    await_line(&echo_file, "quad0/plant/pose seq=1000 ", Duration::from_secs(30));
    signal(router.id(), "KILL");
    let _ = router.wait();
    let (recorded, took) = wait_for(record, Duration::from_secs(30));
    assert!(recorded.status.success(), "{}", stderr(&recorded));
    let mut last = String::new();
    record_out.read_line(&mut last).unwrap();
    let counts: serde_json::Value = serde_json::from_str(&last).expect("the recorder's counts");
    assert_eq!(counts["ended"]["quad0"], "silent", "{counts}");
    assert_eq!(counts["gone"], serde_json::json!(["quad0"]));
    assert!(counts["recorded"]["quad0/plant/pose"].as_u64().unwrap() >= 1000, "{counts}");
    assert!(stderr(&recorded).contains("quad0 fell silent"), "the recorder says so: {}", stderr(&recorded));
    assert!(took < Duration::from_secs(15), "it ended about its 2 s bound after the silence began: {took:?}");
    signal(echo.id(), "INT");
    wait_for(echo, Duration::from_secs(10));

    let (out, _) = wait_for(bench, Duration::from_secs(60));
    assert!(out.status.success(), "{}", failure(&out));
    let t = &json(&out)["telemetry"];
    let link = &t["bridge"]["link"];
    assert_eq!((&link["lost"], &link["up_at_end"]), (&serde_json::json!(1), &serde_json::json!(false)), "{link}");
    assert!(link["undelivered"].as_u64().unwrap() > 1000, "what went nowhere is counted: {link}");
    assert!(link["lost_at_s"][0].as_f64().unwrap() > 1.0, "and when the link went: {link}");
    assert_eq!(t["bridge"]["flush"]["done"], false, "its last samples did not reach a router: {}", t["bridge"]);
}
