//! The negative log marginal likelihood of one GP output and its gradient with respect to
//! `lh = [log l_1..log l_D; log sf; log sn]` (pilco's `gpr.m`), in buffers reused across a
//! training run. With α = K⁻¹y and W = K⁻¹ − ααᵀ: `nlml = ½ yᵀα + ½ log|K| + (n/2) log 2π`,
//! `∂nlml/∂θ = ½ tr(W ∂K/∂θ)`; the curbs are [`super::curb`]'s.

use super::curb::{Curb, curb_terms};
use super::linalg::{LltWork, LowerCols};
use pilco_gauss::kernel::exp_in_place;
use pilco_gauss::{DMatrix, DVector, GaussError};

/// Negative log marginal likelihood of one output (plus curbs if given) and its gradient
/// with respect to `lh` (written to `grad` if given).
pub fn nlml(
    lh: &[f64],
    x: &DMatrix<f64>,
    y: &DVector<f64>,
    curb: Option<&Curb>,
    grad: Option<&mut [f64]>,
) -> Result<f64, GaussError> {
    nlml_in(&mut NlmlWork::new(x.nrows()), lh, x, y, curb, grad)
}

/// The buffers of [`nlml`] for one training set size, reused across the evaluations of a
/// training run: K_f's lower triangle and the factorisation's matrices.
pub struct NlmlWork {
    kf: Vec<f64>,
    llt: LltWork,
}

impl NlmlWork {
    pub fn new(n: usize) -> Self {
        NlmlWork {
            kf: vec![0.0; n * n],
            llt: LltWork::new(n),
        }
    }
}

/// [`nlml`] in the buffers `w` (remade first if they were made for another number of points).
pub fn nlml_in(
    w: &mut NlmlWork,
    lh: &[f64],
    x: &DMatrix<f64>,
    y: &DVector<f64>,
    curb: Option<&Curb>,
    grad: Option<&mut [f64]>,
) -> Result<f64, GaussError> {
    nlml_sourced(w, lh, x, y, None, curb, grad)
}

/// [`nlml_in`] with a second source of data: the rows from `prior_from` on (another plant's
/// transitions, e.g. the simulation a car was trained in) carry the extra noise variance
/// sp² = exp(2 lh[D+2]) on top of sn², so `lh` has D+3 entries and the gradient one more,
/// ∂nlml/∂log sp = sp² Σ_{i ≥ prior_from} W_ii. With None it is [`nlml_in`], bit for bit.
pub fn nlml_sourced(
    w: &mut NlmlWork,
    lh: &[f64],
    x: &DMatrix<f64>,
    y: &DVector<f64>,
    prior_from: Option<usize>,
    curb: Option<&Curb>,
    grad: Option<&mut [f64]>,
) -> Result<f64, GaussError> {
    let (n, d) = x.shape();
    if w.kf.len() != n * n {
        *w = NlmlWork::new(n);
    }
    let il2: Vec<f64> = (0..d).map(|k| (-2.0 * lh[k]).exp()).collect();
    let (sf2, sn2) = ((2.0 * lh[d]).exp(), (2.0 * lh[d + 1]).exp());
    kernel_lower(&mut w.kf, x, &il2, sf2);
    let sp2 = prior_from.map(|_| (2.0 * lh[d + 2]).exp());
    if let (Some(p), Some(sp2)) = (prior_from, sp2) {
        for j in p..n {
            w.kf[j * n + j] = sf2 + sp2;
        }
    }
    w.llt
        .factor("GP kernel matrix K + sn² I", &w.kf, sn2, 1e-10 * sf2)?;
    if let Some(p) = prior_from {
        // back to K_f, whose diagonal the gradient's sums read
        for j in p..n {
            w.kf[j * n + j] = sf2;
        }
    }
    let alpha = w.llt.solve(y.as_slice());
    let mut f = 0.5 * y.dot(&alpha)
        + 0.5 * w.llt.log_det()
        + 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    if let Some(g) = grad {
        let ik = w.llt.inverse_lower();
        let (gsf, tr_w) = grad_sums(&ik, &w.kf, x, alpha.as_slice(), &il2, &mut g[..d]);
        if let (Some(p), Some(sp2)) = (prior_from, sp2) {
            let w_prior: f64 = (p..n).map(|j| ik.col(j)[j] - alpha[j] * alpha[j]).sum();
            g[d + 2] = sp2 * w_prior;
        }
        g[d] = gsf;
        g[d + 1] = sn2 * tr_w;
        if let Some(cb) = curb {
            curb_terms(lh, d, cb, Some(g), &mut f);
        }
    } else if let Some(cb) = curb {
        curb_terms(lh, d, cb, None, &mut f);
    }
    Ok(f)
}

/// The lower triangle (i >= j) of K_f = sf² exp(−½ Σ_k (x_ik − x_jk)² / l_k²) (n x n,
/// column-major), column by column (contiguous), into `kf`; the strict upper triangle is not
/// written. Each entry's sum runs over k in order; the loops run over i innermost, so they
/// vectorise, and so does the exp ([`exp_in_place`], about 2 ulp; it gives the same
/// bits on every CPU).
fn kernel_lower(kf: &mut [f64], x: &DMatrix<f64>, il2: &[f64], sf2: f64) {
    let n = x.nrows();
    let xs = x.as_slice();
    for j in 0..n {
        let col = &mut kf[j * n..(j + 1) * n];
        col[j] = sf2;
        let q = &mut col[j + 1..];
        q.iter_mut().for_each(|v| *v = 0.0);
        for (k, &il) in il2.iter().enumerate() {
            let xk = &xs[k * n + j + 1..(k + 1) * n];
            let xjk = xs[k * n + j];
            for (qi, &xi) in q.iter_mut().zip(xk) {
                let t = xi - xjk;
                *qi += t * t * il;
            }
        }
        q.iter_mut().for_each(|qi| *qi *= -0.5);
        exp_in_place(q);
        q.iter_mut().for_each(|qi| *qi *= sf2);
    }
}

/// The likelihood gradient's sums over the lower triangle of W = K⁻¹ − ααᵀ (ik: K⁻¹'s lower
/// triangle, kf: K_f's): `gl[k] = Σ_{i>j} ½ w_ij t² / l_k²` and `tr(W K_f)` (returned first,
/// with tr W), where `w_ij = 2 (K⁻¹_ij − α_i α_j) K_f,ij` counts (i,j) and (j,i) together and
/// t = x_ik − x_jk. Every sum runs over j, then i > j; the length-scales' sums are four
/// independent lanes at a time (x copied row by row, padded), so they vectorise without a
/// change of order.
fn grad_sums(
    ik: &LowerCols<'_>,
    kf: &[f64],
    x: &DMatrix<f64>,
    a: &[f64],
    il2: &[f64],
    gl: &mut [f64],
) -> (f64, f64) {
    const L: usize = 4;
    let (n, d) = x.shape();
    let (mut gsf, mut tr_w) = (0.0, 0.0);
    let mut xr = vec![0.0; n * L];
    // at least one pass: it also forms tr(W K_f) and tr W
    for k0 in (0..d.max(1)).step_by(L) {
        let lanes = (d - k0).min(L);
        let mut il = [0.0; L];
        il[..lanes].copy_from_slice(&il2[k0..k0 + lanes]);
        for (i, row) in xr.chunks_exact_mut(L).enumerate() {
            for (l, v) in row.iter_mut().enumerate() {
                *v = if l < lanes { x[(i, k0 + l)] } else { 0.0 };
            }
        }
        let first = k0 == 0;
        let mut acc = [0.0; L];
        for j in 0..n {
            let (ikc, kfc) = (&ik.col(j)[j..], &kf[j * n + j..(j + 1) * n]);
            let wjj = ikc[0] - a[j] * a[j];
            if first {
                tr_w += wjj;
                gsf += wjj * kfc[0];
            }
            let xj: [f64; L] = xr[j * L..(j + 1) * L].try_into().expect("row of L");
            let rows = xr[(j + 1) * L..].chunks_exact(L);
            for (((&ikv, &kfv), &ai), xi) in
                ikc[1..].iter().zip(&kfc[1..]).zip(&a[j + 1..]).zip(rows)
            {
                // symmetric: count (i,j) and (j,i) together
                let w = 2.0 * (ikv - ai * a[j]) * kfv;
                if first {
                    gsf += w;
                }
                let h = 0.5 * w;
                for l in 0..L {
                    let t = xi[l] - xj[l];
                    acc[l] += h * t * t * il[l];
                }
            }
        }
        gl[k0..k0 + lanes].copy_from_slice(&acc[..lanes]);
    }
    (gsf, tr_w)
}
