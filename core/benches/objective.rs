//! One J + dJ/dθ evaluation of the study's objective (40 steps, n_b = 100, 2 states, 1 control)
//! at n = 40, 160, 320, 640 training points, full and sparse GP, and GP training at the same
//! sizes. Native policy and cost (the plugin overhead is measured in pilco-tests'
//! plugin_calls bench). `cargo bench -p pilco-core --bench objective`.
//!
//! The synthetic group's policy folds over the sine squash at the start (an unsquashed output
//! of 4.44 > π/2 gives u ≈ −3.99; J ≈ 39.59 of 40, nearly flat); the `objective_real_episode`
//! group takes a real learning episode instead: the transitions and the starting policy of the
//! default study's last policy search (seed 1, `data/study-seed1.json`, made by
//! `tools/bench/objective_fixture.py`), at its first 200, 400 and all 600 transitions.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use pilco_core::gp::{GpConfig, fit};
use pilco_core::predict::synthetic::{dynamics, policy, transitions};
use pilco_core::predict::{Layout, NativeRbf, NativeSaturating, value};
use std::hint::black_box;

#[allow(dead_code)] // not every bench uses every fixture
mod common;
use common::{real_episode, study_task};

fn objective(c: &mut Criterion) {
    let mut g = c.benchmark_group("objective_J_dJ_H40_nb100");
    g.sample_size(10);
    let (mut pol, p) = policy(100, 1);
    let (mut cost, m0, s0) = study_task();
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

fn objective_real(c: &mut Criterion) {
    let mut g = c.benchmark_group("objective_real_episode");
    g.sample_size(10);
    let (mut pol, _) = policy(100, 1);
    let (mut cost, m0, s0) = study_task();
    for n in [200usize, 400, 600] {
        let (x, y, p) = real_episode(n);
        for (label, sparse) in [("full", 0usize), ("sparse200", 200)] {
            if sparse > 0 && n <= 200 {
                continue;
            }
            let cfg = GpConfig {
                sparse_above: sparse,
                inducing: 200,
                ..GpConfig::default()
            };
            let dyn_ = pilco_core::predict::Dynamics {
                gp: fit(&x, &y, None, &cfg).expect("the fixture fits").0,
            };
            let eval = |pol: &mut NativeRbf, cost: &mut NativeSaturating| {
                value(
                    &p,
                    &m0,
                    &s0,
                    &Layout::plain(2, 1),
                    &dyn_,
                    pol,
                    cost,
                    40,
                    1.0,
                    true,
                )
                .expect("J")
            };
            let r = eval(&mut pol, &mut cost);
            eprintln!("real episode, n = {n}, {label}: J = {:.3}", r.j);
            g.bench_with_input(BenchmarkId::new(label, n), &n, |b, _| {
                b.iter(|| black_box(eval(&mut pol, &mut cost).j))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, objective, objective_real, training);
criterion_main!(benches);
