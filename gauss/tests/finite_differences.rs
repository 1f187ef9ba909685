//! Every block's Jacobians against finite differences (pilco checkgrad's metric, 4th-order
//! stencil, symmetric covariance perturbations), on random inputs of several shapes.

use nalgebra::{DMatrix, DVector};
use pilco_gauss::gp::GpSet;
use pilco_gauss::gp_moments::{MomentOptions, gp_moments};
use pilco_gauss::rbf::RbfController;
use pilco_gauss::rng::Rng;
use pilco_gauss::{Moments, fd, linear, loss_sat, squash, trig};

fn flat(mo: &Moments) -> Vec<f64> {
    mo.m.iter()
        .chain(mo.s.iter())
        .chain(mo.c.iter())
        .copied()
        .collect()
}

fn stack(blocks: [&DMatrix<f64>; 3]) -> DMatrix<f64> {
    let rows: usize = blocks.iter().map(|b| b.nrows()).sum();
    let mut out = DMatrix::zeros(rows, blocks[0].ncols());
    let mut r = 0;
    for b in blocks {
        out.rows_mut(r, b.nrows()).copy_from(b);
        r += b.nrows();
    }
    out
}

fn random_cov(d: usize, scale: f64, rng: &mut Rng) -> DMatrix<f64> {
    let a = DMatrix::from_fn(d, d, |_, _| rng.normal());
    (&a * a.transpose()) * (scale / d as f64) + DMatrix::identity(d, d) * (0.1 * scale)
}

/// Check dm, ds (and dp if `p` given) of a block `f(p, m, s)`.
fn check_block(
    name: &str,
    f: &dyn Fn(&[f64], &[f64], &[f64]) -> Moments,
    p: &[f64],
    m: &[f64],
    s: &[f64],
    tol: f64,
) {
    let d = m.len();
    let mo = f(p, m, s);
    let j = mo.jac.as_ref().expect("jacobians");
    let eval = |pp: &[f64], mm: &[f64], ss: &[f64]| flat(&f(pp, mm, ss));
    let rm = fd::check(
        &|x| eval(p, x, s),
        m,
        &stack([&j.dm_dm, &j.ds_dm, &j.dc_dm]),
        1e-4,
    );
    assert!(
        rm.max_rel < tol,
        "{name}: d/dm rel {:.2e} abs {:.2e} at {:?}",
        rm.max_rel,
        rm.max_abs,
        rm.worst
    );
    let rs = fd::check_sym(
        &|x| eval(p, m, x),
        s,
        d,
        &stack([&j.dm_ds, &j.ds_ds, &j.dc_ds]),
        1e-4,
    );
    assert!(
        rs.max_rel < tol,
        "{name}: d/ds rel {:.2e} abs {:.2e} at {:?}",
        rs.max_rel,
        rs.max_abs,
        rs.worst
    );
    if !p.is_empty() {
        let rp = fd::check(
            &|x| eval(x, m, s),
            p,
            &stack([&j.dm_dp, &j.ds_dp, &j.dc_dp]),
            1e-4,
        );
        assert!(
            rp.max_rel < tol,
            "{name}: d/dp rel {:.2e} abs {:.2e} at {:?}",
            rp.max_rel,
            rp.max_abs,
            rp.worst
        );
    }
}

#[test]
fn gp_moments_with_model_variance_several_shapes() {
    let mut rng = Rng::new(11);
    for (n, d, e) in [(30, 3, 2), (25, 2, 3), (40, 4, 1)] {
        let x = DMatrix::from_fn(n, d, |_, _| 2.0 * rng.normal());
        let y = DMatrix::from_fn(n, e, |i, a| {
            (x[(i, 0)] * (a as f64 + 1.0)).sin() + 0.1 * rng.normal()
        });
        let hyp = DMatrix::from_fn(d + 2, e, |k, _| {
            if k < d {
                rng.range(0.0, 1.0)
            } else if k == d {
                rng.range(-0.5, 0.5)
            } else {
                -2.5
            }
        });
        let gp = GpSet::new(x, y, hyp, true).unwrap();
        let opt = MomentOptions {
            model_variance: true,
            jacobians: true,
            param_jacobians: false,
            jitter: 0.0,
            beta_free: false,
        };
        let m: Vec<f64> = (0..d).map(|_| rng.normal()).collect();
        let s = random_cov(d, 0.5, &mut rng);
        let f = |_: &[f64], mm: &[f64], ss: &[f64]| {
            gp_moments(
                &gp,
                &DVector::from_column_slice(mm),
                &DMatrix::from_column_slice(d, d, ss),
                &opt,
            )
            .unwrap()
            .0
        };
        check_block(
            &format!("gp0d n={n} D={d} E={e}"),
            &f,
            &[],
            &m,
            s.as_slice(),
            1e-6,
        );
    }
}

#[test]
fn rbf_controller_all_parameters() {
    let mut rng = Rng::new(5);
    for (d, e, nb) in [(2, 1, 20), (3, 2, 15)] {
        let c = RbfController::pilco(d, e, nb, vec![3.0; e]);
        let mut p = vec![0.0; c.n_params()];
        let [_, oi, ot] = c.offsets();
        for a in 0..e {
            for k in 0..d {
                p[a * (d + 2) + k] = rng.range(0.3, 0.8);
            }
        }
        for v in p[oi..ot].iter_mut() {
            *v = 2.0 * rng.normal();
        }
        // Smooth pseudo-targets keep the network well conditioned (weights O(10)); random
        // targets with pilco's fixed noise 0.01 give weights of 1e3 and finite differences that
        // are noise-limited at 1e-5, which would hide nothing but prove nothing either.
        for a in 0..e {
            for i in 0..nb {
                let (x0, x1) = (p[oi + i], p[oi + nb + i]);
                p[ot + a * nb + i] = (0.5 * x0 + a as f64).sin() + 0.3 * (0.7 * x1).cos();
            }
        }
        let m: Vec<f64> = (0..d).map(|_| rng.normal()).collect();
        let s = random_cov(d, 0.3, &mut rng);
        let f = |pp: &[f64], mm: &[f64], ss: &[f64]| {
            c.moments(
                pp,
                &DVector::from_column_slice(mm),
                &DMatrix::from_column_slice(d, d, ss),
                true,
            )
            .unwrap()
        };
        check_block(
            &format!("rbf D={d} E={e} nb={nb}"),
            &f,
            &p,
            &m,
            s.as_slice(),
            1e-6,
        );
    }
}

#[test]
fn rbf_controller_weights_parametrisation() {
    // The study's form: weights are parameters; random weights are fine (no ill-conditioning).
    let mut rng = Rng::new(6);
    for (d, e, nb) in [(2, 1, 30), (3, 2, 12)] {
        let c = RbfController::weights(d, e, nb, vec![4.0; e]);
        let [_, oi, ot] = c.offsets();
        let mut p = vec![0.0; c.n_params()];
        for a in 0..e {
            for k in 0..d {
                p[c.lengthscale_index(k, a)] = rng.range(0.0, 0.7);
            }
        }
        for v in p[oi..ot].iter_mut() {
            *v = 1.5 * rng.normal();
        }
        for v in p[ot..].iter_mut() {
            *v = 0.5 * rng.normal();
        }
        let m: Vec<f64> = (0..d).map(|_| rng.normal()).collect();
        let s = random_cov(d, 0.3, &mut rng);
        let f = |pp: &[f64], mm: &[f64], ss: &[f64]| {
            c.moments(
                pp,
                &DVector::from_column_slice(mm),
                &DMatrix::from_column_slice(d, d, ss),
                true,
            )
            .unwrap()
        };
        check_block(
            &format!("rbf weights D={d} E={e} nb={nb}"),
            &f,
            &p,
            &m,
            s.as_slice(),
            1e-7,
        );
    }
}

#[test]
fn squash_linear_and_loss() {
    let mut rng = Rng::new(9);
    let d = 3;
    let m: Vec<f64> = (0..d).map(|_| rng.normal()).collect();
    let s = random_cov(d, 0.4, &mut rng);
    let sat = |_: &[f64], mm: &[f64], ss: &[f64]| {
        squash::gsat(
            &DVector::from_column_slice(mm),
            &DMatrix::from_column_slice(d, d, ss),
            &[0, 2],
            &[2.0, 5.0],
            true,
        )
    };
    check_block("gSat I=2", &sat, &[], &m, s.as_slice(), 1e-7);
    let e = 2;
    let mut p: Vec<f64> = (0..e + e * d).map(|_| rng.normal()).collect();
    p[0] = 0.3;
    let lin = |pp: &[f64], mm: &[f64], ss: &[f64]| {
        let b = DVector::from_column_slice(&pp[..e]);
        let w = DMatrix::from_column_slice(e, d, &pp[e..]);
        linear::linear(
            &w,
            &b,
            &DVector::from_column_slice(mm),
            &DMatrix::from_column_slice(d, d, ss),
            true,
        )
    };
    check_block("linear", &lin, &p, &m, s.as_slice(), 1e-7);
    let z = DVector::from_vec(vec![0.5, -0.2, 0.1]);
    let w = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 0.5, 2.0]));
    let loss = |_: &[f64], mm: &[f64], ss: &[f64]| {
        loss_sat::loss_sat(
            &DVector::from_column_slice(mm),
            &DMatrix::from_column_slice(d, d, ss),
            &z,
            &w,
            true,
        )
    };
    check_block("lossSat", &loss, &[], &m, s.as_slice(), 1e-7);
}

#[test]
fn trigonometric_augmentation_jacobians() {
    let mut rng = Rng::new(91);
    for (d, idx, e) in [
        (1usize, vec![0usize], vec![1.0]),
        (3, vec![2, 0], vec![1.0, 2.5]),
        (4, vec![1, 3, 0], vec![1.0, 0.5, 1.5]),
    ] {
        let m: Vec<f64> = (0..d).map(|_| 2.0 * rng.normal()).collect();
        let s = random_cov(d, 0.6, &mut rng);
        let f = |_: &[f64], mm: &[f64], ss: &[f64]| {
            trig::gtrig(
                &DVector::from_column_slice(mm),
                &DMatrix::from_column_slice(d, d, ss),
                &idx,
                &e,
                true,
            )
        };
        check_block(
            &format!("gTrig D={d} I={}", idx.len()),
            &f,
            &[],
            &m,
            s.as_slice(),
            1e-7,
        );
    }
}
