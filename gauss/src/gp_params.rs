//! Jacobians of the GP moments (without model variance, i.e. an RBF network) with respect to
//! the training inputs X (n x D), targets y (n x E) and hyper-parameters (D+2) x E, as pilco's
//! gp2d returns them (`dMdi dSdi dVdi`, `dMdt ...`, `dMdX ...`).
//!
//! Each scalar output o (M_a, S_ab, C_da) is handled in reverse mode: first its explicit
//! partials with β held fixed (∂o/∂β, ∂o/∂X, ∂o/∂log l, ∂o/∂log sf), then the chain through
//! β_a = (K_a + sn_a² I)⁻¹ y_a: with w = (K_a+sn_a²I)⁻¹ ∂o/∂β_a, ∂o/∂y_a = w and
//! ∂o/∂K_a = −w β_aᵀ, pushed to X, log l, log sf and log sn through dK.

use crate::error::GaussError;
use crate::gp::GpSet;
use crate::gp_moments::{First, Pair, pair_input_derivs, weighted_gram};
use crate::layout::vec_index;
use nalgebra::{DMatrix, DVector};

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
    for k in 0..d {
        let t2: f64 = (0..n).map(|i| f.bq[i] * f.t[(i, k)] * f.t[(i, k)]).sum();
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
    for k in 0..d {
        let t3: f64 = (0..n)
            .map(|i| f.bq[i] * f.t[(i, k)] * f.t[(i, k)] * f.t[(i, dd)])
            .sum();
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
    let lo = &left * om;
    let ro = &right * om;
    for i in 0..n {
        for k in 0..d {
            p.gx[(i, k)] = -st.r[i] * nu[(i, k)] * ia[k] + lo[(i, k)] * ia[k]
                - st.cc[i] * nu[(i, k)] * ib[k]
                + ro[(i, k)] * ib[k];
        }
    }
    let (_, _, zz) = pair_input_derivs(pr, nu);
    let ozo = om * &zz * om;
    let nr = weighted_gram(nu, &st.r);
    let nc = weighted_gram(nu, &st.cc);
    let ngn = nu.tr_mul(&st.gnu);
    // Σ G z ν_iᵀ = A Nr + B NGNᵀ ;  Σ G z ν_jᵀ = A NGN + B Nc
    let za = DMatrix::from_fn(d, d, |k, l| ia[k] * nr[(k, l)] + ib[k] * ngn[(l, k)]);
    let zb = DMatrix::from_fn(d, d, |k, l| ia[k] * ngn[(k, l)] + ib[k] * nc[(k, l)]);
    let oza = om * za;
    let ozb = om * zb;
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

/// Push explicit partials through β; returns (∂o/∂X n x D, ∂o/∂y n x E, ∂o/∂hyp (D+2) x E).
fn chain(
    gp: &GpSet,
    p: &Partials,
) -> Result<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>), GaussError> {
    let (n, d, e) = (gp.n(), gp.d(), gp.e());
    if gp.ik.len() != e || gp.k.len() != e {
        return Err(GaussError::Invalid {
            what: "GP set".into(),
            reason: "parameter Jacobians need the GP set built with inverse = true".into(),
        });
    }
    let x = &gp.inputs;
    let mut dx = p.gx.clone();
    let mut dt = DMatrix::zeros(n, e);
    let mut dh = p.gh.clone();
    for a in 0..e {
        let g = p.gb.column(a);
        if g.iter().all(|v| *v == 0.0) {
            continue;
        }
        let w: DVector<f64> = &gp.ik[a] * g;
        dt.set_column(a, &w);
        let beta = gp.beta.column(a);
        let ka = &gp.k[a];
        let h = DMatrix::from_fn(n, n, |i, j| (w[i] * beta[j] + w[j] * beta[i]) * ka[(i, j)]);
        let h1 = DVector::from_fn(n, |i, _| h.row(i).sum());
        let hx = &h * x;
        let lambda = gp.lambda(a);
        for k in 0..d {
            let mut s2 = 0.0;
            for i in 0..n {
                dx[(i, k)] += (x[(i, k)] * h1[i] - hx[(i, k)]) / lambda[k];
                s2 += h1[i] * x[(i, k)] * x[(i, k)] - x[(i, k)] * hx[(i, k)];
            }
            dh[(k, a)] += -s2 / lambda[k];
        }
        dh[(d, a)] += -2.0 * w.dot(&(ka * beta));
        dh[(d + 1, a)] += -2.0 * gp.sn2(a) * w.dot(&beta);
    }
    Ok((dx, dt, dh))
}

pub(crate) fn param_jacobians(
    gp: &GpSet,
    nu: &DMatrix<f64>,
    firsts: &[First],
    pairs: &[Pair],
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
    let mean_p: Vec<Partials> = (0..e).map(|a| mean_partials(gp, &firsts[a], a)).collect();
    for a in 0..e {
        let r = chain(gp, &mean_p[a])?;
        put(&mut j.dm_di, &mut j.dm_dt, &mut j.dm_dh, a, &r);
        for dd in 0..d {
            let r = chain(gp, &c_partials(gp, &firsts[a], a, dd))?;
            put(
                &mut j.dc_di,
                &mut j.dc_dt,
                &mut j.dc_dh,
                vec_index(dd, a, d),
                &r,
            );
        }
    }
    for pr in pairs {
        let (a, b) = (pr.a, pr.b);
        let mut p = pair_partials(gp, nu, pr)?;
        p.axpy(-firsts[a].m, &mean_p[b]);
        p.axpy(-firsts[b].m, &mean_p[a]);
        let r = chain(gp, &p)?;
        put(
            &mut j.ds_di,
            &mut j.ds_dt,
            &mut j.ds_dh,
            vec_index(a, b, e),
            &r,
        );
        if a != b {
            put(
                &mut j.ds_di,
                &mut j.ds_dt,
                &mut j.ds_dh,
                vec_index(b, a, e),
                &r,
            );
        }
    }
    Ok(j)
}
