//! Fitting the dynamics model: one GP per state dimension over `[x, u]`, targets the state
//! differences; hyper-parameters trained (warm-started from the last fit), then the solves a
//! prediction needs are cached in a [`GpSet`]. Above a configurable data size the model is a
//! sparse FITC approximation on inducing inputs (Snelson & Ghahramani 2006, as pilco's
//! `fitc.m`/`gp1d.m`), which the same moment-matching code evaluates.

use super::linalg::chol;
use super::train::{OutputFit, TrainConfig, column_std, train_sourced};
use pilco_gauss::gp::{GpSet, kernel_matrix};
use pilco_gauss::rng::Rng;
use pilco_gauss::{DMatrix, DVector, GaussError};
use rayon::prelude::*;

/// Model settings.
#[derive(Clone, Debug, PartialEq)]
pub struct GpConfig {
    pub train: TrainConfig,
    /// Use the sparse approximation when there are more training points than this (0: never).
    pub sparse_above: usize,
    /// Number of inducing inputs of the sparse approximation.
    pub inducing: usize,
    /// Evaluations of the FITC likelihood spent training the inducing inputs from their
    /// farthest-point start, as pilco does ([`super::inducing`]; 0: farthest points only).
    pub inducing_evals: usize,
}

impl Default for GpConfig {
    fn default() -> Self {
        GpConfig {
            train: TrainConfig::default(),
            sparse_above: 400,
            inducing: 200,
            inducing_evals: 0,
        }
    }
}

/// What a fit did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FitReport {
    pub n: usize,
    pub sparse: bool,
    /// Inducing inputs used (sparse) or n (full).
    pub basis: usize,
    /// Per output: negative log marginal likelihood (with curbs) at the optimum, evaluations.
    pub nlml: Vec<f64>,
    pub evals: Vec<usize>,
    /// Hyper-parameters, (D+2) x E column-major.
    pub hyp: Vec<f64>,
    pub jitter: Vec<f64>,
    /// The sparse model's inducing-input training, when it ran.
    pub inducing: Option<super::inducing::InducingReport>,
    /// A second source's log noise std per output ([`fit_sourced`]; empty: one source).
    pub prior_noise: Vec<f64>,
}

/// Why the data cannot be modelled; names the column and the value.
fn data_error(reason: String) -> GaussError {
    GaussError::Invalid {
        what: "GP training data".into(),
        reason,
    }
}

/// Check the training data: enough points, finite, non-constant columns.
pub fn check_data(
    inputs: &DMatrix<f64>,
    targets: &DMatrix<f64>,
    input_names: &[String],
    output_names: &[String],
) -> Result<(), GaussError> {
    let n = inputs.nrows();
    if n < 3 {
        return Err(data_error(format!("needs at least 3 transitions, got {n}")));
    }
    if targets.nrows() != n {
        return Err(data_error(format!(
            "{n} inputs but {} targets",
            targets.nrows()
        )));
    }
    let name = |names: &[String], k: usize, kind: &str| {
        names
            .get(k)
            .cloned()
            .unwrap_or_else(|| format!("{kind} {k}"))
    };
    for (m, names, kind) in [
        (inputs, input_names, "input"),
        (targets, output_names, "target"),
    ] {
        for k in 0..m.ncols() {
            if let Some(i) = m.column(k).iter().position(|v| !v.is_finite()) {
                return Err(data_error(format!(
                    "{} is {} at transition {i}",
                    name(names, k, kind),
                    m[(i, k)]
                )));
            }
        }
        for (k, s) in column_std(m).iter().enumerate() {
            if !(*s > 0.0) {
                return Err(data_error(format!(
                    "{} is constant ({}) over all {n} transitions, so nothing can be learned about it (did the plant move? did the control vary?)",
                    name(names, k, kind),
                    m[(0, k)]
                )));
            }
        }
    }
    Ok(())
}

/// Fit the model; `warm` are the previous hyper-parameters ((D+2) x E) to start from.
pub fn fit(
    inputs: &DMatrix<f64>,
    targets: &DMatrix<f64>,
    warm: Option<&DMatrix<f64>>,
    cfg: &GpConfig,
) -> Result<(GpSet, FitReport), GaussError> {
    fit_sourced(inputs, targets, warm, None, cfg)
}

/// A second source of training data: the rows from `from` on (another plant's transitions)
/// carry an extra noise variance per output, trained with the hyper-parameters; `warm` are
/// its log std per output from the last fit, if any.
#[derive(Clone, Debug, PartialEq)]
pub struct Sourced<'a> {
    pub from: usize,
    pub warm: Option<&'a [f64]>,
}

/// [`fit`] with the rows from `prior.from` on a second source with their own noise
/// ([`super::likelihood::nlml_sourced`]); the report's `prior_noise` is its log std per output.
pub fn fit_sourced(
    inputs: &DMatrix<f64>,
    targets: &DMatrix<f64>,
    warm: Option<&DMatrix<f64>>,
    prior: Option<Sourced<'_>>,
    cfg: &GpConfig,
) -> Result<(GpSet, FitReport), GaussError> {
    let (n, d) = inputs.shape();
    let e = targets.ncols();
    let prior = prior.filter(|p| p.from < n);
    let sparse = cfg.sparse_above > 0 && n > cfg.sparse_above && cfg.inducing < n;
    // Hyper-parameters are trained on all data, or on a random subset for the sparse model.
    let mut sub_from = prior.as_ref().map(|p| p.from);
    let (tx, ty) = if sparse {
        let mut rng = Rng::new(cfg.train.seed ^ n as u64);
        let mut idx: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            idx.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
        }
        idx.truncate(cfg.sparse_above);
        idx.sort_unstable();
        // (sorted: the second source's rows stay last)
        sub_from = prior
            .as_ref()
            .map(|p| idx.iter().filter(|&&i| i < p.from).count());
        (
            DMatrix::from_fn(idx.len(), d, |r, c| inputs[(idx[r], c)]),
            DMatrix::from_fn(idx.len(), e, |r, c| targets[(idx[r], c)]),
        )
    } else {
        (inputs.clone(), targets.clone())
    };
    let sub_from = sub_from.filter(|&f| f < tx.nrows());
    let x_std = column_std(&tx);
    let fits: Vec<OutputFit> = (0..e)
        .into_par_iter()
        .map(|a| {
            let mut start: Option<Vec<f64>> = warm
                .filter(|w| w.shape() == (d + 2, e))
                .map(|w| w.column(a).iter().copied().collect());
            if let (Some(s), Some(_)) = (start.as_mut(), sub_from) {
                // the second source's noise from the last fit, else from its sn
                let sp = prior
                    .as_ref()
                    .and_then(|p| p.warm)
                    .filter(|w| w.len() == e)
                    .map_or(s[d + 1], |w| w[a]);
                s.push(sp);
            }
            train_sourced(
                &tx,
                &ty.column(a).into_owned(),
                &x_std,
                start.as_deref(),
                &cfg.train,
                a,
                sub_from,
            )
        })
        .collect::<Result<_, _>>()?;
    let mut hyp = DMatrix::zeros(d + 2, e);
    for (a, f) in fits.iter().enumerate() {
        hyp.column_mut(a).copy_from_slice(&f.lh[..d + 2]);
    }
    // the second source's log std per output (empty: one source)
    let prior_noise: Vec<f64> = match sub_from {
        Some(_) => fits.iter().map(|f| f.lh[d + 2]).collect(),
        None => Vec::new(),
    };
    let extra = prior
        .as_ref()
        .filter(|_| !prior_noise.is_empty())
        .map(|p| (p.from, prior_noise.as_slice()));
    let mut inducing = None;
    let gp = if sparse {
        let mut z = farthest_inputs(inputs, &hyp, cfg.inducing);
        let mut ridge = 0.0;
        if cfg.inducing_evals > 0 {
            let (trained, rep) =
                super::inducing::train(&z, inputs, targets, &hyp, cfg.inducing_evals);
            z = trained;
            inducing = rep;
            ridge = super::inducing::RIDGE;
        }
        fitc_sourced(inputs, targets, &hyp, z, ridge, extra)?
    } else {
        full_sourced(inputs, targets, &hyp, extra)?
    };
    let report = FitReport {
        n,
        sparse,
        basis: gp.n(),
        nlml: fits.iter().map(|f| f.nlml).collect(),
        evals: fits.iter().map(|f| f.evals).collect(),
        hyp: hyp.as_slice().to_vec(),
        jitter: gp.jitter.clone(),
        inducing,
        prior_noise,
    };
    Ok((gp, report))
}

/// The full GP's cached solves: β_a = (K_a + sn² I)⁻¹ y_a and the inverses.
pub fn full(
    inputs: &DMatrix<f64>,
    targets: &DMatrix<f64>,
    hyp: &DMatrix<f64>,
) -> Result<GpSet, GaussError> {
    full_sourced(inputs, targets, hyp, None)
}

/// [`full`] with `extra` = (first row, log std per output): those rows' noise is sn² + sp².
pub fn full_sourced(
    inputs: &DMatrix<f64>,
    targets: &DMatrix<f64>,
    hyp: &DMatrix<f64>,
    extra: Option<(usize, &[f64])>,
) -> Result<GpSet, GaussError> {
    let (n, d) = inputs.shape();
    let e = targets.ncols();
    let parts: Vec<(DVector<f64>, DMatrix<f64>, f64)> = (0..e)
        .into_par_iter()
        .map(|a| {
            let mut k = kernel_matrix(inputs, inputs, hyp, a);
            let sn2 = (2.0 * hyp[(d + 1, a)]).exp();
            for i in 0..n {
                k[(i, i)] += sn2;
            }
            if let Some((from, lsp)) = extra {
                let sp2 = (2.0 * lsp[a]).exp();
                for i in from..n {
                    k[(i, i)] += sp2;
                }
            }
            let (c, jit) = chol(
                &format!("GP kernel matrix of output {a}"),
                &k,
                1e-10 * (2.0 * hyp[(d, a)]).exp(),
            )?;
            Ok((c.solve(&targets.column(a).into_owned()), c.inverse(), jit))
        })
        .collect::<Result<_, GaussError>>()?;
    let mut beta = DMatrix::zeros(n, e);
    let (mut ik, mut jitter) = (Vec::new(), Vec::new());
    for (a, (b, inv, j)) in parts.into_iter().enumerate() {
        beta.set_column(a, &b);
        ik.push(inv);
        jitter.push(j);
    }
    Ok(GpSet {
        inputs: inputs.clone(),
        targets: targets.clone(),
        hyp: hyp.clone(),
        beta,
        ik,
        k: Vec::new(),
        jitter,
    })
}

/// Greedy farthest-point selection of `m` rows of `x`, distances scaled by `scale` per column.
pub fn farthest_points(x: &DMatrix<f64>, m: usize, scale: &[f64]) -> Vec<usize> {
    let (n, d) = x.shape();
    let dist = |i: usize, j: usize| {
        (0..d)
            .map(|k| ((x[(i, k)] - x[(j, k)]) / scale[k]).powi(2))
            .sum::<f64>()
    };
    let mut chosen = vec![0usize];
    let mut near: Vec<f64> = (0..n).map(|i| dist(i, 0)).collect();
    while chosen.len() < m.min(n) {
        let (best, _) =
            near.iter().enumerate().fold(
                (0, -1.0),
                |acc, (i, v)| if *v > acc.1 { (i, *v) } else { acc },
            );
        chosen.push(best);
        for i in 0..n {
            near[i] = near[i].min(dist(i, best));
        }
    }
    chosen
}

/// FITC on `m` inducing inputs chosen by farthest-point sampling in length-scale units:
/// Λ = diag(K_nn − Q_nn) + sn² I, Σ = (K_mm + K_mn Λ⁻¹ K_nm)⁻¹, β_m = Σ K_mn Λ⁻¹ y, and the
/// matrix of the predictive variance K_mm⁻¹ − Σ.
///
/// Computed in the well-conditioned form (Snelson's): with K_mm = L Lᵀ, V = L⁻¹ K_mn and
/// B = I + V Λ⁻¹ Vᵀ (eigenvalues >= 1), β_m = L⁻ᵀ B⁻¹ V Λ⁻¹ y and K_mm⁻¹ − Σ = L⁻ᵀ (I − B⁻¹) L⁻¹.
/// Forming K_mm⁻¹ and Σ and subtracting them loses every digit when K_mm is ill-conditioned
/// (measured on a cart-pole run: J of a good policy 37.9 instead of 13.6 at 200 inducing inputs).
pub fn fitc(
    inputs: &DMatrix<f64>,
    targets: &DMatrix<f64>,
    hyp: &DMatrix<f64>,
    m: usize,
) -> Result<GpSet, GaussError> {
    fitc_sourced(
        inputs,
        targets,
        hyp,
        farthest_inputs(inputs, hyp, m),
        0.0,
        None,
    )
}

/// `m` rows of `inputs` by farthest-point sampling in units of the length-scales (averaged
/// over the outputs).
pub fn farthest_inputs(inputs: &DMatrix<f64>, hyp: &DMatrix<f64>, m: usize) -> DMatrix<f64> {
    let d = inputs.ncols();
    let e = hyp.ncols();
    let scale: Vec<f64> = (0..d)
        .map(|k| (0..e).map(|a| hyp[(k, a)].exp()).sum::<f64>() / e as f64)
        .collect();
    let idx = farthest_points(inputs, m, &scale);
    DMatrix::from_fn(idx.len(), d, |r, c| inputs[(idx[r], c)])
}

/// FITC (as [`fitc`]) on the given inducing inputs `z` (M x D), with `ridge` x sf² on K_mm's
/// diagonal (inducing inputs trained with pilco's ridge must be used with it: trained, they
/// may sit closer than K_mm without it can resolve), and `extra` = (first row, log std per
/// output) for a second source of data, whose rows' Λ gets sp² (None: one source).
pub fn fitc_sourced(
    inputs: &DMatrix<f64>,
    targets: &DMatrix<f64>,
    hyp: &DMatrix<f64>,
    z: DMatrix<f64>,
    ridge: f64,
    extra: Option<(usize, &[f64])>,
) -> Result<GpSet, GaussError> {
    let (n, d) = inputs.shape();
    let e = targets.ncols();
    let mm = z.nrows();
    let parts: Vec<(DVector<f64>, DMatrix<f64>, f64)> = (0..e)
        .into_par_iter()
        .map(|a| {
            let sf2 = (2.0 * hyp[(d, a)]).exp();
            let sn2 = (2.0 * hyp[(d + 1, a)]).exp();
            let mut kmm = kernel_matrix(&z, &z, hyp, a);
            if ridge > 0.0 {
                for i in 0..mm {
                    kmm[(i, i)] += ridge * sf2;
                }
            }
            let kmn = kernel_matrix(&z, inputs, hyp, a); // M x n
            let (cmm, jit) = chol(
                &format!("inducing kernel matrix of output {a}"),
                &kmm,
                1e-8 * sf2,
            )?;
            let l = cmm.l();
            let singular = || GaussError::NotPositiveDefinite {
                what: format!("inducing kernel matrix of output {a}"),
                detail: "a zero on the diagonal of its Cholesky factor".into(),
            };
            let v = l.solve_lower_triangular(&kmn).ok_or_else(singular)?; // L⁻¹ K_mn
            let sp2 = extra.map_or(0.0, |(_, lsp)| (2.0 * lsp[a]).exp());
            let from = extra.map_or(n, |(f, _)| f);
            let lam: Vec<f64> = (0..n)
                .map(|i| {
                    let l = (sf2 - v.column(i).norm_squared()).max(0.0) + sn2;
                    if i >= from { l + sp2 } else { l }
                })
                .collect();
            let mut w = v.clone(); // V Λ^-1/2
            for i in 0..n {
                w.column_mut(i).scale_mut(1.0 / lam[i].sqrt());
            }
            let mut b = &w * w.transpose();
            for i in 0..mm {
                b[(i, i)] += 1.0;
            }
            let (cb, _) = chol(
                &format!("FITC matrix I + V Λ⁻¹ Vᵀ of output {a}"),
                &b,
                1e-12,
            )?;
            let ylam = DVector::from_fn(n, |i, _| targets[(i, a)] / lam[i]);
            let beta = l
                .tr_solve_lower_triangular(&cb.solve(&(&v * ylam)))
                .ok_or_else(singular)?;
            let mut core = -cb.inverse(); // I − B⁻¹
            for i in 0..mm {
                core[(i, i)] += 1.0;
            }
            let li = l
                .solve_lower_triangular(&DMatrix::identity(mm, mm))
                .ok_or_else(singular)?; // L⁻¹
            let mut ik = li.transpose() * core * &li;
            for i in 0..mm {
                for j in 0..i {
                    let s = 0.5 * (ik[(i, j)] + ik[(j, i)]);
                    ik[(i, j)] = s;
                    ik[(j, i)] = s;
                }
            }
            Ok((beta, ik, jit))
        })
        .collect::<Result<_, GaussError>>()?;
    let mut beta = DMatrix::zeros(mm, e);
    let (mut ik, mut jitter) = (Vec::new(), Vec::new());
    for (a, (b, inv, j)) in parts.into_iter().enumerate() {
        beta.set_column(a, &b);
        ik.push(inv);
        jitter.push(j);
    }
    Ok(GpSet {
        inputs: z,
        targets: DMatrix::zeros(mm, e),
        hyp: hyp.clone(),
        beta,
        ik,
        k: Vec::new(),
        jitter,
    })
}
