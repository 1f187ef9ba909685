//! One policy search on given plugin instances: the fixed parts of an episode's searches
//! ([`Problem`], shared by searches run side by side), L-BFGS on J's analytic gradient
//! ([`optimise`]) and the cost plugin's configuration for the warm-up or the task
//! ([`configure_cost`]).

use super::config::{Learning, StudyConfig};
use super::open::settings;
use super::progress::SearchProgress;
use super::twin::Split;
use crate::bindings::types::PluginError as WitError;
use crate::plugin::task::Task;
use crate::plugin::{CallError, Cause, CostPlugin, PolicyPlugin};
use anyhow::{Context, Result, anyhow};
use pilco_core::optim::{Failed, LbfgsParams, minimize};
use pilco_core::predict::start::Component;
use pilco_core::predict::{Dynamics, Layout, Objective, Options, Penalty};
use pilco_gauss::{DMatrix, DVector, GaussError};
use std::io::IsTerminal;

/// (Re)configure `cost` for the study `cfg` of `task` (see [`Study::configure_cost`]).
pub(super) fn configure_cost(
    cost: &mut CostPlugin,
    cfg: &StudyConfig,
    task: &Task,
    warmup: Option<f64>,
) -> Result<()> {
    let mut table = cfg.cost.clone();
    let factor = match warmup {
        Some(f) => {
            table.extend(cfg.learning.warmup_cost.clone());
            f
        }
        None => 1.0,
    };
    let what = if warmup.is_some() {
        "the warm-up cost ([cost] with [learning] warmup-cost over it)"
    } else {
        "[cost]"
    };
    cost.configure(&task.cost_context(factor), &settings(&table, "cost")?)
        .with_context(|| format!("configuring the cost from {what}"))?;
    Ok(())
}

/// What every policy search of one episode shares besides the model: the episode's index,
/// the start x0 ~ N(m0, s0) the searches plan from (widened by `learning.start-widen` once
/// the target was reached), the plant's declared start covariance and pilco's variance weight
/// (0 until the target was reached).
#[derive(Clone, Copy)]
pub(super) struct EpisodeSearch<'a> {
    pub index: u32,
    pub m0: &'a DVector<f64>,
    pub s0: &'a DMatrix<f64>,
    pub s0_declared: &'a DMatrix<f64>,
    pub risk: f64,
}

/// The fixed parts of one episode's policy searches: the model, the start distribution, the
/// task's layout, the horizon and the search settings (`Sync`: searches on other threads read
/// it as they are).
pub(super) struct Problem<'a> {
    pub index: u32,
    pub dynamics: &'a Dynamics,
    pub m0: &'a DVector<f64>,
    pub s0: &'a DMatrix<f64>,
    pub layout: &'a Layout,
    pub horizon: usize,
    pub learning: &'a Learning,
    /// Draw the progress bar (a terminal, not quiet, and one search at a time).
    pub progress: bool,
    /// Say nothing on stderr.
    pub quiet: bool,
    /// May a search take the policy's Jacobians from a sibling instance on the chain rule's
    /// thread ([`Split`]; off where searches already run side by side).
    pub twin: bool,
    /// The limits' augmented-Lagrangian term the search adds to J (None: no limits).
    pub penalty: Option<Penalty>,
    /// The run folder's progress file (None: none written).
    pub progress_file: Option<std::path::PathBuf>,
    /// The start split into a mixture (empty: the start itself): J is the mean of the
    /// components' J ([`pilco_core::predict::start`]).
    pub split: &'a [Component],
}

impl<'a> Problem<'a> {
    /// The problem of the episode `ep` with the model `dynamics`, for a study of `task` under
    /// `cfg` (a progress bar unless `quiet` or not on a terminal).
    pub fn new(
        ep: &EpisodeSearch<'a>,
        dynamics: &'a Dynamics,
        task: &'a Task,
        horizon: usize,
        cfg: &'a StudyConfig,
        quiet: bool,
    ) -> Self {
        Problem {
            index: ep.index,
            dynamics,
            m0: ep.m0,
            s0: ep.s0,
            layout: &task.layout,
            horizon,
            learning: &cfg.learning,
            progress: !quiet && std::io::stderr().is_terminal(),
            quiet,
            twin: true,
            penalty: None,
            progress_file: None,
            split: &[],
        }
    }
}

/// Minimise J from `start` with at most `budget` evaluations on the given plugin instances;
/// returns the outcome and J at the start. With more than one of rayon's threads, each
/// evaluation runs its chain rule on a second thread, and (where it pays, [`Split`]) the
/// policy's Jacobians there too, from a sibling instance of the policy.
pub(super) fn optimise(
    pr: &Problem<'_>,
    policy: &mut PolicyPlugin,
    cost: &mut CostPlugin,
    start: &[f64],
    budget: usize,
    label: &str,
    risk: f64,
) -> Result<(pilco_core::optim::Outcome, f64)> {
    let index = pr.index;
    let prm = LbfgsParams {
        max_iters: pr.learning.max_iters,
        max_evals: budget,
        gtol: 1e-7,
        ftol: 1e-9,
        max_step: match pr.learning.max_step {
            0.0 => f64::INFINITY,
            m => m,
        },
        retry_steepest: pr.learning.retry_steepest,
        ..Default::default()
    };
    let mut j_start = f64::NAN;
    let mut no_value: Option<anyhow::Error> = None;
    let mut split = Split::new(
        policy,
        pr.twin && rayon::current_num_threads() > 1,
        pr.quiet,
    );
    // The search runs on one of rayon's threads, so that the kernel's parallel blocks
    // start there (a join) instead of being handed over from this thread and waited for.
    let out = rayon::scope(|_| {
        let mut objective = Objective {
            m0: pr.m0,
            s0: pr.s0,
            layout: pr.layout,
            dynamics: pr.dynamics,
            policy,
            cost,
            horizon: pr.horizon,
            options: Options {
                gamma: pr.learning.gamma,
                risk,
                penalty: pr.penalty.clone(),
            },
        };
        let mut progress = SearchProgress::new(
            pr.progress,
            index,
            label,
            prm.max_iters,
            pr.progress_file.clone(),
        );
        minimize(
            |p, g| match split.evaluate(p, |p, threads| {
                if pr.split.is_empty() {
                    objective.eval(p, true, threads)
                } else {
                    objective.eval_mixture(pr.split, p, true, threads)
                }
            }) {
                Ok(pred) => {
                    if j_start.is_nan() {
                        j_start = pred.j;
                    }
                    g.copy_from_slice(pred.djdp.as_ref().expect("gradient"));
                    Ok(pred.objective())
                }
                // J has no value here: the line search backs off (its reason is kept for
                // a search that finds no value at all)
                Err(e) if no_value_here(&e) => {
                    no_value = Some(e);
                    Ok(f64::NAN)
                }
                Err(e) => Err(e),
            },
            start,
            &prm,
            &mut progress,
        )
    });
    split.finish(policy);
    let out = out.map_err(|f: Failed<anyhow::Error>| {
        f.error.context(format!(
            "optimising the policy for episode {index} (after {} iterations)",
            f.so_far.iters
        ))
    })?;
    if out.stop == pilco_core::optim::Stop::NonFiniteStart {
        return Err(no_value
            .unwrap_or_else(|| anyhow!("the objective is not finite at the start"))
            .context(format!("optimising the policy for episode {index}")));
    }
    Ok((out, j_start))
}

/// Whether evaluating J failed because J has no value at these parameters: a plugin returned
/// a non-finite or out-of-range output (a policy whose output overflows far out along a line
/// search) or a covariance lost its definiteness. The line search backs off from such a point
/// as from a non-finite J. Anything else — a trap, a timeout, the memory cap, a plugin's own
/// error, the host's — ends the search with that error.
fn no_value_here(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        if let Some(ce) = c.downcast_ref::<CallError>() {
            return matches!(
                ce.cause,
                Cause::InvalidOutput { .. } | Cause::Guest(WitError::NonFinite(_))
            );
        }
        matches!(
            c.downcast_ref::<GaussError>(),
            Some(GaussError::NonFinite { .. } | GaussError::NotPositiveDefinite { .. })
        )
    })
}
