//! FITC's inducing inputs trained as pilco trains them (`gp/train.m` step 2b, `gp/fitc.m`):
//! with the hyper-parameters fixed, minimise the FITC negative log marginal likelihood,
//! summed over the outputs (the inducing inputs Z, M x D, are shared), over Z.
//!
//! For one output (hyper-parameters ℓ, sf², sn²; X the n x D inputs, y the targets):
//! K_mm = k(Z, Z) + ridge I, K_mn = k(Z, X), λ_i = sf² + sn² − k_iᵀ K_mm⁻¹ k_i (k_i = K_mn's
//! column i), Λ = diag(λ), C = K_nm K_mm⁻¹ K_mn + Λ, and
//!
//! ```text
//!   nlml = ½ log|C| + ½ yᵀ C⁻¹ y + n/2 log 2π
//!        = ½ (log|B| + Σ log λ_i + yᵀ Λ⁻¹ y − (V r)ᵀ B⁻¹ (V r)) + n/2 log 2π,
//! ```
//!
//! with K_mm = L Lᵀ, V = L⁻¹ K_mn, B = I + V Λ⁻¹ Vᵀ (well conditioned) and r = Λ⁻¹ y.
//! The gradient is by adjoints of K_mm and K_mn (A = K_mm + K_mn Λ⁻¹ K_nm = L B Lᵀ,
//! w = A⁻¹ K_mn r, Ā = ½ (A⁻¹ + w wᵀ)):
//! K̄_mm = Ā − ½ K_mm⁻¹ + P diag(λ̄) Pᵀ and K̄_mn = 2 Ā K_mn Λ⁻¹ − w rᵀ − 2 P diag(λ̄), with
//! P = K_mm⁻¹ K_mn and λ̄_i = ½/λ_i − (k_iᵀ Ā k_i)/λ_i² − ½ y_i²/λ_i² + (w ᵀk_i) y_i/λ_i²; then
//! through the SE kernel, ∂k(z, x)/∂z_k = −k(z, x) (z_k − x_k)/ℓ_k².

use pilco_gauss::gp::kernel_matrix;
use pilco_gauss::{DMatrix, DVector};

/// The ridge on K_mm's diagonal, relative to sf² (pilco: 1e-6 absolute).
pub const RIDGE: f64 = 1e-6;

/// The FITC nlml summed over the outputs at inducing inputs `z` (M x D), and its gradient with
/// respect to z (M x D); `hyp` is (D+2) x E (log ℓ, log sf, log sn per column). None where it
/// has no value (K_mm or B does not factorise, or a λ_i is not positive).
pub fn nlml_and_grad(
    z: &DMatrix<f64>,
    x: &DMatrix<f64>,
    y: &DMatrix<f64>,
    hyp: &DMatrix<f64>,
) -> Option<(f64, DMatrix<f64>)> {
    let (n, d) = x.shape();
    let m = z.nrows();
    let mut total = 0.0;
    let mut grad = DMatrix::zeros(m, d);
    for a in 0..y.ncols() {
        let sf2 = (2.0 * hyp[(d, a)]).exp();
        let sn2 = (2.0 * hyp[(d + 1, a)]).exp();
        let kmm0 = kernel_matrix(z, z, hyp, a);
        let mut kmm = kmm0.clone();
        for i in 0..m {
            kmm[(i, i)] += RIDGE * sf2;
        }
        let kmn = kernel_matrix(z, x, hyp, a); // M x n
        let l = kmm.clone().cholesky()?.l();
        let v = l.solve_lower_triangular(&kmn)?; // L⁻¹ K_mn
        let lam: Vec<f64> = (0..n)
            .map(|i| sf2 + sn2 - v.column(i).norm_squared())
            .collect();
        if lam.iter().any(|&l| !(l > 0.0)) {
            return None;
        }
        let yv = y.column(a);
        let r = DVector::from_fn(n, |i, _| yv[i] / lam[i]);
        let mut vl = v.clone(); // V Λ⁻¹
        for i in 0..n {
            vl.column_mut(i).scale_mut(1.0 / lam[i]);
        }
        let mut b = &vl * v.transpose();
        for i in 0..m {
            b[(i, i)] += 1.0;
        }
        let cb = b.cholesky()?;
        let vr = &v * &r;
        let bvr = cb.solve(&vr);
        let logdet_b = 2.0 * cb.l().diagonal().iter().map(|x| x.ln()).sum::<f64>();
        let quad = yv.iter().zip(&lam).map(|(y, l)| y * y / l).sum::<f64>() - vr.dot(&bvr);
        total += 0.5 * (logdet_b + lam.iter().map(|l| l.ln()).sum::<f64>() + quad)
            + 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();

        // adjoints
        let lt_inv = |mat: &DMatrix<f64>| l.tr_solve_lower_triangular(mat);
        let w = lt_inv(&DMatrix::from_column_slice(m, 1, bvr.as_slice()))?
            .column(0)
            .into_owned(); // A⁻¹ K_mn r
        let a_inv_kmn = lt_inv(&cb.solve(&v))?; // A⁻¹ K_mn (M x n)
        let p = lt_inv(&v)?; // K_mm⁻¹ K_mn
        let kw = kmn.transpose() * &w; // k_iᵀ w
        // k_iᵀ Ā k_i = ½ (k_iᵀ A⁻¹ k_i + (k_iᵀ w)²)
        let lbar: Vec<f64> = (0..n)
            .map(|i| {
                let kak = kmn.column(i).dot(&a_inv_kmn.column(i));
                let kabark = 0.5 * (kak + kw[i] * kw[i]);
                let l2 = lam[i] * lam[i];
                0.5 / lam[i] - kabark / l2 - 0.5 * yv[i] * yv[i] / l2 + kw[i] * yv[i] / l2
            })
            .collect();
        // K̄_mm = ½ (A⁻¹ + w wᵀ) − ½ K_mm⁻¹ + P diag(λ̄) Pᵀ
        let a_inv = lt_inv(&cb.solve(&lt_inv(&DMatrix::identity(m, m))?.transpose()))?;
        let kmm_inv = lt_inv(&l.solve_lower_triangular(&DMatrix::identity(m, m))?)?;
        let mut pl = p.clone();
        for i in 0..n {
            pl.column_mut(i).scale_mut(lbar[i]);
        }
        let kbar_mm = (&a_inv + &w * w.transpose()) * 0.5 - kmm_inv * 0.5 + &pl * p.transpose();
        // K̄_mn = (A⁻¹ K_mn + w (wᵀ K_mn)) Λ⁻¹ − w rᵀ − 2 P diag(λ̄)
        let mut kbar_mn = &a_inv_kmn + &w * kw.transpose();
        for i in 0..n {
            kbar_mn.column_mut(i).scale_mut(1.0 / lam[i]);
        }
        kbar_mn -= &w * r.transpose();
        kbar_mn -= pl * 2.0;
        // through the kernel: Σ_q G_pq K_pq (z_qk − z_pk)/ℓ_k² with G = K̄ + K̄ᵀ, and
        // Σ_i K̄_pi K_pi (x_ik − z_pk)/ℓ_k²
        let g = (&kbar_mm + kbar_mm.transpose()).component_mul(&kmm0);
        let h = kbar_mn.component_mul(&kmn);
        let gz = &g * z;
        let hx = &h * x;
        for k in 0..d {
            let il2 = (-2.0 * hyp[(k, a)]).exp();
            for pi in 0..m {
                let gs: f64 = g.row(pi).sum();
                let hs: f64 = h.row(pi).sum();
                grad[(pi, k)] +=
                    il2 * ((gz[(pi, k)] - gs * z[(pi, k)]) + (hx[(pi, k)] - hs * z[(pi, k)]));
            }
        }
    }
    Some((total, grad))
}

/// What training the inducing inputs did: the summed nlml at the start and at the end, and
/// the evaluations used.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InducingReport {
    pub nlml_start: f64,
    pub nlml_end: f64,
    pub evals: usize,
}

/// Train the inducing inputs from `z0` (M x D) with L-BFGS on [`nlml_and_grad`], at most
/// `max_evals` evaluations (pilco: 500, or 1500 the first time). The result is never worse
/// than `z0` (L-BFGS keeps its best point); `z0` itself is returned, with no report, when the
/// nlml has no value there.
pub fn train(
    z0: &DMatrix<f64>,
    x: &DMatrix<f64>,
    y: &DMatrix<f64>,
    hyp: &DMatrix<f64>,
    max_evals: usize,
) -> (DMatrix<f64>, Option<InducingReport>) {
    let (m, d) = z0.shape();
    let Some((f0, _)) = nlml_and_grad(z0, x, y, hyp) else {
        return (z0.clone(), None);
    };
    let prm = crate::optim::LbfgsParams {
        max_iters: max_evals,
        max_evals,
        gtol: 1e-9,
        ftol: 1e-10,
        ..Default::default()
    };
    let out = crate::optim::minimize(
        |q: &[f64], g: &mut [f64]| -> Result<f64, std::convert::Infallible> {
            Ok(
                match nlml_and_grad(&DMatrix::from_column_slice(m, d, q), x, y, hyp) {
                    Some((f, gr)) => {
                        g.copy_from_slice(gr.as_slice());
                        f
                    }
                    None => f64::NAN,
                },
            )
        },
        z0.as_slice(),
        &prm,
        &mut crate::optim::quiet(),
    );
    match out {
        Ok(o) if o.f.is_finite() && o.f <= f0 => {
            let r = InducingReport {
                nlml_start: f0,
                nlml_end: o.f,
                evals: o.evals,
            };
            (DMatrix::from_column_slice(m, d, &o.x), Some(r))
        }
        _ => (
            z0.clone(),
            Some(InducingReport {
                nlml_start: f0,
                nlml_end: f0,
                evals: 0,
            }),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pilco_gauss::fd;
    use pilco_gauss::rng::Rng;

    #[test]
    fn the_gradient_matches_finite_differences() {
        let mut rng = Rng::new(7);
        let (n, d, m, e) = (40, 2, 8, 2);
        let x = DMatrix::from_fn(n, d, |_, _| rng.normal());
        let y = DMatrix::from_fn(n, e, |i, a| {
            (x[(i, 0)] * (a as f64 + 1.0)).sin() + 0.1 * x[(i, 1)]
        });
        let hyp = DMatrix::from_row_slice(d + 2, e, &[0.0, -0.3, 0.2, 0.4, 0.1, -0.2, -2.0, -1.5]);
        let z = DMatrix::from_fn(m, d, |_, _| rng.normal());
        let (f, g) = nlml_and_grad(&z, &x, &y, &hyp).unwrap();
        assert!(f.is_finite());
        let ana = DMatrix::from_row_slice(1, m * d, g.as_slice());
        let rep = fd::check(
            &|q: &[f64]| {
                vec![
                    nlml_and_grad(&DMatrix::from_column_slice(m, d, q), &x, &y, &hyp)
                        .unwrap()
                        .0,
                ]
            },
            z.as_slice(),
            &ana,
            1e-5,
        );
        assert!(
            rep.max_rel < 1e-5,
            "rel {:.2e} abs {:.2e} at {:?}",
            rep.max_rel,
            rep.max_abs,
            rep.worst
        );
    }

    /// With the inducing inputs at the training inputs, FITC is the full GP: the nlml is the
    /// full GP's (up to the ridge).
    #[test]
    fn at_the_training_inputs_it_is_the_full_gp() {
        let mut rng = Rng::new(3);
        let (n, d) = (12, 2);
        let x = DMatrix::from_fn(n, d, |_, _| rng.normal());
        let y = DMatrix::from_fn(n, 1, |i, _| x[(i, 0)].cos());
        let hyp = DMatrix::from_row_slice(d + 2, 1, &[0.1, 0.3, 0.0, -1.0]);
        let (f, _) = nlml_and_grad(&x, &x, &y, &hyp).unwrap();
        let mut k = kernel_matrix(&x, &x, &hyp, 0);
        for i in 0..n {
            k[(i, i)] += (-2.0f64).exp();
        }
        let c = k.clone().cholesky().unwrap();
        let alpha = c.solve(&y);
        let full = 0.5 * y.column(0).dot(&alpha.column(0))
            + c.l().diagonal().iter().map(|v| v.ln()).sum::<f64>()
            + 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
        assert!((f - full).abs() < 1e-4 * full.abs(), "{f} vs {full}");
    }

    /// Training lowers the nlml from farthest-point inputs, and never raises it.
    #[test]
    fn training_lowers_the_nlml() {
        let mut rng = Rng::new(11);
        let (n, d, m) = (120, 2, 10);
        let x = DMatrix::from_fn(n, d, |_, _| 2.0 * rng.normal());
        let y = DMatrix::from_fn(n, 1, |i, _| {
            (1.5 * x[(i, 0)]).sin() * x[(i, 1)].cos() + 0.01 * rng.normal()
        });
        let hyp = DMatrix::from_row_slice(d + 2, 1, &[-0.5, -0.2, 0.0, -4.0]);
        let idx = crate::gp::model::farthest_points(&x, m, &[1.0, 1.0]);
        let z0 = DMatrix::from_fn(m, d, |r, c| x[(idx[r], c)]);
        let (z, rep) = train(&z0, &x, &y, &hyp, 200);
        let rep = rep.expect("a likelihood at the farthest points");
        assert!(
            rep.evals > 0 && rep.nlml_end < rep.nlml_start - 1.0,
            "{rep:?}"
        );
        assert!((nlml_and_grad(&z, &x, &y, &hyp).unwrap().0 - rep.nlml_end).abs() < 1e-9);
    }
}
