//! Checks of what plugins return. A failure is a message naming the field and the value.

use crate::bindings::types::Gaussian;

/// A number for messages: in exponent notation when very large or very small (`1e308`, not
/// 309 digits).
pub fn num(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-6..1e9).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A range limit for messages: `1e6` rather than `1000000` from 1e5 up, plain below.
pub fn bound(x: f64) -> String {
    if x.abs() >= 1e5 {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// `x` has `n` entries, all finite.
pub fn vector(what: &str, x: &[f64], n: usize) -> Result<(), String> {
    if x.len() != n {
        return Err(format!(
            "wrong length: {what} has {} entries, expected {n}",
            x.len()
        ));
    }
    finite(what, x)
}

/// The largest magnitude the host takes in a plugin's moments and Jacobians: the chain rule
/// multiplies a few dozen of them per prediction step, and entries beyond this overflow it.
pub const MAX_MAGNITUDE: f64 = 1e100;

/// Every entry within ±[`MAX_MAGNITUDE`].
pub fn magnitude(what: &str, x: &[f64]) -> Result<(), String> {
    match x.iter().position(|v| v.abs() > MAX_MAGNITUDE) {
        Some(i) => Err(format!(
            "{what}[{i}] is {}, beyond the ±{} the host takes",
            num(x[i]),
            num(MAX_MAGNITUDE)
        )),
        None => Ok(()),
    }
}

/// Every entry is finite.
pub fn finite(what: &str, x: &[f64]) -> Result<(), String> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(format!("non-finite: {what}[{i}] is {}", x[i])),
        None => Ok(()),
    }
}

/// An n x n covariance: finite, symmetric and with a non-negative diagonal to `tol` times
/// max(1, its largest entry) (so rounding noise around a zero variance passes), and PSD to the
/// same tolerance (checked by a Cholesky of cov + tol·scale·I).
pub fn covariance(what: &str, cov: &[f64], n: usize, tol: f64) -> Result<(), String> {
    vector(what, cov, n * n)?;
    let scale = cov.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1.0);
    for i in 0..n {
        if cov[i + i * n] < -tol * scale {
            return Err(format!(
                "{what} has a negative variance at ({i},{i}): {}",
                cov[i + i * n]
            ));
        }
        for j in 0..i {
            let (a, b) = (cov[i + j * n], cov[j + i * n]);
            if (a - b).abs() > tol * scale {
                return Err(format!(
                    "{what} is not symmetric: ({i},{j}) = {a} but ({j},{i}) = {b}"
                ));
            }
        }
    }
    let mut m = nalgebra::DMatrix::from_column_slice(n, n, cov);
    m = (&m + m.transpose()) * 0.5;
    for i in 0..n {
        m[(i, i)] += tol * scale;
    }
    if m.cholesky().is_none() {
        return Err(format!("{what} is not positive semi-definite"));
    }
    Ok(())
}

/// A Gaussian of dimension n.
pub fn gaussian(what: &str, g: &Gaussian, n: usize) -> Result<(), String> {
    vector(&format!("{what}.mean"), &g.mean, n)?;
    covariance(&format!("{what}.cov"), &g.cov, n, 1e-9)
}
