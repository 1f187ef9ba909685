//! Policy parameters far out along a line search: a length-scale whose inverse overflows makes
//! the controller's moments report a non-finite quantity (J has no value there, and the search
//! backs off from it), not a covariance that lost its definiteness (which ends a search).

use nalgebra::{DMatrix, DVector};
use pilco_gauss::GaussError;
use pilco_gauss::rbf::RbfController;

fn moments_with_log_lengthscale(c: &RbfController, ell: f64) -> Result<(), GaussError> {
    let mut p = vec![0.0; c.n_params()];
    let [_, oi, ot] = c.offsets();
    p[c.lengthscale_index(0, 0)] = ell;
    for i in 0..c.nb {
        p[oi + i] = 0.1 * i as f64;
        p[oi + i + c.nb] = -0.05 * i as f64;
    }
    for (i, v) in p[ot..].iter_mut().enumerate() {
        *v = 0.1 * (i as f64).sin();
    }
    let s = DMatrix::from_diagonal(&DVector::from_column_slice(&[1e-4, 1e-4]));
    c.moments(&p, &DVector::zeros(2), &s, true).map(|_| ())
}

#[test]
fn an_overflowing_length_scale_is_a_non_finite_value_not_a_lost_definiteness() {
    for c in [
        RbfController::pilco(2, 1, 10, vec![4.0]),
        RbfController::weights(2, 1, 10, vec![4.0]),
    ] {
        // exp(800) overflows: Λ^-½ s Λ^-½ has infinite entries
        match moments_with_log_lengthscale(&c, -800.0) {
            // the pseudo-targets' kernel matrix, or the scaled input covariance
            Err(GaussError::NonFinite { what, .. }) => assert!(
                what.contains("kernel matrix") || what.contains("length-scales"),
                "{what}"
            ),
            other => panic!("expected a non-finite quantity, got {other:?}"),
        }
        // an ordinary length-scale has moments
        moments_with_log_lengthscale(&c, 0.0).unwrap();
    }
}
