//! The inputs of the kernel benches (`kernel`, `floor`): one prediction step's output pairs
//! of the study's dynamics GP, owned, and a checksum of the outputs' bits.
#![allow(dead_code)]

use nalgebra::DMatrix;
use pilco_gauss::kernel::{KernelInput, KernelOutput};
use pilco_gauss::rng::Rng;

/// Inputs of one pair, owned.
pub struct PairData {
    pub alpha: Vec<f64>,
    pub gamma: Vec<f64>,
    pub u: DMatrix<f64>,
    pub xi: DMatrix<f64>,
    pub nu: DMatrix<f64>,
    pub wa: Vec<f64>,
    pub wb: Vec<f64>,
    pub ik: Option<DMatrix<f64>>,
    pub symmetric: bool,
}

impl PairData {
    pub fn input(&self) -> KernelInput<'_> {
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
    pub fn entries(&self) -> u64 {
        let n = self.alpha.len() as u64;
        if self.symmetric {
            n * (n + 1) / 2
        } else {
            n * n
        }
    }
}

/// One step's pairs (0,0), (1,0), (1,1) at n training inputs with d = 3.
pub fn step(n: usize, seed: u64) -> Vec<PairData> {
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
pub fn checksum(outs: &[KernelOutput]) -> u64 {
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
