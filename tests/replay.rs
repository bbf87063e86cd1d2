//! What the timing cost: a run's timing script, replayed in virtual time, gives the run's own
//! trajectory bit for bit (lockstep with faults on data and on processes, and real time with
//! whatever lateness this machine gives it); its cost splits by cause exactly; and the worst
//! placement of its timing is written as a run that replays to it. One at a time (see
//! [`system_tests::exclusive`]).

use serde_json::Value;
use system_tests::*;

/// `executive run ARGS --out DIR --json`, then `executive replay DIR --json`.
fn run_and_replay(name: &str, args: &[&str]) -> (Value, Value, std::path::PathBuf) {
    let dir = temp_dir(name);
    let out = dir.to_str().unwrap();
    let mut all = vec!["run", "--json", "--run", name, "--out", out];
    all.extend_from_slice(args);
    let ran = executive(&all);
    let report: Value = serde_json::from_slice(&ran.stdout).unwrap_or_else(|_| panic!("{name}: no report: {}", stderr(&ran)));
    let replayed = executive(&["replay", out, "--json"]);
    assert!(replayed.status.success(), "{name}: replay failed: {}", failure(&replayed));
    (report, json(&replayed), dir)
}

fn assert_replays(name: &str, run: &Value, replay: &Value) {
    assert_eq!(replay["trajectory_digest"]["run"], run["trajectory_digest"], "{name}: the script carries the run's digest");
    assert_eq!(replay["digest_matches"], true, "{name}: the replay is the run, bit for bit; first difference: {}", replay["first_difference"]);
    assert_eq!(replay["first_difference"], Value::Null, "{name}");
    assert_eq!(replay["incomplete"], Value::Null, "{name}");
    assert_eq!(replay["failsafe"]["cause"], run["failsafe"]["cause"], "{name}: the failsafe trips as it did");
    assert_eq!(run["cycle_allocations"]["heap"], 0, "{name}: the script's logs fill without allocating");
}

#[test]
fn lockstep_runs_with_faults_on_data_and_processes_replay_bit_for_bit() {
    let _machine = exclusive();
    let config = config_file("replay-lockstep", "[lockstep]\nhand_off_timeout_ms = 300\n[disturbance]\nenabled = true\n");
    // Commands dropped for 20 ms (held by the ESCs), then for good (the ESCs time out); the plant
    // frozen for less than the hand-off timeout (the flight waits); the disturbance generator
    // frozen past it (declared lost at its hand-off, flown on without it); the plant killed (the
    // run ends, the failsafe's own trip at the loss, and the replay's at the script's end).
    for fault in ["drop-commands@0.5:0.02", "drop-commands@1", "freeze-plant@1:0.1", "freeze-disturbance@1:1", "kill-plant@1"] {
        let name = run_name(&format!("rl-{}", fault.split('@').next().unwrap()));
        let (run, replay, _) = run_and_replay(&name, &["--mode", "lockstep", "--duration", "2", "--config", &config, "--fault", fault]);
        assert_replays(fault, &run, &replay);
        assert_eq!(replay["by_cause"], Value::Null, "{fault}: lockstep has no causes");
        if fault.starts_with("kill") {
            assert_eq!((replay["failsafe"]["cause"].as_str(), replay["failsafe"]["cycle"].as_u64()), (Some("participant_lost"), Some(1001)), "{fault}: {}", replay["failsafe"]);
        }
        if fault.starts_with("drop") {
            assert!(replay["script"]["late_commands"].as_u64().unwrap() >= 20, "{fault}: the dropped commands are the plant's held ones: {}", replay["script"]);
            // A fault on the data is the flight's, not its timing's: the ideal flight has it too.
            assert_eq!(replay["trajectory_digest"]["ideal"], replay["trajectory_digest"]["replayed"], "{fault}: lockstep timing costs nothing");
        }
    }
}

#[test]
fn a_run_on_sensors_and_the_estimator_replays_bit_for_bit() {
    let _machine = exclusive();
    let config = config_file("replay-sensors", "[sensors]\nenabled = true\nseed = 5\n[estimator]\nkind = \"complementary\"\n");
    for mode in ["lockstep", "realtime"] {
        let name = run_name(&format!("rs-{mode}"));
        let (run, replay, _) = run_and_replay(&name, &["--mode", mode, "--scenario", "helix", "--disturbance", "--duration", "2", "--config", &config]);
        assert_replays(mode, &run, &replay);
    }
}

#[test]
fn a_real_time_run_replays_bit_for_bit_and_its_cost_splits_exactly_by_cause() {
    let _machine = exclusive();
    let name = run_name("rr");
    // The plant frozen for 10 ms a second in: late states and releases on any machine, so the
    // cost split and the worst placement below always have lateness to work on.
    let (run, replay, dir) = run_and_replay(&name, &["--scenario", "helix", "--duration", "3", "--fault", "freeze-plant@1:0.01"]);
    assert_replays("real time", &run, &replay);
    let s = &replay["script"];
    assert_eq!(s["releases"], 3000 + 600, "{s}");
    assert!(s["stale_reads"].as_u64().unwrap() >= 5, "the frozen plant's states came late: {s}");
    let b = &replay["by_cause"];
    let ideal = num(&replay["cost"]["ideal"]["rmse_m"]["3d"]);
    // Within a few ulps: serde_json's float parsing may round the last bit either way.
    assert!((num(&b["total_m"]) - (num(&b["derived_rmse_m"]) - ideal)).abs() <= 1e-14, "what is split is the derived flight's cost over the ideal one: {b}");
    let events: u64 = b["causes"].as_array().unwrap().iter().map(|c| c["events"].as_u64().unwrap()).sum();
    assert_eq!(events, s["late_releases_explained"].as_u64().unwrap(), "every explained late release is in one cause's part");
    let bytes = std::fs::metadata(dir.join("timing-script.bin")).unwrap().len();
    let trace = std::fs::metadata(dir.join("trace.csv")).unwrap().len();
    assert!(bytes * 2 < trace, "the script ({bytes} B) is well under trace.csv ({trace} B)");

    // The worst placement of its timing: written as a run, which replays to it.
    let worst = dir.join("worst");
    let searched = executive(&["replay", dir.to_str().unwrap(), "--worst", "16", "--worst-out", worst.to_str().unwrap(), "--json"]);
    assert!(searched.status.success(), "lateness was forced, so there is something to place: {}", failure(&searched));
    let w = json(&searched);
    assert!(w["episodes"].as_u64().unwrap() >= 1, "{w}");
    assert_eq!(w["replays_bit_for_bit"], true, "{w}");
    assert!(num(&w["worst"]["rmse_m"]["3d"]) >= num(&w["measured"]["rmse_m"]["3d"]) || w["worst_failsafe"] != Value::Null, "the worst is no better than the run's own placement: {w}");
    let again = json(&executive(&["replay", worst.to_str().unwrap(), "--json"]));
    assert_eq!(again["digest_matches"], true, "{again}");
    assert_eq!(again["cost"]["measured"], w["worst"], "the worst replays to the cost it reported");
}

/// Each of the user's programs (`executive/examples/`: `user_controller`, its own position law
/// and a third task; `user_attitude`, its own attitude law and position estimator) flies a real-time run and replays it,
/// searches its worst placement and finds its margins, with its own tasks and laws each time;
/// `executive` refuses its run by that program's name. Lateness is forced (the plant frozen for
/// 10 ms), so the worst placement always has episodes to place.
#[test]
fn a_users_program_replays_prices_and_margins_its_own_runs() {
    let _machine = exclusive();
    // The margins judge the steady window: from 1 s in a 3 s flight.
    let config = config_file("replay-user", &format!("{FAILSAFE_OFF}[scenario]\nsteady_from_s = 1.0\n"));
    for (program, position_law, attitude_law, tasks) in [("user_controller", "pd-ff", "cascade-pid", &["position", "attitude", "health"][..]), ("user_attitude", "ntsmc", "geometric-so3", &["position", "attitude", "alpha-beta"])] {
        let name = run_name(&format!("ru-{program}"));
        // In virtual time the three processes fly the in-process flight, bit for bit.
        let flight = ["--scenario", "helix", "--duration", "3", "--config", &config];
        let sim = json(&example(program, &[&["sim", "--json"][..], &flight].concat()));
        let lockstep = example(program, &[&["run", "--mode", "lockstep", "--json", "--run", &format!("{name}-ls")][..], &flight].concat());
        assert!(lockstep.status.success(), "{program}: {}", failure(&lockstep));
        assert_eq!(json(&lockstep)["trajectory_digest"], sim["trajectory_digest"], "{program}: lockstep is sim");
        let dir = temp_dir(&name);
        let out = dir.to_str().unwrap();
        let ran = example(program, &[&["run", "--json", "--run", &name, "--out", out, "--fault", "freeze-plant@1:0.01"][..], &flight].concat());
        assert!(ran.status.success(), "{program}: {}", failure(&ran));
        let run = json(&ran);
        let flown_by = &run["flown_by"];
        assert_eq!((flown_by["program"].as_str(), flown_by["position_law"].as_str(), flown_by["attitude_law"].as_str()), (Some(program), Some(position_law), Some(attitude_law)), "{flown_by}");
        assert_eq!(flown_by["tasks"], serde_json::json!(tasks), "{flown_by}");
        assert_eq!((run["controller"].as_str(), run["attitude_controller"].as_str()), (Some(position_law), Some(attitude_law)), "{program}: the report names its laws");

        let replayed = example(program, &["replay", out, "--json"]);
        assert!(replayed.status.success(), "{program}: {}", failure(&replayed));
        let replay = json(&replayed);
        assert_replays(program, &run, &replay);
        assert_eq!(&replay["flown_by"], flown_by, "{program}: the script records what flew the run");
        assert!(replay["script"]["stale_reads"].as_u64().unwrap() >= 5, "{program}: the frozen plant's states came late: {}", replay["script"]);

        let searched = example(program, &["replay", out, "--worst", "20", "--json"]);
        assert!(searched.status.success(), "{program}: lateness was forced, so there is something to place: {}", failure(&searched));
        let w = json(&searched);
        assert_eq!(&w["flown_by"], flown_by, "{w}");
        assert_eq!(w["replays_bit_for_bit"], true, "{w}");
        let again = json(&example(program, &["replay", w["out_dir"].as_str().unwrap(), "--json"]));
        assert_eq!((again["digest_matches"].as_bool(), &again["flown_by"]), (Some(true), flown_by), "{program}: the worst placement replays, by the same program: {again}");

        let margins = example(program, &["margin", "--from", out, "--phases", "4", "--json"]);
        assert!(margins.status.success(), "{program}: {}", failure(&margins));
        let m = json(&margins);
        assert_eq!((m["controller"].as_str(), m["attitude_controller"].as_str()), (Some(position_law), Some(attitude_law)), "{program}: the margins are its laws': {m}");
        assert!(m["jitter_margin"].is_object(), "{m}");

        // The built-in program cannot fly the user's flight: it says which program can.
        for args in [&["replay", out][..], &["margin", "--from", out]] {
            let refused = executive(args);
            assert_eq!(refused.status.code(), Some(2), "{args:?}: {}", failure(&refused));
            assert!(stderr(&refused).contains(&format!("run this command with `{program}`")), "{args:?}: {}", stderr(&refused));
        }
    }
}
