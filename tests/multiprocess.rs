//! End-to-end tests of multi-process runs: the real `executive`, `plant` and `disturbance`
//! binaries over iceoryx2. One at a time (see [`system_tests::exclusive`]).

use std::time::Duration;
use system_tests::*;

fn sim(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["sim", "--json"];
    all.extend_from_slice(args);
    let out = executive(&all);
    assert!(out.status.success(), "{}", failure(&out));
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
        assert_eq!(run["readiness"]["checks"].as_array().map(Vec::len), Some(12), "the report says what machine it ran on");
    }
}

#[test]
fn with_noisy_sensors_and_the_estimator_in_the_loop_lockstep_still_flies_sim_bit_for_bit() {
    let _machine = exclusive();
    let config = config_file("sensors", "[sensors]\nenabled = true\nseed = 5\n[estimator]\nkind = \"complementary\"\n");
    let args = ["--scenario", "helix", "--disturbance", "--seed", "3", "--duration", "10", "--config", &config];
    let reference = sim(&args);
    let run = lockstep(&run_name("sensors"), &args);
    assert_eq!(run["trajectory_digest"], reference["trajectory_digest"]);
    assert_eq!(run["metrics"], reference["metrics"]);
    assert_eq!(run["timing"]["estimator"]["releases"], 10_000, "every tick, at the IMU's rate");
    assert_eq!(run["timing"]["position-estimator"]["releases"], 1_000, "at the mocap's 100 Hz");
    assert_eq!(run["cycle_allocations"]["heap"], 0, "the estimators stay off the heap");
    let truth = sim(&["--scenario", "helix", "--disturbance", "--seed", "3", "--duration", "10"]);
    assert_ne!(truth["trajectory_digest"], reference["trajectory_digest"], "flown on the estimate, not the truth");
}

/// One measurement: a bare-loop baseline, a real-time run, another baseline.
struct JitterTrial {
    baseline_p99: f64,
    baseline_late: f64,
    p99: f64,
    releases: f64,
    misses: f64,
    report: serde_json::Value,
}

fn jitter_trial(attempt: u32) -> JitterTrial {
    // The test measures jitter, not liveness: a VM stall must not end the run as "plant silent".
    let config = config_file(&format!("jitter{attempt}"), &format!("[realtime]\nplant_silence_ms = 10000\n{FAILSAFE_OFF}"));
    let before = bare_loop_baseline();
    let run = run_name(&format!("jitter{attempt}"));
    let out = executive(&["run", "--mode", "realtime", "--duration", "4", "--json", "--run", &run, "--config", &config]);
    assert!(out.status.success(), "{}", failure(&out));
    let after = bare_loop_baseline();
    let report = json(&out);
    let a = &report["timing"]["attitude"];
    JitterTrial {
        baseline_p99: before.0.max(after.0),
        baseline_late: before.1.max(after.1),
        p99: num(&a["release_latency_us"]["p99"]),
        releases: num(&a["releases"]),
        misses: num(&a["deadline_misses"]) + num(&a["skipped"]),
        report,
    }
}

#[test]
fn a_realtime_run_releases_attitude_within_the_bare_sleep_baseline() {
    let _machine = exclusive();
    // The dispatcher wakes like the bare loop plus a few microseconds of work before the attitude
    // task starts. Bounds: p99 within three times the worse of the two baselines plus 100 µs, and
    // under a 2 ms cap; deadline misses and skips under 2 % plus ten times the baselines' own
    // fraction of wake-ups past the deadline (each VM stall of n ms costs about n releases).
    // This VM has windows of seconds where even the bare loop's p99 passes 5 ms; a trial that
    // lands in one is measured again, up to three trials. A systematic regression fails all three.
    let mut trials = Vec::new();
    for attempt in 1..=3 {
        let t = jitter_trial(attempt);
        let bound = 3.0 * t.baseline_p99 + 100.0;
        let miss_bound = (0.02 + 10.0 * t.baseline_late) * t.releases;
        let ok = t.p99 <= bound && t.p99 <= 2000.0 && t.misses <= miss_bound;
        eprintln!(
            "trial {attempt}: attitude release latency p99 {:.1} µs (bound {bound:.1}, baseline p99 {:.1}); misses {} of {} (bound {miss_bound:.0})",
            t.p99, t.baseline_p99, t.misses, t.releases
        );
        assert!(t.releases >= 3990.0, "{} releases in 4 s", t.releases);
        assert_eq!(t.report["cycle_allocations"]["heap"], 0);
        assert!(num(&t.report["timing"]["sensor_to_actuator_us"]["p50"]) > 0.0);
        trials.push((ok, t.p99, bound, t.misses, miss_bound));
        if ok {
            return;
        }
    }
    panic!("three trials out of bounds (ok, p99, bound, misses, miss bound): {trials:?}");
}

#[test]
fn killing_the_plant_stops_the_run_names_it_and_the_next_run_starts_cleanly() {
    let _machine = exclusive();
    for mode in ["realtime", "lockstep"] {
        let run = run_name(&format!("kill-{mode}"));
        let child = spawn_executive(&["run", "--mode", mode, "--duration", "600", "--json", "--run", &run]);
        let plant = await_process("plant", &run, Duration::from_secs(10));
        // 1.5 s into the flight, as the plant's states show.
        RunWatch::open(&run).await_cycle(1500, Duration::from_secs(20));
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
    // The executive installs its signal handlers before it starts the participants (`run()` in
    // executive/src/run/mod.rs): its plant running proves that SIGINT is handled, not fatal.
    await_process("plant", &run, Duration::from_secs(10));
    // 1.5 s into the flight, as the plant's states show.
    RunWatch::open(&run).await_cycle(1500, Duration::from_secs(20));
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

/// Sensor release and scheduled actuation (the defaults) with the disturbance on: a run that
/// kept every command and disturbance sample in time flies what `sim` flies. This VM makes a
/// command late now and then (a stall of over 200 µs; under `stress-ng --cpu 2` one in about
/// 200 cycles); such a run must say from which cycle it left the model. Up to 30 runs of 0.3 s,
/// until one is clean (most are on a quiet machine, one in four or five under that load).
fn a_clean_real_time_run_flies_sim(name: &str, config: &str) {
    let _machine = exclusive();
    // An acting failsafe would change the flight; off, it only counts.
    let config = config_file(name, &format!("{FAILSAFE_OFF}{config}"));
    let args = ["--scenario", "helix", "--disturbance", "--duration", "0.3", "--config", &config];
    let model = sim(&args)["trajectory_digest"].clone();
    let mut diverged = Vec::new();
    for attempt in 0..30 {
        let mut all = vec!["run", "--json", "--run"];
        let name = run_name(&format!("{name}{attempt}"));
        all.push(&name);
        all.extend_from_slice(&args);
        let out = executive(&all);
        assert!(out.status.success(), "exit {:?}: {}", out.status.code(), stderr(&out));
        let r = json(&out);
        let a = &r["actuation"];
        assert_eq!((a["actuation"].as_str(), a["delay_us"].as_u64(), r["timing"]["release"].as_str()), (Some("scheduled"), Some(200), Some("sensor")));
        let late = a["late_commands"].as_u64().unwrap() + a["late_disturbances"].as_u64().unwrap();
        if late == 0 {
            assert_eq!(a["diverged_at_cycle"], serde_json::Value::Null);
            assert_eq!(r["trajectory_digest"], model, "no input late, yet not sim's flight: {a}");
            eprintln!("clean on attempt {attempt}; the late ones diverged at cycles {diverged:?}");
            return;
        }
        let cycle = a["diverged_at_cycle"].as_u64().unwrap_or_else(|| panic!("{late} late inputs and no divergence cycle: {a}"));
        assert!(cycle <= 300, "{a}");
        assert_ne!(r["trajectory_digest"], model, "a held command changes the flight: {a}");
        diverged.push(cycle);
    }
    panic!("30 runs of 0.3 s, each with a late command (diverged at cycles {diverged:?})");
}

#[test]
fn a_real_time_run_whose_commands_all_come_in_time_flies_sims_trajectory_bit_for_bit() {
    a_clean_real_time_run_flies_sim("det", "");
}

#[test]
fn flown_on_noisy_sensors_and_the_estimators_a_clean_real_time_run_still_flies_sim_bit_for_bit() {
    a_clean_real_time_run_flies_sim("det-sensors", "[sensors]\nenabled = true\nseed = 5\n[estimator]\nkind = \"complementary\"\n");
}

#[test]
fn participants_started_by_hand_join_an_attached_run() {
    let _machine = exclusive();
    let run = run_name("attach");
    let child = spawn_executive(&["run", "--mode", "lockstep", "--attach", "--duration", "3", "--json", "--run", &run]);
    // The run waits for its participants once its executive's node lives: only then start them.
    await_node(&run, "executive", Some(child.id()), Duration::from_secs(10));
    let start = |name| started(bin(name)).args(["--run", &run, "--wait", "10"]).spawn().expect("participant starts");
    let (mut plant, mut disturbance) = (start("plant"), start("disturbance"));
    let (out, _) = wait_for(child, Duration::from_secs(30));
    assert!(out.status.success(), "{}", failure(&out));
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

#[test]
fn refused_real_time_settings_degrade_with_a_warning_not_silently() {
    let _machine = exclusive();
    let dir = temp_dir("refused");
    let config = dir.join("no-such-cpu.toml");
    std::fs::write(&config, format!("[realtime]\ncpu = 64\nparticipant_cpu = 64\n{FAILSAFE_OFF}")).unwrap();
    let run = run_name("refused");
    let out = executive(&["run", "--mode", "realtime", "--duration", "1", "--run", &run, "--config", config.to_str().unwrap()]);
    assert!(out.status.success(), "{}", failure(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("warning: executive affinity cpu 64 refused"), "{text}");
    // Plant and disturbance generator warn at the same moment on the same stderr: each line must
    // come out whole, from one process.
    let err = stderr(&out);
    for who in ["plant", "disturbance"] {
        let want = format!("{who}: warning: affinity cpu 64 refused: ");
        assert!(err.lines().any(|l| l.starts_with(&want)), "no line starting `{want}`:\n{err}");
    }
    for line in err.lines() {
        let from_one = ["plant: ", "disturbance: ", "executive: "].iter().any(|p| line.starts_with(p));
        assert!(from_one && line.matches("warning:").count() <= 1, "an interleaved line: {line:?}");
    }
    let json_out = executive(&["run", "--mode", "realtime", "--duration", "1", "--json", "--run", &run, "--config", config.to_str().unwrap()]);
    let r = json(&json_out);
    let affinity = r["system"]["settings"].as_array().unwrap().iter().find(|s| s["setting"] == "affinity").unwrap().clone();
    assert_eq!(affinity["granted"], false);
    assert!(affinity["detail"].as_str().unwrap().contains("cpu 64"));
    assert_eq!(r["system"]["processes"][0]["cpu"], serde_json::Value::Null);
}

#[test]
fn a_second_executive_cannot_take_over_a_run_in_progress() {
    let _machine = exclusive();
    let run = run_name("busy");
    let first = spawn_executive(&["run", "--mode", "lockstep", "--attach", "--run", &run]);
    // The first executive's node alive: what the second one's check looks for. The executive
    // creates it (on its dispatcher thread) after it installed its signal handlers, so the SIGINT
    // below is handled, while it waits for its participants.
    await_node(&run, "executive", Some(first.id()), Duration::from_secs(10));
    let second = executive(&["run", "--mode", "lockstep", "--attach", "--run", &run]);
    assert_eq!(second.status.code(), Some(1));
    assert!(stderr(&second).contains("already in progress"), "{}", stderr(&second));
    signal(first.id(), "INT");
    let (out, _) = wait_for(first, Duration::from_secs(10));
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(stderr(&out).contains("interrupted while waiting for the participants"), "{}", stderr(&out));
}

/// `trace.json` of a run folder: the count of each (phase, name) of its events, and its counts.
fn timeline(dir: &std::path::Path) -> (std::collections::HashMap<(String, String), u64>, serde_json::Value) {
    let trace: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("trace.json")).unwrap()).expect("trace.json is JSON");
    let mut counts = std::collections::HashMap::new();
    for e in trace["traceEvents"].as_array().expect("a traceEvents array") {
        let key = (e["ph"].as_str().unwrap().to_owned(), e["name"].as_str().unwrap().to_owned());
        assert!(e["ph"] == "M" || e["ts"].as_f64().is_some_and(|t| t >= 0.0), "{e}");
        *counts.entry(key).or_insert(0) += 1;
    }
    (counts, trace["otherData"].clone())
}

#[test]
fn the_trace_holds_every_release_every_state_and_the_hops_between_them() {
    let _machine = exclusive();
    let count = |c: &std::collections::HashMap<(String, String), u64>, ph: &str, name: &str| c.get(&(ph.to_owned(), name.to_owned())).copied().unwrap_or(0);
    // Lockstep, exactly: 3000 attitude and 600 position releases, states 0..=3000, a state hop
    // into every attitude release, and every command k applied by the step to state k + 1.
    let dir = temp_dir("timeline-lockstep");
    let out = executive(&["run", "--mode", "lockstep", "--duration", "3", "--run", &run_name("timeline"), "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", failure(&out));
    let (c, other) = timeline(&dir);
    assert_eq!((count(&c, "X", "attitude"), count(&c, "i", "attitude released")), (3000, 3000));
    assert_eq!((count(&c, "X", "position"), count(&c, "i", "position released")), (600, 600));
    assert_eq!(count(&c, "X", "state"), 3001);
    assert_eq!((count(&c, "s", "state hop"), count(&c, "f", "state hop")), (3000, 3000));
    assert_eq!((count(&c, "s", "command hop"), count(&c, "f", "command hop")), (3000, 3000));
    assert_eq!((count(&c, "M", "process_name"), count(&c, "M", "thread_name")), (2, 2));
    assert_eq!(other["releases_not_kept"], 0);

    // Real time: the same accounting, against the run's own report.
    let dir = temp_dir("timeline-realtime");
    let config = config_file("timeline", FAILSAFE_OFF);
    let out = executive(&["run", "--duration", "2", "--json", "--run", &run_name("timeline-rt"), "--config", &config, "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", failure(&out));
    let a = &json(&out)["timing"]["attitude"];
    let (c, other) = timeline(&dir);
    assert_eq!(count(&c, "X", "attitude") + count(&c, "i", "attitude skipped"), a["releases"].as_u64().unwrap());
    assert_eq!(count(&c, "i", "attitude skipped"), a["skipped"].as_u64().unwrap());
    assert_eq!(other["states"].as_u64(), Some(count(&c, "X", "state")));
    assert!(count(&c, "X", "state") >= 1990, "{other}");
    assert!(count(&c, "f", "state hop") >= count(&c, "X", "attitude") * 9 / 10, "{other}");
    // Every late release the cause sampler explained is annotated with its cause.
    let annotated: u64 = c.iter().filter(|((ph, name), _)| ph == "i" && name.starts_with("late: ")).map(|(_, n)| n).sum();
    let explained = json(&out)["timing"]["causes"]["late_releases"].as_u64().expect("the cause sampler ran");
    assert_eq!((annotated, other["causes"].as_u64()), (explained, Some(explained)));
}

#[test]
fn a_real_time_run_fits_its_tails_keeps_its_releases_and_tail_refits_them() {
    let _machine = exclusive();
    let dir = temp_dir("tail");
    let config = config_file("tail-config", FAILSAFE_OFF);
    let out = executive(&["run", "--duration", "5", "--json", "--run", &run_name("tail"), "--config", &config, "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", failure(&out));
    let r = json(&out);
    let a = &r["timing"]["attitude"];
    let ran = a["releases"].as_u64().unwrap() - a["skipped"].as_u64().unwrap();
    for figure in ["response_us", "release_latency_us"] {
        let fit = &a["tail"][figure];
        // Fitted, or not fitted with the reason: never silently absent.
        assert!(fit["threshold_us"].is_number() || fit["error"].is_string(), "{figure}: {fit}");
        if fit["threshold_us"].is_number() {
            assert_eq!(fit["samples"].as_u64(), Some(ran), "{figure}: every release that ran, in order");
            let deadline = fit["exceedance"].as_array().unwrap().iter().find(|e| e["bound_us"] == 500.0).expect("the deadline is among the bounds");
            assert!(deadline["interval"][0].as_f64() <= deadline["p_per_release"].as_f64() && deadline["p_per_release"].as_f64() <= deadline["interval"][1].as_f64(), "{deadline}");
            for check in ["independence", "extremal_index", "stationarity", "fit"] {
                assert!(fit["checks"][check]["verdict"].is_string(), "{figure} {check}: {}", fit["checks"]);
            }
        }
    }
    assert!(r["lockstep"].is_null() && json(&executive(&["run", "--mode", "lockstep", "--duration", "1", "--json", "--run", &run_name("tail-ls")]))["timing"]["attitude"]["tail"].is_null(), "no tail in lockstep, where nothing is late");
    for file in ["releases.csv", "histograms.csv", "tail.svg", "tail-attitude-response.svg"] {
        assert!(dir.join(file).is_file(), "{file} in --out");
    }
    let releases = std::fs::read_to_string(dir.join("releases.csv")).unwrap();
    assert_eq!(releases.lines().filter(|l| l.starts_with("attitude,")).count() as u64, ran);

    // Refitting the folder gives the run's own fit; a fixed threshold moves it there.
    let refit = executive(&["tail", dir.to_str().unwrap(), "--json"]);
    assert!(refit.status.success(), "{}", stderr(&refit));
    let refit = json(&refit);
    assert_eq!(refit["attitude"]["response_us"]["threshold_us"], a["tail"]["response_us"]["threshold_us"]);
    assert_eq!(refit["attitude"]["response_us"]["exceedance"], a["tail"]["response_us"]["exceedance"], "the same numbers, from the folder");
    let fixed = json(&executive(&["tail", dir.to_str().unwrap(), "--json", "--threshold-us", "60", "--bound-us", "1000"]));
    let fit = &fixed["attitude"]["response_us"];
    assert!(fit["threshold_us"] == 60.0 || fit["error"].as_str().is_some_and(|e| e.contains("60")), "{fit}");
    if fit["threshold_us"] == 60.0 {
        assert!(fit["exceedance"].as_array().unwrap().iter().any(|e| e["bound_us"] == 1000.0), "{fit}");
    }
    // Bad input is refused by name.
    let bad = executive(&["tail", dir.to_str().unwrap(), "--bound-us=-3"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("--bound-us -3"), "{}", stderr(&bad));
    let missing = executive(&["tail", "/nonexistent/run"]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(stderr(&missing).contains("/nonexistent/run/report.json"), "{}", stderr(&missing));
}

#[test]
fn a_late_release_is_blamed_on_the_thread_that_took_the_dispatchers_cpu() {
    if !require_root("SCHED_FIFO 90 for the hog thread, pinned to the dispatcher's CPU") || !require(realtime::setup::online_cpus() >= 2, "one CPU", "needs two CPUs: the hog takes the dispatcher's, CPU 1") {
        return;
    }
    let _machine = exclusive();
    // A busy SCHED_FIFO 90 thread, named, on the dispatcher's CPU (1, the default) for 50 ms in
    // the middle of a 3 s run: the dispatcher (FIFO 80) waits it out, and about 50 releases are
    // late or skipped. The sampler must name the thread for them.
    let run = run_name("blame");
    let config = config_file("blame", FAILSAFE_OFF);
    let child = spawn_executive(&["run", "--duration", "3", "--json", "--run", &run, "--config", &config]);
    await_process("plant", &run, Duration::from_secs(15));
    // 1.2 s into the flight, as the plant's states show (the watch is gone before the hog runs).
    RunWatch::open(&run).await_cycle(1200, Duration::from_secs(20));
    // The hog then sleeps until the run is over, as a real one stays: a thread that is gone by
    // the sampler's next scan cannot be named by anything that reads /proc.
    let (spun, run_over) = (std::sync::mpsc::channel(), std::sync::mpsc::channel::<()>());
    let hog = std::thread::Builder::new()
        .name("hog-test".into())
        .spawn(move || {
            assert!(realtime::setup::pin_to_cpu(1).granted() && realtime::setup::set_fifo(90).granted(), "root may pin and raise itself");
            let started = std::time::Instant::now();
            while started.elapsed() < Duration::from_millis(50) {
                std::hint::spin_loop();
            }
            spun.0.send(()).unwrap();
            let _ = run_over.1.recv();
        })
        .unwrap();
    spun.1.recv().unwrap();
    let (out, _) = wait_for(child, Duration::from_secs(30));
    drop(run_over.0);
    hog.join().unwrap();
    assert!(out.status.success(), "{}", failure(&out));
    let causes = &json(&out)["timing"]["causes"];
    let blamed = causes["table"].as_array().expect("a cause table").iter().find(|c| c["cause"] == "preempted by hog-test").cloned();
    eprintln!("causes: {causes}");
    let blamed = blamed.unwrap_or_else(|| panic!("the hog was not named: {causes}"));
    assert!(num(&blamed["count"]) >= 20.0, "{causes}");
    assert!(num(&blamed["worst_us"]) >= 30_000.0, "the release that waited the hog out: {causes}");
    assert_eq!(causes["worst"][0]["cause"], "preempted by hog-test", "{causes}");
}
