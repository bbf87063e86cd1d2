//! One-hop latency of the bus types over iceoryx2: a ping-pong between two nodes of one run,
//! both sides busy-polling `receive()`; one hop is half the round trip. Compare it with the
//! sensor-to-actuator latency `executive run` reports, which adds the schedule's phasing.

use bus::msg::{PlantStateMsg, RotorCommandMsg};
use bus::port::send;
use bus::{Bus, RunId, Topic};
use criterion::{Criterion, criterion_group, criterion_main};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

fn hop(c: &mut Criterion) {
    let run = RunId::new(&format!("bench-hop-{}", std::process::id())).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let ready = Arc::new(Barrier::new(2));
    // The echo side plays the plant: it answers every state with a rotor command.
    let echo = {
        let (run, stop, ready) = (run.clone(), stop.clone(), ready.clone());
        std::thread::spawn(move || {
            let bus = Bus::new(&run, "echo").unwrap();
            let states = bus.subscriber::<PlantStateMsg>(Topic::PlantState).unwrap();
            let commands = bus.publisher::<RotorCommandMsg>(Topic::RotorCommand).unwrap();
            ready.wait();
            while !stop.load(Ordering::Relaxed) {
                if let Ok(Some(s)) = states.receive() {
                    send(&commands, RotorCommandMsg { cycle: s.cycle, ..Default::default() });
                }
            }
        })
    };
    let bus = Bus::new(&run, "ping").unwrap();
    let states = bus.publisher::<PlantStateMsg>(Topic::PlantState).unwrap();
    let commands = bus.subscriber::<RotorCommandMsg>(Topic::RotorCommand).unwrap();
    ready.wait();
    std::thread::sleep(Duration::from_millis(50));
    let mut cycle = 0u64;
    c.bench_function("iceoryx2 round trip: PlantState -> RotorCommand (two hops)", |b| {
        b.iter_custom(|iters| {
            let started = Instant::now();
            for _ in 0..iters {
                cycle += 1;
                send(&states, PlantStateMsg { cycle, ..Default::default() });
                loop {
                    if let Ok(Some(c)) = commands.receive()
                        && c.cycle == cycle
                    {
                        break;
                    }
                    std::hint::spin_loop();
                }
            }
            started.elapsed()
        })
    });
    stop.store(true, Ordering::Relaxed);
    echo.join().unwrap();
}

criterion_group!(benches, hop);
criterion_main!(benches);
