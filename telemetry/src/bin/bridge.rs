//! `bridge --run NAME`: republishes a run's iceoryx2 samples on Zenoh (see [`telemetry::bridge`]).

use clap::Parser;

#[derive(Debug, Parser)]
#[command(name = "bridge", about = "Republish a run's telemetry from iceoryx2 on Zenoh (CDR, ROS 2 types, rmw_zenoh keys)")]
struct Args {
    #[command(flatten)]
    options: telemetry::bridge::Options,
}

fn main() {
    let args = Args::parse();
    let result = telemetry::stop_on_signals().and_then(|stop| telemetry::bridge::run(&args.options, &stop));
    match result {
        Ok(report) => telemetry::print_line(&report.to_string()),
        Err(e) => {
            realtime::diag!("bridge: error: {e}");
            std::process::exit(1);
        }
    }
}
