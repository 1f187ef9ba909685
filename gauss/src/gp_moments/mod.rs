//! Exact moment matching of a GP set at a Gaussian input x ~ N(m, s): pilco's gp0d (with the
//! model uncertainty, `model_variance = true`) and gp2d (the posterior mean only, i.e. an RBF
//! network, `model_variance = false`), in one function.
//!
//! Notation (Deisenroth 2010, §2.3; pilco-matlab gp0d.m/gp2d.m): n training inputs X (n x D),
//! ν_i = x_i − m, Λ_a = diag(l_a²), β_a = (K_a + sn_a² I)⁻¹ y_a.
//! * Mean: `M_a = Σ_i β_ai q_ai`, `q_ai = c_a exp(−½ ν_iᵀ (s+Λ_a)⁻¹ ν_i)`,
//!   `c_a = sf_a² |Λ_a⁻¹ s + I|^−½`. `C_a = inv(s) cov[x, f_a] = (s+Λ_a)⁻¹ Σ_i β_ai q_ai ν_i`.
//! * Second moments: `E[f_a f_b] = Σ_ij W_ij Q_ij` (+ sf_a² if a = b and model variance), with
//!   `Q_ij = k_a(x_i,m) k_b(x_j,m) |R|^−½ exp(½ z_ijᵀ R⁻¹ s z_ij)`, `R = s (Λ_a⁻¹+Λ_b⁻¹) + I`,
//!   `z_ij = Λ_a⁻¹ν_i + Λ_b⁻¹ν_j`, and `W = β_a β_bᵀ − δ_ab (K_a+sn_a²I)⁻¹` (the second term
//!   only with model variance). The cross term `z_ijᵀ R⁻¹s z_ij` is a rank-D bilinear form in the
//!   training inputs, so everything the Jacobians need reduces to row/column sums of
//!   `G = W ∘ Q` and the products `G ν`, `Gᵀ ν` ([`crate::gp_moments::PairStats`]).
//! * With Ω = R⁻¹ s (symmetric) and g_ij = R⁻ᵀ z_ij: `∂ log Q_ij/∂m = g_ij`,
//!   `∂ log Q_ij/∂s = ½ g_ij g_ijᵀ − ½ sym(R⁻ᵀ diag(Λ_a⁻¹+Λ_b⁻¹))`.

use crate::bits::ordered::tr_mul_ordered;
use crate::bits::portable::mul;
use crate::error::GaussError;
use crate::gp::GpSet;
use crate::gp_moments::params::ParamJacobians;
use crate::layout::{sym_cols, vec_index};
use crate::math;
use crate::moments::{Jacobians, Moments};
use nalgebra::{DMatrix, DVector};

mod pairs;
pub mod params;

/// What to compute.
#[derive(Clone, Copy, Debug)]
pub struct MomentOptions {
    /// Include the GP's model uncertainty (gp0d) or not (gp2d, an RBF network).
    pub model_variance: bool,
    /// Jacobians with respect to the input mean and covariance.
    pub jacobians: bool,
    /// Jacobians with respect to training inputs, targets and hyper-parameters (needs a
    /// [`GpSet`] built with `inverse = true`; only without model variance).
    pub param_jacobians: bool,
    /// Added to the diagonal of the output covariance (gp2d uses 1e-6; gp0d none).
    pub jitter: f64,
    /// With `param_jacobians`: treat β as free parameters (an RBF network's weights), so the
    /// `*_dt` Jacobians are with respect to β and nothing is chained through (K + sn² I)⁻¹.
    pub beta_free: bool,
}

/// Per-output first-moment quantities (also used by the parameter Jacobians).
pub(crate) struct First {
    /// (s + Λ_a)⁻¹, D x D.
    pub ir: DMatrix<f64>,
    /// T = ν (s+Λ_a)⁻¹, n x D.
    pub t: DMatrix<f64>,
    /// q_i = c_a l_i, n.
    pub q: DVector<f64>,
    /// β_ai q_i, n.
    pub bq: DVector<f64>,
    /// Mean M_a.
    pub m: f64,
    /// C_a (= V_a), D.
    pub v: DVector<f64>,
    /// Squared length-scales Λ_a, D.
    pub lambda: Vec<f64>,
}

/// Reductions of G = W ∘ Q for one output pair (a, b).
pub(crate) struct PairStats {
    /// Σ_ij G_ij.
    pub sum: f64,
    /// Row sums G 1, n.
    pub r: DVector<f64>,
    /// Column sums Gᵀ 1, n.
    pub cc: DVector<f64>,
    /// G ν, n x D.
    pub gnu: DMatrix<f64>,
    /// Gᵀ ν, n x D.
    pub gtnu: DMatrix<f64>,
    /// Q β_b and Qᵀ β_a (parameter Jacobians only), n each.
    pub qb: Option<(DVector<f64>, DVector<f64>)>,
    /// Σ_ij iK_ij Q_ij of the model-uncertainty term (0 without it).
    pub ikq: f64,
}

/// Per-pair geometry.
pub(crate) struct Pair {
    pub a: usize,
    pub b: usize,
    /// Λ_a⁻¹ and Λ_b⁻¹ diagonals, D each.
    pub ia: Vec<f64>,
    pub ib: Vec<f64>,
    /// R⁻¹, D x D.
    pub rinv: DMatrix<f64>,
    /// Ω = R⁻¹ s (symmetrised), D x D.
    pub omega: DMatrix<f64>,
    pub stats: PairStats,
}

/// Centred training inputs ν = X − 1 mᵀ, n x D.
pub(crate) fn centred(inputs: &DMatrix<f64>, m: &DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(inputs.nrows(), inputs.ncols(), |i, k| inputs[(i, k)] - m[k])
}

pub(crate) fn first_moments(
    gp: &GpSet,
    nu: &DMatrix<f64>,
    s: &DMatrix<f64>,
    a: usize,
) -> Result<First, GaussError> {
    let d = gp.d();
    let n = gp.n();
    let lambda = gp.lambda(a);
    let il: Vec<f64> = (0..d).map(|k| math::exp(-gp.hyp[(k, a)])).collect();
    let bmat = DMatrix::from_fn(d, d, |i, j| {
        il[i] * s[(i, j)] * il[j] + if i == j { 1.0 } else { 0.0 }
    });
    // a length-scale far out (a line search's trial point) overflows Λ^-½: no value, not a
    // lost definiteness
    crate::error::check_finite(
        "input covariance scaled by the length-scales (Λ^-½ s Λ^-½ + I)",
        bmat.as_slice(),
    )?;
    let chol = bmat
        .cholesky()
        .ok_or_else(|| GaussError::NotPositiveDefinite {
            what: "input covariance scaled by the length-scales (Λ^-½ s Λ^-½ + I)".into(),
            detail: format!("output {a}"),
        })?;
    let det_b: f64 = chol.l().diagonal().iter().map(|x| x * x).product();
    let binv = chol.inverse();
    let ir = DMatrix::from_fn(d, d, |i, j| il[i] * binv[(i, j)] * il[j]);
    let t = mul(nu, &ir);
    let c = gp.sf2(a) / det_b.sqrt();
    let mut q = DVector::zeros(n);
    for i in 0..n {
        let mut e = 0.0;
        for k in 0..d {
            e += t[(i, k)] * nu[(i, k)];
        }
        q[i] = -0.5 * e;
    }
    crate::kernel::exp_in_place(q.as_mut_slice());
    q *= c;
    let bq = q.component_mul(&gp.beta.column(a));
    let m = bq.sum();
    let v = t.tr_mul(&bq);
    Ok(First {
        ir,
        t,
        q,
        bq,
        m,
        v,
        lambda,
    })
}

/// Moments of the GP set at x ~ N(m, s), with Jacobians as `opt` asks. See the module docs.
pub fn gp_moments(
    gp: &GpSet,
    m: &DVector<f64>,
    s: &DMatrix<f64>,
    opt: &MomentOptions,
) -> Result<(Moments, Option<ParamJacobians>), GaussError> {
    let (d, e) = (gp.d(), gp.e());
    if m.len() != d || s.shape() != (d, d) {
        return Err(GaussError::Dimension {
            what: "GP test input".into(),
            expected: format!("mean {d}, covariance {d}x{d}"),
            got: format!("mean {}, covariance {}x{}", m.len(), s.nrows(), s.ncols()),
        });
    }
    let nu = centred(&gp.inputs, m);
    let firsts = (0..e)
        .map(|a| first_moments(gp, &nu, s, a))
        .collect::<Result<Vec<_>, _>>()?;
    let pairs = crate::gp_moments::pairs::pair_moments_all(gp, &nu, s, opt)?;
    let mean = DVector::from_iterator(e, firsts.iter().map(|f| f.m));
    let mut cmat = DMatrix::zeros(d, e);
    for (a, f) in firsts.iter().enumerate() {
        cmat.set_column(a, &f.v);
    }
    let mut cov = DMatrix::zeros(e, e);
    for p in &pairs {
        let mut v = p.stats.sum;
        if p.a == p.b {
            if opt.model_variance {
                // E[σ²(x)] = sf² − Σ iK∘Q is non-negative; rounding in the sum (iK's entries
                // reach 1/sn²) can make it slightly negative, which is clipped to 0.
                let model = gp.sf2(p.a) - p.stats.ikq;
                v += gp.sf2(p.a) + (-model).max(0.0);
            }
            v += opt.jitter;
        }
        v -= mean[p.a] * mean[p.b];
        cov[(p.a, p.b)] = v;
        cov[(p.b, p.a)] = v;
    }
    let jac = if opt.jacobians {
        Some(input_jacobians(s, &nu, &firsts, &pairs, d, e))
    } else {
        None
    };
    let pjac = if opt.param_jacobians {
        Some(crate::gp_moments::params::param_jacobians(
            gp,
            &nu,
            &firsts,
            &pairs,
            opt.beta_free,
        )?)
    } else {
        None
    };
    Ok((
        Moments {
            m: mean,
            s: cov,
            c: cmat,
            jac,
        },
        pjac,
    ))
}

/// The D x D sums of a pair's G that both its input and its parameter Jacobians use:
/// `nr = νᵀ diag(G1) ν`, `nc = νᵀ diag(Gᵀ1) ν`, `ngn = νᵀ G ν`, and
/// `zz = Σ_ij G_ij z_ij z_ijᵀ` with z_ij = Λa⁻¹ν_i + Λb⁻¹ν_j.
pub(crate) struct PairGrams {
    pub nr: DMatrix<f64>,
    pub nc: DMatrix<f64>,
    pub ngn: DMatrix<f64>,
    pub zz: DMatrix<f64>,
}

pub(crate) fn pair_grams(p: &Pair, nu: &DMatrix<f64>) -> PairGrams {
    let d = nu.ncols();
    let st = &p.stats;
    let (ia, ib) = (&p.ia, &p.ib);
    let nr = weighted_gram(nu, &st.r);
    let nc = weighted_gram(nu, &st.cc);
    let ngn = nu.tr_mul(&st.gnu);
    let zz = DMatrix::from_fn(d, d, |k, l| {
        ia[k] * nr[(k, l)] * ia[l]
            + ib[k] * nc[(k, l)] * ib[l]
            + ia[k] * ngn[(k, l)] * ib[l]
            + ib[k] * ngn[(l, k)] * ia[l]
    });
    PairGrams { nr, nc, ngn, zz }
}

/// dE'/dm (D) and dE'/ds (D x D, symmetric) of the non-central second moment of a pair.
fn pair_input_derivs(p: &Pair, nu: &DMatrix<f64>) -> (DVector<f64>, DMatrix<f64>) {
    let d = nu.ncols();
    let st = &p.stats;
    let (ia, ib) = (&p.ia, &p.ib);
    let nur = nu.tr_mul(&st.r);
    let nuc = nu.tr_mul(&st.cc);
    let sz = DVector::from_fn(d, |k, _| ia[k] * nur[k] + ib[k] * nuc[k]);
    let rt = p.rinv.transpose();
    let dm = &rt * sz;
    let zz = pair_grams(p, nu).zz;
    let mut ds = mul(&mul(&rt, &zz), &p.rinv) * 0.5;
    let rp = DMatrix::from_fn(d, d, |k, l| rt[(k, l)] * (ia[l] + ib[l]));
    ds -= crate::layout::symmetrize(&rp) * (0.5 * st.sum);
    (dm, ds)
}

/// νᵀ diag(w) ν, D x D: entry (k, l) is `Σ_i (w_i ν_ik) ν_il`, summed over i in order from
/// −0 (as `Iterator::sum` would), eight sums side by side ([`tr_mul_ordered`]).
pub(crate) fn weighted_gram(nu: &DMatrix<f64>, w: &DVector<f64>) -> DMatrix<f64> {
    let (n, d) = nu.shape();
    let mut wnu = Vec::with_capacity(n * d);
    for col in nu.column_iter() {
        wnu.extend(col.iter().zip(w.iter()).map(|(&v, &wi)| wi * v));
    }
    DMatrix::from_vec(d, d, tr_mul_ordered(&wnu, nu.as_slice(), n, d, d, -0.0))
}

/// `Σ_i ((βq_i t_i,dd) t_ik) t_il` for every (dd, k, l), each summed over i in order from +0:
/// the third moments of dV/ds, D³ entries, (dd, k, l) at `l·D² + dd·D + k`.
fn third_moments(t: &DMatrix<f64>, bq: &DVector<f64>) -> Vec<f64> {
    let (n, d) = t.shape();
    let mut w = Vec::with_capacity(n * d * d);
    for dd in 0..d {
        for k in 0..d {
            w.extend((0..n).map(|i| bq[i] * t[(i, dd)] * t[(i, k)]));
        }
    }
    tr_mul_ordered(&w, t.as_slice(), n, d * d, d, 0.0)
}

fn input_jacobians(
    s: &DMatrix<f64>,
    nu: &DMatrix<f64>,
    firsts: &[First],
    pairs: &[Pair],
    d: usize,
    e: usize,
) -> Jacobians {
    let _ = s;
    let mut j = Jacobians::zeros(d, e, 0);
    let mut dmds_a: Vec<DMatrix<f64>> = Vec::with_capacity(e);
    for (a, f) in firsts.iter().enumerate() {
        // dM/dm = Vᵀ; dM/ds = ½ Tᵀ diag(βq) T − ½ iR M.
        for k in 0..d {
            j.dm_dm[(a, k)] = f.v[k];
        }
        let dmds =
            crate::layout::symmetrize(&(weighted_gram(&f.t, &f.bq) * 0.5 - &f.ir * (0.5 * f.m)));
        for k in 0..d {
            for l in 0..d {
                j.dm_ds[(a, vec_index(k, l, d))] = dmds[(k, l)];
                // dV/dm = 2 dM/ds
                j.dc_dm[(vec_index(k, a, d), l)] = 2.0 * dmds[(k, l)];
            }
        }
        // dV_d/ds_kl = ½ Σ βq t_d t_k t_l − ½V_d iR_kl − ½ iR_dk V_l − ½ iR_dl V_k.
        let third = third_moments(&f.t, &f.bq);
        for dd in 0..d {
            for k in 0..d {
                for l in 0..d {
                    let s3 = third[l * d * d + dd * d + k];
                    j.dc_ds[(vec_index(dd, a, d), vec_index(k, l, d))] = 0.5 * s3
                        - 0.5 * f.v[dd] * f.ir[(k, l)]
                        - 0.5 * f.ir[(dd, k)] * f.v[l]
                        - 0.5 * f.ir[(dd, l)] * f.v[k];
                }
            }
        }
        dmds_a.push(dmds);
    }
    for p in pairs {
        let (a, b) = (p.a, p.b);
        let (dm, ds) = pair_input_derivs(p, nu);
        let (ma, mb) = (firsts[a].m, firsts[b].m);
        for row in [vec_index(a, b, e), vec_index(b, a, e)] {
            for k in 0..d {
                j.ds_dm[(row, k)] = dm[k] - ma * firsts[b].v[k] - mb * firsts[a].v[k];
                for l in 0..d {
                    j.ds_ds[(row, vec_index(k, l, d))] =
                        ds[(k, l)] - ma * dmds_a[b][(k, l)] - mb * dmds_a[a][(k, l)];
                }
            }
            if a == b {
                break;
            }
        }
    }
    sym_cols(&mut j.ds_ds, d);
    sym_cols(&mut j.dc_ds, d);
    j
}
