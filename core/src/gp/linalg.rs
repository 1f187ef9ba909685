//! Dense symmetric positive-definite linear algebra for the GP (faer: blocked, vectorised,
//! parallel), with jitter escalation when a kernel matrix is numerically singular.
//!
//! faer's bits depend on how it splits its work: at n = 640 (not yet at 400), one thread and
//! two give different last digits. Every call here therefore asks for the splits of two threads
//! ([`PAR`]) whatever the machine, so a run gives the same results on any number of cores
//! (and the ones it gave on this 2-core machine before; with one rayon thread the two halves
//! simply run one after the other).

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::{Conj, Mat, MatMut, MatRef, Par};
use pilco_gauss::{DMatrix, DVector, GaussError};

/// faer's parallelism for every factorisation, solve and inverse here.
pub const PAR: Par = Par::Rayon(std::num::NonZeroUsize::new(2).unwrap());

/// A Cholesky factorisation A = L Lᵀ.
pub struct Chol {
    w: LltWork,
}

/// Factorise the symmetric matrix `a` (its lower triangle is read), adding `base · 10^k`
/// (k = 0..7) to its diagonal until it succeeds. Returns the factor and the jitter that was
/// needed (0 if none).
pub fn chol(what: &str, a: &DMatrix<f64>, base: f64) -> Result<(Chol, f64), GaussError> {
    let mut w = LltWork::new(a.nrows());
    let jitter = w.factor(what, a.as_slice(), 0.0, base)?;
    Ok((Chol { w }, jitter))
}

fn not_factorisable(what: &str, jitter: f64) -> GaussError {
    GaussError::NotPositiveDefinite {
        what: what.into(),
        detail: format!("not factorisable even with jitter {jitter:.1e} on the diagonal"),
    }
}

impl Chol {
    /// A⁻¹ b.
    pub fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        self.w.solve(b.as_slice())
    }

    /// A⁻¹ B for a matrix B.
    pub fn solve_mat(&self, b: &DMatrix<f64>) -> DMatrix<f64> {
        let x = self.w.solve_cols(b.as_slice(), b.ncols());
        DMatrix::from_vec(self.w.n, b.ncols(), x)
    }

    /// A⁻¹ (exactly symmetric: the lower triangle mirrored).
    pub fn inverse(&self) -> DMatrix<f64> {
        let n = self.w.n;
        let mut inv = Mat::zeros(n, n);
        let mut mem = MemBuffer::new(scratch(n));
        inverse_into(inv.as_mut(), self.w.l.as_ref(), &mut mem);
        DMatrix::from_fn(n, n, |i, j| if i >= j { inv[(i, j)] } else { inv[(j, i)] })
    }

    /// The lower-triangular factor L.
    pub fn l(&self) -> DMatrix<f64> {
        let l = &self.w.l;
        DMatrix::from_fn(self.w.n, self.w.n, |i, j| l[(i, j)])
    }

    /// log det A.
    pub fn log_det(&self) -> f64 {
        self.w.log_det()
    }
}

fn scratch(n: usize) -> StackReq {
    llt::factor::cholesky_in_place_scratch::<f64>(n, PAR, Default::default())
        .or(llt::inverse::inverse_scratch::<f64>(n, PAR))
}

/// The lower triangle of (L Lᵀ)⁻¹ into `out` (its strict upper triangle is not written).
fn inverse_into(out: MatMut<'_, f64>, l: MatRef<'_, f64>, mem: &mut MemBuffer) {
    llt::inverse::inverse(out, l, PAR, MemStack::new(mem));
}

/// Buffers for repeated Cholesky factorisations and inverses of one size (n x n,
/// column-major), allocated once. The likelihood evaluates K⁻¹ at every L-BFGS step; at
/// n = 640 a fresh 3.3 MB matrix costs some 800 page faults, and on this virtual machine
/// the allocations took about a fifth of a training run. The same faer routines as faer's
/// `Llt` (`cholesky_in_place`, `solve_in_place_with_conj`, `inverse`), so the same bits.
pub struct LltWork {
    n: usize,
    /// The factor L (lower triangle; the strict upper triangle is kept 0).
    l: Mat<f64>,
    /// A⁻¹, lower triangle (the strict upper triangle is not written); made at first use.
    inv: Mat<f64>,
    mem: MemBuffer,
}

impl LltWork {
    pub fn new(n: usize) -> Self {
        LltWork {
            n,
            l: Mat::zeros(n, n),
            inv: Mat::new(),
            mem: MemBuffer::new(scratch(n)),
        }
    }

    /// Factorise the symmetric matrix whose lower triangle (i >= j) `a_lower` holds
    /// (column-major n x n; its strict upper triangle is not read) plus `shift` on the
    /// diagonal, adding `base · 10^k` (k = 0..7) to the diagonal until it succeeds (the
    /// diagonal is then `(a + shift) + jitter`). Returns the jitter that was needed.
    pub fn factor(
        &mut self,
        what: &str,
        a_lower: &[f64],
        shift: f64,
        base: f64,
    ) -> Result<f64, GaussError> {
        let n = self.n;
        assert_eq!(a_lower.len(), n * n, "LltWork::factor: a is not {n} x {n}");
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
                dst[j] = if shift == 0.0 { src[j] } else { src[j] + shift };
                if attempt > 0 {
                    dst[j] += jitter;
                }
                dst[j + 1..].copy_from_slice(&src[j + 1..]);
            }
            let stack = MemStack::new(&mut self.mem);
            let ok = llt::factor::cholesky_in_place(
                self.l.as_mut(),
                Default::default(),
                PAR,
                stack,
                Default::default(),
            )
            .is_ok();
            // as faer's `Llt`: the strict upper triangle of the factor is 0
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

    /// A⁻¹ B of the last factorisation, B (n x k, column-major) in `b`.
    fn solve_cols(&self, b: &[f64], k: usize) -> Vec<f64> {
        let mut x = b.to_vec();
        let rhs = MatMut::from_column_major_slice_mut(&mut x, self.n, k);
        // the solve needs no scratch (faer: StackReq::EMPTY)
        let stack = MemStack::new(&mut []);
        llt::solve::solve_in_place_with_conj(self.l.as_ref(), Conj::No, rhs, PAR, stack);
        x
    }

    /// A⁻¹ b of the last factorisation.
    pub fn solve(&self, b: &[f64]) -> DVector<f64> {
        DVector::from_vec(self.solve_cols(b, 1))
    }

    /// log det A of the last factorisation.
    pub fn log_det(&self) -> f64 {
        (0..self.n).map(|i| 2.0 * self.l[(i, i)].ln()).sum()
    }

    /// A⁻¹ of the last factorisation: column j's entries i >= j are `&col(j)[j..]`, the same
    /// entries as [`Chol::inverse`]'s.
    pub fn inverse_lower(&mut self) -> LowerCols<'_> {
        if self.inv.nrows() != self.n {
            self.inv = Mat::zeros(self.n, self.n);
        }
        inverse_into(self.inv.as_mut(), self.l.as_ref(), &mut self.mem);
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

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Side;
    use faer::linalg::solvers::{DenseSolveCore, Solve};

    fn spd(n: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = pilco_gauss::rng::Rng::new(seed);
        let b = DMatrix::from_fn(n, n, |_, _| rng.normal());
        &b * b.transpose() + DMatrix::identity(n, n)
    }

    /// faer's own `Llt` (what `chol` was), escalating jitter as `chol` does.
    fn reference(a: &DMatrix<f64>, base: f64) -> (faer::linalg::solvers::Llt<f64>, f64) {
        let n = a.nrows();
        let mut jitter = 0.0;
        loop {
            let mut b = a.clone();
            for i in 0..n {
                b[(i, i)] = a[(i, i)] + jitter;
            }
            if let Ok(llt) = MatRef::from_column_major_slice(b.as_slice(), n, n).llt(Side::Lower) {
                return (llt, jitter);
            }
            jitter = if jitter == 0.0 { base } else { jitter * 10.0 };
        }
    }

    /// One buffer, reused for matrices in turn (one of them singular, so jitter is needed),
    /// and `chol`: each time the jitter, solve, log det and inverse bits of faer's `Llt`.
    #[test]
    fn the_factorisations_give_the_bits_of_faers_llt() {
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
            let (llt, jitter) = reference(&shifted, 1e-10);
            assert_eq!(jitter > 0.0, singular);
            let b = DVector::from_fn(n, |i, _| (i as f64).sin());
            let want_x = llt.solve(MatRef::from_column_major_slice(b.as_slice(), n, 1));
            let want_inv = llt.inverse();
            let want_ld: f64 = (0..n).map(|i| 2.0 * llt.L()[(i, i)].ln()).sum();

            let (c, cj) = chol("test matrix", &shifted, 1e-10).unwrap();
            assert_eq!(cj, jitter);
            assert_eq!(
                w.factor("test matrix", lower.as_slice(), shift, 1e-10)
                    .unwrap(),
                jitter
            );
            assert_eq!(w.log_det().to_bits(), want_ld.to_bits());
            assert_eq!(c.log_det().to_bits(), want_ld.to_bits());
            let (x, cx) = (w.solve(b.as_slice()), c.solve(&b));
            let inv = c.inverse();
            let lower_inv = w.inverse_lower();
            for i in 0..n {
                assert_eq!(x[i], want_x[(i, 0)]);
                assert_eq!(cx[i], want_x[(i, 0)]);
                for j in 0..n {
                    assert_eq!(inv[(i, j)], want_inv[(i, j)], "({i}, {j})");
                    if i >= j {
                        assert_eq!(lower_inv.col(j)[i], want_inv[(i, j)]);
                    }
                    assert_eq!(c.l()[(i, j)], llt.L()[(i, j)]);
                }
            }
            let bm = DMatrix::from_fn(n, 3, |i, k| (i + k) as f64);
            let want_xm = llt.solve(MatRef::from_column_major_slice(bm.as_slice(), n, 3));
            let xm = c.solve_mat(&bm);
            assert!((0..n).all(|i| (0..3).all(|k| xm[(i, k)] == want_xm[(i, k)])));
        }
    }

    #[test]
    fn a_matrix_beyond_any_jitter_is_refused_by_name() {
        let n = 5;
        let a = -DMatrix::<f64>::identity(n, n);
        let e = LltWork::new(n)
            .factor("the test's K", a.as_slice(), 0.0, 1e-10)
            .unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("the test's K"), "{msg}");
        assert!(msg.contains("jitter 1.0e-3"), "{msg}");
        assert_eq!(
            chol("the test's K", &a, 1e-10).err().unwrap().to_string(),
            msg
        );
    }
}
