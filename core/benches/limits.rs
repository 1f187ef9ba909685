//! What a declared limit costs one J + dJ/dθ evaluation of the study's objective (40 steps,
//! n_b = 100, 2 states, 1 control, the GP at n = 160 and 640): the same evaluation without
//! limits, with a speed limit |v| <= 4 (one erfc and its derivatives per step, the penalty's
//! gradient through the state's parameter Jacobians) and with limits on both entries.
//! `cargo bench -p pilco-core --bench limits`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use pilco_core::gp::GpConfig;
use pilco_core::predict::synthetic::{dynamics, policy};
use pilco_core::predict::{Layout, Objective, Options, Penalty, StateLimit, Threads};
use std::hint::black_box;

#[allow(dead_code)] // not every bench uses every fixture
mod common;
use common::study_task;

fn limits(c: &mut Criterion) {
    let mut g = c.benchmark_group("objective_limits_H40_nb100");
    g.sample_size(10);
    let (mut pol, p) = policy(100, 1);
    let (mut cost, m0, s0) = study_task();
    let speed = StateLimit {
        entry: 1,
        lower: Some(-4.0),
        upper: Some(4.0),
        risk: 0.05,
    };
    let track = StateLimit {
        entry: 0,
        lower: Some(-0.5),
        upper: Some(5.5),
        risk: 0.05,
    };
    for n in [160usize, 640] {
        let dyn_ = dynamics(
            n,
            7,
            0.002,
            &GpConfig {
                sparse_above: 0,
                ..GpConfig::default()
            },
        );
        for (label, lims) in [
            ("none", vec![]),
            ("speed", vec![speed.clone()]),
            ("speed+track", vec![speed.clone(), track.clone()]),
        ] {
            let opts = Options {
                gamma: 1.0,
                risk: 0.0,
                penalty: (!lims.is_empty()).then(|| {
                    let mut pen = Penalty::new(lims, 40, 20.0);
                    pen.lambda
                        .iter_mut()
                        .for_each(|l| l.iter_mut().for_each(|x| *x = 1.0));
                    pen
                }),
            };
            g.bench_with_input(BenchmarkId::new(label, n), &n, |b, _| {
                b.iter(|| {
                    black_box(
                        Objective {
                            m0: &m0,
                            s0: &s0,
                            layout: &Layout::plain(2, 1),
                            dynamics: &dyn_,
                            policy: &mut pol,
                            cost: &mut cost,
                            horizon: 40,
                            options: opts.clone(),
                        }
                        .eval(&p, true, Threads::One)
                        .unwrap()
                        .objective(),
                    )
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, limits);
criterion_main!(benches);
