//! Helpers for the end-to-end tests: the workspace's binaries, one test at a time on the machine,
//! a fresh run name and folder per test, the Python and Node.js clients ([`provision`]), waits for
//! what a test needs (a process, an iceoryx2 node, a run's flight reaching a cycle) rather than
//! sleeps, and root-only tests that say when they skipped.

pub mod provision;

use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The directory of the workspace's binaries (`target/<profile>`), next to this test's `deps/`.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent().and_then(Path::parent).expect("target/<profile>/deps/<test>").to_path_buf()
}

/// Path of a workspace binary; panics with the command to build it if it is missing.
pub fn bin(name: &str) -> PathBuf {
    let path = bin_dir().join(name);
    assert!(path.is_file(), "{} is missing: run `cargo build --workspace` (cargo test --workspace builds it)", path.display());
    path
}

/// The machine, held by one test at a time: see [`exclusive`].
#[derive(Debug)]
pub struct Machine {
    _lock: std::fs::File,
}

/// The file whose lock [`exclusive`] takes: `<target>/system-tests-machine.lock`, one per target
/// directory, so that debug and release test binaries keep apart too.
pub fn machine_lock_path() -> PathBuf {
    bin_dir().parent().expect("target/<profile> has a parent").join("system-tests-machine.lock")
}

/// These tests start several processes, some SCHED_FIFO, and measure timing: they run one at a
/// time, never beside each other, whichever runner starts them. The guard holds an exclusive
/// `flock(2)` on [`machine_lock_path`] until it drops. Each call opens the file afresh: a flock
/// belongs to an open file description, so two of them conflict whether they are in two
/// processes (cargo-nextest's process per test, test binaries started side by side) or in two
/// threads of one (libtest's threads); see the `machine_lock` tests below. The kernel lets go of
/// it when its process dies, however it dies.
pub fn exclusive() -> Machine {
    use std::os::fd::AsRawFd;
    let path = machine_lock_path();
    // Read-only where it exists and this user may not write it (a lock taken by root first):
    // flock needs no write access.
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .or_else(|_| std::fs::File::open(&path))
        .unwrap_or_else(|e| panic!("cannot open the machine lock {}: {e}", path.display()));
    loop {
        // SAFETY: flock on a descriptor `file` owns, open for the call's duration.
        #[allow(unsafe_code)]
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX) };
        if rc == 0 {
            return Machine { _lock: file };
        }
        let e = std::io::Error::last_os_error();
        assert_eq!(e.kind(), std::io::ErrorKind::Interrupted, "cannot lock {}: {e}", path.display());
    }
}

/// A run name no other test (or test process) uses.
pub fn run_name(test: &str) -> String {
    format!("t{}-{test}", std::process::id())
}

/// A fresh folder under the target directory.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = bin_dir().join("system-tests").join(format!("{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Configuration for the real-time runs of tests that are not about the failsafe: this VM's
/// stalls (a state 20 ms stale, 50 missed releases in a row) can trip it and end a run in
/// failsafe, exit 4. Disabled, it still checks and counts (`would_have_tripped`), never acts.
/// The failsafe itself is tested in `failures.rs`.
pub const FAILSAFE_OFF: &str = "[failsafe]\nenabled = false\n";

/// Writes `toml` to a fresh configuration file for test `name`; returns its path.
pub fn config_file(name: &str, toml: &str) -> String {
    let path = temp_dir(name).join("config.toml");
    std::fs::write(&path, toml).expect("config written");
    path.to_str().expect("a UTF-8 path").to_owned()
}

/// Why a run did not succeed: its exit code, stderr, and (with `--json`) the report's
/// `aborted` and `failsafe`, which a summary printed to stdout would otherwise hide.
pub fn failure(out: &Output) -> String {
    let report: Value = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    format!("exit {:?}: {} aborted={} failsafe={}", out.status.code(), stderr(out), report["aborted"], report["failsafe"])
}

/// A command for a process the test starts: it gets SIGTERM from the kernel when the test's
/// thread ends, however it ends (a failed assertion, the test binary killed), so nothing a test
/// starts outlives it. Each test runs on a thread of its own.
pub fn started(program: impl AsRef<std::ffi::OsStr>) -> Command {
    let mut cmd = Command::new(program);
    realtime::signals::die_with_parent(&mut cmd);
    cmd
}

/// Runs `executive` with `args` to completion.
pub fn executive(args: &[&str]) -> Output {
    started(bin("executive")).args(args).output().expect("executive starts")
}

/// Runs the example program `name` (`executive/examples/NAME.rs`, built beside the binaries by
/// `cargo test --workspace`) with `args` to completion.
pub fn example(name: &str, args: &[&str]) -> Output {
    let path = bin_dir().join("examples").join(name);
    assert!(path.is_file(), "{} is missing: run `cargo build --workspace --examples` (cargo test --workspace builds it)", path.display());
    started(path).args(args).output().expect("the example starts")
}

/// Starts `executive` with `args` in the background, stdout captured.
pub fn spawn_executive(args: &[&str]) -> Child {
    started(bin("executive"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("executive starts")
}

/// Waits for `child` up to `timeout`; kills it and panics if it does not end. Its piped output
/// is read meanwhile, so a report longer than a pipe's buffer cannot block it.
pub fn wait_for(mut child: Child, timeout: Duration) -> (Output, Duration) {
    use std::io::Read;
    fn drain(pipe: Option<impl Read + Send + 'static>) -> std::thread::JoinHandle<Vec<u8>> {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut bytes);
            }
            bytes
        })
    }
    let started = Instant::now();
    let (stdout, stderr) = (drain(child.stdout.take()), drain(child.stderr.take()));
    let status = loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            break status;
        }
        if started.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            panic!("did not end within {timeout:?}; stderr: {}", String::from_utf8_lossy(&stderr.join().unwrap_or_default()));
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let took = started.elapsed();
    let output = Output { status, stdout: stdout.join().expect("stdout"), stderr: stderr.join().expect("stderr") };
    (output, took)
}

/// The one JSON object on stdout.
pub fn json(out: &Output) -> Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!("stdout is not one JSON object ({e}); stderr: {}", String::from_utf8_lossy(&out.stderr))
    })
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Pids of the processes whose command line has `--run <run>` and whose name is `name`.
pub fn pids_of(name: &str, run: &str) -> Vec<u32> {
    pids_with(name, "--run", run)
}

/// Waits until `name` of run `run` is running; returns its pid.
pub fn await_process(name: &str, run: &str, timeout: Duration) -> u32 {
    let started = Instant::now();
    loop {
        if let Some(pid) = pids_of(name, run).first() {
            return *pid;
        }
        assert!(started.elapsed() < timeout, "{name} of run {run} did not start within {timeout:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Sends `signal` to `pid`.
pub fn signal(pid: u32, signal: &str) {
    let status = Command::new("kill").args([&format!("-{signal}"), &pid.to_string()]).status().expect("kill runs");
    assert!(status.success(), "kill -{signal} {pid}");
}

/// A number from a JSON value.
pub fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The bare sleep loop's wake-up latency on this machine now, from a 2 s `executive baseline`:
/// its p99 (µs) and the fraction of its wake-ups past the deadline. Timing tests measure one
/// before and after their run and bound the run by the worse.
pub fn bare_loop_baseline() -> (f64, f64) {
    let out = executive(&["baseline", "--duration", "2", "--json"]);
    assert!(out.status.success(), "{}", failure(&out));
    let b = json(&out);
    (num(&b["latency_us"]["p99"]), num(&b["over_deadline"]) / num(&b["cycles"]))
}

/// Pids of the processes named `name` whose command line has `flag` followed by `value`.
pub fn pids_with(name: &str, flag: &str, value: &str) -> Vec<u32> {
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else { continue };
        let args: Vec<String> = cmdline.split(|b| *b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
        let is_name = args.first().is_some_and(|a| Path::new(a).file_name().is_some_and(|f| f == name));
        if is_name && args.windows(2).any(|w| w[0] == flag && w[1] == value) {
            pids.push(pid);
        }
    }
    pids
}

/// The iceoryx2 node directories of this user whose name mentions `run` (what a dead node leaves
/// behind until someone cleans it up).
pub fn iceoryx_nodes_of(run: &str) -> Vec<String> {
    // SAFETY: geteuid has no preconditions.
    #[allow(unsafe_code)]
    let uid = unsafe { libc::geteuid() };
    let dir = format!("/tmp/quadexec-{uid}/iceoryx2/nodes");
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        for file in std::fs::read_dir(entry.path()).into_iter().flatten().flatten() {
            if std::fs::read_to_string(file.path()).is_ok_and(|t| t.contains(run)) {
                found.push(entry.file_name().to_string_lossy().into_owned());
                break;
            }
        }
    }
    found
}

/// Whether the tests run as root (CI does; a test that needs root says it skipped otherwise).
pub fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    #[allow(unsafe_code)]
    let uid = unsafe { libc::geteuid() };
    uid == 0
}

/// Set to `1` (`.ci/run` does), every root-only test must run: one that would skip fails instead.
pub const REQUIRE_ROOT_VAR: &str = "QUADEXEC_REQUIRE_ROOT";

/// For a test that needs root: true as root. Otherwise, with `QUADEXEC_REQUIRE_ROOT=1` it panics
/// naming `need`; without, it says the test skipped where a plain `cargo test` shows it (see
/// [`skipped`]) and returns false, and the test returns.
pub fn require_root(need: &str) -> bool {
    require(is_root(), "not root", &format!("needs root: {need}"))
}

/// The same for what else a root-only test needs (`have`: whether this machine has it; `lacking`:
/// what it lacks, for the line): a skip that `QUADEXEC_REQUIRE_ROOT=1` makes a failure.
pub fn require(have: bool, lacking: &str, need: &str) -> bool {
    if have {
        return true;
    }
    let test = current_test();
    if std::env::var(REQUIRE_ROOT_VAR).is_ok_and(|v| v == "1") {
        panic!("{test} {need}, and {REQUIRE_ROOT_VAR}=1 is set: it must run, not skip ({lacking})");
    }
    skipped(&format!("SKIPPED ({lacking}): {test}: {need} (set {REQUIRE_ROOT_VAR}=1 to make this a failure)"));
    false
}

/// `<test binary>::<test>` of the running test: libtest names each test's thread after it.
pub fn current_test() -> String {
    let exe = std::env::current_exe().ok();
    let binary = exe.as_ref().and_then(|e| e.file_stem()).map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    // cargo names a test executable `<test>-<hash>`.
    let binary = binary.rsplit_once('-').map_or(binary.as_str(), |(name, _)| name).to_owned();
    let thread = std::thread::current();
    format!("{binary}::{}", thread.name().unwrap_or("?"))
}

/// Writes `line` to the process's stderr itself: libtest captures `print!` and `eprint!` output
/// (shown only for a failing test or with `--nocapture`), not writes to the stderr handle, so a
/// plain `cargo test` run shows this line among its results.
pub fn skipped(line: &str) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_all(format!("{line}\n").as_bytes());
    let _ = err.flush();
}

/// Waits until `done` holds, polling every 10 ms; panics with `what` if it does not within
/// `timeout`.
pub fn await_true(what: &str, timeout: Duration, mut done: impl FnMut() -> bool) {
    let started = Instant::now();
    while !done() {
        assert!(started.elapsed() < timeout, "{what}: not within {timeout:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Waits until run `run` has a live iceoryx2 node of `role` (of process `pid`, if given), as the
/// executive's own checks see nodes ([`bus::Bus::live_nodes_of_run`]); returns its pid.
pub fn await_node(run: &str, role: &str, pid: Option<u32>, timeout: Duration) -> u32 {
    let id = bus::RunId::new(run).expect("a valid run name");
    let mut found = 0;
    await_true(&format!("a live `{role}` node of run {run} (pid {pid:?})"), timeout, || {
        let node = bus::Bus::live_nodes_of_run(&id).into_iter().find(|(r, p)| r == role && pid.is_none_or(|want| *p == want));
        found = node.as_ref().map_or(0, |(_, p)| *p);
        node.is_some()
    });
    found
}

/// A test's view of a run in flight: the plant's states as iceoryx2 delivers them, read by a node
/// `<run>/test-watch` of the test process. The run has no dealings with it (nothing of the run
/// looks up a node of that role, its queue drops what it does not read), but it is a live node of
/// the run name: drop it before a run of the same name starts, or before checking that no node
/// of the run is left. Open it once the run's plant exists, so the plant's publisher connects to
/// it before the flight (as [`bus::port::connect`] does), not in its cycle.
#[derive(Debug)]
pub struct RunWatch {
    // Declared before the node: dropped first.
    states: bus::port::Sub<bus::msg::PlantStateMsg>,
    _node: bus::Bus,
    run: String,
    cycle: Option<u64>,
}

impl RunWatch {
    pub fn open(run: &str) -> Self {
        let node = bus::Bus::new(&bus::RunId::new(run).expect("a valid run name"), "test-watch").expect("the test's watch node");
        let states = node.subscriber(bus::Topic::PlantState).expect("the test's watch subscribes to the plant's states");
        Self { states, _node: node, run: run.to_owned(), cycle: None }
    }

    /// The cycle of the newest state the plant has published so far, if any.
    pub fn cycle(&mut self) -> Option<u64> {
        if let Some(s) = bus::port::latest(&self.states) {
            self.cycle = Some(s.cycle);
        }
        self.cycle
    }

    /// Waits until the plant has published the state of `cycle` or a later one (at the 1 kHz
    /// tick, `cycle` ms of flight); returns the newest cycle.
    pub fn await_cycle(&mut self, cycle: u64, timeout: Duration) -> u64 {
        let started = Instant::now();
        loop {
            match self.cycle() {
                Some(c) if c >= cycle => return c,
                newest => assert!(started.elapsed() < timeout, "run {}: no state of cycle {cycle} or later within {timeout:?} (newest: {newest:?})", self.run),
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

#[cfg(test)]
mod machine_lock {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn two_guards_never_overlap_between_threads() {
        let inside = Arc::new(AtomicUsize::new(0));
        let entered = Arc::new(AtomicUsize::new(0));
        let threads: Vec<_> = (0..4)
            .map(|_| {
                let (inside, entered) = (inside.clone(), entered.clone());
                std::thread::spawn(move || {
                    for _ in 0..10 {
                        let _machine = exclusive();
                        assert_eq!(inside.fetch_add(1, Ordering::SeqCst), 0, "another guard was held");
                        entered.fetch_add(1, Ordering::SeqCst);
                        // Hold it a while, so that the others try meanwhile.
                        std::thread::sleep(Duration::from_millis(5));
                        assert_eq!(inside.fetch_sub(1, Ordering::SeqCst), 1, "another guard was taken meanwhile");
                    }
                })
            })
            .collect();
        for t in threads {
            t.join().expect("no overlap");
        }
        assert_eq!(entered.load(Ordering::SeqCst), 40);
    }

    /// `flock -n FILE true` from util-linux: whether another process could take the lock now.
    fn another_process_may_lock() -> bool {
        let status = Command::new("flock").args(["--nonblock", "--conflict-exit-code", "75"]).arg(machine_lock_path()).arg("true").status().expect("flock (util-linux) runs");
        assert!(matches!(status.code(), Some(0 | 75)), "flock: {status}");
        status.code() == Some(0)
    }

    #[test]
    fn a_guard_keeps_other_processes_out_until_it_drops() {
        // The lock is the machine's: wait for any test binary that holds it now.
        let machine = exclusive();
        assert!(!another_process_may_lock(), "another process took the machine while a guard was held");
        drop(machine);
        // Another test thread of this binary may take it the moment it is free: wait for that one.
        let started = Instant::now();
        while !another_process_may_lock() {
            assert!(started.elapsed() < Duration::from_secs(60), "the machine lock is not free 60 s after the guard dropped");
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}
