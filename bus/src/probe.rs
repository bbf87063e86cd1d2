//! The raw round trip between two processes over this bus, measured beside a run, so that a
//! lockstep tick (which is one such round trip plus the work of both sides) can be stated as a
//! multiple of what this machine's shared memory allows, and not as a figure from another VM.
//!
//! One side [`answer_pings`]: it answers each [`PlantStateMsg`] with a [`RotorCommandMsg`] of the
//! same cycle, the messages and the services a lockstep tick uses, under a run name of its own.
//! The other side [`time_round_trips`]. Both busy-poll (`receive()` in a loop), as
//! `bus/benches/hop.rs` does, so the figure is the transport's and not a scheduler's wake-up.

use crate::msg::{PlantStateMsg, RotorCommandMsg};
use crate::port::{Bus, BusError, RunId, send};
use crate::topic::Topic;
use realtime::time::now_ns;
use std::time::Duration;

/// The ping that tells the answering side to leave.
const LEAVE: u64 = u64::MAX;

/// Why a round trip could not be measured.
#[derive(Debug, thiserror::Error)]
pub enum ProbeError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("no answer to ping {cycle} within {waited_ms} ms")]
    NoAnswer { cycle: u64, waited_ms: u64 },
}

/// Answers pings on run `run` until told to leave, or until no ping has come for `silence`
/// (the measuring side is gone). Returns the pings answered.
pub fn answer_pings(run: &RunId, silence: Duration) -> Result<u64, BusError> {
    let bus = Bus::new(run, "echo")?;
    let pings = bus.subscriber::<PlantStateMsg>(Topic::PlantState)?;
    let answers = bus.publisher::<RotorCommandMsg>(Topic::RotorCommand)?;
    let silence_ns = silence.as_nanos() as u64;
    let (mut answered, mut last_ping_ns, mut polls) = (0u64, now_ns(), 0u32);
    loop {
        if let Ok(Some(ping)) = pings.receive() {
            if ping.cycle == LEAVE {
                return Ok(answered);
            }
            send(&answers, RotorCommandMsg { cycle: ping.cycle, ..Default::default() });
            answered += 1;
            last_ping_ns = now_ns();
            continue;
        }
        polls = polls.wrapping_add(1);
        if polls % 1024 == 0 && now_ns() - last_ping_ns > silence_ns {
            return Ok(answered);
        }
        std::hint::spin_loop();
    }
}

/// Round trips measured against a process that [`answer_pings`] on `run`: `warm_up` untimed, then
/// `samples` timed, each from the ping's send to its answer's arrival (ns, in order). Waits up to
/// `first_answer` for the other side to come up; later answers get 100 ms each. Tells the other
/// side to leave at the end, whatever the outcome.
pub fn time_round_trips(run: &RunId, warm_up: u32, samples: u32, first_answer: Duration) -> Result<Vec<u64>, ProbeError> {
    let bus = Bus::new(run, "ping")?;
    let pings = bus.publisher::<PlantStateMsg>(Topic::PlantState)?;
    let answers = bus.subscriber::<RotorCommandMsg>(Topic::RotorCommand)?;
    let result = (|| {
        // The first ping is repeated until answered: the other side may not have subscribed yet.
        let started = now_ns();
        while !ping_once(&pings, &answers, 0, Duration::from_millis(5))? {
            let waited_ns = now_ns() - started;
            if waited_ns > first_answer.as_nanos() as u64 {
                return Err(ProbeError::NoAnswer { cycle: 0, waited_ms: waited_ns / 1_000_000 });
            }
        }
        let mut times = Vec::with_capacity(samples as usize);
        for cycle in 1..=u64::from(warm_up + samples) {
            let sent = now_ns();
            if !ping_once(&pings, &answers, cycle, Duration::from_millis(100))? {
                return Err(ProbeError::NoAnswer { cycle, waited_ms: 100 });
            }
            if cycle > u64::from(warm_up) {
                times.push(now_ns() - sent);
            }
        }
        Ok(times)
    })();
    send(&pings, PlantStateMsg { cycle: LEAVE, ..Default::default() });
    result
}

/// Sends ping `cycle` and polls for its answer, up to `timeout`; true if it came.
fn ping_once(pings: &crate::port::Pub<PlantStateMsg>, answers: &crate::port::Sub<RotorCommandMsg>, cycle: u64, timeout: Duration) -> Result<bool, ProbeError> {
    send(pings, PlantStateMsg { cycle, ..Default::default() });
    let give_up = now_ns() + timeout.as_nanos() as u64;
    let mut polls = 0u32;
    loop {
        while let Ok(Some(answer)) = answers.receive() {
            if answer.cycle == cycle {
                return Ok(true);
            }
        }
        polls = polls.wrapping_add(1);
        if polls % 256 == 0 && now_ns() > give_up {
            return Ok(false);
        }
        std::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_round_trip_to_a_thread_is_timed_and_the_answering_side_leaves_when_told() {
        let run = RunId::new(&format!("probe-test-{}", std::process::id())).unwrap();
        let echo = {
            let run = run.clone();
            std::thread::spawn(move || answer_pings(&run, Duration::from_secs(10)).unwrap())
        };
        let times = time_round_trips(&run, 10, 100, Duration::from_secs(10)).unwrap();
        assert_eq!(times.len(), 100);
        assert!(times.iter().all(|&t| t > 0));
        // The first ping (cycle 0, possibly sent more than once), the warm-up and the timed ones.
        assert!(echo.join().unwrap() >= 111);
    }

    #[test]
    fn no_answering_side_is_an_error_that_says_how_long_it_waited() {
        let run = RunId::new(&format!("probe-none-{}", std::process::id())).unwrap();
        let e = time_round_trips(&run, 0, 1, Duration::from_millis(50)).unwrap_err();
        assert!(matches!(e, ProbeError::NoAnswer { cycle: 0, waited_ms } if waited_ms >= 50), "{e}");
    }
}
