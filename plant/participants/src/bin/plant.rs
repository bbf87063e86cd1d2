//! `plant --run NAME`: the quadrotor as a participant of a run (see [`participants::plant`]).

use clap::Parser;

fn main() {
    let args = participants::plant::Args::parse();
    bus::participant::exit(bus::msg::Role::Plant, participants::plant::run(&args));
}
