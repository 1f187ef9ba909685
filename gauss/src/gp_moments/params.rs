//! Jacobians of the GP moments (without model variance, i.e. an RBF network) with respect to
//! the training inputs X (n x D), targets y (n x E) and hyper-parameters (D+2) x E, as pilco's
//! gp2d returns them (`dMdi dSdi dVdi`, `dMdt ...`, `dMdX ...`).
//!
//! Each scalar output o (M_a, S_ab, C_da) is handled in reverse mode: first its explicit
//! partials with β held fixed (∂o/∂β, ∂o/∂X, ∂o/∂log l, ∂o/∂log sf), then the chain through
//! β_a = (K_a + sn_a² I)⁻¹ y_a: with w = (K_a+sn_a²I)⁻¹ ∂o/∂β_a, ∂o/∂y_a = w and
//! ∂o/∂K_a = −w β_aᵀ, pushed to X, log l, log sf and log sn through dK.

use crate::bits::portable::mul;
use crate::error::GaussError;
use crate::gp::GpSet;
use crate::gp_moments::{First, Pair, PairGrams, pair_grams};
use crate::layout::vec_index;
use nalgebra::DMatrix;

/// Jacobians with respect to the GP's training data and hyper-parameters. Rows as in
/// [`crate::Jacobians`] (M: E, S: E², C: DE); columns: `*_di` vec(inputs) (n·D), `*_dt`
/// vec(targets) (n·E), `*_dh` vec(hyp) ((D+2)·E), all column-major.
#[derive(Clone, Debug)]
pub struct ParamJacobians {
    pub dm_di: DMatrix<f64>,
    pub ds_di: DMatrix<f64>,
    pub dc_di: DMatrix<f64>,
    pub dm_dt: DMatrix<f64>,
    pub ds_dt: DMatrix<f64>,
    pub dc_dt: DMatrix<f64>,
    pub dm_dh: DMatrix<f64>,
    pub ds_dh: DMatrix<f64>,
    pub dc_dh: DMatrix<f64>,
}

/// Explicit partials of one scalar output with β held fixed.
struct Partials {
    /// ∂o/∂β, n x E.
    gb: DMatrix<f64>,
    /// ∂o/∂X, n x D.
    gx: DMatrix<f64>,
    /// ∂o/∂hyp, (D+2) x E (log sn only enters through β).
    gh: DMatrix<f64>,
}

impl Partials {
    fn zeros(n: usize, d: usize, e: usize) -> Self {
        Partials {
            gb: DMatrix::zeros(n, e),
            gx: DMatrix::zeros(n, d),
            gh: DMatrix::zeros(d + 2, e),
        }
    }
    fn axpy(&mut self, alpha: f64, other: &Partials) {
        self.gb += &other.gb * alpha;
        self.gx += &other.gx * alpha;
        self.gh += &other.gh * alpha;
    }
}

fn mean_partials(gp: &GpSet, f: &First, a: usize) -> Partials {
    let (n, d, e) = (gp.n(), gp.d(), gp.e());
    let mut p = Partials::zeros(n, d, e);
    p.gb.set_column(a, &f.q);
    for i in 0..n {
        for k in 0..d {
            p.gx[(i, k)] = -f.bq[i] * f.t[(i, k)];
        }
    }
    // t2_k = Σ_i (βq_i t_ik) t_ik, each summed over i in order from −0 (as `Iterator::sum`),
    // the D sums side by side.
    let mut t2s = vec![-0.0; d];
    for i in 0..n {
        for (k, acc) in t2s.iter_mut().enumerate() {
            let tk = f.t[(i, k)];
            *acc += f.bq[i] * tk * tk;
        }
    }
    for (k, &t2) in t2s.iter().enumerate() {
        p.gh[(k, a)] = f.m * (1.0 - f.lambda[k] * f.ir[(k, k)]) + f.lambda[k] * t2;
    }
    p.gh[(d, a)] = 2.0 * f.m;
    p
}

fn c_partials(gp: &GpSet, f: &First, a: usize, dd: usize) -> Partials {
    let (n, d, e) = (gp.n(), gp.d(), gp.e());
    let mut p = Partials::zeros(n, d, e);
    for i in 0..n {
        p.gb[(i, a)] = f.q[i] * f.t[(i, dd)];
        for k in 0..d {
            p.gx[(i, k)] = f.bq[i] * (f.ir[(k, dd)] - f.t[(i, dd)] * f.t[(i, k)]);
        }
    }
    // t3_k = Σ_i ((βq_i t_ik) t_ik) t_i,dd, each summed over i in order from −0 (as
    // `Iterator::sum`), the D sums side by side.
    let mut t3s = vec![-0.0; d];
    for i in 0..n {
        let (bqi, tdd) = (f.bq[i], f.t[(i, dd)]);
        for (k, acc) in t3s.iter_mut().enumerate() {
            let tk = f.t[(i, k)];
            *acc += bqi * tk * tk * tdd;
        }
    }
    for (k, &t3) in t3s.iter().enumerate() {
        p.gh[(k, a)] = f.v[dd] * (1.0 - f.lambda[k] * f.ir[(k, k)]) + f.lambda[k] * t3
            - 2.0 * f.lambda[k] * f.ir[(dd, k)] * f.v[k];
    }
    p.gh[(d, a)] = 2.0 * f.v[dd];
    p
}

/// Partials of the non-central second moment E'_ab = β_aᵀ Q β_b.
fn pair_partials(gp: &GpSet, nu: &DMatrix<f64>, pr: &Pair) -> Result<Partials, GaussError> {
    let (n, d, e) = (gp.n(), gp.d(), gp.e());
    let (a, b) = (pr.a, pr.b);
    let st = &pr.stats;
    let (ia, ib, om) = (&pr.ia, &pr.ib, &pr.omega);
    let (qb, qtb) = st.qb.as_ref().ok_or_else(|| GaussError::Invalid {
        what: "pair statistics".into(),
        reason: "computed without the Q β products".into(),
    })?;
    let mut p = Partials::zeros(n, d, e);
    {
        let mut ca = p.gb.column_mut(a);
        ca += qb;
    }
    {
        let mut cb = p.gb.column_mut(b);
        cb += qtb;
    }
    // gx = −diag(r)ζ + (diag(r)ζ + Gξ) Ω A − diag(cc)ξ + (Gᵀζ + diag(cc)ξ) Ω B
    let left = DMatrix::from_fn(n, d, |i, k| {
        st.r[i] * nu[(i, k)] * ia[k] + st.gnu[(i, k)] * ib[k]
    });
    let right = DMatrix::from_fn(n, d, |i, k| {
        st.gtnu[(i, k)] * ia[k] + st.cc[i] * nu[(i, k)] * ib[k]
    });
    let lo = mul(&left, om);
    let ro = mul(&right, om);
    for i in 0..n {
        for k in 0..d {
            p.gx[(i, k)] = -st.r[i] * nu[(i, k)] * ia[k] + lo[(i, k)] * ia[k]
                - st.cc[i] * nu[(i, k)] * ib[k]
                + ro[(i, k)] * ib[k];
        }
    }
    let PairGrams { nr, nc, ngn, zz } = pair_grams(pr, nu);
    let ozo = mul(&mul(om, &zz), om);
    // Σ G z ν_iᵀ = A Nr + B NGNᵀ ;  Σ G z ν_jᵀ = A NGN + B Nc
    let za = DMatrix::from_fn(d, d, |k, l| ia[k] * nr[(k, l)] + ib[k] * ngn[(l, k)]);
    let zb = DMatrix::from_fn(d, d, |k, l| ia[k] * ngn[(k, l)] + ib[k] * nc[(k, l)]);
    let oza = mul(om, &za);
    let ozb = mul(om, &zb);
    for k in 0..d {
        let common = -0.5 * ozo[(k, k)] - 0.5 * om[(k, k)] * st.sum;
        let da = -0.5 * nr[(k, k)] + oza[(k, k)] + common;
        let db = -0.5 * nc[(k, k)] + ozb[(k, k)] + common;
        p.gh[(k, a)] += -2.0 * ia[k] * da;
        p.gh[(k, b)] += -2.0 * ib[k] * db;
    }
    p.gh[(d, a)] += 2.0 * st.sum;
    p.gh[(d, b)] += 2.0 * st.sum;
    Ok(p)
}

/// Push the explicit partials of every output through β at once; returns per output
/// (∂o/∂X n x D, ∂o/∂y n x E, ∂o/∂hyp (D+2) x E).
///
/// With w = (K_a+sn²I)⁻¹ ∂o/∂β_a and H = (w βᵀ + β wᵀ) ∘ K_a, the kernel-matrix derivatives
/// reduce to products with K_a: `H1 = w ∘ Kβ + β ∘ Kw` and
/// `(H X)_k = w ∘ K(β ∘ X_k) + β ∘ K(w ∘ X_k)`, so all outputs share two matrix products.
fn chain_all(
    gp: &GpSet,
    parts: &[Partials],
) -> Result<Vec<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)>, GaussError> {
    let (n, d, e) = (gp.n(), gp.d(), gp.e());
    if gp.ik.len() != e || gp.k.len() != e {
        return Err(GaussError::Invalid {
            what: "GP set".into(),
            reason: "parameter Jacobians need the GP set built with inverse = true".into(),
        });
    }
    let x = &gp.inputs;
    let no = parts.len();
    let mut out: Vec<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)> = parts
        .iter()
        .map(|p| (p.gx.clone(), DMatrix::zeros(n, e), p.gh.clone()))
        .collect();
    for a in 0..e {
        let used: Vec<usize> = (0..no)
            .filter(|&o| parts[o].gb.column(a).iter().any(|v| *v != 0.0))
            .collect();
        if used.is_empty() {
            continue;
        }
        let g = DMatrix::from_fn(n, used.len(), |i, c| parts[used[c]].gb[(i, a)]);
        let w = mul(&gp.ik[a], &g); // n x |used|
        let beta = gp.beta.column(a);
        let ka = &gp.k[a];
        // K [β, β∘X_1 .. β∘X_D]
        let bx = DMatrix::from_fn(n, d + 1, |i, c| {
            if c == 0 {
                beta[i]
            } else {
                beta[i] * x[(i, c - 1)]
            }
        });
        let kb = mul(ka, &bx);
        // K [w, w∘X_1 .. w∘X_D] for every used output
        let wx = DMatrix::from_fn(n, used.len() * (d + 1), |i, c| {
            let (o, k) = (c / (d + 1), c % (d + 1));
            if k == 0 {
                w[(i, o)]
            } else {
                w[(i, o)] * x[(i, k - 1)]
            }
        });
        let kw = mul(ka, &wx);
        let lambda = gp.lambda(a);
        let sn2 = gp.sn2(a);
        for (c, &o) in used.iter().enumerate() {
            let (dx, dt, dh) = &mut out[o];
            let wo = w.column(c);
            dt.set_column(a, &wo);
            let h1: Vec<f64> = (0..n)
                .map(|i| wo[i] * kb[(i, 0)] + beta[i] * kw[(i, c * (d + 1))])
                .collect();
            for k in 0..d {
                let mut s2 = 0.0;
                for i in 0..n {
                    let hx = wo[i] * kb[(i, k + 1)] + beta[i] * kw[(i, c * (d + 1) + k + 1)];
                    dx[(i, k)] += (x[(i, k)] * h1[i] - hx) / lambda[k];
                    s2 += h1[i] * x[(i, k)] * x[(i, k)] - x[(i, k)] * hx;
                }
                dh[(k, a)] += -s2 / lambda[k];
            }
            let (mut wkb, mut wb) = (0.0, 0.0);
            for i in 0..n {
                wkb += wo[i] * kb[(i, 0)];
                wb += wo[i] * beta[i];
            }
            dh[(d, a)] += -2.0 * wkb;
            dh[(d + 1, a)] += -2.0 * sn2 * wb;
        }
    }
    Ok(out)
}

pub(crate) fn param_jacobians(
    gp: &GpSet,
    nu: &DMatrix<f64>,
    firsts: &[First],
    pairs: &[Pair],
    beta_free: bool,
) -> Result<ParamJacobians, GaussError> {
    let (n, d, e) = (gp.n(), gp.d(), gp.e());
    let (ni, nt, nh) = (n * d, n * e, (d + 2) * e);
    let mut j = ParamJacobians {
        dm_di: DMatrix::zeros(e, ni),
        ds_di: DMatrix::zeros(e * e, ni),
        dc_di: DMatrix::zeros(d * e, ni),
        dm_dt: DMatrix::zeros(e, nt),
        ds_dt: DMatrix::zeros(e * e, nt),
        dc_dt: DMatrix::zeros(d * e, nt),
        dm_dh: DMatrix::zeros(e, nh),
        ds_dh: DMatrix::zeros(e * e, nh),
        dc_dh: DMatrix::zeros(d * e, nh),
    };
    let put = |dst_i: &mut DMatrix<f64>,
               dst_t: &mut DMatrix<f64>,
               dst_h: &mut DMatrix<f64>,
               row: usize,
               r: &(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)| {
        dst_i.row_mut(row).copy_from_slice(r.0.as_slice());
        dst_t.row_mut(row).copy_from_slice(r.1.as_slice());
        dst_h.row_mut(row).copy_from_slice(r.2.as_slice());
    };
    // Every scalar output's explicit partials, then one batched chain through β.
    let mean_p: Vec<Partials> = (0..e).map(|a| mean_partials(gp, &firsts[a], a)).collect();
    let mut parts: Vec<Partials> = Vec::new();
    let mut rows: Vec<(u8, usize, Option<usize>)> = Vec::new(); // (kind, row, mirror row)
    for a in 0..e {
        parts.push(Partials {
            gb: mean_p[a].gb.clone(),
            gx: mean_p[a].gx.clone(),
            gh: mean_p[a].gh.clone(),
        });
        rows.push((0, a, None));
        for dd in 0..d {
            parts.push(c_partials(gp, &firsts[a], a, dd));
            rows.push((2, vec_index(dd, a, d), None));
        }
    }
    for pr in pairs {
        let (a, b) = (pr.a, pr.b);
        let mut p = pair_partials(gp, nu, pr)?;
        p.axpy(-firsts[a].m, &mean_p[b]);
        p.axpy(-firsts[b].m, &mean_p[a]);
        parts.push(p);
        rows.push((1, vec_index(a, b, e), (a != b).then(|| vec_index(b, a, e))));
    }
    let chained = if beta_free {
        // β are the parameters: the explicit partials are the whole story.
        parts.into_iter().map(|p| (p.gx, p.gb, p.gh)).collect()
    } else {
        chain_all(gp, &parts)?
    };
    for ((kind, row, mirror), r) in rows.into_iter().zip(chained.iter()) {
        let (di, dt, dh) = match kind {
            0 => (&mut j.dm_di, &mut j.dm_dt, &mut j.dm_dh),
            1 => (&mut j.ds_di, &mut j.ds_dt, &mut j.ds_dh),
            _ => (&mut j.dc_di, &mut j.dc_dt, &mut j.dc_dh),
        };
        for rr in std::iter::once(row).chain(mirror) {
            put(di, dt, dh, rr, r);
        }
    }
    Ok(j)
}
