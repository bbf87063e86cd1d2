//! Telemetry, outside the real-time path: the bridge that republishes a run's iceoryx2 samples on
//! Zenoh, the MCAP recorder, and the subscriber tools.
//!
//! * [`bridge`]: the bridge's engine, iceoryx2 to Zenoh (the `bridge` binary is a thin main).
//! * [`cdr`]: CDR (XCDR1, little endian) encoding into fixed buffers, and decoding.
//! * [`schema`]: the topics, their ROS 2 types and `.msg` definitions.
//! * [`encode`]: bus samples to CDR, and CDR back to readable text.
//! * [`typehash`]: RIHS01 type hashes, the last segment of every key.
//! * [`wire`]: rmw_zenoh's key expressions and attachment.
//! * [`foxglove_ws`]: a Foxglove WebSocket protocol server, for the live view.
//! * [`zconf`]: Zenoh configuration from Zenoh's own command-line flags.
//! * [`vehicles`]: which vehicles a station tool has heard, and whether each stopped or fell silent.
//!
//! Zenoh is compiled into this crate only; no process that runs a real-time task links it.

pub mod bridge;
pub mod cdr;
pub mod encode;
pub mod foxglove_ws;
pub mod schema;
pub mod typehash;
pub mod vehicles;
pub mod wire;
pub mod zconf;

pub use realtime::signals::stop_on_signals;

/// Prints a tool's closing line (its JSON report) on stdout. A reader that went away (the
/// executive that started the tool died) is no error: the work is done, the line has nowhere to go.
pub fn print_line(line: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}").and_then(|()| out.flush());
}
