//! `analyse` on 30 000 releases (an i.i.d. series with a GPD tail, shape 0.1): the whole pipeline,
//! fit, profile intervals, checks with their bootstraps, stability table and validation. Target:
//! well under 50 ms, so that a bench run can report its tail at the end.

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use timing_tail::{Gpd, Input, Options, analyse};

fn series(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let body = Gpd { scale: 40.0, shape: 0.1 };
    (0..n).map(|_| 200.0 + body.isf(1.0 - rng.random::<f64>())).collect()
}

fn bench(c: &mut Criterion) {
    let s = series(30_000, 1);
    let options = Options::default();
    c.bench_function("analyse 30 000 releases", |b| {
        b.iter(|| analyse(Input::Series(&s), 3.6e6, 1000.0, &[2000.0], &options).expect("a report"))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
