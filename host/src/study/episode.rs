//! One episode's record (what the run folder stores per episode) and the metrics computed
//! from it.

use serde::{Deserialize, Serialize};

/// Who chose the controls.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Controller {
    /// Uniform random controls within the bounds (the first episode).
    Random,
    /// The learned policy.
    Policy,
    /// A policy learned elsewhere (e.g. in simulation), run before learning here.
    Transfer,
}

/// Why an episode ended early.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Aborted {
    /// Steps completed before the failure.
    pub step: usize,
    /// What failed (plugin, function, cause).
    pub error: String,
}

/// The model and the optimisation that produced a policy episode.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Learned {
    /// GP hyper-parameters after training on all earlier episodes, (D+2) x D column-major.
    pub gp_hyp: Vec<f64>,
    pub gp_nlml: Vec<f64>,
    pub gp_sparse: bool,
    pub gp_points: usize,
    /// The sparse model's inducing inputs trained on its likelihood (`gp.inducing-evals`):
    /// the summed FITC nlml before and after, and the evaluations used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gp_inducing: Option<pilco_core::gp::inducing::InducingReport>,
    /// With `gp.prior-noise`: the prior transitions' own noise, log std per output (their
    /// noise variance is sn² + this std²; empty: one source).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gp_prior_noise: Vec<f64>,
    /// Policy parameters the episode ran with.
    pub policy_params: Vec<f64>,
    /// J of the initial and of the final parameters under the model.
    pub j_start: f64,
    pub j_final: f64,
    pub opt_iters: usize,
    /// Objective evaluations the search used (its budget, `learning.max-evals`, counts these).
    pub opt_evals: usize,
    /// Of `opt_evals`: how many computed J (the others were points the line search had already
    /// evaluated, bit for bit, answered from memory; absent in runs before this field).
    #[serde(default)]
    pub opt_calls: usize,
    pub opt_stop: String,
    /// Set when the model check failed (`learning.model-check`): the new model's J of the last
    /// episode's policy over that episode's actual cost. The episode then ran the best policy
    /// so far (`policy_params`) without a search.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_check: Option<f64>,
    /// The Cholesky columns of the start the search under the task's cost split it along
    /// (`learning.start-split`; empty: not split).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub start_split: Vec<usize>,
    /// Per column, the relative change of J at the search's start when the start is split
    /// along it alone (empty: not looked at — off, limits in the search, or no search).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub start_split_change: Vec<f64>,
    /// The warm-started GP fit failed the model check and a fit from pilco's initial values
    /// passed it: the episode's model (`gp_hyp`) is that one.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub gp_refit: bool,
    /// How often a failed quasi-Newton step reset the search to steepest descent.
    #[serde(default)]
    pub opt_resets: usize,
    /// The factor on the task's scales of the warm-up search whose result was kept (None: no
    /// warm-up); above `learning.warmup-scale` when a flat search was widened.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warmup_factor: Option<f64>,
    /// Which warm-up search was kept: 0 the one from the previous policy, k the k-th search
    /// from a random policy (tried after a stalled one, or always with `restart-always`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub warmup_restarts: usize,
    /// The stages between the warm-up and the task's cost (`learning.warmup-stages`): per
    /// stage [factor on the task's scales, the search's objective at its end: J under that
    /// cost, plus the limits' penalty when limits are in the search] (empty: none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warmup_stages: Vec<[f64; 2]>,
    /// The search ran as a stuck first arrival's (`learning.stuck-after`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub stuck: bool,
    /// Predicted state means (H+1 x D) and variances (diagonal, H+1 x D), expected costs.
    pub predicted_mean: Vec<Vec<f64>>,
    pub predicted_var: Vec<Vec<f64>>,
    pub predicted_cost: Vec<f64>,
    /// Seconds training the model (with the model check and its refit, if any).
    pub gp_seconds: f64,
    pub opt_seconds: f64,
    /// Of `opt_seconds`: time inside the policy and cost plugins' calls (summed over the
    /// instances of searches run side by side, so it can exceed `opt_seconds`).
    #[serde(default)]
    pub policy_call_seconds: f64,
    #[serde(default)]
    pub cost_call_seconds: f64,
    /// With limits: per predicted step t = 1..H the largest probability, over the limits, of
    /// leaving one (the policy searched under the limits).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub predicted_violation: Vec<f64>,
    /// With limits: the constrained search's multipliers after this episode (carried to the
    /// next one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub multipliers: Option<Multipliers>,
}

/// The augmented Lagrangian's state after a constrained search: per limit in force, one
/// multiplier per predicted step, and the penalty weight ρ.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Multipliers {
    pub lambda: Vec<Vec<f64>>,
    pub rho: f64,
}

/// Everything about one episode.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Episode {
    pub index: u32,
    pub controller: Controller,
    /// Seed passed to the plant's `reset`.
    pub seed: u64,
    pub dt: f64,
    /// Observed states x_0..x_H.
    pub states: Vec<Vec<f64>>,
    /// Noise-free states, if the plant reports them.
    pub truth: Option<Vec<Vec<f64>>>,
    /// Controls u_0..u_{H-1} as applied.
    pub controls: Vec<Vec<f64>>,
    /// Whether the stabilising controller chose u_t.
    pub stabilized: Vec<bool>,
    /// The stabiliser's linear-model error near the target per state entry, relative to the
    /// region's half-width (None: stabiliser off, or no model yet); above
    /// `stabilizer.max-fit-error` the policy kept control.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stabilizer_fit: Option<Vec<f64>>,
    /// The steps whose control the shield replaced to keep the plant inside its hard limits
    /// (`constraints.shield`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shielded: Vec<usize>,
    /// Plant clock at each observation (s).
    pub times: Vec<f64>,
    /// Immediate cost c(x_t) of each observed state, t = 0..H.
    pub costs: Vec<f64>,
    /// Σ_{t=1..H} γ^t c(x_t), comparable with the predicted J.
    pub cost: f64,
    /// First step in the target region (None: never).
    pub steps_to_target: Option<usize>,
    /// First step from which the state stays in the region to the end (None: never).
    pub settle_step: Option<usize>,
    /// The policy run and how it was learned (None for random episodes).
    pub learned: Option<Learned>,
    pub rollout_seconds: f64,
    pub wall_seconds: f64,
    /// Set when the episode was cut short (a dropped or stalled plant connection, a trap):
    /// such episodes are kept in `aborted/`, not in the episode sequence.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aborted: Option<Aborted>,
    /// Index of the first observation the plant reported as halted (it stopped following the
    /// controls, e.g. an emergency stop); learning uses only the transitions before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub halted_from: Option<usize>,
    /// The observations (0-based) at which the state left a limit in force (the noise-free
    /// state where the plant reports it). Absent without limits.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit_exits: Option<Vec<usize>>,
}

/// The first non-finite entry of `x`, named `what[i]`.
fn finite_list(what: &str, x: &[f64]) -> Result<(), String> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(format!("{what}[{i}] is {}", x[i])),
        None => Ok(()),
    }
}

fn finite_named(fields: &[(&str, f64)]) -> Result<(), String> {
    match fields.iter().find(|(_, v)| !v.is_finite()) {
        Some((name, v)) => Err(format!("{name} is {v}")),
        None => Ok(()),
    }
}

fn finite_rows(what: &str, rows: &[Vec<f64>]) -> Result<(), String> {
    for (t, r) in rows.iter().enumerate() {
        finite_list(&format!("{what}[{t}]"), r)?;
    }
    Ok(())
}

impl Learned {
    /// Every number finite (JSON holds no NaN or infinity); the error names the field.
    pub fn check_finite(&self) -> Result<(), String> {
        finite_list("gp_hyp", &self.gp_hyp)?;
        finite_list("gp_nlml", &self.gp_nlml)?;
        finite_list("policy_params", &self.policy_params)?;
        finite_named(&[
            ("j_start", self.j_start),
            ("j_final", self.j_final),
            ("gp_seconds", self.gp_seconds),
            ("opt_seconds", self.opt_seconds),
            ("policy_call_seconds", self.policy_call_seconds),
            ("cost_call_seconds", self.cost_call_seconds),
        ])?;
        finite_rows("predicted_mean", &self.predicted_mean)?;
        finite_rows("predicted_var", &self.predicted_var)?;
        finite_list("predicted_violation", &self.predicted_violation)?;
        finite_list("start_split_change", &self.start_split_change)?;
        finite_list("gp_prior_noise", &self.gp_prior_noise)?;
        let stages: Vec<Vec<f64>> = self.warmup_stages.iter().map(|s| s.to_vec()).collect();
        finite_rows("warmup_stages", &stages)?;
        if let Some(i) = &self.gp_inducing {
            finite_named(&[
                ("gp_inducing.nlml_start", i.nlml_start),
                ("gp_inducing.nlml_end", i.nlml_end),
            ])?;
        }
        if let Some(m) = &self.multipliers {
            finite_rows("multipliers.lambda", &m.lambda)?;
            finite_named(&[("multipliers.rho", m.rho)])?;
        }
        finite_list("predicted_cost", &self.predicted_cost)
    }
}

impl Episode {
    /// Every number finite (JSON holds no NaN or infinity); the error names the field.
    pub fn check_finite(&self) -> Result<(), String> {
        finite_rows("states", &self.states)?;
        if let Some(t) = &self.truth {
            finite_rows("truth", t)?;
        }
        finite_rows("controls", &self.controls)?;
        finite_list("times", &self.times)?;
        finite_list("costs", &self.costs)?;
        finite_named(&[
            ("cost", self.cost),
            ("dt", self.dt),
            ("rollout_seconds", self.rollout_seconds),
            ("wall_seconds", self.wall_seconds),
        ])?;
        match &self.learned {
            Some(l) => l.check_finite().map_err(|e| format!("learned.{e}")),
            None => Ok(()),
        }
    }

    /// Number of leading transitions (x_t, u_t) -> x_{t+1} that learning may use: all recorded
    /// ones, up to the first halted observation.
    pub fn learnable(&self) -> usize {
        let n = self.controls.len().min(self.states.len().saturating_sub(1));
        self.halted_from.map_or(n, |h| n.min(h))
    }
}

/// (first step in the region, first step from which it stays there); the region is the task's
/// target ± `tol` (angles around the circle).
pub fn region_steps(
    states: &[Vec<f64>],
    task: &crate::plugin::task::Task,
    tol: &[f64],
) -> (Option<usize>, Option<usize>) {
    let inside: Vec<bool> = states.iter().map(|x| task.in_region(x, tol)).collect();
    let first = inside.iter().position(|b| *b);
    let settle = match inside.iter().rposition(|b| !*b) {
        None => Some(0),
        Some(last_out) if last_out + 1 < inside.len() => Some(last_out + 1),
        Some(_) => None,
    };
    (first, settle)
}

/// Σ_{t=1..H} γ^t c_t.
pub fn discounted(costs: &[f64], gamma: f64) -> f64 {
    let mut d = 1.0;
    costs
        .iter()
        .skip(1)
        .map(|c| {
            d *= gamma;
            d * c
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn region_metrics() {
        let s = |v: &[f64]| v.iter().map(|x| vec![*x, 0.0]).collect::<Vec<_>>();
        let (t, tol) = (
            crate::plugin::task::Task::plain(vec![5.0, 0.0], vec![0.1, 0.3], 1),
            [0.1, 0.3],
        );
        assert_eq!(
            region_steps(&s(&[0.0, 4.95, 5.2, 5.05, 5.0]), &t, &tol),
            (Some(1), Some(3))
        );
        assert_eq!(region_steps(&s(&[0.0, 1.0, 5.2]), &t, &tol), (None, None));
        assert_eq!(
            region_steps(&s(&[0.0, 5.0, 5.3]), &t, &tol),
            (Some(1), None)
        );
        assert_eq!(region_steps(&s(&[5.0, 5.0]), &t, &tol), (Some(0), Some(0)));
    }

    #[test]
    fn discounted_sums_from_step_one() {
        assert!((discounted(&[9.0, 1.0, 1.0], 0.5) - 0.75).abs() < 1e-15);
    }

    #[test]
    fn learning_uses_the_transitions_before_a_halt_or_an_abort() {
        let ep = |states: usize, controls: usize, halted_from: Option<usize>| Episode {
            index: 0,
            controller: Controller::Policy,
            seed: 1,
            dt: 0.1,
            states: vec![vec![0.0]; states],
            truth: None,
            controls: vec![vec![0.0]; controls],
            stabilized: vec![false; controls],
            stabilizer_fit: None,
            shielded: vec![],
            times: vec![0.0; states],
            costs: vec![1.0; states],
            cost: 0.0,
            steps_to_target: None,
            settle_step: None,
            learned: None,
            rollout_seconds: 0.0,
            wall_seconds: 0.0,
            aborted: None,
            halted_from,
            limit_exits: None,
        };
        assert_eq!(ep(41, 40, None).learnable(), 40);
        // halted at observation 12: transitions 0..=11 started before it
        assert_eq!(ep(41, 40, Some(12)).learnable(), 12);
        assert_eq!(ep(41, 40, Some(0)).learnable(), 0);
        // aborted after 7 controls whose last reply never came: 7 states, 7 controls
        assert_eq!(ep(7, 7, None).learnable(), 6);
    }
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}
