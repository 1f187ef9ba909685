//! The output pairs (a, b), b <= a, of moment matching ([`crate::gp_moments`]): each pair's
//! geometry (R = s (Λa⁻¹ + Λb⁻¹) + I, Ω = R⁻¹ s, the log-kernel terms α, γ and the bilinear
//! factors u, ξ), then the n² kernel of all pairs in one call ([`crate::kernel::pair_kernels`]).

use crate::bits::portable::mul;
use crate::error::GaussError;
use crate::gp::GpSet;
use crate::gp_moments::{MomentOptions, Pair, PairStats};
use crate::math;
use nalgebra::DMatrix;

/// A pair's geometry and the inputs of its kernel, before the kernel runs.
struct PairSetup<'a> {
    a: usize,
    b: usize,
    ia: Vec<f64>,
    ib: Vec<f64>,
    rinv: DMatrix<f64>,
    omega: DMatrix<f64>,
    alpha: Vec<f64>,
    gamma: Vec<f64>,
    u: DMatrix<f64>,
    xi: DMatrix<f64>,
    ik: Option<&'a DMatrix<f64>>,
}

fn pair_setup<'a>(
    gp: &'a GpSet,
    nu: &DMatrix<f64>,
    s: &DMatrix<f64>,
    a: usize,
    b: usize,
    opt: &MomentOptions,
) -> Result<PairSetup<'a>, GaussError> {
    let d = gp.d();
    let n = gp.n();
    let ia: Vec<f64> = (0..d).map(|k| math::exp(-2.0 * gp.hyp[(k, a)])).collect();
    let ib: Vec<f64> = (0..d).map(|k| math::exp(-2.0 * gp.hyp[(k, b)])).collect();
    let rmat = DMatrix::from_fn(d, d, |i, j| {
        s[(i, j)] * (ia[j] + ib[j]) + if i == j { 1.0 } else { 0.0 }
    });
    crate::error::check_finite("R = s (Λa⁻¹ + Λb⁻¹) + I", rmat.as_slice())?;
    let lu = rmat.clone().lu();
    let det_r = lu.determinant();
    if !(det_r > 0.0) {
        return Err(GaussError::NotPositiveDefinite {
            what: "R = s (Λa⁻¹ + Λb⁻¹) + I".into(),
            detail: format!("outputs ({a},{b}), det = {det_r}"),
        });
    }
    let rinv = lu
        .try_inverse()
        .ok_or_else(|| GaussError::NotPositiveDefinite {
            what: "R = s (Λa⁻¹ + Λb⁻¹) + I".into(),
            detail: format!("outputs ({a},{b}) singular"),
        })?;
    let omega = crate::layout::symmetrize(&mul(&rinv, s));
    let zeta = DMatrix::from_fn(n, d, |i, k| nu[(i, k)] * ia[k]);
    let xi = DMatrix::from_fn(n, d, |i, k| nu[(i, k)] * ib[k]);
    let hdet = -0.25 * math::ln(det_r);
    // log of the kernel's scale per centre i: ln sf² + hdet + Σ_k (−½ ν_ik² w_k + ½ (zΩ)_ik z_ik),
    // summed over k in order, all i at once (column-major slices: no index checks, and the
    // loop over i vectorises); zΩ for α is u itself.
    let logk = |w: &[f64], z: &DMatrix<f64>, zo: &DMatrix<f64>, sf2: f64| -> Vec<f64> {
        let mut e = vec![math::ln(sf2) + hdet; n];
        for (k, &wk) in w.iter().enumerate() {
            let (nk, zk, zok) = (nu.column(k), z.column(k), zo.column(k));
            let (nk, zk, zok) = (nk.as_slice(), zk.as_slice(), zok.as_slice());
            for (((ei, &v), &zv), &zov) in e.iter_mut().zip(nk).zip(zk).zip(zok) {
                *ei += -0.5 * v * v * wk + 0.5 * zov * zv;
            }
        }
        e
    };
    let u = mul(&zeta, &omega);
    let alpha = logk(&ia, &zeta, &u, gp.sf2(a));
    let gamma = logk(&ib, &xi, &mul(&xi, &omega), gp.sf2(b));
    let ik = if opt.model_variance && a == b {
        Some(gp.ik.get(a).ok_or_else(|| GaussError::Invalid {
            what: "GP set".into(),
            reason: "model variance needs the GP set built with inverse = true".into(),
        })?)
    } else {
        None
    };
    Ok(PairSetup {
        a,
        b,
        ia,
        ib,
        rinv,
        omega,
        alpha,
        gamma,
        u,
        xi,
        ik,
    })
}

/// Every output pair (a, b), b <= a: their geometry, then all their kernels in one call.
pub(crate) fn pair_moments_all(
    gp: &GpSet,
    nu: &DMatrix<f64>,
    s: &DMatrix<f64>,
    opt: &MomentOptions,
) -> Result<Vec<Pair>, GaussError> {
    let e = gp.e();
    let mut setups = Vec::with_capacity(e * (e + 1) / 2);
    for a in 0..e {
        for b in 0..=a {
            setups.push(pair_setup(gp, nu, s, a, b, opt)?);
        }
    }
    let n = gp.n();
    let beta = |a: usize| &gp.beta.as_slice()[a * n..(a + 1) * n];
    let inputs: Vec<crate::kernel::KernelInput<'_>> = setups
        .iter()
        .map(|p| crate::kernel::KernelInput {
            alpha: &p.alpha,
            gamma: &p.gamma,
            u: &p.u,
            xi: &p.xi,
            nu,
            wa: beta(p.a),
            wb: beta(p.b),
            ik: p.ik,
            symmetric: p.a == p.b,
            reductions: opt.jacobians || opt.param_jacobians,
            qb: opt.param_jacobians,
        })
        .collect();
    let outs = crate::kernel::pair_kernels(&inputs);
    drop(inputs);
    Ok(setups
        .into_iter()
        .zip(outs)
        .map(|(p, out)| Pair {
            a: p.a,
            b: p.b,
            ia: p.ia,
            ib: p.ib,
            rinv: p.rinv,
            omega: p.omega,
            stats: PairStats {
                sum: out.sum,
                r: out.r,
                cc: out.cc,
                gnu: out.gnu,
                gtnu: out.gtnu,
                qb: out.qb,
                ikq: out.ikq,
            },
        })
        .collect())
}
