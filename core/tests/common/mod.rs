//! What the optimiser's tests share.

use pilco_core::optim::{LbfgsParams, Outcome, minimize, quiet};

/// `minimize` of an objective that never fails, without an observer.
pub fn min(mut f: impl FnMut(&[f64], &mut [f64]) -> f64, x0: &[f64], prm: &LbfgsParams) -> Outcome {
    minimize(|x, g| Ok::<f64, ()>(f(x, g)), x0, prm, &mut quiet())
        .expect("the objective does not fail")
}
