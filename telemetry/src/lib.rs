//! Telemetry, outside the real-time path: the bridge that republishes a run's iceoryx2 samples on
//! Zenoh, the MCAP recorder, and the subscriber tools.
//!
//! * [`cdr`]: CDR (XCDR1, little endian) encoding into fixed buffers, and decoding.
//! * [`schema`]: the topics, their ROS 2 types and `.msg` definitions.
//! * [`encode`]: bus samples to CDR, and CDR back to readable text.
//! * [`typehash`]: RIHS01 type hashes, the last segment of every key.
//! * [`wire`]: rmw_zenoh's key expressions and attachment.
//! * [`foxglove_ws`]: a Foxglove WebSocket protocol server, for the live view.
//! * [`zconf`]: Zenoh configuration from Zenoh's own command-line flags.
//!
//! Zenoh is compiled into this crate only; no process that runs a real-time task links it.

pub mod cdr;
pub mod encode;
pub mod foxglove_ws;
pub mod schema;
pub mod typehash;
pub mod wire;
pub mod zconf;

/// A flag that SIGINT and SIGTERM raise, for the tools' loops to poll. Handlers are installed
/// explicitly, so the tools stop cleanly even where they were started with SIGINT ignored (a
/// background job of a non-interactive shell inherits it so).
pub fn stop_on_signals() -> Result<std::sync::Arc<std::sync::atomic::AtomicBool>, String> {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for s in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(s, stop.clone()).map_err(|e| format!("cannot handle signals: {e}"))?;
    }
    Ok(stop)
}
