//! Errors of the numerical blocks.

/// What went wrong in a block. Every variant names the quantity at fault.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GaussError {
    /// An argument of the wrong size.
    #[error("{what} has the wrong size: expected {expected}, got {got}")]
    Dimension {
        what: String,
        expected: String,
        got: String,
    },
    /// A NaN or infinite entry.
    #[error("{what} has a NaN or infinite entry at index {index}")]
    NonFinite { what: String, index: usize },
    /// A matrix that should be positive definite is not, even after adding jitter.
    #[error("{what} is not positive definite ({detail})")]
    NotPositiveDefinite { what: String, detail: String },
    /// A hyper-parameter or setting outside its valid range.
    #[error("{what}: {reason}")]
    Invalid { what: String, reason: String },
}

/// Check that every entry of `x` is finite; the error names `what` and the first bad index.
pub fn check_finite(what: &str, x: &[f64]) -> Result<(), GaussError> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(GaussError::NonFinite {
            what: what.to_string(),
            index,
        }),
        None => Ok(()),
    }
}

/// Check a length; the error names `what`.
pub fn check_len(what: &str, x: &[f64], expected: usize) -> Result<(), GaussError> {
    if x.len() == expected {
        Ok(())
    } else {
        Err(GaussError::Dimension {
            what: what.to_string(),
            expected: expected.to_string(),
            got: x.len().to_string(),
        })
    }
}
