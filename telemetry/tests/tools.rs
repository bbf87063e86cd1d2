//! The telemetry binaries on their own: each explains itself, and bad input gives a clear error.
//! (Their end-to-end behaviour is in the workspace's `tests/telemetry.rs`.)

use std::process::Command;

fn run(path: &str, args: &[&str]) -> std::process::Output {
    Command::new(path).args(args).output().expect("binary starts")
}

#[test]
fn every_tool_explains_itself_with_zenoh_flags() {
    for path in [env!("CARGO_BIN_EXE_bridge"), env!("CARGO_BIN_EXE_echo"), env!("CARGO_BIN_EXE_record"), env!("CARGO_BIN_EXE_top"), env!("CARGO_BIN_EXE_foxglove")] {
        let out = run(path, &["--help"]);
        assert!(out.status.success(), "{path}");
        let help = String::from_utf8_lossy(&out.stdout);
        for flag in ["--zenoh-config", "--mode", "--connect", "--listen", "--no-multicast-scouting"] {
            assert!(help.contains(flag), "{path} lacks {flag}");
        }
    }
}

#[test]
fn a_bad_run_name_or_file_is_refused_by_name() {
    let out = run(env!("CARGO_BIN_EXE_bridge"), &["--run", "bad/name"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad/name"));
    let out = run(env!("CARGO_BIN_EXE_record"), &["--out", "/nonexistent-dir/x.mcap"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent-dir/x.mcap"));
    let out = run(env!("CARGO_BIN_EXE_echo"), &["-c", "/nonexistent.json5"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent.json5"));
    let out = run(env!("CARGO_BIN_EXE_foxglove"), &["--host", "not-an-address", "--duration", "0"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not-an-address"), "{}", String::from_utf8_lossy(&out.stderr));
}
