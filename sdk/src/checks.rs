//! Input checks every role's wrapper runs before a plugin sees the data, and conversions
//! between the WIT types and `pilco-gauss`.

use crate::types::{Gaussian, LengthProblem, PluginError};
use pilco_gauss::{DMatrix, DVector, GaussError};

/// `x` must have `expected` entries.
pub fn length(what: &str, x: &[f64], expected: usize) -> Result<(), PluginError> {
    if x.len() == expected {
        Ok(())
    } else {
        Err(PluginError::WrongLength(LengthProblem {
            what: what.to_string(),
            expected: expected as u32,
            got: x.len() as u32,
        }))
    }
}

/// Every entry of `x` must be finite.
pub fn finite(what: &str, x: &[f64]) -> Result<(), PluginError> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(PluginError::NonFinite(format!("{what}[{i}] = {}", x[i]))),
        None => Ok(()),
    }
}

/// Length and finiteness together.
pub fn vector(what: &str, x: &[f64], expected: usize) -> Result<(), PluginError> {
    length(what, x, expected)?;
    finite(what, x)
}

/// A Gaussian of dimension `d`: sizes, finiteness, symmetry (to 1e-9 relative) and a
/// non-negative diagonal. Returns nalgebra copies, the covariance symmetrised.
pub fn gaussian(
    what: &str,
    g: &Gaussian,
    d: usize,
) -> Result<(DVector<f64>, DMatrix<f64>), PluginError> {
    vector(&format!("{what}.mean"), &g.mean, d)?;
    vector(&format!("{what}.cov"), &g.cov, d * d)?;
    let s = DMatrix::from_column_slice(d, d, &g.cov);
    let scale = s.iter().fold(1e-300f64, |m, x| m.max(x.abs()));
    for i in 0..d {
        if s[(i, i)] < 0.0 {
            return Err(PluginError::Other(format!(
                "{what}.cov has a negative variance at ({i},{i}): {}",
                s[(i, i)]
            )));
        }
        for j in 0..i {
            if (s[(i, j)] - s[(j, i)]).abs() > 1e-9 * scale {
                return Err(PluginError::Other(format!(
                    "{what}.cov is not symmetric: ({i},{j}) = {} but ({j},{i}) = {}",
                    s[(i, j)],
                    s[(j, i)]
                )));
            }
        }
    }
    Ok((
        DVector::from_column_slice(&g.mean),
        (&s + s.transpose()) * 0.5,
    ))
}

/// A numerical block's error as a plugin error.
pub fn gauss_error(e: GaussError) -> PluginError {
    match e {
        GaussError::NonFinite { what, index } => PluginError::NonFinite(format!("{what}[{index}]")),
        other => PluginError::Other(other.to_string()),
    }
}

/// A Gaussian from a mean and a diagonal of variances.
pub fn diag_gaussian(mean: &[f64], var: &[f64]) -> Gaussian {
    let d = mean.len();
    let mut cov = vec![0.0; d * d];
    for i in 0..d {
        cov[i + i * d] = var[i];
    }
    Gaussian {
        mean: mean.to_vec(),
        cov,
    }
}
