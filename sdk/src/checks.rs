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

/// Whether every entry of `x` is finite: a branch-free pass over the exponent bits (all ones
/// for ±inf and NaN) that vectorises, unlike a search that stops at the first bad entry (the
/// policy's 302 parameters are checked on every call).
pub fn all_finite(x: &[f64]) -> bool {
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    !x.iter()
        .fold(false, |bad, v| bad | (v.to_bits() & EXP == EXP))
}

/// Every entry of `x` must be finite.
pub fn finite(what: &str, x: &[f64]) -> Result<(), PluginError> {
    if all_finite(x) {
        return Ok(());
    }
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
    // the names are formatted only for an error
    if g.mean.len() != d || !all_finite(&g.mean) {
        vector(&format!("{what}.mean"), &g.mean, d)?;
    }
    if g.cov.len() != d * d || !all_finite(&g.cov) {
        vector(&format!("{what}.cov"), &g.cov, d * d)?;
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_finite_finds_every_kind_of_non_finite_entry() {
        let ok = [
            0.0,
            -0.0,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            5e-324,
            -1.5,
        ];
        assert!(all_finite(&ok) && all_finite(&[]));
        for bad in [f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for at in [0, 3, 6] {
                let mut x = ok;
                x[at] = bad;
                assert!(!all_finite(&x), "{bad} at {at}");
                match finite("params", &x) {
                    Err(PluginError::NonFinite(msg)) => {
                        assert!(msg.starts_with(&format!("params[{at}] = ")), "{msg}")
                    }
                    other => panic!("{bad} at {at}: {other:?}"),
                }
            }
        }
    }

    #[test]
    fn a_gaussian_names_its_bad_part() {
        let g = |mean: Vec<f64>, cov: Vec<f64>| Gaussian { mean, cov };
        assert!(gaussian("input", &g(vec![1.0, 2.0], vec![1.0, 0.0, 0.0, 1.0]), 2).is_ok());
        match gaussian("input", &g(vec![1.0], vec![1.0, 0.0, 0.0, 1.0]), 2) {
            Err(PluginError::WrongLength(p)) => {
                assert_eq!((p.what.as_str(), p.got), ("input.mean", 1))
            }
            other => panic!("{other:?}"),
        }
        match gaussian(
            "input",
            &g(vec![1.0, 2.0], vec![1.0, f64::NAN, 0.0, 1.0]),
            2,
        ) {
            Err(PluginError::NonFinite(m)) => assert!(m.starts_with("input.cov[1]"), "{m}"),
            other => panic!("{other:?}"),
        }
    }
}
