//! When things go wrong: injected faults trip the failsafe with the right cause at the right
//! cycle; every process of a run is killed and frozen in turn (the kill matrix); a normal user
//! runs the executive; two runs share the machine. One at a time (see [`system_tests::exclusive`]).

use serde_json::Value;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use system_tests::*;

fn run_json(args: &[&str]) -> (Option<i32>, Value, String) {
    let out = executive(args);
    let report = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    (out.status.code(), report, stderr(&out))
}

/// `executive run --json --run NAME ARGS`.
fn run(name: &str, args: &[&str]) -> (Option<i32>, Value, String) {
    let mut all = vec!["run", "--json", "--run", name];
    all.extend_from_slice(args);
    run_json(&all)
}

#[test]
fn each_data_fault_trips_the_failsafe_at_its_cycle_the_same_way_every_time_in_lockstep() {
    let _machine = exclusive();
    // ESC timeout 50 ms = 50 ticks: the plant cuts at tick 1000 + 51 (the last command was the
    // one for cycle 999, taken at tick 1000), and its state of that tick reports it.
    // The trace has a row per position tick the position task ran: not while the state is NaN.
    let cases = [("nan-state@1:0.01", "non_finite_state", 1000, 1.010), ("nan-command@1", "non_finite_command", 1000, 1.0), ("drop-commands@1", "command_timeout", 1051, 1.055)];
    for (fault, cause, cycle, first_row_s) in cases {
        let dir = temp_dir(&format!("fault-{cause}"));
        let mut digests = Vec::new();
        for attempt in 0..2 {
            let name = run_name(&format!("f{attempt}-{cause}"));
            let (code, r, err) = run(&name, &["--mode", "lockstep", "--duration", "3", "--fault", fault, "--out", dir.to_str().unwrap()]);
            assert_eq!(code, Some(4), "{fault}: a run that ended in failsafe exits 4: {err}");
            let f = &r["failsafe"];
            assert_eq!(f["triggered"], true, "{fault}");
            assert_eq!(f["cause"], cause, "{fault}");
            assert_eq!(f["cycle"], cycle, "{fault}");
            assert_eq!(f["non_finite_commands_sent"], 0, "{fault}: no NaN left the executive");
            assert_eq!(f["esc_non_finite_commands"], 0, "{fault}: and none reached the plant's ESCs");
            assert_eq!(r["aborted"], Value::Null);
            let written: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
            assert_eq!(written["failsafe"], r["failsafe"], "{fault}: the report is written");
            assert_trace_shows_the_trip(&dir.join("trace.csv"), (num(&f["t_s"]), f["action"].as_str().unwrap()), first_row_s, fault);
            digests.push(r["trajectory_digest"].clone());
        }
        assert_eq!(digests[0], digests[1], "{fault}: the same fault at the same cycle, the same flight");
    }
    let (_, clean, _) = run(&run_name("f-clean"), &["--mode", "lockstep", "--duration", "3"]);
    assert_eq!(clean["failsafe"]["triggered"], false);
    assert_eq!(clean["failsafe"]["commands_shaped"], 0);
}

/// In `trace.csv`: every rotor command is finite, and the failsafe column is empty before the
/// trip and filled from the first row after it (at `first_row_s`, with the trip's first
/// action) to the end.
fn assert_trace_shows_the_trip(csv: &std::path::Path, (trip_s, first_action): (f64, &str), first_row_s: f64, fault: &str) {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    let (t, failsafe) = (col("t"), col("failsafe"));
    let rotors: Vec<usize> = ["w1_cmd", "w2_cmd", "w3_cmd", "w4_cmd"].iter().map(|c| col(c)).collect();
    let mut first_annotated = None;
    for line in lines {
        let row: Vec<&str> = line.split(',').collect();
        let at: f64 = row[t].parse().unwrap();
        for &c in &rotors {
            assert!(row[c].parse::<f64>().unwrap().is_finite(), "{fault}: non-finite rotor command at t = {at}: {line}");
        }
        match (row[failsafe], first_annotated) {
            ("", None) => assert!(at < trip_s, "{fault}: no failsafe action at t = {at}, after the trip at {trip_s}"),
            ("", Some(_)) => panic!("{fault}: the failsafe let go at t = {at}: it is latched"),
            (action, None) => {
                assert_eq!(action, first_action, "{fault}: the first action");
                first_annotated = Some(at);
            }
            _ => {}
        }
    }
    let first = first_annotated.unwrap_or_else(|| panic!("{fault}: the trace never shows the failsafe"));
    assert!((first - first_row_s).abs() < 1e-9, "{fault}: trace shows it from {first} s, tripped at {trip_s} s, first row after it at {first_row_s} s");
}

#[test]
fn process_faults_in_lockstep_are_named_at_their_hand_off_the_same_way_every_time() {
    let _machine = exclusive();
    let config = config_file("lockstep-process-faults", "[lockstep]\nhand_off_timeout_ms = 300\n");
    // The plant's hand-off is every cycle, the disturbance generator's every hold period
    // (100 cycles): each is lost at the first hand-off it misses, however soon the supervisor saw
    // it die. A lost plant ends the run (exit 3); without the disturbance generator the vehicle
    // comes down in failsafe to the end of the run (exit 4).
    let cases: [(&str, i32, &str, u64); 4] = [
        ("kill-plant@1", 3, "participant_lost", 1001),
        ("freeze-plant@1:0.1", 3, "participant_lost", 1001),
        ("kill-disturbance@1", 4, "disturbance_lost", 1100),
        ("freeze-disturbance@1:1", 4, "disturbance_lost", 1100),
    ];
    for (fault, exit, cause, cycle) in cases {
        let mut digests = Vec::new();
        for attempt in 0..2 {
            let name = run_name(&format!("lp{attempt}-{}", fault.split('@').next().unwrap()));
            let (code, r, err) = run(&name, &["--mode", "lockstep", "--duration", "3", "--config", &config, "--fault", fault]);
            assert_eq!(code, Some(exit), "{fault}: {err}");
            let f = &r["failsafe"];
            assert_eq!((f["cause"].as_str(), f["cycle"].as_u64()), (Some(cause), Some(cycle)), "{fault}: {f}");
            let who = if cause == "disturbance_lost" { "the disturbance" } else { "the plant" };
            assert!(f["lost"].as_str().is_some_and(|l| l.starts_with(who)), "{fault}: {f}");
            assert_eq!(f["non_finite_commands_sent"], 0, "{fault}");
            assert!(pids_of("plant", &name).is_empty() && pids_of("disturbance", &name).is_empty(), "{fault}: nothing left");
            digests.push(r["trajectory_digest"].clone());
        }
        assert_eq!(digests[0], digests[1], "{fault}: the same fault, the same flight");
    }
}

#[test]
fn process_faults_in_real_time_are_caught_and_named() {
    let _machine = exclusive();
    // (fault, exit code, failsafe cause, lost participant, latest cycle it may be noticed at).
    let cases: [(&str, i32, &str, Option<&str>, u64); 5] = [
        ("nan-state@1:0.01", 4, "non_finite_state", None, 1000),
        // 20 attitude periods stale.
        ("freeze-plant@1:0.1", 4, "stale_state", None, 1000 + 21 + 50),
        // Dead processes: the supervisor polls every 5 ms.
        ("kill-plant@1", 3, "participant_lost", Some("plant"), 1000 + 100),
        ("kill-disturbance@1", 4, "disturbance_lost", Some("disturbance"), 1000 + 100),
        // Silent for 5 hold periods of 100 ms.
        ("freeze-disturbance@1:1", 4, "disturbance_lost", Some("disturbance"), 1000 + 500 + 100),
    ];
    for (fault, exit, cause, lost, by_cycle) in cases {
        // This VM's stalls can trip the failsafe on their own before the fault acts (a command
        // 50 ms late under load: the ESC timeout): such a run is flown again, up to three times.
        let mut attempt = 0;
        let (name, code, r, err) = loop {
            let name = run_name(&format!("rt{attempt}-{}", fault.split('@').next().unwrap()));
            let (code, r, err) = run(&name, &["--duration", "3", "--fault", fault]);
            let f = &r["failsafe"];
            let stalled = f["cycle"].as_u64().is_some_and(|c| c < 1000) && matches!(f["cause"].as_str(), Some("stale_state" | "deadline_misses" | "command_timeout"));
            if stalled && attempt < 2 {
                eprintln!("{fault}, attempt {attempt}: the VM tripped the failsafe before the fault ({f}); again");
                attempt += 1;
                continue;
            }
            break (name, code, r, err);
        };
        assert_eq!(code, Some(exit), "{fault}: {err}");
        let f = &r["failsafe"];
        assert_eq!(f["cause"], cause, "{fault}: {f}");
        let cycle = f["cycle"].as_u64().unwrap();
        assert!((1000..=by_cycle).contains(&cycle), "{fault}: noticed at cycle {cycle}, bound {by_cycle}");
        assert_eq!(f["non_finite_commands_sent"], 0, "{fault}");
        if let Some(who) = lost {
            assert!(f["lost"].as_str().is_some_and(|l| l.starts_with(&format!("the {who} was lost"))), "{fault}: {f}");
            let aborted = if who == "plant" { Value::from(who) } else { Value::Null };
            assert_eq!(r["aborted"]["participant"], aborted, "{fault}: only a lost plant ends the run");
        }
        assert!(pids_of("plant", &name).is_empty() && pids_of("disturbance", &name).is_empty(), "{fault}: nothing left");
    }
    // A killed bridge costs the flight nothing; the summary names it. This VM's stalls can trip
    // the failsafe on their own (a state 20 periods stale, 50 misses in a row): such a run is
    // flown again, up to three times.
    let endpoint = format!("tcp/127.0.0.1:{}", 36_000 + (std::process::id() % 2_000) as u16);
    for attempt in 0..3 {
        let name = run_name(&format!("rt-kill-bridge{attempt}"));
        let (code, r, err) = run(&name, &["--duration", "3", "--telemetry", "--telemetry-endpoint", &endpoint, "--fault", "kill-bridge@1"]);
        let warnings = r["telemetry"]["warnings"].as_array().unwrap();
        assert!(warnings.iter().any(|w| w.as_str().unwrap().contains("`bridge` killed by SIGKILL")), "{warnings:?}");
        assert!(pids_of("bridge", &name).is_empty());
        let f = &r["failsafe"];
        if code == Some(4) && matches!(f["cause"].as_str(), Some("stale_state" | "deadline_misses")) {
            eprintln!("kill-bridge, attempt {attempt}: the VM tripped the failsafe ({f}); again");
            continue;
        }
        assert_eq!(code, Some(0), "kill-bridge: {f} {err}");
        return;
    }
    panic!("kill-bridge: three runs in a row tripped by the VM's stalls");
}

/// A real-time run with a recorder, its processes, and the test's watch on its flight (a node of
/// the run: dropped before the checks that no node of the run is left).
struct Bench {
    name: String,
    mcap: std::path::PathBuf,
    executive: Child,
    watch: Option<RunWatch>,
}

impl Bench {
    fn start(test: &str, endpoint: &str) -> Self {
        let name = run_name(test);
        let mcap = temp_dir(test).join("run.mcap");
        let executive = spawn_executive(&[
            "run", "--duration", "30", "--json", "--run", &name, "--record", mcap.to_str().unwrap(), "--telemetry-endpoint", endpoint,
        ]);
        // The executive starts the recorder and the bridge and waits until they are ready, then
        // the participants: with these, the whole run exists.
        await_process("plant", &name, Duration::from_secs(20));
        await_process("disturbance", &name, Duration::from_secs(20));
        let watch = Some(RunWatch::open(&name));
        Self { name, mcap, executive, watch }
    }

    fn watch(&mut self) -> &mut RunWatch {
        self.watch.as_mut().expect("the watch is open")
    }

    fn pid(&self, who: &str) -> u32 {
        match who {
            "executive" => self.executive.id(),
            "recorder" => *pids_with("record", "--out", self.mcap.to_str().unwrap()).first().expect("the recorder runs"),
            "bridge" => *pids_of("bridge", &self.name).first().expect("the bridge runs"),
            other => *pids_of(other, &self.name).first().unwrap_or_else(|| panic!("{other} runs")),
        }
    }

    /// Every process of the run still alive.
    fn alive(&self) -> Vec<String> {
        let mut alive: Vec<String> = ["plant", "disturbance", "bridge"].iter().filter(|n| !pids_of(n, &self.name).is_empty()).map(|n| n.to_string()).collect();
        if !pids_with("record", "--out", self.mcap.to_str().unwrap()).is_empty() {
            alive.push("record".into());
        }
        alive
    }
}

fn wait_until(timeout: Duration, mut done: impl FnMut() -> bool) -> Option<Duration> {
    let started = Instant::now();
    while started.elapsed() < timeout {
        if done() {
            return Some(started.elapsed());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

fn mcap_opens(file: &std::path::Path) -> Result<Value, String> {
    let out = started(provision::python())
        .arg(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("python").join("read_mcap.py"))
        .arg(file)
        .output()
        .map_err(|e| e.to_string())?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    serde_json::from_slice(&out.stdout).map_err(|e| e.to_string())
}

/// One cell of the kill matrix: `signal` to `who` at a time in 1.0–2.0 s; returns how long until
/// the run noticed: the executive's exit for a lost plant, the failsafe's trip for a lost
/// disturbance generator (the flight goes on, coming down), the children's leaving for the
/// executive itself.
fn kill_cell(who: &str, signal_name: &str, cell: u16) -> Duration {
    let endpoint = format!("tcp/127.0.0.1:{}", 24_000 + (std::process::id() % 1_000) as u16 * 12 + cell);
    let mut bench = Bench::start(&format!("km-{who}-{signal_name}"), &endpoint);
    // The signal goes at a point of the flight in 1.0–2.0 s, per cell and test process: once the
    // plant has published that cycle's state (1 kHz).
    let at_ms = 1000 + u64::from(std::process::id() * 7919 + u32::from(cell) * 104_729) % 1000;
    let at_cycle = bench.watch().await_cycle(at_ms, Duration::from_secs(20));
    let target = bench.pid(who);
    if who == "plant" || who == "executive" {
        // What follows needs no sight of the flight: no node of the test's beside the dead one.
        drop(bench.watch.take());
    }
    let (sent, sent_ns) = (Instant::now(), realtime::time::now_ns());
    signal(target, signal_name);
    let cell_name = format!("{signal_name} {who} at {at_ms} ms");
    let detected = if who == "executive" {
        // The run's own processes must see it: parent-death signal (SIGKILL) or the heartbeat
        // going silent (SIGSTOP), and leave.
        let left = wait_until(Duration::from_secs(3), || bench.alive().is_empty());
        let took = left.unwrap_or_else(|| panic!("{cell_name}: still alive after 3 s: {:?}", bench.alive()));
        if signal_name == "STOP" {
            signal(target, "KILL");
        }
        let _ = bench.executive.wait();
        took
    } else {
        if who != "plant" {
            // Without the disturbance generator or the telemetry the flight goes on: the plant's
            // states show it, for 1.5 s of flight past the signal for the disturbance generator
            // (its loss is declared within 5 hold periods, 0.5 s, and the report must name it),
            // 0.5 s for the telemetry (whose loss the run sees as it ends). Then end it, as a user
            // would. (The run does not say a loss while it flies: it publishes its `lost` and
            // `failsafe` events as it ends.)
            let flown_on = if who == "disturbance" { 1500 } else { 500 };
            bench.watch().await_cycle(at_cycle + flown_on, Duration::from_secs(20));
            signal(bench.executive.id(), "INT");
        }
        drop(bench.watch.take());
        let (out, _) = wait_for(std::mem::replace(&mut bench.executive, Command::new("true").spawn().unwrap()), Duration::from_secs(20));
        let ended = sent.elapsed();
        let r = json(&out);
        match who {
            "plant" => {
                assert_eq!(out.status.code(), Some(3), "{cell_name}: {}", stderr(&out));
                assert_eq!(r["aborted"]["participant"], who, "{cell_name}: named");
                ended
            }
            "disturbance" => {
                assert_eq!(out.status.code(), Some(130), "{cell_name}: the flight went on until the user's Ctrl-C: {}", stderr(&out));
                // The failsafe trips on the loss, unless this VM's stalls tripped it first (a
                // stale state, the miss counter; it latches the first cause, as one of 20
                // repetitions each showed): the loss is named either way.
                let f = &r["failsafe"];
                assert!(matches!(f["cause"].as_str(), Some("disturbance_lost" | "deadline_misses" | "stale_state")), "{cell_name}: {f}");
                assert!(f["lost"].as_str().is_some_and(|l| l.starts_with("the disturbance was lost")), "{cell_name}: named: {f}");
                let lost_ns = r["epoch_monotonic_ns"].as_u64().unwrap() + (num(&f["lost_at_s"]) * 1e9) as u64;
                Duration::from_nanos(lost_ns.saturating_sub(sent_ns))
            }
            _ => {
                assert_eq!(out.status.code(), Some(130), "{cell_name}: the flight went on until the user's Ctrl-C: {}", stderr(&out));
                let warned = r["telemetry"]["warnings"].as_array().unwrap().iter().any(|w| w.as_str().unwrap().contains(if who == "recorder" { "record" } else { "bridge" }));
                assert!(warned, "{cell_name}: the dead or frozen telemetry process is named: {}", r["telemetry"]);
                ended
            }
        }
    };
    // Nothing of the run outlives it by more than 2 s (a frozen process too: it is killed).
    let gone = wait_until(Duration::from_secs(2), || bench.alive().is_empty());
    assert!(gone.is_some(), "{cell_name}: left behind: {:?}", bench.alive());
    // No iceoryx2 node of the run is left: a node dies with its process, and whoever leaves
    // last (or the next run) removes what a killed one left.
    let stale = wait_until(Duration::from_secs(2), || iceoryx_nodes_of(&bench.name).is_empty());
    assert!(stale.is_some() || who == "executive", "{cell_name}: stale nodes {:?}", iceoryx_nodes_of(&bench.name));
    // The next run of the same name works, and cleans up anything a killed executive left.
    let (code, again, err) = run(&bench.name, &["--mode", "lockstep", "--duration", "1"]);
    assert_eq!(code, Some(0), "{cell_name}: the next run of the same name: {err}");
    assert_eq!(again["aborted"], Value::Null);
    assert!(iceoryx_nodes_of(&bench.name).is_empty(), "{cell_name}: stale nodes after the next run: {:?}", iceoryx_nodes_of(&bench.name));
    if who != "recorder" {
        let m = mcap_opens(&bench.mcap).unwrap_or_else(|e| panic!("{cell_name}: the MCAP file does not open: {e}"));
        assert!(m["counts"]["/quad0/plant/pose"].as_u64().unwrap_or(0) > 0, "{cell_name}: {m}");
    }
    detected
}

#[test]
fn kill_matrix_every_process_killed_or_frozen_is_noticed_and_nothing_is_left_behind() {
    let _machine = exclusive();
    let reps: usize = std::env::var("QUADEXEC_KILL_MATRIX_REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(1);
    // Times are from the signal to the run's end (the executive's exit, its report written and
    // its telemetry closed; for the executive itself, to the last of its processes leaving; for
    // the disturbance generator, whose loss the flight outlives, to the failsafe's trip).
    // Bounds, with room for this VM's stalls: a dead participant is seen within 5 ms (the
    // supervisor), a frozen one after 250 ms of silence (plant) or 5 hold periods (disturbance);
    // the executive's processes leave at once on SIGKILL (parent-death signal), after 500 ms
    // without a heartbeat on SIGSTOP (1 s for the bridge). A frozen telemetry process costs the
    // run's end one 5 s wait.
    let cells = [
        ("executive", "KILL", 2.0),
        ("executive", "STOP", 3.0),
        ("plant", "KILL", 2.0),
        ("plant", "STOP", 2.5),
        ("disturbance", "KILL", 2.0),
        ("disturbance", "STOP", 2.5),
        ("bridge", "KILL", 10.0),
        ("bridge", "STOP", 10.0),
        ("recorder", "KILL", 10.0),
        ("recorder", "STOP", 10.0),
    ];
    let mut table = String::from("cell                 p50 ms   max ms   reps\n");
    for (i, (who, sig, bound_s)) in cells.iter().enumerate() {
        let mut times: Vec<f64> = (0..reps).map(|r| kill_cell(who, sig, (i * reps + r) as u16 % 12).as_secs_f64() * 1e3).collect();
        times.sort_by(f64::total_cmp);
        let (p50, max) = (times[times.len() / 2], times[times.len() - 1]);
        assert!(max <= bound_s * 1e3, "SIG{sig} {who}: noticed after {max:.0} ms, bound {bound_s} s");
        table.push_str(&format!("SIG{sig:<5} {who:<12} {p50:>7.0} {max:>8.0} {reps:>6}\n"));
    }
    eprintln!("{table}");
}

/// A folder under the system's temporary directory that any user may read and enter, removed
/// when dropped.
struct WorldReadable(std::path::PathBuf);

impl WorldReadable {
    fn with_binaries(names: &[&str]) -> Self {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("quadexec-nobody-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
        for name in names {
            std::fs::copy(bin(name), dir.join(name)).unwrap();
            std::fs::set_permissions(dir.join(name), std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        Self(dir)
    }
}

impl Drop for WorldReadable {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn a_normal_user_runs_real_time_and_lockstep() {
    if !require_root("setpriv --reuid, to run the executive as nobody") {
        return;
    }
    let _machine = exclusive();
    // The build folder may be out of a normal user's reach (a clone under a 0700 `mktemp -d`, as
    // CI's may be): the run's three binaries go to a world-readable folder of their own.
    let dir = WorldReadable::with_binaries(&["executive", "plant", "disturbance"]);
    let dir = dir.0.as_path();
    let as_nobody = |args: &[&str]| {
        let out = Command::new("setpriv")
            .args(["--reuid=65534", "--regid=65534", "--clear-groups", "--"])
            .arg(dir.join("executive"))
            .args(args)
            .current_dir(dir)
            .stdin(Stdio::null())
            .output()
            .expect("setpriv runs (util-linux)");
        (out.status.code(), serde_json::from_slice::<Value>(&out.stdout).unwrap_or(Value::Null), stderr(&out))
    };
    // Without SCHED_FIFO the VM's stalls are longer: the failsafe (tested elsewhere) only counts.
    let config = dir.join("failsafe-off.toml");
    std::fs::write(&config, FAILSAFE_OFF).unwrap();
    let (code, r, err) = as_nobody(&["run", "--duration", "2", "--json", "--config", config.to_str().unwrap(), "--run", &run_name("nobody-rt")]);
    assert_eq!(code, Some(0), "a real-time run as nobody: {err} failsafe={}", r["failsafe"]);
    assert!(r["timing"]["attitude"]["releases"].as_u64().unwrap() >= 1990);
    let refused: Vec<&str> = r["system"]["settings"].as_array().unwrap().iter().filter(|s| s["granted"] == false).map(|s| s["setting"].as_str().unwrap()).collect();
    assert!(refused.contains(&"sched_fifo") && refused.contains(&"mlockall"), "refusals are reported: {refused:?}");
    assert!(err.contains("plant: warning: mlockall"), "{err}");
    let args = ["--duration", "2", "--scenario", "helix", "--disturbance"];
    let (code, r, err) = as_nobody(&[&["run", "--mode", "lockstep", "--json", "--run", &run_name("nobody-ls")][..], &args].concat());
    assert_eq!(code, Some(0), "a lockstep run as nobody: {err}");
    let sim = executive(&[&["sim", "--json"][..], &args].concat());
    assert_eq!(r["trajectory_digest"], json(&sim)["trajectory_digest"]);
}

#[test]
fn two_runs_at_once_never_cross() {
    let _machine = exclusive();
    let (a, b) = (run_name("cross-a"), run_name("cross-b"));
    let long = ["--scenario", "helix", "--disturbance", "--duration", "600"];
    let run_a = spawn_executive(&["run", "--duration", "30", "--json", "--run", &a]);
    let run_b = spawn_executive(&[&["run", "--mode", "lockstep", "--json", "--run", &b][..], &long].concat());
    let plant_a = await_process("plant", &a, Duration::from_secs(20));
    await_process("plant", &b, Duration::from_secs(20));
    // Both in flight, half a second in.
    for run in [&a, &b] {
        RunWatch::open(run).await_cycle(500, Duration::from_secs(20));
    }
    signal(plant_a, "KILL");
    let (out_a, _) = wait_for(run_a, Duration::from_secs(10));
    assert_eq!(out_a.status.code(), Some(3), "{}", stderr(&out_a));
    let (out_b, _) = wait_for(run_b, Duration::from_secs(120));
    assert_eq!(out_b.status.code(), Some(0), "killing run A's plant left run B alone: {}", failure(&out_b));
    let sim = executive(&[&["sim", "--json"][..], &long].concat());
    assert_eq!(json(&out_b)["trajectory_digest"], json(&sim)["trajectory_digest"], "run B flew its own flight");
}

#[test]
fn a_run_name_with_a_live_node_is_refused_unless_it_waits_for_an_attach_run() {
    let _machine = exclusive();
    let name = run_name("taken");
    let run_id = bus::port::RunId::new(&name).unwrap();
    let by_hand = |who| started(bin(who)).args(["--run", &name, "--wait", "20"]).stderr(Stdio::piped()).spawn().unwrap();
    // A plant started by hand, waiting for its executive, holds a node of the run (alive as the
    // executive's check sees it: iceoryx2 writes a node's details before its liveness token).
    let plant = by_hand("plant");
    let alive = wait_until(Duration::from_secs(5), || bus::port::Bus::live_nodes_of_run(&run_id).iter().any(|(role, pid)| role == "plant" && *pid == plant.id()));
    assert!(alive.is_some(), "the plant's node never came alive: {:?}", iceoryx_nodes_of(&name));
    let (code, _, err) = run(&name, &["--mode", "lockstep", "--duration", "1"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("live `plant` node") && err.contains(&plant.id().to_string()), "{err}");
    // An --attach run is what a participant started first waits for: it is taken, not refused.
    // A second plant started for it is turned away: the first to announce itself plays, and the
    // flight is the one `sim` flies, not two plants' states interleaved.
    let (second_plant, disturbance) = (by_hand("plant"), by_hand("disturbance"));
    let args = ["--duration", "1", "--scenario", "helix", "--disturbance"];
    let (code, r, err) = run(&name, &[&["--mode", "lockstep", "--attach"][..], &args].concat());
    assert_eq!(code, Some(0), "participants started before an --attach run join it: {err}");
    assert_eq!(r["aborted"], Value::Null);
    let sim = executive(&[&["sim", "--json"][..], &args].concat());
    assert_eq!(r["trajectory_digest"], json(&sim)["trajectory_digest"], "one plant flew");
    let outcomes: Vec<(Option<i32>, String)> = [plant, second_plant].into_iter().map(|p| wait_for(p, Duration::from_secs(5)).0).map(|o| (o.status.code(), stderr(&o))).collect();
    let turned_away: Vec<&String> = outcomes.iter().filter(|(code, _)| *code == Some(1)).map(|(_, e)| e).collect();
    assert_eq!(turned_away.len(), 1, "one plant played, the other left: {outcomes:?}");
    assert!(turned_away[0].contains("admitted another plant"), "{}", turned_away[0]);
    assert!(outcomes.iter().any(|(code, _)| *code == Some(0)), "the admitted plant left on STOP: {outcomes:?}");
    let (out, _) = wait_for(disturbance, Duration::from_secs(5));
    assert!(out.status.success(), "the disturbance left on STOP: {}", stderr(&out));
}

#[test]
fn a_participant_started_by_hand_leaves_when_its_executive_dies() {
    let _machine = exclusive();
    let name = run_name("orphan");
    let mut executive = spawn_executive(&["run", "--attach", "--duration", "60", "--json", "--run", &name]);
    // The executive claims the name first: a node of the test's in the run before then (the
    // watch below) would make it refuse the name.
    await_node(&name, "executive", Some(executive.id()), Duration::from_secs(20));
    let start = |who| started(bin(who)).args(["--run", &name, "--wait", "10"]).stderr(Stdio::piped()).spawn().unwrap();
    let (plant, disturbance) = (start("plant"), start("disturbance"));
    // Both joined and the run flying (it starts once both have joined): half a second in.
    RunWatch::open(&name).await_cycle(500, Duration::from_secs(20));
    signal(executive.id(), "KILL");
    let _ = executive.wait();
    for (who, child) in [("plant", plant), ("disturbance", disturbance)] {
        let (out, took) = wait_for(child, Duration::from_secs(3));
        assert_eq!(out.status.code(), Some(1), "{who}");
        assert!(stderr(&out).contains("the executive went quiet"), "{who}: {}", stderr(&out));
        assert!(took < Duration::from_secs(2), "{who} left {took:?} after the kill (bound: 500 ms of silence)");
    }
    let (code, _, err) = run(&name, &["--mode", "lockstep", "--duration", "1"]);
    assert_eq!(code, Some(0), "the name is free again: {err}");
}

#[test]
fn bad_durations_and_fault_specs_are_refused_with_the_value() {
    let _machine = exclusive();
    for (bin_name, args, says) in [
        ("plant", vec!["--run", "x", "--wait", "inf"], "--wait must be a finite number"),
        ("disturbance", vec!["--run", "x", "--wait", "1e20"], "--wait is too long"),
        ("record", vec!["--out", "/nonexistent/x.mcap", "--duration", "inf"], "--duration must be a finite number"),
    ] {
        let out = started(bin(bin_name)).args(&args).output().unwrap();
        assert!(out.status.code().is_some_and(|c| c != 0 && c < 100), "{bin_name}: no panic, an error exit");
        assert!(stderr(&out).contains(says), "{bin_name}: {}", stderr(&out));
    }
    for (fault, says) in [("boom@1", "unknown fault `boom`"), ("nan-state@20", "after the run's end")] {
        let (code, _, err) = run(&run_name("badfault"), &["--mode", "lockstep", "--duration", "3", "--fault", fault]);
        assert_eq!(code, Some(2), "{fault}: bad input");
        assert!(err.contains(says), "{fault}: {err}");
    }
}

#[test]
fn a_participant_waiting_to_join_leaves_on_sigterm_at_once() {
    let _machine = exclusive();
    // The parent-death signal is SIGTERM: a participant still waiting for its run must heed it,
    // not wait out its --wait.
    for who in ["plant", "disturbance"] {
        let run = run_name("waiting");
        let child = started(bin(who)).args(["--run", &run, "--wait", "30"]).stderr(Stdio::piped()).spawn().unwrap();
        // A participant installs its signal handlers before it creates its iceoryx2 node
        // (`bus::participant::join`): its node alive proves the handlers are in place, and that
        // it is waiting for its run.
        await_node(&run, who, Some(child.id()), Duration::from_secs(10));
        signal(child.id(), "TERM");
        let (out, took) = wait_for(child, Duration::from_secs(3));
        assert_eq!(out.status.code(), Some(130), "{who}: {}", stderr(&out));
        assert!(took < Duration::from_secs(1), "{who} took {took:?}");
    }
}

/// `kill -9` of the executive part way through a real-time run with `--out`: the folder exists
/// from the first tick, its manifest says the run never ended, and its flight record holds the
/// flight up to a checkpoint at most 10 s before the kill, which `replay` flies bit for bit;
/// the readers that need the run's end say it did not finish; nothing of the run is left
/// running.
#[test]
fn a_run_killed_part_way_leaves_a_folder_whose_record_replays_bit_for_bit() {
    let _machine = exclusive();
    let name = run_name("killed-out");
    let dir = temp_dir(&name);
    let out = dir.to_str().unwrap();
    let config = config_file("killed-out", FAILSAFE_OFF);
    let child = spawn_executive(&["run", "--json", "--run", &name, "--duration", "30", "--config", &config, "--out", out]);
    let executive_pid = child.id();
    await_true("the manifest, before the flight's end", Duration::from_secs(10), || dir.join("manifest.json").is_file());
    // The second segment closes 10 s into the flight; two more seconds, and the kill.
    await_true("the record's second segment", Duration::from_secs(30), || dir.join("record/segment-000001.bin").is_file());
    std::thread::sleep(Duration::from_secs(2));
    signal(executive_pid, "KILL");
    let killed_at = Instant::now();
    let (ended, _) = wait_for(child, Duration::from_secs(5));
    assert_eq!(ended.status.code(), None, "killed by a signal");
    await_true("the run's processes to leave", Duration::from_secs(5), || ["plant", "disturbance", "executive"].iter().all(|p| pids_of(p, &name).is_empty()));
    eprintln!("the run's processes (its flight recorder among them) left {:?} after the kill", killed_at.elapsed());
    let manifest: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!((manifest["status"].as_str(), manifest["mode"].as_str(), manifest["pid"].as_u64()), (Some("flying"), Some("realtime"), Some(u64::from(executive_pid))), "{manifest}");
    assert!(dir.join("config.toml").is_file(), "the run's configuration is there from the first tick");
    let replayed = executive(&["replay", out, "--json"]);
    assert_eq!(replayed.status.code(), Some(0), "{}", failure(&replayed));
    let replay = json(&replayed);
    assert_eq!((replay["complete"].as_bool(), replay["digest_matches"].as_bool()), (Some(false), Some(true)), "the recorded span, bit for bit: {replay}");
    let recorded_s = replay["recorded_s"].as_f64().unwrap();
    // Killed about 12 s in: the span ends on a checkpoint, every 5 s of flight.
    assert!((10.0..30.0).contains(&recorded_s), "the record holds {recorded_s} s");
    let summary = executive(&["replay", out]);
    assert!(String::from_utf8_lossy(&summary.stdout).contains(&format!("the run did not finish: its flight record holds its first {recorded_s:.1} s")), "{}", failure(&summary));
    for args in [&["compare", out, out][..], &["tail", out]] {
        let read = executive(args);
        assert_eq!(read.status.code(), Some(2), "{args:?}: {}", failure(&read));
        assert!(stderr(&read).contains("the run did not finish"), "{args:?}: {}", stderr(&read));
    }
    std::fs::remove_dir_all(&dir).unwrap();
    // The next run of the name clears what the killed executive left in shared memory.
    let (code, _, err) = run(&name, &["--mode", "lockstep", "--duration", "0.2"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(iceoryx_nodes_of(&name).is_empty(), "stale nodes: {:?}", iceoryx_nodes_of(&name));
}
