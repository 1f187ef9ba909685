//! Finite-difference Jacobian checks, as pilco's `test/checkgrad.m` does them: a fourth-order
//! central stencil `(−f(x+2h) + 8f(x+h) − 8f(x−h) + f(x−2h)) / 12h`, covariance entries perturbed
//! symmetrically (s ± h(E_ab + E_ba)), and per output row the metric
//! `d = ‖num − ana‖ / ‖num + ana‖`.

use nalgebra::DMatrix;

/// Result of comparing an analytic Jacobian with finite differences.
#[derive(Clone, Debug)]
pub struct FdReport {
    /// Largest per-row relative discrepancy d (checkgrad's metric), over the rows checked.
    pub max_rel: f64,
    /// Largest absolute entry-wise discrepancy.
    pub max_abs: f64,
    /// (row, column) of the largest absolute discrepancy, and there the numerical and the
    /// analytic value.
    pub worst: (usize, usize),
    pub worst_values: (f64, f64),
    /// Rows skipped as finite-difference noise (all entries below 1e-5 and d > 1e-3).
    pub skipped_rows: usize,
}

impl FdReport {
    /// True when the Jacobian agrees within `rel` (per-row metric) or `abs` (entry-wise).
    pub fn passes(&self, rel: f64, abs: f64) -> bool {
        self.max_rel <= rel || self.max_abs <= abs
    }
}

fn stencil(f: &dyn Fn(&[f64]) -> Vec<f64>, x: &[f64], dir: &[f64], h: f64) -> Vec<f64> {
    let at = |t: f64| {
        let y: Vec<f64> = x.iter().zip(dir).map(|(a, b)| a + t * b).collect();
        f(&y)
    };
    let (p2, p1, m1, m2) = (at(2.0 * h), at(h), at(-h), at(-2.0 * h));
    (0..p1.len())
        .map(|i| (-p2[i] + 8.0 * p1[i] - 8.0 * m1[i] + m2[i]) / (12.0 * h))
        .collect()
}

/// Numerical Jacobian of `f` at `x` (rows: outputs, columns: inputs).
pub fn jacobian(f: &dyn Fn(&[f64]) -> Vec<f64>, x: &[f64], h: f64) -> DMatrix<f64> {
    let rows = f(x).len();
    let mut j = DMatrix::zeros(rows, x.len());
    let mut dir = vec![0.0; x.len()];
    for c in 0..x.len() {
        dir[c] = 1.0;
        let col = stencil(f, x, &dir, h);
        j.column_mut(c).copy_from_slice(&col);
        dir[c] = 0.0;
    }
    j
}

/// Numerical symmetric-split Jacobian of `f` with respect to a d x d covariance `s`
/// (column-major, length d²): column (a,b) is half the derivative along E_ab + E_ba.
pub fn jacobian_sym(f: &dyn Fn(&[f64]) -> Vec<f64>, s: &[f64], d: usize, h: f64) -> DMatrix<f64> {
    let rows = f(s).len();
    let mut j = DMatrix::zeros(rows, d * d);
    let mut dir = vec![0.0; d * d];
    for a in 0..d {
        for b in a..d {
            dir[a + b * d] += 1.0;
            dir[b + a * d] += 1.0;
            let col: Vec<f64> = stencil(f, s, &dir, h).iter().map(|v| v / 2.0).collect();
            j.column_mut(a + b * d).copy_from_slice(&col);
            j.column_mut(b + a * d).copy_from_slice(&col);
            dir[a + b * d] = 0.0;
            dir[b + a * d] = 0.0;
        }
    }
    j
}

/// Compare analytic `ana` with numerical `num` (same shape) with checkgrad's metric.
pub fn compare(num: &DMatrix<f64>, ana: &DMatrix<f64>) -> FdReport {
    assert_eq!(num.shape(), ana.shape(), "Jacobian shapes differ");
    let mut rep = FdReport {
        max_rel: 0.0,
        max_abs: 0.0,
        worst: (0, 0),
        worst_values: (0.0, 0.0),
        skipped_rows: 0,
    };
    for r in 0..num.nrows() {
        let (mut dn, mut sn, mut big) = (0.0, 0.0, false);
        for c in 0..num.ncols() {
            let (a, b) = (num[(r, c)], ana[(r, c)]);
            dn += (a - b) * (a - b);
            sn += (a + b) * (a + b);
            big |= a.abs() >= 1e-5 || b.abs() >= 1e-5;
            if (a - b).abs() > rep.max_abs {
                rep.max_abs = (a - b).abs();
                rep.worst = (r, c);
                rep.worst_values = (a, b);
            }
        }
        let d = if sn > 0.0 { (dn / sn).sqrt() } else { 0.0 };
        if !big && d > 1e-3 {
            rep.skipped_rows += 1;
            continue;
        }
        rep.max_rel = rep.max_rel.max(d);
    }
    rep
}

/// Check the Jacobian of `f` at `x` against `ana` with step `h`.
pub fn check(f: &dyn Fn(&[f64]) -> Vec<f64>, x: &[f64], ana: &DMatrix<f64>, h: f64) -> FdReport {
    compare(&jacobian(f, x, h), ana)
}

/// Check a symmetric-split covariance Jacobian of `f` at `s` (d x d) against `ana`.
pub fn check_sym(
    f: &dyn Fn(&[f64]) -> Vec<f64>,
    s: &[f64],
    d: usize,
    ana: &DMatrix<f64>,
    h: f64,
) -> FdReport {
    compare(&jacobian_sym(f, s, d, h), ana)
}
