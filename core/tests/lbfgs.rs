//! L-BFGS on smooth and awkward objectives: Rosenbrock, a region where the objective is not
//! finite, a trust region in the max norm, the retry along steepest descent, the evaluation
//! budget and a non-finite start (moved out of `core/src/optim/lbfgs.rs`).

use pilco_core::optim::{LbfgsParams, Stop};

mod common;
use common::min;

fn rosenbrock(x: &[f64], g: &mut [f64]) -> f64 {
    let n = x.len();
    let mut f = 0.0;
    g.iter_mut().for_each(|v| *v = 0.0);
    for i in 0..n - 1 {
        let (a, b) = (1.0 - x[i], x[i + 1] - x[i] * x[i]);
        f += a * a + 100.0 * b * b;
        g[i] += -2.0 * a - 400.0 * x[i] * b;
        g[i + 1] += 200.0 * b;
    }
    f
}

#[test]
fn finds_the_rosenbrock_minimum() {
    let prm = LbfgsParams {
        max_iters: 1000,
        max_evals: 5000,
        ..Default::default()
    };
    for n in [2, 10, 50] {
        let x0: Vec<f64> = (0..n)
            .map(|i| if i % 2 == 0 { -1.2 } else { 1.0 })
            .collect();
        let out = min(rosenbrock, &x0, &prm);
        assert!(
            out.f < 1e-12,
            "n={n}: f = {} after {} iterations ({:?})",
            out.f,
            out.iters,
            out.stop
        );
        assert!(out.x.iter().all(|v| (v - 1.0).abs() < 1e-5));
        assert!(out.history.windows(2).all(|w| w[1] <= w[0]), "not monotone");
    }
}

#[test]
fn backs_off_from_non_finite_regions() {
    // f = (x-3)^2 but undefined (NaN) beyond x > 3.5: a unit step from 0 overshoots into it.
    let f = |x: &[f64], g: &mut [f64]| {
        if x[0] > 3.5 {
            g[0] = f64::NAN;
            return f64::NAN;
        }
        g[0] = 2.0 * (x[0] - 3.0);
        (x[0] - 3.0).powi(2)
    };
    let out = min(f, &[-20.0], &LbfgsParams::default());
    assert!(
        (out.x[0] - 3.0).abs() < 1e-6,
        "x = {:?} ({:?})",
        out.x,
        out.stop
    );
}

#[test]
fn max_step_bounds_every_coordinate_change() {
    // f = -exp(-(x-10)^2 / 50) + tiny slope: from 0 an unbounded search jumps far; with
    // max_step 0.5 no iteration moves a coordinate by more than 0.5
    let f = |x: &[f64], g: &mut [f64]| {
        let mut v = 0.0;
        for (i, xi) in x.iter().enumerate() {
            let e = (-(xi - 10.0).powi(2) / 50.0).exp();
            v += -e;
            g[i] = e * 2.0 * (xi - 10.0) / 50.0;
        }
        v
    };
    let prm = LbfgsParams {
        max_step: 0.5,
        max_iters: 200,
        max_evals: 2000,
        ..Default::default()
    };
    let out = min(f, &[0.0, 3.0], &prm);
    let free = min(f, &[0.0, 3.0], &LbfgsParams::default());
    assert!(
        (out.x[0] - 10.0).abs() < 1e-3 && (out.x[1] - 10.0).abs() < 1e-3,
        "{:?}",
        out.x
    );
    assert!(out.history.windows(2).all(|w| w[1] <= w[0]));
    assert!(
        out.iters >= 20,
        "10 units at 0.5 per iteration take at least 20: {}",
        out.iters
    );
    assert!(
        free.iters < 20,
        "without the bound it is a few steps: {}",
        free.iters
    );
}

#[test]
fn a_failed_quasi_newton_step_retries_along_steepest_descent() {
    // Rosenbrock with a coarse ftol: plain L-BFGS stops at the first small gain (NoProgress);
    // with retry_steepest it resets its memory, goes on, and ends lower
    let prm = LbfgsParams {
        ftol: 1e-3,
        max_iters: 1000,
        max_evals: 5000,
        ..Default::default()
    };
    let x0 = [-1.2, 1.0, -1.2, 1.0, -1.2, 1.0];
    let plain = min(rosenbrock, &x0, &prm);
    let retry = min(
        rosenbrock,
        &x0,
        &LbfgsParams {
            retry_steepest: true,
            ..prm.clone()
        },
    );
    assert_eq!(plain.stop, Stop::NoProgress);
    assert_eq!(plain.resets, 0);
    assert!(retry.resets > 0, "{retry:?}");
    assert!(retry.iters > plain.iters);
    assert!(
        retry.f < plain.f,
        "retry {} ({:?}) vs plain {} ({:?})",
        retry.f,
        retry.stop,
        plain.f,
        plain.stop
    );
    assert!(retry.history.windows(2).all(|w| w[1] <= w[0]));
}

#[test]
fn respects_the_evaluation_budget() {
    let prm = LbfgsParams {
        max_evals: 25,
        ..Default::default()
    };
    let out = min(rosenbrock, &[-1.2, 1.0, -1.2, 1.0], &prm);
    assert!(out.evals <= 26, "{} evaluations", out.evals);
    assert_eq!(out.stop, Stop::MaxEvaluations);
}

#[test]
fn reports_a_non_finite_start() {
    let out = min(
        |_, g| {
            g[0] = 0.0;
            f64::INFINITY
        },
        &[1.0],
        &LbfgsParams::default(),
    );
    assert_eq!(out.stop, Stop::NonFiniteStart);
}

/// An objective's error ends the run at once, with the error and the best point so far; a
/// non-finite value does not (the line search backs off from it).
#[test]
fn an_objective_error_ends_the_run_with_the_best_point() {
    let mut calls = 0;
    let r = pilco_core::optim::minimize(
        |x, g| {
            calls += 1;
            if calls == 4 {
                return Err("the plugin trapped");
            }
            if calls == 2 {
                return Ok(f64::NAN);
            }
            Ok(rosenbrock(x, g))
        },
        &[-1.2, 1.0],
        &LbfgsParams::default(),
        &mut pilco_core::optim::quiet(),
    );
    let failed = r.expect_err("the error ends the run");
    assert_eq!(failed.error, "the plugin trapped");
    assert_eq!(calls, 4, "no call after the error");
    assert!(failed.so_far.f.is_finite() && failed.so_far.x.len() == 2);
    // the observer hears of every iteration
    let mut seen = Vec::new();
    let out = pilco_core::optim::minimize(
        |x, g| Ok::<f64, ()>(rosenbrock(x, g)),
        &[-1.2, 1.0],
        &LbfgsParams::default(),
        &mut |it: usize, f: f64| seen.push((it, f)),
    )
    .unwrap();
    assert_eq!(seen.len(), out.iters);
    assert_eq!(seen.last().map(|s| s.1), Some(out.f));
}
