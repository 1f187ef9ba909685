//! The shield's cost per step (`host/src/study/shield.rs`): adding a transition to its running
//! least squares, and checking a control (the refit after an added transition included, as in
//! an episode: one 4×4 Cholesky, then up to 2 backups × 40 steps of the linear model), for a
//! plant of 2 state entries and 1 control with one hard limit — the car's shape.
//!
//!     cargo bench -p pilco-tests --bench shield

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use pilco_core::predict::synthetic::zoh;
use pilco_host::study::shield::{HardLimit, Shield};

fn shield() -> Shield {
    let hard = vec![HardLimit {
        entry: 0,
        lower: -1.0,
        upper: 6.0,
    }];
    let mut s = Shield::new(2, &[-4.0], &[4.0], hard, 40).expect("a limit");
    let mut rng = pilco_gauss::rng::Rng::new(5);
    for _ in 0..400 {
        let x = [rng.range(0.0, 5.0), rng.range(-3.0, 3.0)];
        let u = rng.range(-4.0, 4.0);
        s.add(&x, &[u], &zoh(x, u));
    }
    s
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("shield");
    let mut s = shield();
    g.bench_function("add a transition", |b| {
        b.iter(|| {
            s.add(
                black_box(&[2.0, 1.0]),
                black_box(&[0.5]),
                black_box(&[2.1, 1.1]),
            )
        })
    });
    let mut s = shield();
    // far from the bounds (kept after one backup's look-ahead) and near the wall (replaced:
    // every backup looked ahead), each after a new transition, as in an episode
    for (name, x, u) in [
        ("check, room", [2.5, 0.0], 4.0),
        ("check, near the wall", [5.0, 3.0], 4.0),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                s.add(&[2.0, 1.0], &[0.5], &zoh([2.0, 1.0], 0.5));
                black_box(s.replacement(black_box(&x), black_box(&[u])))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
