//! End-to-end tests of multi-process runs: the real `executive`, `plant` and `disturbance`
//! binaries over iceoryx2. One at a time (see [`system_tests::exclusive`]).

use std::time::Duration;
use system_tests::*;

fn sim(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["sim", "--json"];
    all.extend_from_slice(args);
    let out = executive(&all);
    assert!(out.status.success(), "{}", stderr(&out));
    json(&out)
}

fn lockstep(run: &str, args: &[&str]) -> serde_json::Value {
    let mut all = vec!["run", "--mode", "lockstep", "--json", "--run", run];
    all.extend_from_slice(args);
    let out = executive(&all);
    assert!(out.status.success(), "exit {:?}: {}", out.status.code(), stderr(&out));
    json(&out)
}

#[test]
fn lockstep_runs_reproduce_the_in_process_flight_bit_for_bit() {
    let _machine = exclusive();
    for (name, args) in [
        ("setpoint", vec!["--scenario", "setpoint", "--controller", "ntsmc"]),
        ("helix", vec!["--scenario", "helix", "--controller", "smc", "--disturbance", "--seed", "7"]),
    ] {
        let reference = sim(&args);
        let run = lockstep(&run_name(name), &args);
        assert_eq!(run["trajectory_digest"], reference["trajectory_digest"], "{name}");
        assert_eq!(run["metrics"], reference["metrics"], "{name}");
        for key in ["scenario", "controller", "boundary", "disturbance", "seed", "duration_s"] {
            assert_eq!(run[key], reference[key], "{name}: {key}");
        }
        assert_eq!(run["mode"], "lockstep");
        assert_eq!(run["aborted"], serde_json::Value::Null);
        assert_eq!(run["timing"]["attitude"]["releases"], 30_000);
        assert_eq!(run["timing"]["position"]["releases"], 6_000);
        assert_eq!(run["cycle_allocations"]["heap"], 0, "the cycle stays off the heap");
        assert!(num(&run["cycle_allocations"]["pool_peak"]) < 64.0);
    }
}

#[test]
fn a_realtime_run_releases_attitude_within_the_bare_sleep_baseline() {
    let _machine = exclusive();
    let baseline = || {
        let out = executive(&["baseline", "--duration", "2", "--json"]);
        assert!(out.status.success(), "{}", stderr(&out));
        num(&json(&out)["latency_us"]["p99"])
    };
    let before = baseline();
    let out = executive(&["run", "--mode", "realtime", "--duration", "4", "--json", "--run", &run_name("jitter")]);
    assert!(out.status.success(), "{}", stderr(&out));
    let after = baseline();
    let r = json(&out);
    let attitude = &r["timing"]["attitude"];
    let p99 = num(&attitude["release_latency_us"]["p99"]);
    let releases = num(&attitude["releases"]);
    let misses = num(&attitude["deadline_misses"]) + num(&attitude["skipped"]);
    // The dispatcher's wake-up is the bare loop's plus a few microseconds of work before the
    // attitude task starts; three times the worse baseline plus 100 µs absorbs the VM's bursts,
    // and 2 ms is a cap this two-core VM meets every time.
    let bound = 3.0 * before.max(after) + 100.0;
    eprintln!("attitude release latency p99 {p99} µs; baseline p99 {before} / {after} µs; bound {bound} µs; misses {misses}/{releases}");
    assert!(p99 <= bound, "p99 {p99} µs over the bound {bound} µs (baseline {before} / {after} µs)");
    assert!(p99 <= 2000.0, "p99 {p99} µs over the 2 ms cap");
    assert!(releases >= 3990.0, "{releases} releases in 4 s");
    assert!(misses <= 0.01 * releases, "{misses} deadline misses or skips of {releases}");
    assert_eq!(r["cycle_allocations"]["heap"], 0);
    assert!(num(&r["timing"]["sensor_to_actuator_us"]["p50"]) > 0.0);
}

#[test]
fn killing_the_plant_stops_the_run_names_it_and_the_next_run_starts_cleanly() {
    let _machine = exclusive();
    for mode in ["realtime", "lockstep"] {
        let run = run_name(&format!("kill-{mode}"));
        let child = spawn_executive(&["run", "--mode", mode, "--duration", "600", "--json", "--run", &run]);
        let plant = await_process("plant", &run, Duration::from_secs(10));
        std::thread::sleep(Duration::from_millis(1500));
        signal(plant, "KILL");
        let (out, took) = wait_for(child, Duration::from_secs(10));
        assert_eq!(out.status.code(), Some(3), "{mode}: {}", stderr(&out));
        assert!(took < Duration::from_secs(4), "{mode}: stopped {took:?} after the kill");
        let r = json(&out);
        assert_eq!(r["aborted"]["reason"], "participant_lost", "{mode}");
        assert_eq!(r["aborted"]["participant"], "plant", "{mode}");
        assert!(r["aborted"]["detail"].as_str().unwrap().contains("plant"), "{mode}");
        assert!(num(&r["flown_s"]) > 0.5, "{mode}: it flew before the kill");
        assert!(pids_of("disturbance", &run).is_empty(), "{mode}: the disturbance generator was stopped too");
        // The same run name at once: the dead plant's resources are gone, so this works.
        let again = lockstep(&run, &["--duration", "1"]);
        assert_eq!(again["aborted"], serde_json::Value::Null);
    }
}

#[test]
fn sigint_stops_everything_and_still_writes_the_report() {
    let _machine = exclusive();
    let run = run_name("sigint");
    let dir = temp_dir("sigint");
    let child = spawn_executive(&["run", "--mode", "realtime", "--duration", "600", "--run", &run, "--out", dir.to_str().unwrap()]);
    let executive_pid = child.id();
    await_process("plant", &run, Duration::from_secs(10));
    std::thread::sleep(Duration::from_millis(1500));
    signal(executive_pid, "INT");
    let (out, took) = wait_for(child, Duration::from_secs(10));
    assert_eq!(out.status.code(), Some(130), "{}", stderr(&out));
    assert!(took < Duration::from_secs(4), "{took:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("ABORTED") && text.contains("interrupted"), "{text}");
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["aborted"]["reason"], "signal");
    for f in ["histogram.txt", "jitter.svg", "trace.csv", "setpoint_trajectory.svg"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let histogram = std::fs::read_to_string(dir.join("histogram.txt")).unwrap();
    assert!(histogram.contains("# Histogram") && histogram.contains("# Max Latencies:"));
    assert!(pids_of("plant", &run).is_empty() && pids_of("disturbance", &run).is_empty());
}

#[test]
fn participants_started_by_hand_join_an_attached_run() {
    let _machine = exclusive();
    let run = run_name("attach");
    let child = spawn_executive(&["run", "--mode", "lockstep", "--attach", "--duration", "3", "--json", "--run", &run]);
    std::thread::sleep(Duration::from_millis(300));
    let start = |name| std::process::Command::new(bin(name)).args(["--run", &run, "--wait", "10"]).spawn().expect("participant starts");
    let (mut plant, mut disturbance) = (start("plant"), start("disturbance"));
    let (out, _) = wait_for(child, Duration::from_secs(30));
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(plant.wait().unwrap().success() && disturbance.wait().unwrap().success(), "both exit cleanly on STOP");
    assert_eq!(json(&out)["trajectory_digest"], sim(&["--duration", "3"])["trajectory_digest"]);
}

#[test]
fn a_run_nobody_joins_fails_with_a_clear_error() {
    let _machine = exclusive();
    let dir = temp_dir("nobody");
    let config = dir.join("short.toml");
    std::fs::write(&config, "[lockstep]\njoin_timeout_ms = 300\n").unwrap();
    let out = executive(&["run", "--mode", "lockstep", "--attach", "--run", &run_name("nobody"), "--config", config.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let e = stderr(&out);
    assert!(e.contains("plant and disturbance did not join"), "{e}");
}
