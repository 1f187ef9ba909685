//! GP hyper-parameter training: minimise the negative log marginal likelihood with pilco's
//! curbs (`gpr.m`, `hypCurb.m`, `train.m`) by L-BFGS with the analytic gradient.
//!
//! Per output, `lh = [log l_1..log l_D; log sf; log sn]`, kernel
//! `k(x,x') = sf² exp(−½ Σ_d (x_d−x'_d)²/l_d²) + sn² δ`. With α = K⁻¹y and W = K⁻¹ − ααᵀ:
//! `nlml = ½ yᵀα + ½ log|K| + (n/2) log 2π`, `∂nlml/∂θ = ½ tr(W ∂K/∂θ)`.
//! The curbs against degenerate hyper-parameters are [`super::curb`]'s.

pub use super::curb::Curb;
pub use super::likelihood::{NlmlWork, nlml, nlml_in, nlml_sourced};
use crate::optim::{LbfgsParams, minimize};
use pilco_gauss::rng::Rng;
use pilco_gauss::{DMatrix, DVector, GaussError};

/// Sample std (normalised by n−1) of each column.
pub fn column_std(x: &DMatrix<f64>) -> Vec<f64> {
    let n = x.nrows() as f64;
    (0..x.ncols())
        .map(|k| {
            let m = x.column(k).sum() / n;
            (x.column(k).iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0)).sqrt()
        })
        .collect()
}

/// pilco's initial hyper-parameters: log std of each input, log std(y), log std(y)/10.
pub fn initial_hyp(x_std: &[f64], y_std: f64) -> Vec<f64> {
    let mut lh: Vec<f64> = x_std.iter().map(|s| s.ln()).collect();
    lh.push(y_std.ln());
    lh.push((y_std / 10.0).ln());
    lh
}

/// Training settings.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainConfig {
    /// Objective evaluations for a cold start (pilco: 500).
    pub max_evals: usize,
    /// Objective evaluations when warm-started from the previous episode's hyper-parameters.
    pub warm_max_evals: usize,
    /// Extra random restarts (perturbing the start by N(0, 1) in log space); the best wins.
    pub restarts: usize,
    pub snr: f64,
    pub ls: f64,
    /// The length-scale curb below the data's spread (0: `ls`).
    pub ls_short: f64,
    /// Smallest noise std, relative to the output's std.
    pub noise_floor_rel: f64,
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            max_evals: 500,
            warm_max_evals: 150,
            restarts: 0,
            snr: 1000.0,
            ls: 100.0,
            ls_short: 0.0,
            noise_floor_rel: 1e-4,
            seed: 1,
        }
    }
}

/// Result for one output.
#[derive(Clone, Debug)]
pub struct OutputFit {
    pub lh: Vec<f64>,
    pub nlml: f64,
    pub evals: usize,
}

/// Train one output's hyper-parameters from `start` (or pilco's initial values).
pub fn train_output(
    x: &DMatrix<f64>,
    y: &DVector<f64>,
    x_std: &[f64],
    start: Option<&[f64]>,
    cfg: &TrainConfig,
    output: usize,
) -> Result<OutputFit, GaussError> {
    train_sourced(x, y, x_std, start, cfg, output, None)
}

/// [`train_output`] with a second source of data from row `prior_from` on
/// ([`nlml_sourced`]): `lh` then has D+3 entries, the last log sp (initially pilco's log sn).
pub fn train_sourced(
    x: &DMatrix<f64>,
    y: &DVector<f64>,
    x_std: &[f64],
    start: Option<&[f64]>,
    cfg: &TrainConfig,
    output: usize,
    prior_from: Option<usize>,
) -> Result<OutputFit, GaussError> {
    let y_std = column_std(&DMatrix::from_column_slice(y.len(), 1, y.as_slice()))[0];
    let curb = Curb {
        snr: cfg.snr,
        ls: cfg.ls,
        ls_short: if cfg.ls_short > 0.0 {
            cfg.ls_short
        } else {
            cfg.ls
        },
        std: x_std.to_vec(),
        noise_floor: cfg.noise_floor_rel * y_std,
    };
    let mut init = initial_hyp(x_std, y_std);
    if prior_from.is_some() {
        init.push(init[init.len() - 1]);
    }
    let (first, budget) = match start {
        Some(s) if s.len() == init.len() && s.iter().all(|v| v.is_finite()) => {
            (s.to_vec(), cfg.warm_max_evals)
        }
        _ => (init.clone(), cfg.max_evals),
    };
    let mut rng = Rng::with_stream(cfg.seed, output as u64);
    let mut starts = vec![first];
    for _ in 0..cfg.restarts {
        starts.push(init.iter().map(|v| v + rng.normal()).collect());
    }
    if prior_from.is_some() {
        // also from the second source trusted less than the first (its noise std at the
        // targets' std): where the sources disagree, a start with equal noise fits the larger
        // source and blames the disagreement on the smaller one's, a worse likelihood
        let mut distrust = init.clone();
        let k = distrust.len() - 1;
        distrust[k] = y_std.ln();
        starts.push(distrust);
    }
    let mut best: Option<OutputFit> = None;
    let mut last_err = None;
    let mut work = NlmlWork::new(x.nrows());
    for s0 in starts {
        let prm = LbfgsParams {
            max_evals: budget,
            max_iters: budget,
            gtol: 1e-6,
            ftol: 1e-10,
            ..Default::default()
        };
        // hyper-parameters at which K is not positive definite or a term overflows have no
        // likelihood: a non-finite value the line search backs off from (the error is kept
        // for the report if no start finds one); a wrong size is an error of the call
        let out = minimize(
            |lh, g| match nlml_sourced(&mut work, lh, x, y, prior_from, Some(&curb), Some(g)) {
                Ok(v) => Ok(v),
                Err(e @ GaussError::Dimension { .. }) => Err(e),
                Err(e) => {
                    last_err = Some(e);
                    Ok(f64::NAN)
                }
            },
            &s0,
            &prm,
            &mut crate::optim::quiet(),
        )
        .map_err(|f| f.error)?;
        if out.f.is_finite() && best.as_ref().is_none_or(|b| out.f < b.nlml) {
            best = Some(OutputFit {
                lh: out.x,
                nlml: out.f,
                evals: out.evals,
            });
        }
    }
    best.ok_or_else(|| {
        last_err.unwrap_or(GaussError::Invalid {
            what: format!("GP output {output}"),
            reason: "training found no finite likelihood".into(),
        })
    })
}
