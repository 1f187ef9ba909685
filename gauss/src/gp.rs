//! A set of E Gaussian processes sharing their training inputs (pilco's `gpmodel`): SE-ARD
//! kernel `k(x,x') = sf² exp(-½ Σ_d (x_d - x'_d)² / l_d²)`, noise variance sn².
//!
//! Hyper-parameters `hyp` are (D+2) x E, column a = [log l_1 .. log l_D; log sf; log sn] for
//! output a, exactly as in pilco-matlab.

use crate::error::{GaussError, check_finite};
use crate::math;
use nalgebra::{Cholesky, DMatrix, Dyn};

/// Training data, hyper-parameters and the cached solves a prediction needs.
#[derive(Clone, Debug)]
pub struct GpSet {
    /// Training inputs, n x D.
    pub inputs: DMatrix<f64>,
    /// Training targets, n x E.
    pub targets: DMatrix<f64>,
    /// Log hyper-parameters, (D+2) x E.
    pub hyp: DMatrix<f64>,
    /// beta = (K + sn² I)⁻¹ y, n x E.
    pub beta: DMatrix<f64>,
    /// (K_a + sn_a² I)⁻¹ per output, when built with `inverse = true` (needed for the model
    /// uncertainty term and for derivatives with respect to the training data).
    pub ik: Vec<DMatrix<f64>>,
    /// The noise-free kernel matrices K_a, when built with `inverse = true`.
    pub k: Vec<DMatrix<f64>>,
    /// Jitter added to the diagonal of K_a + sn_a² I to make it factorise (0 if none was needed).
    pub jitter: Vec<f64>,
}

/// SE-ARD kernel matrix between the rows of `a` (n x D) and `b` (m x D) for output `col` of
/// `hyp`, without noise.
pub fn kernel_matrix(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    hyp: &DMatrix<f64>,
    col: usize,
) -> DMatrix<f64> {
    let d = a.ncols();
    let il2: Vec<f64> = (0..d).map(|k| math::exp(-2.0 * hyp[(k, col)])).collect();
    let sf2 = math::exp(2.0 * hyp[(d, col)]);
    DMatrix::from_fn(a.nrows(), b.nrows(), |i, j| {
        let mut q = 0.0;
        for k in 0..d {
            let diff = a[(i, k)] - b[(j, k)];
            q += diff * diff * il2[k];
        }
        sf2 * math::exp(-0.5 * q)
    })
}

/// Cholesky factor of a symmetric matrix, adding jitter `base * 10^k` (k = 0..6) to the
/// diagonal until it factorises. Returns the factor and the jitter used. A matrix with a NaN
/// or infinite entry (a length-scale whose inverse overflowed) is `NonFinite`, not a lost
/// definiteness.
pub fn chol_with_jitter(
    what: &str,
    a: &DMatrix<f64>,
    base: f64,
) -> Result<(Cholesky<f64, Dyn>, f64), GaussError> {
    crate::error::check_finite(what, a.as_slice())?;
    if let Some(c) = Cholesky::new(a.clone()) {
        return Ok((c, 0.0));
    }
    let mut jitter = base;
    for _ in 0..7 {
        let mut b = a.clone();
        for i in 0..b.nrows() {
            b[(i, i)] += jitter;
        }
        if let Some(c) = Cholesky::new(b) {
            return Ok((c, jitter));
        }
        jitter *= 10.0;
    }
    Err(GaussError::NotPositiveDefinite {
        what: what.to_string(),
        detail: format!(
            "still singular after adding jitter {:.1e} to the diagonal",
            jitter / 10.0
        ),
    })
}

impl GpSet {
    /// Build the GP set. `inverse` also stores K_a and (K_a + sn² I)⁻¹.
    pub fn new(
        inputs: DMatrix<f64>,
        targets: DMatrix<f64>,
        hyp: DMatrix<f64>,
        inverse: bool,
    ) -> Result<Self, GaussError> {
        let (n, d) = inputs.shape();
        let e = targets.ncols();
        if targets.nrows() != n {
            return Err(GaussError::Dimension {
                what: "GP targets".into(),
                expected: format!("{n} rows (one per input)"),
                got: format!("{} rows", targets.nrows()),
            });
        }
        if hyp.shape() != (d + 2, e) {
            return Err(GaussError::Dimension {
                what: "GP hyper-parameters".into(),
                expected: format!("{}x{e}", d + 2),
                got: format!("{}x{}", hyp.nrows(), hyp.ncols()),
            });
        }
        if n == 0 {
            return Err(GaussError::Invalid {
                what: "GP inputs".into(),
                reason: "no training points".into(),
            });
        }
        check_finite("GP inputs", inputs.as_slice())?;
        check_finite("GP targets", targets.as_slice())?;
        check_finite("GP hyper-parameters", hyp.as_slice())?;
        let mut beta = DMatrix::zeros(n, e);
        let (mut iks, mut ks, mut jitters) = (Vec::new(), Vec::new(), Vec::new());
        for a in 0..e {
            let k = kernel_matrix(&inputs, &inputs, &hyp, a);
            let sn2 = math::exp(2.0 * hyp[(d + 1, a)]);
            let sf2 = math::exp(2.0 * hyp[(d, a)]);
            let mut kn = k.clone();
            for i in 0..n {
                kn[(i, i)] += sn2;
            }
            let (chol, jitter) =
                chol_with_jitter(&format!("GP kernel matrix of output {a}"), &kn, 1e-10 * sf2)?;
            beta.set_column(a, &chol.solve(&targets.column(a).into_owned()));
            if inverse {
                iks.push(chol.inverse());
                ks.push(k);
            }
            jitters.push(jitter);
        }
        Ok(GpSet {
            inputs,
            targets,
            hyp,
            beta,
            ik: iks,
            k: ks,
            jitter: jitters,
        })
    }

    /// Number of training points n.
    pub fn n(&self) -> usize {
        self.inputs.nrows()
    }
    /// Input dimension D.
    pub fn d(&self) -> usize {
        self.inputs.ncols()
    }
    /// Output dimension E.
    pub fn e(&self) -> usize {
        self.beta.ncols()
    }
    /// Squared length-scales of output `a`, length D.
    pub fn lambda(&self, a: usize) -> Vec<f64> {
        (0..self.d())
            .map(|k| math::exp(2.0 * self.hyp[(k, a)]))
            .collect()
    }
    /// Signal variance sf² of output `a`.
    pub fn sf2(&self, a: usize) -> f64 {
        math::exp(2.0 * self.hyp[(self.d(), a)])
    }
    /// Noise variance sn² of output `a`.
    pub fn sn2(&self, a: usize) -> f64 {
        math::exp(2.0 * self.hyp[(self.d() + 1, a)])
    }
}
