//! L-BFGS (two-loop recursion, memory m) with the Moré–Thuente line search, for smooth
//! objectives with analytic gradients (the policy objective J(θ), GP marginal likelihoods).
//!
//! Robustness: a non-finite value or gradient makes the line search back off; an objective
//! that keeps failing stops the run with the best point found so far; an uphill direction
//! resets the memory to steepest descent, and so does a quasi-Newton step that fails (its line
//! search finds no decrease, or it gains less than `ftol`): the run stops only when a steepest-
//! descent step fails too. (Stale curvature pairs from a region the iterate has left can point
//! the quasi-Newton direction nearly along a level set; the policy searches of the seed study
//! stopped after 0-5 iterations that way.)
//!
//! Noise: near a minimum the objective's rounding noise outgrows the decreases a step could
//! bring (the seed study's J ≈ 14.7 moves by 1e-5 under steps of 1e-8, where its slope
//! predicts 1e-14). Two rules keep the line search from sampling that noise: a trial at a
//! point already evaluated, bit for bit, is answered from memory (`Outcome::calls` counts
//! the real calls), and a search whose bracket could gain no more than the progress test
//! below would count as progress (`ftol` times max(|f|, 1), to first order along the slope)
//! stops with its best step (`LineSearchParams::negligible`).

use super::known::Known;
use super::line_search::{LineSearchParams, more_thuente};

/// Limits and tolerances.
#[derive(Clone, Debug)]
pub struct LbfgsParams {
    /// Memory (number of correction pairs).
    pub memory: usize,
    /// Largest number of iterations (line searches).
    pub max_iters: usize,
    /// Largest number of objective evaluations in total.
    pub max_evals: usize,
    /// Stop when the largest gradient entry is below this.
    pub gtol: f64,
    /// Stop when an iteration improves f by less than this times max(|f|, 1).
    pub ftol: f64,
    /// Largest change of any one coordinate in one iteration (a trust region in the max norm;
    /// infinite: none). Keeps the line search from running far out along a direction where the
    /// objective flattens (e.g. a policy's log-length-scale growing until its output is
    /// constant), which the Wolfe conditions accept.
    pub max_step: f64,
    /// When a quasi-Newton step fails (no decrease, or less than `ftol`), reset the memory and
    /// try steepest descent before stopping.
    pub retry_steepest: bool,
    pub line_search: LineSearchParams,
}

impl Default for LbfgsParams {
    fn default() -> Self {
        LbfgsParams {
            memory: 10,
            max_iters: 150,
            max_evals: 600,
            gtol: 1e-8,
            ftol: 1e-12,
            max_step: f64::INFINITY,
            retry_steepest: false,
            line_search: LineSearchParams::default(),
        }
    }
}

/// Why the optimiser stopped.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stop {
    GradientSmall,
    NoProgress,
    MaxIterations,
    MaxEvaluations,
    LineSearchFailed,
    NonFiniteStart,
}

/// Outcome of a minimisation.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub x: Vec<f64>,
    pub f: f64,
    pub iters: usize,
    /// Objective values the run used; `max_evals` counts these.
    pub evals: usize,
    /// How many of them called the objective. The others were points the line search had
    /// already evaluated, bit for bit (its base point or an earlier trial: steps too small
    /// to move x past them; the accepted step when it was not the last trial), answered from
    /// memory: the objective is taken to be a function of x alone.
    pub calls: usize,
    pub stop: Stop,
    /// How often a failed quasi-Newton step made the memory reset to steepest descent.
    pub resets: usize,
    /// Best f after each iteration (for progress reports and tests).
    pub history: Vec<f64>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// What a minimisation reports as it goes (argmin's observers): called after every
/// iteration with its number and the best f. Any `FnMut(usize, f64)` is one.
pub trait Observer {
    fn iteration(&mut self, iter: usize, f: f64);
}

impl<F: FnMut(usize, f64)> Observer for F {
    fn iteration(&mut self, iter: usize, f: f64) {
        self(iter, f)
    }
}

/// An observer that does nothing.
pub fn quiet() -> impl Observer {
    |_: usize, _: f64| {}
}

/// The objective failed: its error, and the run up to the failing call (the best point so far,
/// with `stop` as it stood).
#[derive(Debug)]
pub struct Failed<E> {
    pub error: E,
    pub so_far: Outcome,
}

/// Minimise `f` from `x0`. `f(x, grad)` returns the value and writes the gradient; a value it
/// cannot compute is `Ok` of a non-finite number (the line search backs off from it), an
/// `Err` ends the run at once with that error ([`Failed`]). `observer` hears of every
/// iteration.
pub fn minimize<E>(
    mut f: impl FnMut(&[f64], &mut [f64]) -> Result<f64, E>,
    x0: &[f64],
    prm: &LbfgsParams,
    observer: &mut impl Observer,
) -> Result<Outcome, Failed<E>> {
    let n = x0.len();
    let mut x = x0.to_vec();
    let mut g = vec![0.0; n];
    let mut failed: Option<E> = None;
    let outcome = |x: Vec<f64>, f: f64, iters, evals, calls, stop, resets, history| Outcome {
        x,
        f,
        iters,
        evals,
        calls,
        stop,
        resets,
        history,
    };
    let mut fx = match f(&x, &mut g) {
        Ok(v) => v,
        Err(error) => {
            let so_far = outcome(x, f64::NAN, 0, 1, 1, Stop::NonFiniteStart, 0, Vec::new());
            return Err(Failed { error, so_far });
        }
    };
    let (mut evals, mut calls) = (1, 1);
    let mut history = Vec::new();
    if !fx.is_finite() || g.iter().any(|v| !v.is_finite()) {
        return Ok(outcome(
            x,
            fx,
            0,
            evals,
            calls,
            Stop::NonFiniteStart,
            0,
            history,
        ));
    }
    let m = prm.memory.max(1);
    let (mut ss, mut ys, mut rhos): (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<f64>) =
        (Vec::new(), Vec::new(), Vec::new());
    let mut d = vec![0.0; n];
    let mut alpha = vec![0.0; m];
    let mut xt = vec![0.0; n];
    let mut gt = vec![0.0; n];
    let mut known = Known::new(n);
    let mut stop = Stop::MaxIterations;
    let mut iters = 0;
    let mut resets = 0;
    while iters < prm.max_iters {
        if g.iter().fold(0.0f64, |a, v| a.max(v.abs())) <= prm.gtol {
            stop = Stop::GradientSmall;
            break;
        }
        // Two-loop recursion: d = -H g.
        d.copy_from_slice(&g);
        for k in (0..ss.len()).rev() {
            alpha[k] = rhos[k] * dot(&ss[k], &d);
            for (di, yi) in d.iter_mut().zip(&ys[k]) {
                *di -= alpha[k] * yi;
            }
        }
        let gamma = match (ss.last(), ys.last()) {
            (Some(s), Some(y)) => dot(s, y) / dot(y, y),
            _ => 1.0 / g.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300),
        };
        for di in d.iter_mut() {
            *di *= gamma;
        }
        for k in 0..ss.len() {
            let beta = rhos[k] * dot(&ys[k], &d);
            for (di, si) in d.iter_mut().zip(&ss[k]) {
                *di += (alpha[k] - beta) * si;
            }
        }
        for di in d.iter_mut() {
            *di = -*di;
        }
        let mut g0 = dot(&g, &d);
        let mut steepest = ss.is_empty();
        if !(g0 < 0.0) {
            steepest = true;
            // Not a descent direction: forget the curvature pairs.
            forget(&mut ss, &mut ys, &mut rhos);
            let gn = g.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-300);
            for (di, gi) in d.iter_mut().zip(&g) {
                *di = -gi / gn;
            }
            g0 = dot(&g, &d);
        }
        let budget = prm.max_evals.saturating_sub(evals);
        if budget == 0 {
            stop = Stop::MaxEvaluations;
            break;
        }
        let mut ls = prm.line_search;
        ls.max_evals = ls.max_evals.min(budget);
        // a gain the progress test below would call none
        ls.negligible = ls.negligible.max(prm.ftol * fx.abs().max(1.0));
        if prm.max_step.is_finite() {
            let dmax = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            if dmax > 0.0 {
                ls.stpmax = ls.stpmax.min(prm.max_step / dmax).max(ls.stpmin);
            }
        }
        let mut last_step = f64::NAN;
        known.clear();
        known.push(&x, fx, g0, &g);
        let res = more_thuente(
            |a| {
                for i in 0..n {
                    xt[i] = x[i] + a * d[i];
                }
                last_step = a;
                if let Some(v) = known.find(&xt, &mut gt) {
                    return v;
                }
                if failed.is_some() {
                    // the run ends after this line search: no more calls
                    return (f64::NAN, f64::NAN);
                }
                let v = match f(&xt, &mut gt) {
                    Ok(v) => v,
                    Err(e) => {
                        failed = Some(e);
                        f64::NAN
                    }
                };
                calls += 1;
                let slope = dot(&gt, &d);
                known.push(&xt, v, slope, &gt);
                (v, slope)
            },
            fx,
            g0,
            1.0,
            &ls,
        );
        evals += res.evals;
        if let Some(error) = failed.take() {
            let so_far = outcome(x, fx, iters, evals, calls, stop, resets, history);
            return Err(Failed { error, so_far });
        }
        if !(res.step > 0.0) || !(res.f < fx) {
            if prm.retry_steepest && !steepest && evals < prm.max_evals {
                forget(&mut ss, &mut ys, &mut rhos);
                resets += 1;
                continue;
            }
            stop = if evals >= prm.max_evals {
                Stop::MaxEvaluations
            } else {
                Stop::LineSearchFailed
            };
            break;
        }
        // Make sure the gradient at the accepted step is the one in `gt`.
        if last_step != res.step {
            for i in 0..n {
                xt[i] = x[i] + res.step * d[i];
            }
            evals += 1;
            let v = match known.find(&xt, &mut gt) {
                Some((v, _)) => v,
                None => {
                    calls += 1;
                    match f(&xt, &mut gt) {
                        Ok(v) => v,
                        Err(error) => {
                            let so_far = outcome(x, fx, iters, evals, calls, stop, resets, history);
                            return Err(Failed { error, so_far });
                        }
                    }
                }
            };
            if !v.is_finite() {
                stop = Stop::LineSearchFailed;
                break;
            }
        }
        let s: Vec<f64> = (0..n).map(|i| xt[i] - x[i]).collect();
        let y: Vec<f64> = (0..n).map(|i| gt[i] - g[i]).collect();
        let sy = dot(&s, &y);
        let improvement = fx - res.f;
        x.copy_from_slice(&xt);
        g.copy_from_slice(&gt);
        fx = res.f;
        iters += 1;
        history.push(fx);
        observer.iteration(iters, fx);
        if sy > 1e-12 * dot(&y, &y).sqrt() * dot(&s, &s).sqrt() {
            if ss.len() == m {
                ss.remove(0);
                ys.remove(0);
                rhos.remove(0);
            }
            ss.push(s);
            ys.push(y);
            rhos.push(1.0 / sy);
        }
        if improvement <= prm.ftol * fx.abs().max(1.0) {
            if prm.retry_steepest && !steepest && evals < prm.max_evals {
                forget(&mut ss, &mut ys, &mut rhos);
                resets += 1;
                continue;
            }
            stop = Stop::NoProgress;
            break;
        }
        if evals >= prm.max_evals {
            stop = Stop::MaxEvaluations;
            break;
        }
    }
    Ok(outcome(x, fx, iters, evals, calls, stop, resets, history))
}

/// Forget the curvature pairs: the next direction is steepest descent.
fn forget(ss: &mut Vec<Vec<f64>>, ys: &mut Vec<Vec<f64>>, rhos: &mut Vec<f64>) {
    ss.clear();
    ys.clear();
    rhos.clear();
}
