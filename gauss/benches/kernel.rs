//! The n² kernel of second-moment matching alone: the three output pairs of one prediction step
//! of the study's dynamics GP (E = 2 outputs, D = 3 inputs: two symmetric pairs with the
//! model-variance term iK, one non-symmetric pair; all reductions for the Jacobians), at
//! n = 160, 200 (FITC's inducing points), 320, 640. Criterion's throughput is visited entries
//! (n(n+1)/2 per symmetric pair, n² otherwise) per second. Before timing it prints a checksum of
//! the outputs' bits, so a change that must not alter results can be checked bit for bit.
//!
//! `cargo bench -p pilco-gauss --bench kernel` (one thread);
//! `cargo bench -p pilco-gauss --features parallel --bench kernel` (rayon's threads).

mod common;

use common::{PairData, checksum, step};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use pilco_gauss::kernel::{KernelInput, KernelOutput, pair_kernels};
use std::hint::black_box;

fn kernel(c: &mut Criterion) {
    let mut g = c.benchmark_group("kernel_step_d3");
    g.sample_size(20);
    for n in [160usize, 200, 320, 640] {
        let pairs = step(n, 5);
        let inputs: Vec<KernelInput<'_>> = pairs.iter().map(PairData::input).collect();
        let outs: Vec<KernelOutput> = pair_kernels(&inputs);
        println!("kernel n={n}: output checksum {:016x}", checksum(&outs));
        g.throughput(Throughput::Elements(
            pairs.iter().map(PairData::entries).sum(),
        ));
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| black_box(pair_kernels(&inputs)[0].sum))
        });
    }
    g.finish();
    // The RBF policy's one pair: n_b = 100 centres, D = 2, β free (qb), no model variance.
    let mut g = c.benchmark_group("kernel_rbf_policy_d2");
    g.sample_size(50);
    let mut one = step(100, 9).remove(0);
    one.nu = one.nu.columns(0, 2).into_owned();
    one.u = one.u.columns(0, 2).into_owned();
    one.xi = one.xi.columns(0, 2).into_owned();
    one.ik = None;
    let inp = KernelInput {
        qb: true,
        ..one.input()
    };
    println!(
        "kernel rbf: output checksum {:016x}",
        checksum(&[pair_kernels(&[inp]).remove(0)])
    );
    g.throughput(Throughput::Elements(one.entries()));
    g.bench_function("100", |b| b.iter(|| black_box(pair_kernels(&[inp])[0].sum)));
    g.finish();
}

criterion_group!(benches, kernel);
criterion_main!(benches);
