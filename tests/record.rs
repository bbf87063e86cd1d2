//! The flight recorder: memory that does not grow with the flight, a recorder that falls behind
//! (a test hook stalls it) costing the flight nothing, and the record saying what it holds.
//! A recorder killed with its executive is in `failures.rs`.

use serde_json::Value;
use std::process::{Child, Stdio};
use std::time::Duration;
use system_tests::*;


/// The recorder's test hook: µs of stall after each batch it takes.
const STALL: &str = "QUADEXEC_RECORDER_STALL_US";

/// The highest resident memory (KB) `child` showed while `flying()` held, sampled every 20 ms,
/// and its output (read meanwhile, so a long report never blocks it).
fn peak_while(mut child: Child, flying: impl Fn() -> bool) -> (u64, std::process::Output) {
    use std::io::Read;
    let pid = child.id();
    let drain = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut bytes);
            }
            bytes
        })
    };
    let stdout = drain(child.stdout.take().map(|p| Box::new(p) as Box<dyn Read + Send>));
    let stderr = drain(child.stderr.take().map(|p| Box::new(p) as Box<dyn Read + Send>));
    let mut peak = 0;
    while child.try_wait().expect("try_wait").is_none() {
        if flying()
            && let Ok(status) = std::fs::read_to_string(format!("/proc/{pid}/status"))
            && let Some(kb) = status.lines().find_map(|l| l.strip_prefix("VmRSS:")).and_then(|v| v.trim().trim_end_matches(" kB").trim().parse::<u64>().ok())
        {
            peak = peak.max(kb);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = child.wait().expect("wait");
    (peak, std::process::Output { status, stdout: stdout.join().expect("stdout"), stderr: stderr.join().expect("stderr") })
}

fn spawn(args: &[&str], env: &[(&str, &str)]) -> Child {
    let mut cmd = started(bin("executive"));
    cmd.args(args).envs(env.iter().copied()).stdout(Stdio::piped()).stderr(Stdio::piped());
    cmd.spawn().expect("executive starts")
}

#[test]
fn memory_while_flying_does_not_grow_with_the_flight() {
    let _machine = exclusive();
    let mut peaks = Vec::new();
    for duration in ["10", "120"] {
        let name = run_name(&format!("mem-{duration}"));
        let dir = temp_dir(&name);
        let out = dir.to_str().unwrap().to_owned();
        // Flying: the recorder is alive (it ends with the flight, before the outputs are written).
        let recorder_of = name.clone();
        let child = spawn(&["run", "--mode", "lockstep", "--json", "--run", &name, "--duration", duration, "--out", &out], &[]);
        let (peak, ran) = peak_while(child, move || pids_of("executive", &recorder_of).len() >= 2);
        assert!(ran.status.success(), "{}", failure(&ran));
        assert!(peak > 0, "{duration} s: no sample was taken while the recorder lived");
        let sim = spawn(&["sim", "--json", "--duration", duration, "--out", &format!("{out}/sim")], &[]);
        let (sim_peak, simmed) = peak_while(sim, || true);
        assert!(simmed.status.success(), "{}", failure(&simmed));
        eprintln!("{duration} s: lockstep executive {peak} KB while flying, sim --out {sim_peak} KB");
        peaks.push((peak, sim_peak));
        std::fs::remove_dir_all(&dir).unwrap();
    }
    let ((short, short_sim), (long, long_sim)) = (peaks[0], peaks[1]);
    // 12 times the flight; the logs it once kept grew by about 100 KB a flown second.
    assert!(long <= short + 4 * 1024, "lockstep: {long} KB for 120 s against {short} KB for 10 s");
    assert!(long_sim <= short_sim + 8 * 1024, "sim --out: {long_sim} KB for 120 s against {short_sim} KB for 10 s");
}

#[test]
fn a_recorder_that_falls_behind_costs_the_flight_nothing_and_replay_flies_what_it_holds() {
    let _machine = exclusive();
    let config = config_file("record-slow", FAILSAFE_OFF);
    // Lockstep waits for the recorder: nothing is lost, and the flight is the in-process one.
    let name = run_name("slow-ls");
    let dir = temp_dir(&name);
    let out = dir.to_str().unwrap();
    let (_, ran) = peak_while(spawn(&["run", "--mode", "lockstep", "--json", "--run", &name, "--duration", "12", "--config", &config, "--out", out], &[(STALL, "1500")]), || false);
    assert!(ran.status.success(), "{}", failure(&ran));
    let run = json(&ran);
    let sim = json(&executive(&["sim", "--json", "--duration", "12", "--config", &config]));
    assert_eq!(run["timing"]["record_batches_lost"], 0, "lockstep waits for its recorder");
    assert_eq!(run["trajectory_digest"], sim["trajectory_digest"], "and flies the in-process flight");
    let replay = json(&executive(&["replay", out, "--json"]));
    assert_eq!((replay["digest_matches"].as_bool(), replay["recorded_s"].as_f64()), (Some(true), Some(12.0)), "{replay}");

    // Real time never waits: the batches the recorder could not take are lost and counted, and
    // replay flies the span before the first, bit for bit, with no trip the run never had.
    let name = run_name("slow-rt");
    let dir = temp_dir(&name);
    let out = dir.to_str().unwrap();
    let (_, ran) = peak_while(spawn(&["run", "--json", "--run", &name, "--duration", "20", "--config", &config, "--out", out], &[(STALL, "20000")]), || false);
    assert!(ran.status.success(), "{}", failure(&ran));
    let run = json(&ran);
    let lost = run["timing"]["record_batches_lost"].as_u64().unwrap();
    assert!(lost > 0, "a recorder taking 20 ms a batch falls behind: {}", run["timing"]);
    let replayed = executive(&["replay", out, "--json"]);
    assert!(replayed.status.success(), "{}", failure(&replayed));
    let replay: Value = json(&replayed);
    let recorded_s = replay["recorded_s"].as_f64().unwrap();
    assert_eq!((replay["complete"].as_bool(), replay["digest_matches"].as_bool()), (Some(true), Some(true)), "{replay}");
    assert!((5.0..20.0).contains(&recorded_s), "the span before the first lost batch: {recorded_s} s");
    assert!(replay["incomplete"].as_str().is_some_and(|w| w.contains(&format!("{lost} batches"))), "{}", replay["incomplete"]);
    assert_eq!(replay["failsafe"], Value::Null, "no trip the run never had");
    std::fs::remove_dir_all(&dir).unwrap();
}
