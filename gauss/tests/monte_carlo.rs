//! Every moment-matching result against Monte Carlo: sample x ~ N(m, s), push it through the
//! exact map, compare mean, covariance and inv(s)·cov[x, y] within a stated number of standard
//! errors.

use nalgebra::{DMatrix, DVector};
use pilco_gauss::gp::{GpSet, kernel_matrix};
use pilco_gauss::gp_moments::{MomentOptions, gp_moments};
use pilco_gauss::rbf::RbfController;
use pilco_gauss::rng::Rng;
use pilco_gauss::{Moments, loss_sat, squash, trig};

const N: usize = 40_000;
/// Allowed deviation in standard errors.
const SIGMAS: f64 = 5.0;

/// Samples y = f(x) (E outputs) plus an extra per-sample variance term (for GP model
/// uncertainty), and checks `mo` against them.
fn check(
    name: &str,
    mo: &Moments,
    m: &[f64],
    s: &DMatrix<f64>,
    f: &dyn Fn(&[f64]) -> (Vec<f64>, Vec<f64>),
) {
    let d = m.len();
    let e = mo.m.len();
    let l = s.clone().cholesky().unwrap().l();
    let mut rng = Rng::new(42);
    let mut xs = Vec::with_capacity(N);
    let mut ys = Vec::with_capacity(N);
    let mut extra = vec![0.0; e];
    for _ in 0..N {
        let z = DVector::from_fn(d, |_, _| rng.normal());
        let x: Vec<f64> = (0..d).map(|i| m[i] + (&l * &z)[i]).collect();
        let (y, v) = f(&x);
        for a in 0..e {
            extra[a] += v[a] / N as f64;
        }
        xs.push(x);
        ys.push(y);
    }
    let ybar: Vec<f64> = (0..e)
        .map(|a| ys.iter().map(|y| y[a]).sum::<f64>() / N as f64)
        .collect();
    let xbar: Vec<f64> = (0..d)
        .map(|k| xs.iter().map(|x| x[k]).sum::<f64>() / N as f64)
        .collect();
    let cov = |a: usize, b: usize| {
        ys.iter()
            .map(|y| (y[a] - ybar[a]) * (y[b] - ybar[b]))
            .sum::<f64>()
            / (N - 1) as f64
    };
    let xcov = |k: usize, a: usize| {
        xs.iter()
            .zip(&ys)
            .map(|(x, y)| (x[k] - xbar[k]) * (y[a] - ybar[a]))
            .sum::<f64>()
            / (N - 1) as f64
    };
    let cxy = s * &mo.c;
    for a in 0..e {
        let var = cov(a, a) + extra[a];
        let se = (var / N as f64).sqrt();
        assert!(
            (ybar[a] - mo.m[a]).abs() < SIGMAS * se + 1e-9,
            "{name}: mean[{a}] MC {} vs {} (se {se:.1e})",
            ybar[a],
            mo.m[a]
        );
        for b in 0..e {
            let sv = cov(a, b) + if a == b { extra[a] } else { 0.0 };
            let se = ((cov(a, a) * cov(b, b) + cov(a, b).powi(2)) / N as f64).sqrt();
            assert!(
                (sv - mo.s[(a, b)]).abs() < SIGMAS * se + 1e-9,
                "{name}: cov[{a},{b}] MC {sv} vs {} (se {se:.1e})",
                mo.s[(a, b)]
            );
        }
        for k in 0..d {
            let se = (s[(k, k)] * cov(a, a) / N as f64).sqrt();
            assert!(
                (xcov(k, a) - cxy[(k, a)]).abs() < SIGMAS * se + 1e-9,
                "{name}: cov[x{k},y{a}] MC {} vs {}",
                xcov(k, a),
                cxy[(k, a)]
            );
        }
    }
}

fn posterior(gp: &GpSet, x: &[f64], model_variance: bool) -> (Vec<f64>, Vec<f64>) {
    let xm = DMatrix::from_row_slice(1, x.len(), x);
    (0..gp.e())
        .map(|a| {
            let k = kernel_matrix(&xm, &gp.inputs, &gp.hyp, a);
            let mean = (0..gp.n())
                .map(|i| k[(0, i)] * gp.beta[(i, a)])
                .sum::<f64>();
            let var = if model_variance {
                let kt = k.transpose();
                gp.sf2(a) - (&k * &gp.ik[a] * kt)[(0, 0)]
            } else {
                0.0
            };
            (mean, var)
        })
        .unzip()
}

#[test]
fn gp_with_model_uncertainty() {
    let mut rng = Rng::new(1);
    let (n, d, e) = (30, 3, 2);
    let x = DMatrix::from_fn(n, d, |_, _| 1.5 * rng.normal());
    let y = DMatrix::from_fn(n, e, |i, a| {
        (x[(i, a)]).sin() + 0.3 * x[(i, 2)] + 0.05 * rng.normal()
    });
    let hyp = DMatrix::from_fn(d + 2, e, |k, _| {
        if k < d {
            0.3
        } else if k == d {
            0.0
        } else {
            -2.0
        }
    });
    let gp = GpSet::new(x, y, hyp, true).unwrap();
    let m = [0.3, -0.5, 0.2];
    let s = DMatrix::from_column_slice(3, 3, &[0.4, 0.1, 0.0, 0.1, 0.3, 0.05, 0.0, 0.05, 0.2]);
    let opt = MomentOptions {
        model_variance: true,
        jacobians: false,
        param_jacobians: false,
        jitter: 0.0,
        beta_free: false,
    };
    let (mo, _) = gp_moments(&gp, &DVector::from_column_slice(&m), &s, &opt).unwrap();
    check("gp0d", &mo, &m, &s, &|x| posterior(&gp, x, true));
}

#[test]
fn rbf_network_unsquashed_wide_input() {
    let c = RbfController::pilco(2, 1, 100, vec![4.0]);
    let mut rng = Rng::new(3);
    let mut p = vec![0.0; c.n_params()];
    let [_, oi, ot] = c.offsets();
    p[0] = 2.0f64.ln();
    p[1] = 1.0f64.ln();
    for k in 0..2 {
        for i in 0..c.nb {
            p[oi + i + k * c.nb] = rng.range(-2.5, 7.5) / (k + 1) as f64;
        }
    }
    for v in p[ot..].iter_mut() {
        *v = 0.1 * rng.normal();
    }
    let m = [1.0, 2.0];
    let s = DMatrix::from_column_slice(2, 2, &[0.5, 0.1, 0.1, 0.8]);
    let mo = c
        .congp(&p, &DVector::from_column_slice(&m), &s, false)
        .unwrap();
    let gp = c.gp(&p, false).unwrap();
    // congp adds 1e-6 to the variance; the MC estimate has none.
    let mut mo2 = mo.clone();
    mo2.s[(0, 0)] -= 1e-6;
    check("congp nb=100", &mo2, &m, &s, &|x| posterior(&gp, x, false));
}

#[test]
fn squashes_and_saturating_cost() {
    let m = [0.7, -1.2, 0.4];
    let s = DMatrix::from_column_slice(3, 3, &[0.8, 0.2, 0.1, 0.2, 1.5, -0.3, 0.1, -0.3, 0.5]);
    let mv = DVector::from_column_slice(&m);
    let g = squash::gsat(&mv, &s, &[0, 1], &[2.0, 4.0], false);
    check("gSat", &g, &m, &s, &|x| {
        (
            vec![squash::sat(x[0], 2.0), squash::sat(x[1], 4.0)],
            vec![0.0; 2],
        )
    });
    let g = squash::gsin(&mv, &s, &[2, 0], &[1.5, 0.5], false);
    check("gSin", &g, &m, &s, &|x| {
        (vec![1.5 * x[2].sin(), 0.5 * x[0].sin()], vec![0.0; 2])
    });
    let z = DVector::from_vec(vec![1.0, -1.0, 0.0]);
    let w = DMatrix::from_diagonal(&DVector::from_vec(vec![0.5, 1.0, 2.0]));
    let l = loss_sat::loss_sat(&mv, &s, &z, &w, false);
    check("lossSat", &l, &m, &s, &|x| {
        (
            vec![loss_sat::cost_sat(&DVector::from_column_slice(x), &z, &w)],
            vec![0.0],
        )
    });
}

#[test]
fn squashed_rbf_controller_narrow_input() {
    // The squashed controller's moments assume a Gaussian unsquashed control (pilco conCat);
    // that holds for a narrow input, where they must agree with Monte Carlo.
    let c = RbfController::pilco(2, 1, 50, vec![4.0]);
    let mut rng = Rng::new(8);
    let mut p = vec![0.0; c.n_params()];
    let [_, oi, ot] = c.offsets();
    for v in p[oi..ot].iter_mut() {
        *v = 2.0 * rng.normal();
    }
    // Smooth pseudo-targets: a wildly oscillating network would make the unsquashed control
    // non-Gaussian even for a narrow input.
    for i in 0..c.nb {
        p[ot + i] = 1.5 * (0.5 * p[oi + i]).sin() + 0.3 * (0.7 * p[oi + c.nb + i]).cos();
    }
    let m = [0.5, -0.5];
    let s = DMatrix::from_column_slice(2, 2, &[0.01, 0.002, 0.002, 0.02]);
    let mo = c
        .moments(&p, &DVector::from_column_slice(&m), &s, false)
        .unwrap();
    check("conCat(congp, gSat)", &mo, &m, &s, &|x| {
        (c.act(&p, x).unwrap(), vec![0.0])
    });
}

#[test]
fn trigonometric_augmentation() {
    // two angles, one of them wide (variance 1.5 rad²), correlated with each other and with a
    // third entry that is not augmented
    let m = [0.7, -1.2, 2.9];
    let s = DMatrix::from_column_slice(3, 3, &[0.8, 0.2, 0.3, 0.2, 1.5, -0.4, 0.3, -0.4, 0.5]);
    let mv = DVector::from_column_slice(&m);
    let g = trig::gtrig(&mv, &s, &[2, 1], &[1.0, 0.5], false);
    check("gTrig", &g, &m, &s, &|x| {
        (
            vec![x[2].sin(), x[2].cos(), 0.5 * x[1].sin(), 0.5 * x[1].cos()],
            vec![0.0; 4],
        )
    });
    // a narrow angle near the upright, as in a balanced pendulum
    let s = DMatrix::from_column_slice(2, 2, &[1e-3, 2e-4, 2e-4, 4e-4]);
    let m = [0.3, std::f64::consts::PI - 0.05];
    let g = trig::gtrig(&DVector::from_column_slice(&m), &s, &[1], &[1.0], false);
    check("gTrig narrow", &g, &m, &s, &|x| {
        (vec![x[1].sin(), x[1].cos()], vec![0.0; 2])
    });
}
