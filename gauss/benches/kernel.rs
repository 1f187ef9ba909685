//! The n² kernel of second-moment matching alone: the three output pairs of one prediction step
//! of the study's dynamics GP (E = 2 outputs, D = 3 inputs: two symmetric pairs with the
//! model-variance term iK, one non-symmetric pair; all reductions for the Jacobians), at
//! n = 160, 200 (FITC's inducing points), 320, 640. Criterion's throughput is visited entries
//! (n(n+1)/2 per symmetric pair, n² otherwise) per second. Before timing it prints a checksum of
//! the outputs' bits, so a change that must not alter results can be checked bit for bit.
//!
//! `cargo bench -p pilco-gauss --bench kernel` (one thread);
//! `cargo bench -p pilco-gauss --features parallel --bench kernel` (rayon's threads).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::DMatrix;
use pilco_gauss::kernel::{KernelInput, KernelOutput, pair_kernels};
use pilco_gauss::rng::Rng;
use std::hint::black_box;

/// Inputs of one pair, owned.
struct PairData {
    alpha: Vec<f64>,
    gamma: Vec<f64>,
    u: DMatrix<f64>,
    xi: DMatrix<f64>,
    nu: DMatrix<f64>,
    wa: Vec<f64>,
    wb: Vec<f64>,
    ik: Option<DMatrix<f64>>,
    symmetric: bool,
}

impl PairData {
    fn input(&self) -> KernelInput<'_> {
        KernelInput {
            alpha: &self.alpha,
            gamma: &self.gamma,
            u: &self.u,
            xi: &self.xi,
            nu: &self.nu,
            wa: &self.wa,
            wb: &self.wb,
            ik: self.ik.as_ref(),
            symmetric: self.symmetric,
            reductions: true,
            qb: false,
        }
    }
    fn entries(&self) -> u64 {
        let n = self.alpha.len() as u64;
        if self.symmetric {
            n * (n + 1) / 2
        } else {
            n * n
        }
    }
}

/// One step's pairs (0,0), (1,0), (1,1) at n training inputs with d = 3.
fn step(n: usize, seed: u64) -> Vec<PairData> {
    let d = 3;
    let mut rng = Rng::new(seed);
    let nu = DMatrix::from_fn(n, d, |_, _| rng.normal());
    let ls: Vec<Vec<f64>> = (0..2)
        .map(|_| (0..d).map(|_| rng.range(0.3, 1.0)).collect())
        .collect();
    let a = DMatrix::from_fn(n, n, |_, _| 0.05 * rng.normal());
    let ikm = &a * a.transpose();
    let w: Vec<Vec<f64>> = (0..2)
        .map(|_| (0..n).map(|_| rng.normal()).collect())
        .collect();
    let logk = |ia: &[f64]| -> Vec<f64> {
        (0..n)
            .map(|i| -0.5 * (0..d).map(|k| nu[(i, k)].powi(2) * ia[k]).sum::<f64>())
            .collect()
    };
    let omega = DMatrix::from_fn(d, d, |i, j| if i == j { 0.3 } else { 0.05 });
    [(0usize, 0usize), (1, 0), (1, 1)]
        .into_iter()
        .map(|(pa, pb)| {
            let (ia, ib) = (&ls[pa], &ls[pb]);
            let zeta = DMatrix::from_fn(n, d, |i, k| nu[(i, k)] * ia[k]);
            PairData {
                alpha: logk(ia),
                gamma: logk(ib),
                u: &zeta * &omega,
                xi: DMatrix::from_fn(n, d, |i, k| nu[(i, k)] * ib[k]),
                nu: nu.clone(),
                wa: w[pa].clone(),
                wb: w[pb].clone(),
                ik: (pa == pb).then(|| ikm.clone()),
                symmetric: pa == pb,
            }
        })
        .collect()
}

/// FNV-1a over the bits of every output.
fn checksum(outs: &[KernelOutput]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |x: f64| {
        for b in x.to_bits().to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for o in outs {
        eat(o.sum);
        eat(o.ikq);
        for x in
            o.r.iter()
                .chain(o.cc.iter())
                .chain(o.gnu.iter())
                .chain(o.gtnu.iter())
        {
            eat(*x);
        }
    }
    h
}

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
