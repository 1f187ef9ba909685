//! Dense symmetric positive-definite linear algebra for the GP (faer: blocked, vectorised,
//! parallel), with jitter escalation when a kernel matrix is numerically singular.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt;
use faer::linalg::solvers::{DenseSolveCore, Llt, Solve};
use faer::{Conj, Mat, MatRef, Side, get_global_parallelism};
use pilco_gauss::{DMatrix, DVector, GaussError};

/// A Cholesky factorisation A = L Lᵀ.
pub struct Chol {
    llt: Llt<f64>,
    n: usize,
}

/// Factorise the symmetric matrix `a`, adding `base · 10^k` (k = 0..7) to its diagonal until it
/// succeeds. Returns the factor and the jitter that was needed (0 if none).
pub fn chol(what: &str, a: &DMatrix<f64>, base: f64) -> Result<(Chol, f64), GaussError> {
    let n = a.nrows();
    let view = MatRef::from_column_major_slice(a.as_slice(), n, n);
    if let Ok(llt) = view.llt(Side::Lower) {
        return Ok((Chol { llt, n }, 0.0));
    }
    let mut jitter = base;
    let mut b = a.clone();
    for _ in 0..8 {
        for i in 0..n {
            b[(i, i)] = a[(i, i)] + jitter;
        }
        if let Ok(llt) = MatRef::from_column_major_slice(b.as_slice(), n, n).llt(Side::Lower) {
            return Ok((Chol { llt, n }, jitter));
        }
        jitter *= 10.0;
    }
    Err(not_factorisable(what, jitter / 10.0))
}

fn not_factorisable(what: &str, jitter: f64) -> GaussError {
    GaussError::NotPositiveDefinite {
        what: what.into(),
        detail: format!("not factorisable even with jitter {jitter:.1e} on the diagonal"),
    }
}

/// Buffers for repeated Cholesky factorisations, solves and inverses of one size (n x n,
/// column-major), allocated once. The likelihood evaluates K⁻¹ at every L-BFGS step; at
/// n = 640 each fresh 3.3 MB matrix costs some 800 page faults, which on a virtual machine
/// took about a quarter of an evaluation. The same faer routines as [`chol`] and [`Chol`]
/// (`Llt::new`, `solve`, `inverse`), so the same bits.
pub struct LltWork {
    n: usize,
    /// The factor L (lower triangle; the strict upper triangle is kept 0).
    l: Mat<f64>,
    /// A⁻¹, lower triangle (the strict upper triangle is not written).
    inv: Mat<f64>,
    rhs: Mat<f64>,
    mem: MemBuffer,
}

impl LltWork {
    pub fn new(n: usize) -> Self {
        let par = get_global_parallelism();
        let req = llt::factor::cholesky_in_place_scratch::<f64>(n, par, Default::default())
            .or(llt::inverse::inverse_scratch::<f64>(n, par));
        LltWork {
            n,
            l: Mat::zeros(n, n),
            inv: Mat::zeros(n, n),
            rhs: Mat::zeros(n, 1),
            mem: MemBuffer::new(req),
        }
    }

    /// Factorise the symmetric matrix whose lower triangle (i >= j) `a_lower` holds
    /// (column-major n x n; its strict upper triangle is not read) plus `shift` on the
    /// diagonal, escalating jitter as [`chol`] does (the diagonal is `(a + shift) + jitter`).
    /// Returns the jitter that was needed.
    pub fn factor(
        &mut self,
        what: &str,
        a_lower: &[f64],
        shift: f64,
        base: f64,
    ) -> Result<f64, GaussError> {
        let n = self.n;
        assert_eq!(a_lower.len(), n * n, "LltWork::factor: a is not {n} x {n}");
        let par = get_global_parallelism();
        let mut jitter = 0.0;
        for attempt in 0..9 {
            for j in 0..n {
                let src = &a_lower[j * n..(j + 1) * n];
                let dst = self
                    .l
                    .col_mut(j)
                    .try_as_col_major_mut()
                    .expect("contiguous column");
                let dst = dst.as_slice_mut();
                dst[j] = src[j] + shift;
                if attempt > 0 {
                    dst[j] += jitter;
                }
                dst[j + 1..].copy_from_slice(&src[j + 1..]);
            }
            let stack = MemStack::new(&mut self.mem);
            let ok = llt::factor::cholesky_in_place(
                self.l.as_mut(),
                Default::default(),
                par,
                stack,
                Default::default(),
            )
            .is_ok();
            // as `Llt::new`: the strict upper triangle of the factor is 0
            for j in 1..n {
                for i in 0..j {
                    self.l[(i, j)] = 0.0;
                }
            }
            if ok {
                return Ok(jitter);
            }
            jitter = if attempt == 0 { base } else { jitter * 10.0 };
        }
        Err(not_factorisable(what, jitter / 10.0))
    }

    /// A⁻¹ b of the last factorisation.
    pub fn solve(&mut self, b: &[f64]) -> DVector<f64> {
        let n = self.n;
        for (i, v) in b.iter().enumerate() {
            self.rhs[(i, 0)] = *v;
        }
        let stack = MemStack::new(&mut self.mem);
        llt::solve::solve_in_place_with_conj(
            self.l.as_ref(),
            Conj::No,
            self.rhs.as_mut(),
            get_global_parallelism(),
            stack,
        );
        DVector::from_fn(n, |i, _| self.rhs[(i, 0)])
    }

    /// log det A of the last factorisation.
    pub fn log_det(&self) -> f64 {
        (0..self.n).map(|i| 2.0 * self.l[(i, i)].ln()).sum()
    }

    /// A⁻¹ of the last factorisation: column j's entries i >= j are `&col(j)[j..]`, the same
    /// entries as [`Chol::inverse_lower`].
    pub fn inverse_lower(&mut self) -> LowerCols<'_> {
        let stack = MemStack::new(&mut self.mem);
        llt::inverse::inverse(
            self.inv.as_mut(),
            self.l.as_ref(),
            get_global_parallelism(),
            stack,
        );
        LowerCols {
            m: self.inv.as_ref(),
        }
    }
}

/// Columns of a symmetric matrix of which only the lower triangle is valid.
pub struct LowerCols<'a> {
    m: MatRef<'a, f64>,
}

impl LowerCols<'_> {
    /// Column j, all n entries; only `[j..]` are valid.
    pub fn col(&self, j: usize) -> &[f64] {
        self.m
            .col(j)
            .try_as_col_major()
            .expect("contiguous column")
            .as_slice()
    }
}

impl Chol {
    /// A⁻¹ b.
    pub fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        let rhs = MatRef::from_column_major_slice(b.as_slice(), self.n, 1);
        let x = self.llt.solve(rhs);
        DVector::from_fn(self.n, |i, _| x[(i, 0)])
    }

    /// A⁻¹ B for a matrix B.
    pub fn solve_mat(&self, b: &DMatrix<f64>) -> DMatrix<f64> {
        let rhs = MatRef::from_column_major_slice(b.as_slice(), self.n, b.ncols());
        let x = self.llt.solve(rhs);
        DMatrix::from_fn(self.n, b.ncols(), |i, j| x[(i, j)])
    }

    /// A⁻¹ (symmetrised).
    pub fn inverse(&self) -> DMatrix<f64> {
        let inv = self.llt.inverse();
        let mut out = DMatrix::from_fn(self.n, self.n, |i, j| inv[(i, j)]);
        for i in 0..self.n {
            for j in 0..i {
                let v = 0.5 * (out[(i, j)] + out[(j, i)]);
                out[(i, j)] = v;
                out[(j, i)] = v;
            }
        }
        out
    }

    /// A⁻¹ with only its lower triangle (i >= j) filled in, the rest 0: for consumers that read
    /// one triangle of a symmetric matrix (the likelihood's gradient). The same entries as
    /// [`Chol::inverse`] there.
    pub fn inverse_lower(&self) -> DMatrix<f64> {
        let inv = self.llt.inverse();
        let n = self.n;
        let mut out = DMatrix::zeros(n, n);
        for j in 0..n {
            let src = inv.col(j);
            let dst = &mut out.as_mut_slice()[j * n..(j + 1) * n];
            for i in j..n {
                // the symmetrised entry of `inverse`, bit for bit
                dst[i] = 0.5 * (src[i] + inv[(j, i)]);
            }
        }
        out
    }

    /// The lower-triangular factor L.
    pub fn l(&self) -> DMatrix<f64> {
        let l = self.llt.L();
        DMatrix::from_fn(self.n, self.n, |i, j| if i >= j { l[(i, j)] } else { 0.0 })
    }

    /// log det A.
    pub fn log_det(&self) -> f64 {
        let l = self.llt.L();
        (0..self.n).map(|i| 2.0 * l[(i, i)].ln()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(n: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = pilco_gauss::rng::Rng::new(seed);
        let b = DMatrix::from_fn(n, n, |_, _| rng.normal());
        &b * b.transpose() + DMatrix::identity(n, n)
    }

    /// One buffer, reused for matrices in turn (one of them singular, so jitter is needed):
    /// each time the same jitter, solve, log det and inverse bits as a fresh `chol`.
    #[test]
    fn the_reused_buffers_give_the_bits_of_a_fresh_factorisation() {
        let n = 70;
        let mut w = LltWork::new(n);
        let ones = DMatrix::from_element(n, n, 1.0); // rank 1: needs jitter
        for (a, shift, singular) in [
            (spd(n, 1), 0.5, false),
            (ones, 0.0, true),
            (spd(n, 2), 0.0, false),
        ] {
            let mut lower = a.clone();
            for j in 0..n {
                for i in 0..j {
                    lower[(i, j)] = f64::NAN; // the strict upper triangle is not read
                }
            }
            let mut shifted = a.clone();
            for i in 0..n {
                shifted[(i, i)] += shift;
            }
            let (c, jitter) = chol("test matrix", &shifted, 1e-10).unwrap();
            assert_eq!(jitter > 0.0, singular);
            assert_eq!(
                w.factor("test matrix", lower.as_slice(), shift, 1e-10)
                    .unwrap(),
                jitter
            );
            let b = DVector::from_fn(n, |i, _| (i as f64).sin());
            assert_eq!(w.solve(b.as_slice()), c.solve(&b));
            assert_eq!(w.log_det().to_bits(), c.log_det().to_bits());
            let want = c.inverse_lower();
            let got = w.inverse_lower();
            for j in 0..n {
                assert_eq!(&got.col(j)[j..], &want.as_slice()[j * n + j..(j + 1) * n]);
            }
        }
    }

    #[test]
    fn a_matrix_beyond_any_jitter_is_refused_by_name() {
        let n = 5;
        let a = -DMatrix::<f64>::identity(n, n);
        let e = LltWork::new(n)
            .factor("the test's K", a.as_slice(), 0.0, 1e-10)
            .unwrap_err();
        let want = chol("the test's K", &a, 1e-10).err().unwrap().to_string();
        assert_eq!(e.to_string(), want);
        assert!(want.contains("the test's K"), "{want}");
    }
}
