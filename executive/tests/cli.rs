//! End-to-end tests of the `executive` command line: the real binary, its output and exit codes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn executive(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_executive")).args(args).output().expect("executive runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

/// A fresh folder per test under the target directory.
fn temp_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn num(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "stderr: {}", stderr(o));
    serde_json::from_str(&stdout(o)).expect("one JSON object on stdout")
}

#[test]
fn sim_json_has_the_contract_fields_and_is_byte_identical_across_runs() {
    let args = ["sim", "--scenario", "helix", "--controller", "ntsmc", "--disturbance", "--seed", "7", "--duration", "10", "--json"];
    let (a, b) = (executive(&args), executive(&args));
    assert_eq!(a.stdout, b.stdout);
    let v = json(&a);
    assert_eq!(v["scenario"], "helix");
    assert_eq!(v["controller"], "ntsmc");
    assert_eq!(v["disturbance"], true);
    assert_eq!(v["seed"], 7);
    assert_eq!(v["duration_s"], 10.0);
    // The values themselves are pinned in tests/golden.rs.
    for key in ["rmse_m", "rmse_steady_m", "max_err_m", "max_err_steady_m"] {
        for axis in ["x", "y", "z"] {
            assert!(v["metrics"][key][axis].is_f64(), "{key}.{axis}");
        }
    }
    let digest = v["trajectory_digest"].as_str().unwrap();
    assert_eq!(digest.len(), 64);
    assert!(digest.chars().all(|c| c.is_ascii_hexdigit()));
}

#[test]
fn setpoint_json_reports_settling_per_axis_and_total() {
    let v = json(&executive(&["sim", "--scenario", "setpoint", "--controller", "smc", "--json"]));
    for axis in ["x", "y", "z", "total"] {
        assert!(v["metrics"]["settling_s"][axis].is_f64() || v["metrics"]["settling_s"][axis].is_null(), "{axis}");
    }
    // λ = β^(q/p) per axis (z: β = 2, p = 13, q = 11); serde_json's parser may miss the last bit.
    assert!((v["smc_lambda"]["z"].as_f64().unwrap() - 2f64.powf(11.0 / 13.0)).abs() < 1e-12);
    // A run too short to settle reports null, not a number.
    let v = json(&executive(&["sim", "--duration", "1", "--json"]));
    assert!(v["metrics"]["settling_s"]["total"].is_null());
}

#[test]
fn sim_summary_is_readable_and_out_writes_files() {
    let dir = temp_dir("sim_out");
    let o = executive(&["sim", "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("settling (5 %)") && text.contains("trajectory digest"), "{text}");
    for f in ["report.json", "config.toml", "trace.csv", "setpoint_trajectory.svg", "setpoint_error.svg", "setpoint_sliding.svg", "setpoint_commands.svg"] {
        assert!(dir.join(f).metadata().unwrap().len() > 0, "{f}");
    }
    let svg = std::fs::read_to_string(dir.join("setpoint_trajectory.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("<polyline"));
}

fn config_error(dir: &Path, name: &str, toml: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, toml).unwrap();
    let o = executive(&["sim", "--config", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
    assert!(o.stdout.is_empty());
    stderr(&o)
}

#[test]
fn malformed_configs_exit_2_naming_the_key() {
    let dir = temp_dir("bad_configs");
    let e = config_error(&dir, "unknown.toml", "[vehicle]\nmass = 1.5\nwingspan = 2\n");
    assert!(e.contains("wingspan"), "{e}");
    let e = config_error(&dir, "even_p.toml", "[ntsmc.x]\nbeta = 1.1\np = 14\nq = 13\nepsilon = 0.2\nd = 1.0\neta = 0.01\n");
    assert!(e.contains("`ntsmc.x.p` = 14"), "{e}");
    let e = config_error(&dir, "ratio.toml", "[ntsmc.z]\nbeta = 2.0\np = 23\nq = 11\nepsilon = 0.1\nd = 5.0\neta = 0.01\n");
    assert!(e.contains("`ntsmc.z.p`") && e.contains("between 1 and 2"), "{e}");
    let e = config_error(&dir, "mass.toml", "[vehicle]\nmass = -1.5\n");
    assert!(e.contains("`vehicle.mass` = -1.5"), "{e}");
    let e = config_error(&dir, "type.toml", "[vehicle]\nmass = \"heavy\"\n");
    assert!(e.contains("mass"), "{e}");
    let e = config_error(&dir, "syntax.toml", "[vehicle\n");
    assert!(e.contains("syntax.toml"), "{e}");
    let o = executive(&["sim", "--config", dir.join("missing.toml").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.toml"));
}

#[test]
fn bad_arguments_exit_2() {
    assert_eq!(executive(&["sim", "--scenario", "loop"]).status.code(), Some(2));
    let o = executive(&["sim", "--duration=-3"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("scenario.duration_s"));
}

#[test]
fn print_default_is_a_config_that_reproduces_the_default_run() {
    let dir = temp_dir("print_default");
    let o = executive(&["config", "--print-default"]);
    assert!(o.status.success());
    let path = dir.join("default.toml");
    std::fs::write(&path, &o.stdout).unwrap();
    let with_file = executive(&["sim", "--duration", "2", "--json", "--config", path.to_str().unwrap()]);
    let without = executive(&["sim", "--duration", "2", "--json"]);
    assert_eq!(with_file.stdout, without.stdout);
}

#[test]
fn reproduce_prints_both_tables_and_writes_its_report() {
    let dir = temp_dir("reproduce");
    let o = executive(&["reproduce", "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("Table 4") && text.contains("Table 5") && text.contains("NTSMC, paper"), "{text}");
    for f in ["report.md", "report.json", "setpoint_trajectory.svg", "helix_disturbed_commands.svg"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    for c in ["ntsmc", "smc"] {
        assert_eq!(v["setpoint"][c]["controller"], c);
        assert_eq!(v["helix"][c]["disturbed"]["disturbance"], true);
        assert_eq!(v["helix"][c]["clean"]["disturbance"], false);
    }
    assert_ne!(v["alternate_boundary"]["boundary"], v["boundary"]);
    assert_eq!(v["smc_lambda_sweep"].as_array().unwrap().len(), 5);
    // The readings table: as configured first (the main tables' runs again), then one change each.
    let readings = v["readings"].as_array().unwrap();
    assert_eq!(readings.len(), 5);
    assert_eq!(readings[0]["reading"], "as configured");
    assert_eq!(readings[0]["helix_rmse_m"], v["helix"]["ntsmc"]["clean"]["metrics"]["rmse_m"]);
    assert_eq!(readings[1]["reading"], "attitude.derivative = \"measurement\"");
    assert_ne!(readings[1]["helix_rmse_m"], readings[0]["helix_rmse_m"]);
    // Both tables again on the sensors, through the estimators: another flight, its own error.
    let sensed = &v["on_sensors"];
    assert_eq!((sensed["imu_preset"].as_str(), sensed["position_preset"].as_str()), (Some("px4-iris"), Some("mocap")));
    assert_ne!(sensed["helix"]["ntsmc"]["clean"]["trajectory_digest"], v["helix"]["ntsmc"]["clean"]["trajectory_digest"]);
    let error = &sensed["estimator_error"]["ntsmc"]["clean"];
    assert!((0.1..5.0).contains(&num(&error["attitude_rms_deg"])) && num(&error["position_rms_m"]) < 0.01, "{error}");
    assert!(text.contains("Table 5 on the sensors"), "{text}");
    // The JSON on stdout is the same report.
    let j = json(&executive(&["reproduce", "--json"]));
    assert_eq!(j, v);
}

#[test]
fn plant_replay_writes_one_state_per_row_after_the_first() {
    let dir = temp_dir("replay");
    let input = dir.join("cmd.csv");
    let hover = (1.5f64 * 9.8 / (4.0 * 1.105e-5)).sqrt();
    let mut csv = String::from("t,om1,om2,om3,om4\n");
    for k in 0..=20 {
        // A short burst on rotor 1 pitches the nose up (positive pitch torque).
        let o1 = if k < 5 { hover + 50.0 } else { hover };
        csv.push_str(&format!("{},{o1},{hover},{hover},{hover}\n", f64::from(k) * 0.01));
    }
    std::fs::write(&input, csv).unwrap();
    let out = dir.join("states.csv");
    let o = executive(&["plant-replay", "--commands", input.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t,x,y,z,vx,vy,vz,qx,qy,qz,qw,p,q,r,Om1,Om2,Om3,Om4");
    assert_eq!(lines.len(), 21);
    let last: Vec<f64> = lines[20].split(',').map(|v| v.parse().unwrap()).collect();
    assert!((last[0] - 0.2).abs() < 1e-12);
    assert!(last[12] > 0.0, "pitch rate q > 0 after rotor 1 pushed: {}", last[12]);
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "time,a,b,c,d\n").unwrap();
    let o = executive(&["plant-replay", "--commands", bad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("header"));
}

#[test]
fn compare_puts_two_runs_side_by_side_and_refuses_what_is_not_a_report() {
    let dir = temp_dir("compare");
    let (a, b) = (dir.join("a"), dir.join("b"));
    for (out, extra) in [(&a, None), (&b, Some("--disturbance"))] {
        let mut args = vec!["sim", "--scenario", "helix", "--duration", "8", "--out", out.to_str().unwrap()];
        args.extend(extra);
        assert!(executive(&args).status.success());
    }
    let c = json(&executive(&["compare", a.to_str().unwrap(), b.join("report.json").to_str().unwrap(), "--json"]));
    assert_eq!(c["same_trajectory"], false);
    let report = |d: &Path| -> serde_json::Value { serde_json::from_str(&std::fs::read_to_string(d.join("report.json")).unwrap()).unwrap() };
    let (ra, rb) = (report(&a), report(&b));
    let row = c["figures"].as_array().unwrap().iter().find(|r| r["figure"] == "rmse_m y").expect("the helix's tracking error is compared").clone();
    let (ya, yb) = (ra["metrics"]["rmse_m"]["y"].as_f64().unwrap(), rb["metrics"]["rmse_m"]["y"].as_f64().unwrap());
    assert_eq!((row["a"].as_f64(), row["b"].as_f64()), (Some(ya), Some(yb)));
    assert!((row["ratio"].as_f64().unwrap() - yb / ya).abs() < 1e-12);
    assert!(c["figures"].as_array().unwrap().iter().all(|r| r["figure"] != "attitude release latency p99 (µs)"), "a sim has no timing: {c}");
    let table = stdout(&executive(&["compare", a.to_str().unwrap(), a.to_str().unwrap()]));
    assert!(table.contains("trajectory: the same, bit for bit") && table.contains("B/A"), "{table}");

    // --out draws the runs' attitude histograms: a sim folder has none, a run folder has one.
    let no_histogram = executive(&["compare", a.to_str().unwrap(), b.to_str().unwrap(), "--out", dir.join("plot").to_str().unwrap()]);
    assert_eq!(no_histogram.status.code(), Some(2));
    assert!(stderr(&no_histogram).contains("histogram.txt"), "{}", stderr(&no_histogram));
    for (d, counts) in [(&a, "000003 000900 000180\n000004 000100 000020\n"), (&b, "000010 000990 000200\n000600 000010 000000\n")] {
        std::fs::write(d.join("histogram.txt"), format!("# release latency histogram, 1 µs buckets; columns: attitude position\n# Histogram\n{counts}# Total: 000001000 000000200\n")).unwrap();
    }
    let plotted = executive(&["compare", a.to_str().unwrap(), b.to_str().unwrap(), "--out", dir.join("plot").to_str().unwrap()]);
    assert!(plotted.status.success(), "{}", stderr(&plotted));
    assert!(std::fs::read_to_string(dir.join("plot/compare.svg")).unwrap().contains("<svg"));

    let missing = executive(&["compare", a.to_str().unwrap(), dir.join("nowhere").to_str().unwrap()]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(stderr(&missing).contains("B: cannot read") && stderr(&missing).contains("nowhere"), "{}", stderr(&missing));
    std::fs::write(dir.join("garbage.json"), "{\"not\": \"a report\"}").unwrap();
    let garbage = executive(&["compare", dir.join("garbage.json").to_str().unwrap(), a.to_str().unwrap()]);
    assert_eq!(garbage.status.code(), Some(2));
    assert!(stderr(&garbage).contains("A:") && stderr(&garbage).contains("not a report"), "{}", stderr(&garbage));
}

/// A part of a test that needs root, run without: with `QUADEXEC_REQUIRE_ROOT=1` (`.ci/run`) a
/// failure; otherwise a line a plain `cargo test` shows (written to the stderr handle, which
/// libtest does not capture), as `system_tests::require_root` does for the system tests.
fn skipped_unless_required(what: &str, need: &str) {
    use std::io::Write;
    if std::env::var("QUADEXEC_REQUIRE_ROOT").is_ok_and(|v| v == "1") {
        panic!("{what} {need}, and QUADEXEC_REQUIRE_ROOT=1 is set: it must run, not skip (not root)");
    }
    let _ = writeln!(std::io::stderr().lock(), "SKIPPED (not root): {what}: {need} (set QUADEXEC_REQUIRE_ROOT=1 to make this a failure)");
}

#[test]
fn doctor_names_each_check_with_its_evidence_and_fails_only_on_a_must_have() {
    let out = executive(&["doctor", "--json"]);
    let r: serde_json::Value = serde_json::from_str(&stdout(&out)).expect("one JSON object on stdout");
    let checks = r["checks"].as_array().unwrap();
    assert_eq!(checks.len(), 12);
    for c in checks {
        assert!(matches!(c["status"].as_str(), Some("pass" | "warn" | "fail")), "{c}");
        assert!(!c["evidence"].as_str().unwrap().is_empty(), "{c}");
        assert_eq!(c["fix"].is_null(), c["status"] == "pass", "a fix for each warn and fail, none for a pass: {c}");
    }
    let fails = checks.iter().filter(|c| c["status"] == "fail").count();
    assert_eq!(r["fail"].as_u64(), Some(fails as u64));
    assert_eq!(out.status.code(), Some(if fails > 0 { 1 } else { 0 }));
    // SAFETY: geteuid has no preconditions.
    #[allow(unsafe_code)]
    let root = unsafe { libc::geteuid() } == 0;
    if root {
        assert_eq!(out.status.code(), Some(0), "root may run SCHED_FIFO and mlockall: {}", stdout(&out));
        // The same machine for a user without those rights: the must-have fails, exit 1.
        let nobody = Command::new("setpriv")
            .args(["--reuid=65534", "--regid=65534", "--clear-groups", env!("CARGO_BIN_EXE_executive"), "doctor"])
            .output()
            .expect("setpriv runs");
        assert_eq!(nobody.status.code(), Some(1), "{}", stdout(&nobody));
        let text = stdout(&nobody);
        let line = text.lines().find(|l| l.contains("privileges")).unwrap();
        assert!(line.trim_start().starts_with("fail") && line.contains("uid 65534"), "{text}");
        assert!(text.contains("fix: run as root; or in /etc/security/limits.conf"), "{text}");
    } else {
        skipped_unless_required("cli::doctor_names_each_check_with_its_evidence_and_fails_only_on_a_must_have (its check as nobody)", "needs root: setpriv --reuid");
    }
    let bad = executive(&["doctor", "--config", "/nonexistent.toml"]);
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn margin_refuses_bad_settings_before_flying_anything() {
    for (args, message) in [
        (&["margin", "--phases", "0"][..], "--phases 0: must be between 1 and 100000"),
        (&["margin", "--rmse-ratio", "1"][..], "--rmse-ratio 1: must be a number above 1"),
        (&["margin", "--resolution-ms", "0"][..], "--resolution-ms 0: must be between 0.001 and 100 ms"),
        (&["margin", "--duration", "0"][..], "`scenario.duration_s`"),
        (&["margin", "--jitter-resolution", "0"][..], "--jitter-resolution 0: must be between 0.0001 and 1"),
        (&["margin", "--from", "/nonexistent", "--scenario", "helix", "--seed", "3"][..], "--scenario, --seed cannot be given with it"),
        (&["margin", "--from", "/nonexistent"][..], "no config.toml: not the folder of a run"),
    ] {
        let o = executive(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(message), "{args:?}: {}", stderr(&o));
    }
}
