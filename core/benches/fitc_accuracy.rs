//! How good the sparse GP (FITC with inducing inputs picked by farthest-point sampling) is
//! against the full GP, on the default study's own data: predictive error on held-out
//! transitions (NLPD and RMSE per output) and the effect on the objective J at the study's
//! starting policy. A bench binary that prints a table (nothing is timed):
//! `cargo bench -p pilco-core --bench fitc_accuracy`.
//!
//! Data: `data/study-seed1.json` (the default study's 600 transitions, 15 episodes of 40 steps,
//! in order). Models are trained on the first 480 (12 episodes) and tested on the last 120 —
//! later episodes than any training point, as in learning. The double integrator is linear, so
//! a second table does the same for 600 random transitions of the (nonlinear) pendulum, inputs
//! (θ', sin θ, cos θ, u), noise sd 0.01, split 480 / 120 at random. Predictions are at the test
//! inputs themselves (zero input covariance) with the model's uncertainty plus the noise sn².
//! With `FITC_EXPORT=FILE` the pendulum's transitions are also written to FILE as JSON
//! (`inputs`, `targets`: rows), for `tools/octave/fitc_side_by_side.m`. A third table takes a
//! harder plant's learning data: a pilco-host cart-pole run's 640 transitions
//! (`tests/data/cart_pole_transitions.json`, 16 episodes of 40 steps; inputs x, x', θ', sin θ,
//! cos θ, u; four outputs), trained on the first 480 and tested on the last 160, as for the
//! double integrator (the same file is the Octave script's `FIXTURE`). FITC's inducing inputs
//! are also trained on its likelihood from their farthest-point start (`gp.inducing-evals`,
//! as pilco's `train.m`); stderr gives each fit's time and that likelihood before and after.

use pilco_core::gp::{GpConfig, fit};
use pilco_core::predict::synthetic::{pendulum_transitions, policy};
use pilco_core::predict::{Dynamics, Layout, value};
use pilco_gauss::gp::GpSet;
use pilco_gauss::gp_moments::{MomentOptions, gp_moments};
use pilco_gauss::{DMatrix, DVector};

mod common;
use common::{cart_pole_transitions, real_episode, study_task};

/// Per output: NLPD (mean over the test points, nats; over those with a positive predictive
/// variance), RMSE, and the number of test points whose predictive variance is not positive.
fn errors(gp: &GpSet, x: &DMatrix<f64>, y: &DMatrix<f64>) -> Vec<(f64, f64, usize)> {
    let (n, d) = x.shape();
    let e = y.ncols();
    let opt = MomentOptions {
        model_variance: true,
        jacobians: false,
        param_jacobians: false,
        jitter: 0.0,
        beta_free: false,
    };
    let s = DMatrix::zeros(d, d);
    let mut acc = vec![(0.0, 0.0, 0usize); e];
    for i in 0..n {
        let m = DVector::from_fn(d, |k, _| x[(i, k)]);
        let (mo, _) = gp_moments(gp, &m, &s, &opt).expect("a prediction");
        for (a, acc) in acc.iter_mut().enumerate() {
            let var = mo.s[(a, a)] + (2.0 * gp.hyp[(d + 1, a)]).exp();
            let r = y[(i, a)] - mo.m[a];
            if var > 0.0 {
                acc.0 += 0.5 * (2.0 * std::f64::consts::PI * var).ln() + r * r / (2.0 * var);
            } else {
                acc.2 += 1;
            }
            acc.1 += r * r;
        }
    }
    acc.iter()
        .map(|(nlpd, sse, bad)| (nlpd / (n - bad) as f64, (sse / n as f64).sqrt(), *bad))
        .collect()
}

/// On stderr: the fit's time and, for trained inducing inputs, the FITC nlml before and after.
fn note(label: &str, rep: &pilco_core::gp::FitReport, seconds: f64) {
    match &rep.inducing {
        Some(i) => eprintln!(
            "{label}: fit {seconds:.2} s; FITC nlml {:.1} -> {:.1} in {} evaluations",
            i.nlml_start, i.nlml_end, i.evals
        ),
        None => eprintln!("{label}: fit {seconds:.2} s"),
    }
}

/// The compared models: the full GP, and FITC with m inducing inputs (hyper-parameters trained
/// on a random 400 of the training points, as the study does above 400).
fn models() -> Vec<(String, GpConfig)> {
    let mut cases = vec![(
        "full GP".to_string(),
        GpConfig {
            sparse_above: 0,
            ..GpConfig::default()
        },
    )];
    for m in [50usize, 100, 200, 300] {
        cases.push((
            format!("FITC, {m} inducing"),
            GpConfig {
                sparse_above: 400,
                inducing: m,
                ..GpConfig::default()
            },
        ));
        if m == 100 || m == 200 {
            for evals in [100usize, 500] {
                cases.push((
                    format!("FITC, {m} inducing trained ({evals} evaluations)"),
                    GpConfig {
                        sparse_above: 400,
                        inducing: m,
                        inducing_evals: evals,
                        ..GpConfig::default()
                    },
                ));
            }
        }
    }
    cases
}

/// The cart-pole table: every model trained on the first 480 transitions of a learning run,
/// tested on its last 160 (its last 4 episodes).
fn cart_pole() {
    let (x, y) = cart_pole_transitions(usize::MAX);
    let (ntr, n) = (480, x.nrows());
    println!();
    println!(
        "cart-pole: train on the first {ntr} transitions of a learning run, test on the last {}",
        n - ntr
    );
    println!(
        "| model | NLPD Δx | NLPD Δx' | NLPD Δθ' | NLPD Δθ | RMSE Δx | RMSE Δx' | RMSE Δθ' | RMSE Δθ | variance ≤ 0 |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let (xtr, ytr) = (x.rows(0, ntr).into_owned(), y.rows(0, ntr).into_owned());
    let (xte, yte) = (
        x.rows(ntr, n - ntr).into_owned(),
        y.rows(ntr, n - ntr).into_owned(),
    );
    for (label, cfg) in models() {
        let t = std::time::Instant::now();
        let (gp, rep) = fit(&xtr, &ytr, None, &cfg).expect("the cart-pole fits");
        note(&label, &rep, t.elapsed().as_secs_f64());
        let err = errors(&gp, &xte, &yte);
        let nlpd: Vec<String> = err.iter().map(|e| format!("{:.3}", e.0)).collect();
        let rmse: Vec<String> = err.iter().map(|e| format!("{:.2e}", e.1)).collect();
        let bad: usize = err.iter().map(|e| e.2).sum();
        println!(
            "| {label} | {} | {} | {bad} |",
            nlpd.join(" | "),
            rmse.join(" | ")
        );
    }
}

fn main() {
    let (x, y, p) = real_episode(usize::MAX);
    let (ntr, n) = (480, x.nrows());
    let (xtr, ytr) = (x.rows(0, ntr).into_owned(), y.rows(0, ntr).into_owned());
    let (xte, yte) = (
        x.rows(ntr, n - ntr).into_owned(),
        y.rows(ntr, n - ntr).into_owned(),
    );
    let (mut pol, _) = policy(100, 1);
    let (mut cost, m0, s0) = study_task();
    println!(
        "train on {ntr} transitions, test on {} (the last {} episodes)",
        n - ntr,
        (n - ntr) / 40
    );
    println!(
        "| model | NLPD Δx | NLPD Δv | RMSE Δx | RMSE Δv | variance ≤ 0 | J at the study's policy |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (label, cfg) in models() {
        let t = std::time::Instant::now();
        let (gp, rep) = fit(&xtr, &ytr, None, &cfg).expect("the fixture fits");
        note(&label, &rep, t.elapsed().as_secs_f64());
        let err = errors(&gp, &xte, &yte);
        let dynamics = Dynamics { gp };
        let j = value(
            &p,
            &m0,
            &s0,
            &Layout::plain(2, 1),
            &dynamics,
            &mut pol,
            &mut cost,
            40,
            1.0,
            false,
        )
        .expect("J")
        .j;
        println!(
            "| {label} | {:.3} | {:.3} | {:.2e} | {:.2e} | {} | {j:.3} |",
            err[0].0,
            err[1].0,
            err[0].1,
            err[1].1,
            err[0].2 + err[1].2
        );
    }
    let (x, y) = pendulum_transitions(600, 21, 0.01);
    if let Some(file) = std::env::var_os("FITC_EXPORT") {
        let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
            (0..m.nrows())
                .map(|i| m.row(i).iter().copied().collect())
                .collect()
        };
        let json = serde_json::json!({
            "source": "pendulum_transitions(600, 21, 0.01) of core/benches/fitc_accuracy.rs",
            "inputs": rows(&x),
            "targets": rows(&y),
        });
        std::fs::write(&file, json.to_string()).expect("writing FITC_EXPORT");
    }
    println!();
    println!("pendulum: train on 480 random transitions, test on 120 others");
    println!("| model | NLPD Δθ' | NLPD Δθ | RMSE Δθ' | RMSE Δθ | variance ≤ 0 |");
    println!("|---|---|---|---|---|---|");
    let (xtr, ytr) = (x.rows(0, 480).into_owned(), y.rows(0, 480).into_owned());
    let (xte, yte) = (x.rows(480, 120).into_owned(), y.rows(480, 120).into_owned());
    for (label, cfg) in models() {
        let t = std::time::Instant::now();
        let (gp, rep) = fit(&xtr, &ytr, None, &cfg).expect("the pendulum fits");
        note(&label, &rep, t.elapsed().as_secs_f64());
        let err = errors(&gp, &xte, &yte);
        println!(
            "| {label} | {:.3} | {:.3} | {:.2e} | {:.2e} | {} |",
            err[0].0,
            err[1].0,
            err[0].1,
            err[1].1,
            err[0].2 + err[1].2
        );
    }
    cart_pole();
}
