//! The start distribution split into a mixture (the host's `learning.start-split`). Moment
//! matching carries one Gaussian through the horizon, so a policy that fails from part of a
//! wide start x0 ~ N(m0, s0) — a swing-up that needs one more pump when the pendulum starts
//! moving the other way — can be predicted to succeed from all of it, and a search has no
//! gradient towards a policy that works from everywhere.
//!
//! Split along columns L_i of the start's Cholesky factor (s0 = L Lᵀ; for a diagonal s0, the
//! state entries' own axes): for a set K of k columns and a fraction f in (0, 1), the 2k
//! equally weighted components
//!
//! ```text
//!   N(m0 ± √(k f) L_i, s0 − f Σ_{j∈K} L_j L_jᵀ),   i ∈ K,
//! ```
//!
//! have the mixture mean m0 and covariance s0 exactly (the means' spread is f Σ_K L_j L_jᵀ);
//! each component's covariance keeps 1 − f of the start's variance along every split column.
//! J of the mixture is the mean of the components' J (the expectation is linear), and so is
//! its gradient. See [`split`].

use pilco_gauss::{DMatrix, DVector};

/// One component of a split start, weighted 1 / (number of components).
#[derive(Clone, Debug, PartialEq)]
pub struct Component {
    pub m: DVector<f64>,
    pub s: DMatrix<f64>,
}

/// Why a start cannot be split.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SplitError {
    #[error("the split fraction {0} is not in (0, 1)")]
    Fraction(f64),
    #[error("the start covariance ({0}) is not positive definite")]
    NotPositiveDefinite(String),
    #[error(
        "column {col} of the start's Cholesky factor does not exist (the state has {d} entries)"
    )]
    Column { col: usize, d: usize },
}

/// The Cholesky factor L of the start covariance `s0` (D x D, lower triangular, s0 = L Lᵀ).
pub fn factor(s0: &DMatrix<f64>) -> Result<DMatrix<f64>, SplitError> {
    s0.clone()
        .cholesky()
        .map(|c| c.l())
        .ok_or_else(|| SplitError::NotPositiveDefinite(format!("{} x {}", s0.nrows(), s0.ncols())))
}

/// The 2k components of N(m0, s0) split along the Cholesky columns `cols` (k of them, each
/// once, in this order: + then − for each) with fraction `f`; `l` is [`factor`]`(s0)`. An empty
/// `cols` gives no components (the start is not split).
pub fn split(
    m0: &DVector<f64>,
    s0: &DMatrix<f64>,
    l: &DMatrix<f64>,
    cols: &[usize],
    f: f64,
) -> Result<Vec<Component>, SplitError> {
    if !(f > 0.0 && f < 1.0) {
        return Err(SplitError::Fraction(f));
    }
    let d = m0.len();
    if let Some(&col) = cols.iter().find(|&&c| c >= d) {
        return Err(SplitError::Column { col, d });
    }
    if cols.is_empty() {
        return Ok(Vec::new());
    }
    let mut s = s0.clone();
    for &j in cols {
        s -= l.column(j) * l.column(j).transpose() * f;
    }
    // symmetric to the last bit, whatever the order of the subtractions
    let s = (&s + s.transpose()) * 0.5;
    let offset = (cols.len() as f64 * f).sqrt();
    let mut out = Vec::with_capacity(2 * cols.len());
    for &i in cols {
        for sign in [1.0, -1.0] {
            out.push(Component {
                m: m0 + l.column(i) * (sign * offset),
                s: s.clone(),
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mixture(c: &[Component]) -> (DVector<f64>, DMatrix<f64>) {
        let w = 1.0 / c.len() as f64;
        let m = c
            .iter()
            .fold(DVector::zeros(c[0].m.len()), |a, k| a + &k.m * w);
        let s = c.iter().fold(DMatrix::zeros(m.len(), m.len()), |a, k| {
            a + (&k.s + (&k.m - &m) * (&k.m - &m).transpose()) * w
        });
        (m, s)
    }

    fn full_start() -> (DVector<f64>, DMatrix<f64>) {
        let m0 = DVector::from_vec(vec![0.3, -1.0, 2.0]);
        let a = DMatrix::from_row_slice(3, 3, &[0.2, 0.05, 0.0, -0.1, 0.3, 0.02, 0.04, 0.0, 0.1]);
        (m0, &a * a.transpose() + DMatrix::identity(3, 3) * 1e-3)
    }

    #[test]
    fn the_mixture_keeps_the_mean_and_the_covariance_of_the_start() {
        let (m0, s0) = full_start();
        let l = factor(&s0).unwrap();
        for cols in [vec![0, 1, 2], vec![1], vec![2, 0]] {
            for f in [0.1, 0.5, 0.9] {
                let c = split(&m0, &s0, &l, &cols, f).unwrap();
                assert_eq!(c.len(), 2 * cols.len());
                let (m, s) = mixture(&c);
                assert!((m - &m0).amax() < 1e-14, "{cols:?} {f}");
                assert!((s - &s0).amax() < 1e-14, "{cols:?} {f}");
                // every component's covariance is still a covariance
                assert!(c[0].s.clone().cholesky().is_some(), "{cols:?} {f}");
            }
        }
    }

    #[test]
    fn a_diagonal_start_splits_along_its_own_entries() {
        let m0 = DVector::from_vec(vec![0.0, 3.0]);
        let s0 = DMatrix::from_diagonal(&DVector::from_vec(vec![0.04, 0.01]));
        let l = factor(&s0).unwrap();
        let c = split(&m0, &s0, &l, &[0, 1], 0.5).unwrap();
        // ± σ_i along entry i (√(k f) = 1), half the variance left in each component
        assert!((c[0].m[0] - 0.2).abs() < 1e-15 && c[0].m[1] == 3.0);
        assert!((c[1].m[0] + 0.2).abs() < 1e-15);
        assert!((c[2].m[1] - 3.1).abs() < 1e-15 && c[2].m[0] == 0.0);
        assert!((c[0].s[(0, 0)] - 0.02).abs() < 1e-15 && (c[0].s[(1, 1)] - 0.005).abs() < 1e-15);
    }

    #[test]
    fn bad_splits_are_refused_by_name() {
        let (m0, s0) = full_start();
        let l = factor(&s0).unwrap();
        assert_eq!(
            split(&m0, &s0, &l, &[0], 1.0),
            Err(SplitError::Fraction(1.0))
        );
        assert_eq!(
            split(&m0, &s0, &l, &[0], 0.0),
            Err(SplitError::Fraction(0.0))
        );
        assert_eq!(
            split(&m0, &s0, &l, &[3], 0.5),
            Err(SplitError::Column { col: 3, d: 3 })
        );
        assert!(split(&m0, &s0, &l, &[], 0.5).unwrap().is_empty());
        let singular = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
        assert!(matches!(
            factor(&singular),
            Err(SplitError::NotPositiveDefinite(_))
        ));
    }
}
