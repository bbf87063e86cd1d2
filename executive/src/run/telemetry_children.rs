//! The telemetry processes of `executive run --telemetry` / `--record` / `--foxglove`: the Zenoh
//! bridge, the MCAP recorder and the Foxglove live view, started from the binaries beside the
//! executive. They are separate processes, so Zenoh never enters the executive; each prints a
//! ready line, then one JSON line of counts when the run's `stopped` event has gone through.

use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

/// Zenoh's own flags, as its tools spell them, for the telemetry processes of a run (the bridge,
/// the recorder, the Foxglove view). Zenoh never enters the executive: they are handed on.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ZenohFlags {
    /// Zenoh configuration file (JSON5); the flags below override it.
    #[arg(id = "zenoh_config", short = 'c', long = "zenoh-config", value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Zenoh mode of the bridge: peer (default), or client of a router (`-e tcp/ROUTER:7447`).
    #[arg(id = "zenoh_mode", short = 'm', long = "zenoh-mode", value_name = "MODE", value_parser = ["peer", "client"])]
    pub mode: Option<String>,
    /// Zenoh endpoint to connect to (repeatable), e.g. a router: tcp/10.0.0.1:7447.
    #[arg(id = "zenoh_connect", short = 'e', long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Zenoh endpoint the bridge listens on (repeatable; default tcp/127.0.0.1:7447).
    #[arg(id = "zenoh_listen", short = 'l', long = "listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Keep multicast scouting off even if the configuration file turns it on (it is off by
    /// default).
    #[arg(long = "no-multicast-scouting")]
    pub no_multicast_scouting: bool,
}

impl ZenohFlags {
    /// Whether any flag was given: then the bridge is set up by them alone.
    fn given(&self) -> bool {
        self.config.is_some() || self.mode.is_some() || !self.connect.is_empty() || !self.listen.is_empty()
    }

    /// The flags as the telemetry tools take them.
    fn to_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(c) = &self.config {
            a.extend(["-c".to_owned(), c.display().to_string()]);
        }
        if let Some(m) = &self.mode {
            a.extend(["-m".to_owned(), m.clone()]);
        }
        for e in &self.connect {
            a.extend(["-e".to_owned(), e.clone()]);
        }
        for l in &self.listen {
            a.extend(["-l".to_owned(), l.clone()]);
        }
        if self.no_multicast_scouting {
            a.push("--no-multicast-scouting".to_owned());
        }
        a
    }
}

/// What to start.
#[derive(Debug, Clone)]
pub struct TelemetryOptions {
    /// The loopback endpoint the bridge listens on (and the recorder connects to), where no Zenoh
    /// flag is given.
    pub endpoint: String,
    pub zenoh: ZenohFlags,
    /// Where the run's telemetry lives: `<domain>/<namespace>/**`.
    pub domain: u32,
    pub namespace: String,
    pub record: Option<PathBuf>,
    /// Port of the Foxglove WebSocket live view.
    pub foxglove_port: Option<u16>,
    /// Zenoh subscribers (besides the recorder and the Foxglove view) the bridge waits for
    /// before the run starts.
    pub wait_peers: usize,
}

impl TelemetryOptions {
    fn scope_args(&self) -> Vec<String> {
        vec!["--domain".to_owned(), self.domain.to_string(), "--namespace".to_owned(), self.namespace.clone()]
    }

    /// Where the recorder and the Foxglove view, on this machine, find the run's telemetry: the
    /// bridge itself where it listens (a wildcard address reached on loopback), else the router
    /// or peers the bridge was pointed at, with the same configuration.
    fn subscriber_args(&self) -> Vec<String> {
        let z = &self.zenoh;
        let bridge_listens = z.mode.as_deref() != Some("client") && z.config.is_none();
        let mut a = self.scope_args();
        if !z.given() {
            a.extend(["-e".to_owned(), self.endpoint.clone()]);
        } else if bridge_listens && let Some(l) = z.listen.first() {
            a.extend(["-e".to_owned(), l.replace("0.0.0.0", "127.0.0.1").replace("[::]", "[::1]")]);
        } else {
            if let Some(c) = &z.config {
                a.extend(["-c".to_owned(), c.display().to_string()]);
            }
            for e in &z.connect {
                a.extend(["-e".to_owned(), e.clone()]);
            }
        }
        a
    }
}

/// Counts the telemetry processes reported at the end.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TelemetryCounts {
    pub published: Option<u64>,
    pub dropped: Option<u64>,
    pub recorded: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub record_file: Option<String>,
    /// Samples passed to the Foxglove live view (sent on to every viewer subscribed to them).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub forwarded_to_foxglove: Option<u64>,
    /// The processes' own JSON reports.
    pub bridge: serde_json::Value,
    pub recorder: serde_json::Value,
    #[serde(skip_serializing_if = "serde_json::Value::is_null")]
    pub foxglove: serde_json::Value,
    /// Telemetry processes that died or failed, by name and how: the flight went on without them.
    pub warnings: Vec<String>,
    /// What the run gave its telemetry, per topic, where the executive knows it (see
    /// `RunOutcome::produced`).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub produced: BTreeMap<&'static str, u64>,
    /// Samples of the run the bridge neither published nor counted as dropped, per topic: still
    /// queued for it when their publishers left the run (it was that far behind), they never came.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub not_forwarded: BTreeMap<&'static str, u64>,
}

impl TelemetryCounts {
    /// Holds the bridge's counts against what the run `produced` per topic.
    pub fn account(&mut self, produced: &[(&'static str, u64)]) {
        self.produced = produced.iter().copied().collect();
        let count = |what: &str, topic: &str| self.bridge[what][topic].as_u64();
        self.not_forwarded = produced
            .iter()
            .filter_map(|&(topic, n)| Some((topic, n.saturating_sub(count("published", topic)? + count("dropped", topic)?))))
            .filter(|&(_, missing)| missing > 0)
            .collect();
    }
}

struct Reporting {
    name: &'static str,
    child: Child,
    lines: Receiver<String>,
}

fn start(dir: &Path, name: &'static str, args: &[String], ready: &str, timeout: Duration) -> Result<Reporting, String> {
    let path = dir.join(name);
    if !path.is_file() {
        return Err(format!("the `{name}` binary is not beside the executive ({}): build the workspace", path.display()));
    }
    let (child, lines) = start_ready(&path, name, args, ready, timeout)?;
    Ok(Reporting { name, child, lines })
}

/// Starts `path` with `args` (its own process group, tied to this process's life) and waits up
/// to `timeout` for it to print `ready`: the child and the rest of its standard output.
pub(super) fn start_ready(path: &Path, name: &str, args: &[String], ready: &str, timeout: Duration) -> Result<(Child, Receiver<String>), String> {
    let mut command = Command::new(path);
    command.args(args).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::inherit()).process_group(0);
    realtime::signals::die_with_parent(&mut command);
    let mut child = command
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", path.display()))?;
    let stdout = child.stdout.take().expect("stdout is piped");
    let (tx, lines) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                return;
            }
        }
    });
    let deadline = Instant::now() + timeout;
    loop {
        match lines.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(line) if line.trim() == ready => return Ok((child, lines)),
            Ok(_) => {}
            // Its stdout closed: it ended, with its error on stderr above.
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                let status = child.wait().map_or_else(|e| e.to_string(), |s| super::participants::describe(&s));
                return Err(format!("`{name}` ended before it was ready ({status}); its error is above"));
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!("`{name}` did not get ready within {timeout:?}"));
            }
        }
    }
}

/// The running telemetry processes.
pub struct Telemetry {
    bridge: Reporting,
    recorder: Option<Reporting>,
    foxglove: Option<Reporting>,
    record_file: Option<PathBuf>,
}

impl std::fmt::Debug for Telemetry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Telemetry").field("bridge", &self.bridge.child.id()).finish()
    }
}

impl Telemetry {
    /// Starts the recorder and the Foxglove view (if asked for), then the bridge, and waits until
    /// all are ready: the bridge waits for them to subscribe, so they miss nothing.
    pub fn start(dir: &Path, run: &str, opts: &TelemetryOptions) -> Result<Self, String> {
        let recorder = match &opts.record {
            Some(file) => Some(start(
                dir,
                "record",
                &[&["--out".into(), file.display().to_string()][..], &opts.subscriber_args()].concat(),
                "record: ready",
                Duration::from_secs(10),
            )?),
            None => None,
        };
        let foxglove = match opts.foxglove_port {
            Some(port) => Some(start(
                dir,
                "foxglove",
                &[&["--port".into(), port.to_string(), "--exit-after-run".into()][..], &opts.subscriber_args()].concat(),
                "foxglove: ready",
                Duration::from_secs(10),
            )?),
            None => None,
        };
        let peers = opts.wait_peers + usize::from(recorder.is_some()) + usize::from(foxglove.is_some());
        let zenoh = if opts.zenoh.given() { opts.zenoh.to_args() } else { vec!["-l".to_owned(), opts.endpoint.clone()] };
        let args = [vec!["--run".to_owned(), run.to_owned(), "--wait-for-peers".to_owned(), peers.to_string()], opts.scope_args(), zenoh].concat();
        let bridge = start(dir, "bridge", &args, "bridge: ready", Duration::from_secs(15))?;
        Ok(Self { bridge, recorder, foxglove, record_file: opts.record.clone() })
    }

    pub fn bridge_pid(&self) -> u32 {
        self.bridge.child.id()
    }

    /// Waits (bounded) for the processes to end after the run's `stopped` event, and collects
    /// their counts; a process that does not end is stopped and reported as `null`, and one that
    /// died or was stopped is named in `warnings`.
    pub fn finish(self, timeout: Duration) -> TelemetryCounts {
        let warnings = std::cell::RefCell::new(Vec::new());
        // One deadline for all: a frozen process costs the run `timeout` once, not once each.
        let deadline = Instant::now() + timeout;
        let collect = |mut r: Reporting| -> serde_json::Value {
            let mut last = serde_json::Value::Null;
            loop {
                match r.lines.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
                    Ok(line) => {
                        if let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) {
                            last = v;
                        }
                    }
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                        realtime::diag!("executive: warning: `{}` did not end within {timeout:?}; stopping it", r.name);
                        realtime::signals::signal(r.child.id(), libc::SIGINT);
                        std::thread::sleep(Duration::from_millis(500));
                        let _ = r.child.kill();
                        break;
                    }
                }
            }
            if let Ok(status) = r.child.wait()
                && !status.success()
            {
                warnings.borrow_mut().push(format!("`{}` {}", r.name, super::participants::describe(&status)));
            }
            last
        };
        // A bridge that died sends no `stopped` event: the processes downstream of it are told to
        // stop at once (the recorder still closes its file) rather than waited for.
        let mut bridge_child = self.bridge;
        if matches!(bridge_child.child.try_wait(), Ok(Some(status)) if !status.success()) {
            for r in self.recorder.iter().chain(&self.foxglove) {
                realtime::signals::signal(r.child.id(), libc::SIGINT);
            }
        }
        let recorder = self.recorder.map(collect).unwrap_or(serde_json::Value::Null);
        let foxglove = self.foxglove.map(collect).unwrap_or(serde_json::Value::Null);
        let bridge = collect(bridge_child);
        TelemetryCounts {
            published: bridge["published_total"].as_u64(),
            dropped: bridge["dropped_total"].as_u64(),
            recorded: recorder["recorded_total"].as_u64(),
            record_file: self.record_file.map(|f| f.display().to_string()),
            forwarded_to_foxglove: foxglove["forwarded_total"].as_u64(),
            bridge,
            recorder,
            foxglove,
            warnings: warnings.into_inner(),
            produced: BTreeMap::new(),
            not_forwarded: BTreeMap::new(),
        }
    }
}
