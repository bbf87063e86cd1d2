//! The participant binaries on their own: arguments, and the clear error when no run exists.

use std::process::Command;
use std::time::{Duration, Instant};

fn run(bin: &str, args: &[&str]) -> std::process::Output {
    let path = match bin {
        "plant" => env!("CARGO_BIN_EXE_plant"),
        _ => env!("CARGO_BIN_EXE_disturbance"),
    };
    Command::new(path).args(args).output().expect("binary starts")
}

#[test]
fn both_explain_themselves() {
    for bin in ["plant", "disturbance"] {
        let out = run(bin, &["--help"]);
        assert!(out.status.success());
        assert!(String::from_utf8_lossy(&out.stdout).contains("--run"), "{bin}");
    }
}

#[test]
fn a_bad_run_name_is_refused_by_name() {
    for bin in ["plant", "disturbance"] {
        let out = run(bin, &["--run", "no/slashes", "--wait", "0"]);
        assert_eq!(out.status.code(), Some(1), "{bin}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("no/slashes"), "{bin}");
    }
}

#[test]
fn without_an_executive_they_give_up_after_the_wait_and_say_why() {
    for bin in ["plant", "disturbance"] {
        let started = Instant::now();
        let name = format!("nobody-{}-{bin}", std::process::id());
        let out = run(bin, &["--run", &name, "--wait", "0.3"]);
        assert_eq!(out.status.code(), Some(1), "{bin}");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains("no run spec") && e.contains(&name), "{bin}: {e}");
        assert!(started.elapsed() < Duration::from_secs(10));
    }
}
