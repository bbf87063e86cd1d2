//! What one port operation costs, in one thread (no hop): a receive that finds nothing, and a
//! send received by one and by four subscribers. A lockstep tick is a handful of these on each
//! side of the hand-off, so they bound how fast lockstep can go.

use bus::msg::PlantStateMsg;
use bus::port::send;
use bus::{Bus, RunId, Topic};
use criterion::{Criterion, criterion_group, criterion_main};

fn ports(c: &mut Criterion) {
    let run = RunId::new(&format!("bench-ports-{}", std::process::id())).unwrap();
    let bus = Bus::new(&run, "bench").unwrap();
    let states = bus.publisher::<PlantStateMsg>(Topic::PlantState).unwrap();
    let readers: Vec<_> = (0..4).map(|_| bus.subscriber::<PlantStateMsg>(Topic::PlantState).unwrap()).collect();
    let mut cycle = 0;
    c.bench_function("receive, nothing queued", |b| b.iter(|| readers[0].receive().unwrap().is_none()));
    drop(readers);
    for subscribers in [1, 4] {
        let readers: Vec<_> = (0..subscribers).map(|_| bus.subscriber::<PlantStateMsg>(Topic::PlantState).unwrap()).collect();
        c.bench_function(&format!("send PlantState, received by {subscribers} subscriber(s)"), |b| {
            b.iter(|| {
                cycle += 1;
                send(&states, PlantStateMsg { cycle, ..Default::default() });
                readers.iter().all(|r| r.receive().unwrap().is_some())
            })
        });
    }
}

criterion_group!(benches, ports);
criterion_main!(benches);
