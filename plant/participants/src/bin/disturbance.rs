//! `disturbance --run NAME`: the seeded wind generator as a participant of a run (see
//! [`participants::disturbance`]).

use clap::Parser;

fn main() {
    let args = participants::disturbance::Args::parse();
    bus::participant::exit(bus::msg::Role::Disturbance, participants::disturbance::run(&args));
}
