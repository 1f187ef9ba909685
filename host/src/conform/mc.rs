//! Monte Carlo helpers for the moment checks.

use pilco_gauss::rng::Rng;
use pilco_gauss::{DMatrix, DVector};

/// `n` samples of N(m, s) (s made PSD-factorable with a tiny jitter).
pub fn sample(m: &[f64], s: &[f64], n: usize, rng: &mut Rng) -> Vec<Vec<f64>> {
    let d = m.len();
    let mut sm = DMatrix::from_column_slice(d, d, s);
    let scale = sm.iter().fold(1e-300f64, |a, x| a.max(x.abs()));
    for i in 0..d {
        sm[(i, i)] += 1e-12 * scale;
    }
    let l = sm
        .cholesky()
        .map(|c| c.l())
        .unwrap_or_else(|| DMatrix::zeros(d, d));
    (0..n)
        .map(|_| {
            let z = DVector::from_fn(d, |_, _| rng.normal());
            let x = &l * z;
            (0..d).map(|i| m[i] + x[i]).collect()
        })
        .collect()
}

/// Sample mean of rows.
pub fn mean(xs: &[Vec<f64>]) -> Vec<f64> {
    let d = xs[0].len();
    let mut m = vec![0.0; d];
    for x in xs {
        for i in 0..d {
            m[i] += x[i];
        }
    }
    m.iter().map(|v| v / xs.len() as f64).collect()
}

/// Sample cross-covariance of xs (n x a) and ys (n x b), a x b column-major.
pub fn cross_cov(xs: &[Vec<f64>], ys: &[Vec<f64>]) -> Vec<f64> {
    let (mx, my) = (mean(xs), mean(ys));
    let (a, b) = (mx.len(), my.len());
    let mut c = vec![0.0; a * b];
    for (x, y) in xs.iter().zip(ys) {
        for j in 0..b {
            for i in 0..a {
                c[i + j * a] += (x[i] - mx[i]) * (y[j] - my[j]);
            }
        }
    }
    let n = xs.len() as f64 - 1.0;
    c.iter().map(|v| v / n).collect()
}
