//! GP training: the marginal likelihood and its gradient against pilco's gpr/hypCurb (golden),
//! the gradient against finite differences, a GP trained on a known linear system predicting
//! held-out steps within its own error bars, the sparse model against the full one, and bad
//! data refused with errors that name the column.

use pilco_core::gp::train::{Curb, nlml};
use pilco_core::gp::{GpConfig, check_data, fit};
use pilco_gauss::gp_moments::{MomentOptions, gp_moments};
use pilco_gauss::rng::Rng;
use pilco_gauss::{DMatrix, DVector, fd};
use serde_json::Value;

fn mat(v: &Value) -> DMatrix<f64> {
    match v {
        Value::Number(x) => DMatrix::from_element(1, 1, x.as_f64().unwrap()),
        Value::Array(rows) => {
            let c = rows[0].as_array().unwrap().len();
            DMatrix::from_fn(rows.len(), c, |i, j| rows[i][j].as_f64().unwrap())
        }
        _ => panic!("not numeric"),
    }
}

#[test]
fn nlml_and_curbs_match_pilco() {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../gauss/tests/golden/gpr_hypCurb.json"
    );
    let g: Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    let x = mat(&g["inputs"]);
    let curb = Curb {
        snr: g["curb_snr"].as_f64().unwrap(),
        ls: g["curb_ls"].as_f64().unwrap(),
        ls_short: g["curb_ls"].as_f64().unwrap(),
        std: mat(&g["curb_std"]).iter().copied().collect(),
        noise_floor: 0.0,
    };
    for (k, o) in g["outputs"].as_array().unwrap().iter().enumerate() {
        let lh: Vec<f64> = mat(&o["lh"]).iter().copied().collect();
        let y = DVector::from_column_slice(mat(&o["y"]).as_slice());
        let mut gr = vec![0.0; lh.len()];
        let f = nlml(&lh, &x, &y, None, Some(&mut gr)).unwrap();
        let want = o["nlml"].as_f64().unwrap();
        assert!(
            (f - want).abs() <= 1e-9 * want.abs().max(1.0),
            "case {k}: nlml {f} vs {want}"
        );
        let dwant: Vec<f64> = mat(&o["dnlml"]).iter().copied().collect();
        for (a, b) in gr.iter().zip(&dwant) {
            assert!(
                (a - b).abs() <= 1e-9 * dwant.iter().fold(1.0f64, |m, v| m.max(v.abs())),
                "case {k}: dnlml {gr:?} vs {dwant:?}"
            );
        }
        let fc = nlml(&lh, &x, &y, Some(&curb), Some(&mut gr)).unwrap();
        let want = o["nlml_curb"].as_f64().unwrap();
        assert!(
            (fc - want).abs() <= 1e-9 * want.abs().max(1.0),
            "case {k}: nlml_curb {fc} vs {want}"
        );
        let dwant: Vec<f64> = mat(&o["dnlml_curb"]).iter().copied().collect();
        let scale = dwant.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for (a, b) in gr.iter().zip(&dwant) {
            assert!(
                (a - b).abs() <= 1e-9 * scale,
                "case {k}: dnlml_curb {gr:?} vs {dwant:?}"
            );
        }
    }
}

#[test]
fn hyper_gradient_matches_finite_differences() {
    let mut rng = Rng::new(4);
    let (n, d) = (40, 3);
    let x = DMatrix::from_fn(n, d, |_, _| rng.normal());
    let y = DVector::from_fn(n, |i, _| {
        (x[(i, 0)] + 0.5 * x[(i, 2)]).sin() + 0.05 * rng.normal()
    });
    let curb = Curb {
        snr: 1000.0,
        ls: 100.0,
        ls_short: 20.0,
        std: vec![1.0; d],
        noise_floor: 0.05,
    };
    for lh in [
        vec![0.1, 0.5, -0.2, 0.0, -3.0],
        vec![-0.5, 1.0, 0.3, 0.4, -1.5],
        // below the spread by more than ls_short: the short-side curb dominates
        vec![-3.5, 1.0, 0.3, 0.4, -1.5],
    ] {
        let mut g = vec![0.0; lh.len()];
        nlml(&lh, &x, &y, Some(&curb), Some(&mut g)).unwrap();
        assert_gradient(&g, &lh, &x, &y, Some(&curb), 1e-8, "curbed");
    }
}

/// Two sources of data (`nlml_sourced`): the rows from `prior_from` on carry an extra noise
/// sp²; the gradient, sp's entry included, against finite differences; the likelihood equals
/// a GP whose K has sn² + sp² on those rows (computed directly); with no prior rows it is
/// `nlml_in`'s, bit for bit.
#[test]
fn a_second_source_of_data_has_its_own_noise_and_gradient() {
    use pilco_core::gp::train::{NlmlWork, nlml_in, nlml_sourced};
    let mut rng = Rng::new(12);
    let (n, d, p) = (36, 2, 24);
    let x = DMatrix::from_fn(n, d, |_, _| rng.normal());
    let y = DVector::from_fn(n, |i, _| {
        x[(i, 0)].sin()
            + if i >= p {
                0.2 * rng.normal()
            } else {
                0.02 * rng.normal()
            }
    });
    let curb = Curb {
        snr: 1000.0,
        ls: 100.0,
        ls_short: 100.0,
        std: vec![1.0; d],
        noise_floor: 0.0,
    };
    let mut w = NlmlWork::new(n);
    for lh in [
        vec![0.1, 0.4, 0.0, -3.0, -1.5],
        vec![-0.3, 0.2, 0.3, -2.0, -2.5],
    ] {
        let mut g = vec![0.0; lh.len()];
        let f = nlml_sourced(&mut w, &lh, &x, &y, Some(p), Some(&curb), Some(&mut g)).unwrap();
        let ana = DMatrix::from_row_slice(1, lh.len(), &g);
        let rep = fd::check(
            &|h| {
                vec![
                    nlml_sourced(&mut NlmlWork::new(n), h, &x, &y, Some(p), Some(&curb), None)
                        .unwrap(),
                ]
            },
            &lh,
            &ana,
            1e-4,
        );
        assert!(
            rep.max_rel < 1e-7,
            "rel {:.2e} abs {:.2e}",
            rep.max_rel,
            rep.max_abs
        );
        // directly: K_f + diag(sn², …, sn² + sp², …)
        let mut k = pilco_gauss::gp::kernel_matrix(
            &x,
            &x,
            &DMatrix::from_column_slice(d + 2, 1, &lh[..d + 2]),
            0,
        );
        for i in 0..n {
            k[(i, i)] +=
                (2.0 * lh[d + 1]).exp() + if i >= p { (2.0 * lh[d + 2]).exp() } else { 0.0 };
        }
        let c = k.cholesky().unwrap();
        let mut direct = 0.5 * y.dot(&c.solve(&y))
            + c.l().diagonal().iter().map(|v| v.ln()).sum::<f64>()
            + 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
        let none;
        {
            // the curbs' share, from the plain likelihood with and without them
            let plain = &lh[..d + 2];
            let with = nlml_in(&mut w, plain, &x, &y, Some(&curb), None).unwrap();
            let without = nlml_in(&mut w, plain, &x, &y, None, None).unwrap();
            direct += with - without;
            none = nlml_sourced(&mut w, plain, &x, &y, None, Some(&curb), None).unwrap();
            assert_eq!(none.to_bits(), with.to_bits());
        }
        assert!(
            (f - direct).abs() < 1e-9 * direct.abs(),
            "{f} vs {direct} ({none})"
        );
    }
}

/// `g` against central differences of `nlml` at `lh`, within `tol` (relative).
fn assert_gradient(
    g: &[f64],
    lh: &[f64],
    x: &DMatrix<f64>,
    y: &DVector<f64>,
    curb: Option<&Curb>,
    tol: f64,
    what: &str,
) {
    let ana = DMatrix::from_row_slice(1, lh.len(), g);
    let rep = fd::check(
        &|h| vec![nlml(h, x, y, curb, None).unwrap()],
        lh,
        &ana,
        1e-4,
    );
    assert!(
        rep.max_rel < tol,
        "{what}: rel {:.2e} abs {:.2e}",
        rep.max_rel,
        rep.max_abs
    );
}

/// The gradient's length-scale sums run four input dimensions at a time: one, five and nine
/// inputs (one, two and three passes, with padded lanes) against finite differences; and
/// buffers reused across evaluations (`nlml_in`) give the bits of fresh ones.
#[test]
fn hyper_gradient_matches_finite_differences_in_any_dimension() {
    use pilco_core::gp::train::{NlmlWork, nlml_in};
    for d in [1usize, 5, 9] {
        let mut rng = Rng::new(40 + d as u64);
        let n = 30;
        let x = DMatrix::from_fn(n, d, |_, _| rng.normal());
        let y = DVector::from_fn(n, |i, _| x[(i, 0)].sin() + 0.05 * rng.normal());
        let mut work = NlmlWork::new(n + 3); // made for another size: remade on first use
        for shift in [0.0, 0.3] {
            let lh: Vec<f64> = (0..d)
                .map(|k| 0.2 * k as f64 - 0.3 + shift)
                .chain([0.1, -2.0])
                .collect();
            let mut g = vec![0.0; lh.len()];
            let f = nlml(&lh, &x, &y, None, Some(&mut g)).unwrap();
            let mut g2 = vec![0.0; lh.len()];
            assert_eq!(
                nlml_in(&mut work, &lh, &x, &y, None, Some(&mut g2)).unwrap(),
                f
            );
            assert_eq!(g2, g, "d = {d}: reused buffers");
            assert_gradient(&g, &lh, &x, &y, None, 1e-7, &format!("d = {d}"));
        }
    }
}

/// faer's splits are fixed at two threads' worth: at n = 640, where one thread and two gave
/// other last digits before, the likelihood and its gradient have the same bits on one, two
/// and three rayon threads; and so has the model fitted on them (its inverse).
#[test]
fn the_likelihood_has_the_same_bits_on_any_number_of_threads() {
    let n = 640;
    let mut rng = Rng::new(77);
    let x = DMatrix::from_fn(n, 3, |_, _| rng.normal());
    let y = DVector::from_fn(n, |i, _| {
        (x[(i, 0)] - x[(i, 2)]).sin() + 0.01 * rng.normal()
    });
    let lh = [0.2, 0.4, 0.1, 0.0, -3.0];
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut g = vec![0.0; 5];
            let f = nlml(&lh, &x, &y, None, Some(&mut g)).unwrap();
            let (c, _) = pilco_core::gp::linalg::chol(
                "K",
                &DMatrix::from_fn(n, n, |i, j| {
                    (-(x[(i, 0)] - x[(j, 0)]).powi(2)).exp() + if i == j { 0.1 } else { 0.0 }
                }),
                1e-10,
            )
            .unwrap();
            (f, g, c.inverse())
        })
    };
    let one = on(1);
    for threads in [2, 3] {
        let other = on(threads);
        assert_eq!(
            other.0.to_bits(),
            one.0.to_bits(),
            "{threads} threads: nlml"
        );
        assert_eq!(other.1, one.1, "{threads} threads: gradient");
        assert!(other.2 == one.2, "{threads} threads: the inverse");
    }
}

/// `ls_short` bounds a length-scale below the data's spread without touching the long side:
/// y = sin(8 x) wants a length-scale near 0.3 for inputs of std ~1; curbed at a factor 2 below
/// the spread it stays above std / 2.2. With y = sin(2 x) the second, irrelevant input's
/// length-scale still grows far beyond the spread under the same curb.
#[test]
fn the_short_side_curb_bounds_length_scales_below_the_spread() {
    use pilco_core::gp::train::{TrainConfig, train_output};
    let mut rng = Rng::new(9);
    let n = 300;
    let x = DMatrix::from_fn(n, 2, |_, _| rng.normal());
    let noise: Vec<f64> = (0..n).map(|_| 0.01 * rng.normal()).collect();
    let std: Vec<f64> = (0..2)
        .map(|k| {
            let c = x.column(k);
            let m = c.mean();
            (c.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        })
        .collect();
    let fit = |freq: f64, ls_short: f64| {
        let y = DVector::from_fn(n, |i, _| (freq * x[(i, 0)]).sin() + noise[i]);
        let cfg = TrainConfig {
            ls_short,
            ..TrainConfig::default()
        };
        train_output(&x, &y, &std, None, &cfg, 0).unwrap().lh
    };
    let ratio = |lh: &[f64], k: usize| std[k] / lh[k].exp();
    let (free, curbed) = (fit(8.0, 0.0), fit(8.0, 2.0));
    assert!(ratio(&free, 0) > 2.8, "unconstrained: {free:?}");
    assert!(ratio(&curbed, 0) < 2.2, "curbed at 2: {curbed:?}");
    let smooth = fit(2.0, 2.0);
    assert!(
        ratio(&smooth, 1) < 0.2,
        "the long side is not curbed: {smooth:?}"
    );
}

/// Transitions of x' = A x + B u + noise (2 states, 1 control); GP targets are x' − x.
fn linear_data(n: usize, rng: &mut Rng, noise: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let a = [[0.95, 0.1], [-0.2, 0.9]];
    let b = [0.05, 0.1];
    let mut inputs = DMatrix::zeros(n, 3);
    let mut targets = DMatrix::zeros(n, 2);
    for i in 0..n {
        let x = [rng.range(-2.0, 2.0), rng.range(-2.0, 2.0)];
        let u = rng.range(-1.0, 1.0);
        for r in 0..2 {
            let next = a[r][0] * x[0] + a[r][1] * x[1] + b[r] * u + noise * rng.normal();
            targets[(i, r)] = next - x[r];
        }
        inputs[(i, 0)] = x[0];
        inputs[(i, 1)] = x[1];
        inputs[(i, 2)] = u;
    }
    (inputs, targets)
}

fn predict(gp: &pilco_gauss::gp::GpSet, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let opt = MomentOptions {
        model_variance: true,
        jacobians: false,
        param_jacobians: false,
        jitter: 0.0,
        beta_free: false,
    };
    let (mo, _) = gp_moments(
        gp,
        &DVector::from_column_slice(x),
        &DMatrix::zeros(x.len(), x.len()),
        &opt,
    )
    .unwrap();
    let e = mo.m.len();
    (
        mo.m.iter().copied().collect(),
        (0..e).map(|a| mo.s[(a, a)]).collect(),
    )
}

#[test]
fn learns_a_linear_system_within_its_error_bars() {
    let mut rng = Rng::new(7);
    let noise = 0.01;
    let (x, y) = linear_data(150, &mut rng, noise);
    let (gp, rep) = fit(&x, &y, None, &GpConfig::default()).unwrap();
    assert!(!rep.sparse);
    let (xt, yt) = linear_data(200, &mut rng, noise);
    let (mut inside, mut sq) = (0, 0.0);
    for i in 0..xt.nrows() {
        let (m, v) = predict(&gp, &[xt[(i, 0)], xt[(i, 1)], xt[(i, 2)]]);
        for a in 0..2 {
            // predictive std of a noisy target: latent variance + learned noise variance
            let sn2 = (2.0 * rep.hyp[a * 5 + 4]).exp();
            let sd = (v[a] + sn2).sqrt();
            let err = (m[a] - yt[(i, a)]).abs();
            sq += err * err;
            if err <= 3.0 * sd {
                inside += 1;
            }
        }
    }
    let rmse = (sq / 400.0).sqrt();
    assert!(rmse < 3.0 * noise, "held-out RMSE {rmse}");
    assert!(
        inside >= 380,
        "only {inside}/400 held-out targets within 3 predictive std"
    );
    // The learned noise std is close to the true one.
    for a in 0..2 {
        let sn = rep.hyp[a * 5 + 4].exp();
        assert!(
            sn > 0.5 * noise && sn < 2.0 * noise,
            "output {a}: noise std {sn} vs true {noise}"
        );
    }
}

#[test]
fn sparse_model_agrees_with_the_full_one() {
    let mut rng = Rng::new(9);
    let (x, y) = linear_data(500, &mut rng, 0.01);
    let mut cfg = GpConfig::default();
    cfg.sparse_above = 0;
    let (full, _) = fit(&x, &y, None, &cfg).unwrap();
    cfg.sparse_above = 300;
    cfg.inducing = 150;
    let (sparse, rep) = fit(&x, &y, None, &cfg).unwrap();
    assert!(rep.sparse && sparse.n() == 150);
    let (xt, _) = linear_data(100, &mut rng, 0.0);
    let mut worst: f64 = 0.0;
    for i in 0..xt.nrows() {
        let row = [xt[(i, 0)], xt[(i, 1)], xt[(i, 2)]];
        let (mf, _) = predict(&full, &row);
        let (ms, _) = predict(&sparse, &row);
        for a in 0..2 {
            worst = worst.max((mf[a] - ms[a]).abs());
        }
    }
    assert!(
        worst < 0.01,
        "sparse and full means differ by up to {worst}"
    );
    // Under input uncertainty too (the moment matching is the same code).
    let opt = MomentOptions {
        model_variance: true,
        jacobians: false,
        param_jacobians: false,
        jitter: 0.0,
        beta_free: false,
    };
    let m = DVector::from_vec(vec![0.5, -0.3, 0.2]);
    let s = DMatrix::from_diagonal(&DVector::from_vec(vec![0.1, 0.1, 0.05]));
    let (a, _) = gp_moments(&full, &m, &s, &opt).unwrap();
    let (b, _) = gp_moments(&sparse, &m, &s, &opt).unwrap();
    assert!(
        (&a.m - &b.m).amax() < 0.01 && (&a.s - &b.s).amax() < 0.005,
        "full {a:?}\nsparse {b:?}"
    );
}

#[test]
fn bad_data_is_refused_with_the_column_named() {
    let names = vec!["position".to_string(), "velocity".into(), "force".into()];
    let outs = vec!["Δposition".to_string(), "Δvelocity".into()];
    let mut rng = Rng::new(1);
    let (mut x, y) = linear_data(20, &mut rng, 0.01);
    assert!(check_data(&x, &y, &names, &outs).is_ok());
    let e = check_data(
        &x.rows(0, 2).into_owned(),
        &y.rows(0, 2).into_owned(),
        &names,
        &outs,
    )
    .unwrap_err();
    assert!(e.to_string().contains("at least 3 transitions"), "{e}");
    x[(5, 1)] = f64::NAN;
    let e = check_data(&x, &y, &names, &outs).unwrap_err();
    assert!(
        e.to_string().contains("velocity is NaN at transition 5"),
        "{e}"
    );
    x[(5, 1)] = 0.0;
    x.column_mut(2).fill(4.0);
    let e = check_data(&x, &y, &names, &outs).unwrap_err();
    assert!(e.to_string().contains("force is constant (4)"), "{e}");
}

#[test]
fn fitc_predicts_as_well_as_the_full_gp_on_real_transitions() {
    // A cart-pole run's transitions (tests/data): train on 440, test on the other 200. FITC on
    // 200 inducing inputs used to form K_mm⁻¹ − Σ as a difference of two inverses, which lost
    // its digits on this data (NLPD −7.66 against the full GP's −9.18, and a policy's predicted
    // cost 37.9 instead of 13.8); the stable form is within 0.15 of the full GP.
    let v: Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/cart_pole_transitions.json"
        ))
        .unwrap(),
    )
    .unwrap();
    let x = mat(&v["inputs"]);
    let y = mat(&v["targets"]);
    let (tr, te) = (440, x.nrows());
    let (xtr, ytr) = (x.rows(0, tr).into_owned(), y.rows(0, tr).into_owned());
    let nlpd = |cfg: &GpConfig| {
        let (gp, rep) = fit(&xtr, &ytr, None, cfg).unwrap();
        let opt = MomentOptions {
            model_variance: true,
            jacobians: false,
            param_jacobians: false,
            jitter: 0.0,
            beta_free: false,
        };
        let mut total = 0.0;
        for r in tr..te {
            let xi = DVector::from_fn(6, |c, _| x[(r, c)]);
            let (mo, _) = gp_moments(&gp, &xi, &DMatrix::zeros(6, 6), &opt).unwrap();
            for a in 0..4 {
                let var = mo.s[(a, a)] + gp.sn2(a);
                assert!(var > 0.0, "a non-positive predictive variance {var}");
                let d = y[(r, a)] - mo.m[a];
                total += 0.5 * (d * d / var + (2.0 * std::f64::consts::PI * var).ln());
            }
        }
        (total / (te - tr) as f64, rep.sparse)
    };
    let (full, s0) = nlpd(&GpConfig {
        sparse_above: 0,
        ..GpConfig::default()
    });
    let (sparse, s1) = nlpd(&GpConfig {
        sparse_above: 400,
        inducing: 200,
        ..GpConfig::default()
    });
    assert!(!s0 && s1);
    assert!(
        (sparse - full).abs() < 0.15,
        "NLPD per point: full {full:.3}, FITC {sparse:.3}"
    );
}

/// A second source that disagrees with the first where they overlap (`fit_sourced`): 30 own
/// transitions y = sin x, 60 prior ones at the same inputs y = 1.3 sin x. The model puts the
/// disagreement in the prior rows' own noise (sp far above sn) and predicts the own data.
#[test]
fn a_disagreeing_second_source_gets_the_larger_noise() {
    use pilco_core::gp::{Sourced, fit_sourced};
    let mut rng = Rng::new(21);
    let (own, prior) = (30, 60);
    let xs: Vec<f64> = (0..own).map(|_| 3.0 * rng.normal()).collect();
    let n = own + prior;
    let x = DMatrix::from_fn(n, 1, |i, _| {
        xs[i % own] + if i >= own { 0.01 * rng.normal() } else { 0.0 }
    });
    let y = DMatrix::from_fn(n, 1, |i, _| {
        let f = x[(i, 0)].sin();
        if i < own {
            f + 0.01 * rng.normal()
        } else {
            1.3 * f + 0.01 * rng.normal()
        }
    });
    let cfg = GpConfig {
        sparse_above: 0,
        ..GpConfig::default()
    };
    let (gp, rep) = fit_sourced(
        &x,
        &y,
        None,
        Some(Sourced {
            from: own,
            warm: None,
        }),
        &cfg,
    )
    .unwrap();
    let (log_sn, log_sp) = (rep.hyp[2], rep.prior_noise[0]);
    assert!(log_sp > log_sn + 1.0, "log sp {log_sp} vs log sn {log_sn}");
    // the prediction follows the own source
    let opt = MomentOptions {
        model_variance: true,
        jacobians: false,
        param_jacobians: false,
        jitter: 0.0,
        beta_free: false,
    };
    let m = DVector::from_vec(vec![1.2]);
    let (mo, _) = gp_moments(&gp, &m, &DMatrix::zeros(1, 1), &opt).unwrap();
    assert!(
        (mo.m[0] - 1.2f64.sin()).abs() < 0.05,
        "{} vs {}",
        mo.m[0],
        1.2f64.sin()
    );
}
