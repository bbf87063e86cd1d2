//! End-to-end tests of the telemetry path: a real-time run republished on Zenoh by the bridge,
//! read by the `echo` tool, the recorder and the official Python clients. One at a time.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;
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
    let mut c = Command::new("python3");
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
    let echo = Command::new(bin("echo"))
        .args(["-e", &ep])
        .stdout(std::fs::File::create(&echo_file).unwrap())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let top_file = dir.join("top.txt");
    let top = Command::new(bin("top"))
        .args(["-e", &ep, "--iterations", "8"])
        .stdout(std::fs::File::create(&top_file).unwrap())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let out = executive(&[
        "run", "--mode", "realtime", "--duration", "10", "--json", "--run", &run_name("telemetry"),
        "--record", mcap.to_str().unwrap(), "--telemetry-endpoint", &ep, "--telemetry-wait-peers", "2",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    std::thread::sleep(Duration::from_millis(500));
    signal(echo.id(), "INT");
    wait_for(echo, Duration::from_secs(10));
    let echoed = std::fs::read_to_string(&echo_file).unwrap();
    let r = json(&out);
    let t = &r["telemetry"];
    let releases = r["timing"]["attitude"]["releases"].as_u64().unwrap() + r["timing"]["position"]["releases"].as_u64().unwrap();
    assert!(releases >= 12_000, "{releases} releases in 10 s");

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
    assert_eq!(t["published"], t["recorded"]);
    assert!(echoed.contains("events seq=") && echoed.contains("kind=stopped"), "the stop event came through");
    wait_for(top, Duration::from_secs(20));
    let screen = std::fs::read_to_string(&top_file).unwrap();
    let last = screen.rsplit("quadexec top").next().unwrap();
    assert!(last.contains("attitude") && last.contains("position") && last.contains("P99"), "top shows every task:\n{last}");

    // The Python MCAP readers decode the recording: same counts.
    let py = python("read_mcap.py", &[mcap.to_str().unwrap()]).output().expect("python3 runs");
    assert!(py.status.success(), "pip install -r tests/python/requirements.txt: {}", String::from_utf8_lossy(&py.stderr));
    let m: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();
    assert_eq!(m["counts"]["/quad0/plant/pose"], poses.len() as u64);
    assert_eq!(m["counts"]["/quad0/timing/task"], releases);
    assert_eq!(m["encodings"][0], serde_json::json!(["ros2msg", "cdr"]));
    assert_eq!(m["pose"]["frame_id"], "ned");
}

#[test]
fn a_python_zenoh_subscriber_receives_and_decodes_state_samples() {
    let _machine = exclusive();
    let ep = endpoint(1);
    let mut sub = python("subscribe_pose.py", &[&ep]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("python3 runs");
    let out = executive(&[
        "run", "--mode", "realtime", "--duration", "3", "--json", "--run", &run_name("python"),
        "--telemetry", "--telemetry-endpoint", &ep, "--telemetry-wait-peers", "1",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let published = json(&out)["telemetry"]["bridge"]["published"]["plant/pose"].as_u64().unwrap();
    let started = std::time::Instant::now();
    while sub.try_wait().unwrap().is_none() {
        assert!(started.elapsed() < Duration::from_secs(30), "the Python subscriber did not finish");
        std::thread::sleep(Duration::from_millis(20));
    }
    let py = sub.wait_with_output().unwrap();
    assert!(py.status.success(), "pip install -r tests/python/requirements.txt: {}", String::from_utf8_lossy(&py.stderr));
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

#[test]
fn a_stalled_bridge_costs_the_run_nothing_and_its_drops_are_counted() {
    let _machine = exclusive();
    let ep = endpoint(2);
    let baseline = json(&executive(&["baseline", "--duration", "2", "--json"]));
    let run = run_name("stall");
    let child = spawn_executive(&["run", "--mode", "realtime", "--duration", "6", "--json", "--run", &run, "--telemetry", "--telemetry-endpoint", &ep]);
    await_process("plant", &run, Duration::from_secs(15));
    std::thread::sleep(Duration::from_millis(1500));
    // Freeze the bridge, the run's iceoryx2 reader: its bounded queues overflow (512 states, about
    // 1300 timing records) and drop their oldest samples; the run must not notice.
    let bridge = pids_of("bridge", &run)[0];
    signal(bridge, "STOP");
    std::thread::sleep(Duration::from_millis(1500));
    signal(bridge, "CONT");
    let (out, took) = wait_for(child, Duration::from_secs(30));
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(took < Duration::from_secs(20), "{took:?}");
    let r = json(&out);
    assert_eq!(r["aborted"], serde_json::Value::Null);
    let a = &r["timing"]["attitude"];
    let p99 = num(&a["release_latency_us"]["p99"]);
    let bound = 3.0 * num(&baseline["latency_us"]["p99"]) + 100.0;
    eprintln!("stalled bridge: attitude p99 {p99} µs (bound {bound}); telemetry {}", r["telemetry"]);
    // The jitter test's bound (against a baseline measured just before), with a floor of 300 µs
    // for a quiet baseline, and the same 2 ms cap.
    assert!(p99 <= bound.max(300.0) && p99 <= 2000.0, "attitude p99 {p99} µs");
    assert!(num(&a["releases"]) >= 5990.0);
    let t = &r["telemetry"];
    assert!(t["dropped"].as_u64().expect("the bridge reported") > 0, "drops were counted: {t}");
    assert!(t["bridge"]["dropped"]["plant/pose"].as_u64().unwrap() > 0);
    assert!(t["bridge"]["dropped"]["timing/task"].as_u64().unwrap() > 0);
}
