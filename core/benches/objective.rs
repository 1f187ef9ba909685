//! One J + dJ/dθ evaluation of the study's objective (40 steps, n_b = 100, 2 states, 1 control)
//! at n = 40, 160, 320, 640 training points, full and sparse GP, and GP training at the same
//! sizes. Native policy and cost (the plugin overhead is measured in pilco-tests'
//! plugin_calls bench). `cargo bench -p pilco-core --bench objective`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use pilco_core::gp::{GpConfig, fit};
use pilco_core::predict::synthetic::{dynamics, policy, transitions};
use pilco_core::predict::{Layout, NativeSaturating, value};
use pilco_gauss::{DMatrix, DVector};
use std::hint::black_box;

fn objective(c: &mut Criterion) {
    let mut g = c.benchmark_group("objective_J_dJ_H40_nb100");
    g.sample_size(10);
    let (mut pol, p) = policy(100, 1);
    let mut cost = NativeSaturating {
        z: DVector::from_vec(vec![5.0, 0.0]),
        w: DMatrix::identity(2, 2),
    };
    let (m0, s0) = (
        DVector::from_vec(vec![0.0, 0.0]),
        DMatrix::identity(2, 2) * 1e-4,
    );
    for n in [40usize, 160, 320, 640] {
        for (label, sparse) in [("full", 0usize), ("sparse200", 200)] {
            if sparse > 0 && n <= 200 {
                continue;
            }
            let cfg = GpConfig {
                sparse_above: sparse,
                inducing: 200,
                ..GpConfig::default()
            };
            let dyn_ = dynamics(n, 7, 0.002, &cfg);
            g.bench_with_input(BenchmarkId::new(label, n), &n, |b, _| {
                b.iter(|| {
                    black_box(
                        value(
                            &p,
                            &m0,
                            &s0,
                            &Layout::plain(2, 1),
                            &dyn_,
                            &mut pol,
                            &mut cost,
                            40,
                            1.0,
                            true,
                        )
                        .unwrap()
                        .j,
                    )
                })
            });
        }
    }
    g.finish();
}

fn training(c: &mut Criterion) {
    let mut g = c.benchmark_group("gp_training_cold");
    g.sample_size(10);
    for n in [40usize, 160, 320, 640] {
        let (x, y) = transitions(n, 3, 0.002);
        let cfg = GpConfig {
            sparse_above: 0,
            ..GpConfig::default()
        };
        g.bench_with_input(BenchmarkId::new("full", n), &n, |b, _| {
            b.iter(|| black_box(fit(&x, &y, None, &cfg).unwrap().1.nlml[0]))
        });
        if n > 200 {
            let cfg = GpConfig {
                sparse_above: 200,
                inducing: 200,
                ..GpConfig::default()
            };
            g.bench_with_input(BenchmarkId::new("sparse200", n), &n, |b, _| {
                b.iter(|| black_box(fit(&x, &y, None, &cfg).unwrap().1.nlml[0]))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, objective, training);
criterion_main!(benches);
