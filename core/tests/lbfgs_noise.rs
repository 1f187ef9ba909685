//! L-BFGS at a noisy minimum (the GP likelihood at n = 640, the policy objective at the end of
//! a search), where the Moré–Thuente line search would spend most of its trials sampling the
//! noise:
//! - it answers the trials whose values it already knows without calling the objective: a
//!   step too small to move x past a point already evaluated (bit for bit), and the accepted
//!   step's gradient when that step was not the search's last trial. `evals` still counts
//!   them (the budget and every result are those of a run that called the objective each
//!   time); `calls` does not;
//! - a line search whose bracket holds no gain above `negligible` (L-BFGS: its progress
//!   test's) stops with its best step.

use pilco_core::optim::line_search::{LineSearchParams, more_thuente};
use pilco_core::optim::{LbfgsParams, Stop};
use std::collections::HashMap;

mod common;
use common::min;

/// Σ (i+1) u_i² + u_i⁴/10, u = x − 1/3, plus a deterministic rounding-like noise of 1e-13
/// drawn from x's bits; the gradient is the smooth part's. Near the minimum the noise hides
/// every decrease, so the run ends in the tiny steps of a failing line search.
fn noisy_bowl(x: &[f64], g: &mut [f64]) -> f64 {
    let mut h: u64 = 0x9e37_79b9_7f4a_7c15;
    for v in x {
        h = (h ^ v.to_bits())
            .wrapping_mul(0x0100_0000_01b3)
            .rotate_left(29);
    }
    let noise = (h >> 11) as f64 / (1u64 << 53) as f64;
    let mut f = 1e-13 * noise;
    for (i, (gi, xi)) in g.iter_mut().zip(x).enumerate() {
        let (c, u) = ((i + 1) as f64, xi - 1.0 / 3.0);
        f += c * u * u + 0.1 * u.powi(4);
        *gi = 2.0 * c * u + 0.4 * u.powi(3);
    }
    f
}

/// Runs `minimize` on `f`, counting its calls and the points it called twice (bit for bit).
fn run(
    f: fn(&[f64], &mut [f64]) -> f64,
    x0: &[f64],
    prm: &LbfgsParams,
) -> (pilco_core::optim::Outcome, usize, usize) {
    let mut seen: HashMap<Vec<u64>, usize> = HashMap::new();
    let mut count = 0;
    let out = min(
        |x, g| {
            count += 1;
            *seen
                .entry(x.iter().map(|v| v.to_bits()).collect())
                .or_default() += 1;
            f(x, g)
        },
        x0,
        prm,
    );
    let repeats = seen.values().map(|k| k - 1).sum();
    (out, count, repeats)
}

#[test]
fn no_point_is_evaluated_twice_and_calls_counts_the_objective_calls() {
    // no gradient or progress test: the run goes on until the line search fails in the noise
    let prm = LbfgsParams {
        gtol: -1.0,
        ftol: 0.0,
        max_iters: 200,
        max_evals: 400,
        ..Default::default()
    };
    let x0 = [-0.7, 2.5, 0.3, 1.9];
    let (out, count, repeats) = run(noisy_bowl, &x0, &prm);
    assert_eq!(out.stop, Stop::LineSearchFailed, "{out:?}");
    assert!(
        out.x.iter().all(|v| (v - 1.0 / 3.0).abs() < 1e-5),
        "{:?}",
        out.x
    );
    assert_eq!(
        out.calls, count,
        "calls is not the number of objective calls"
    );
    assert_eq!(repeats, 0, "{repeats} points were evaluated twice");
    // the failing search's tiny steps were known, so fewer calls than evaluations
    assert!(
        out.calls < out.evals,
        "calls {} evals {}: nothing was known",
        out.calls,
        out.evals
    );
}

#[test]
fn a_smooth_run_calls_the_objective_for_every_evaluation_it_needs() {
    fn rosenbrock(x: &[f64], g: &mut [f64]) -> f64 {
        let (a, b) = (1.0 - x[0], x[1] - x[0] * x[0]);
        g[0] = -2.0 * a - 400.0 * x[0] * b;
        g[1] = 200.0 * b;
        a * a + 100.0 * b * b
    }
    let prm = LbfgsParams {
        max_iters: 1000,
        max_evals: 5000,
        ..Default::default()
    };
    let (out, count, repeats) = run(rosenbrock, &[-1.2, 1.0], &prm);
    assert!(out.f < 1e-12, "{out:?}");
    assert_eq!(out.calls, count);
    assert_eq!(repeats, 0);
    assert!(out.calls <= out.evals);
}

/// A line f(a) = 10 + g0 a along which a decrease is hidden by a noise of up to 1e-6 (from
/// a's bits, never below 0 except at a = 0).
fn noisy_line(a: f64, g0: f64) -> (f64, f64) {
    let h = a
        .to_bits()
        .wrapping_mul(0x9e37_79b9_7f4a_7c15)
        .rotate_left(17);
    let noise = if a == 0.0 {
        0.0
    } else {
        1e-6 * (0.5 + 0.5 * (h >> 11) as f64 / (1u64 << 53) as f64)
    };
    (10.0 + g0 * a + noise, g0)
}

#[test]
fn a_bracket_of_negligible_gain_ends_the_line_search() {
    let g0 = -1e-9;
    let plain = LineSearchParams::default();
    let full = more_thuente(|a| noisy_line(a, g0), 10.0, g0, 1.0, &plain);
    // without the cut the search samples the noise between 0 and its overshoot
    assert!(full.evals > 2, "{full:?}");
    assert_eq!(full.step, 0.0);
    // a gain of at most 1e-9 in [0, 1] is below 1e-8: stop once the bracket is [0, 1]
    let cut = LineSearchParams {
        negligible: 1e-8,
        ..plain
    };
    let short = more_thuente(|a| noisy_line(a, g0), 10.0, g0, 1.0, &cut);
    assert_eq!(short.evals, 1, "{short:?}");
    assert_eq!((short.step, short.f), (0.0, 10.0));
    // a slope whose gain over the bracket is not negligible keeps searching
    let g0 = -1e-7;
    let kept = more_thuente(|a| noisy_line(a, g0), 10.0, g0, 1.0, &cut);
    assert!(kept.evals > 1, "{kept:?}");
}
