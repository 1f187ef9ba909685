//! `summary.json`: per-episode results next to the time optimum.

use super::bang_bang::bang_bang_switches;
use super::episode::{Controller, Episode};
pub use crate::linear::OptimumSummary;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct EpisodeSummary {
    pub index: u32,
    pub controller: Controller,
    /// Σ_{t=1..H} γ^t c(x_t) of the executed episode.
    pub cost: f64,
    /// J the model predicted for the policy before it ran.
    pub predicted_cost: Option<f64>,
    pub steps_to_target: Option<usize>,
    pub settle_step: Option<usize>,
    /// For a plant whose declared model has the double-integrator form (no limits): control saturation switches before reaching the
    /// target, and whether the input was bang-bang with one switch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switches: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bang_bang: Option<bool>,
    /// With limits in force: the largest probability of leaving one the model predicted for
    /// the policy (over the steps and limits) ...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_predicted_violation: Option<f64>,
    /// ... and the observations at which the state (noise-free where the plant reports it)
    /// actually left one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit_exits: Option<Vec<usize>>,
    /// The first observation the plant reported as halted (an emergency stop), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub halted_from: Option<usize>,
    /// How many controls the shield replaced to keep the plant inside its hard limits.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub shielded: usize,
    pub wall_s: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RegionSummary {
    pub target: Vec<f64>,
    pub tolerance: Vec<f64>,
    /// "truth" (the plant's noise-free state) or "observation".
    pub measured_on: String,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Timing {
    pub gp_s: f64,
    pub optimisation_s: f64,
    /// Of `optimisation_s`: inside the policy plugin's and the cost plugin's calls.
    pub policy_calls_s: f64,
    pub cost_calls_s: f64,
    pub rollout_s: f64,
    pub other_s: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    pub episodes: Vec<EpisodeSummary>,
    pub optimum: Option<OptimumSummary>,
    /// Policy episode with the lowest cost.
    pub best_episode: Option<u32>,
    pub total_wall_s: f64,
    pub timing: Timing,
    pub target_region: RegionSummary,
    /// All configured episodes are done.
    pub complete: bool,
    /// Plugins replaced on resume (`--accept-changed`): episodes from `from_episode` on ran
    /// with the new build.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub plugin_changes: Vec<super::runfolder::PluginChange>,
}

/// Build the summary of `episodes`.
pub fn build(
    episodes: &[Episode],
    optimum: Option<OptimumSummary>,
    region: RegionSummary,
    u_bounds: (f64, f64),
    total: usize,
) -> Summary {
    let mut timing = Timing::default();
    let eps: Vec<EpisodeSummary> = episodes
        .iter()
        .map(|e| {
            // the bang-bang shape is the optimum of the double-integrator form; other plants skip it
            let shape = optimum
                .as_ref()
                .filter(|o| o.params.is_some() && o.limits.is_empty())
                .map(|_| {
                    let u: Vec<f64> = e.controls.iter().map(|c| c[0]).collect();
                    let until = e.steps_to_target.unwrap_or(u.len()).min(u.len());
                    bang_bang_switches(&u, u_bounds.0, u_bounds.1, until, 0.1)
                });
            let (gp, opt) = e
                .learned
                .as_ref()
                .map(|l| (l.gp_seconds, l.opt_seconds))
                .unwrap_or((0.0, 0.0));
            timing.gp_s += gp;
            timing.optimisation_s += opt;
            if let Some(l) = &e.learned {
                timing.policy_calls_s += l.policy_call_seconds;
                timing.cost_calls_s += l.cost_call_seconds;
            }
            timing.rollout_s += e.rollout_seconds;
            timing.other_s += (e.wall_seconds - gp - opt - e.rollout_seconds).max(0.0);
            EpisodeSummary {
                index: e.index,
                controller: e.controller,
                cost: e.cost,
                predicted_cost: e.learned.as_ref().map(|l| l.j_final),
                steps_to_target: e.steps_to_target,
                settle_step: e.settle_step,
                switches: shape.map(|s| s.0),
                bang_bang: shape.map(|s| e.controller == Controller::Policy && s.1),
                max_predicted_violation: e
                    .learned
                    .as_ref()
                    .filter(|l| !l.predicted_violation.is_empty())
                    .map(|l| l.predicted_violation.iter().cloned().fold(0.0, f64::max)),
                limit_exits: e.limit_exits.clone(),
                halted_from: e.halted_from,
                shielded: e.shielded.len(),
                wall_s: e.wall_seconds,
            }
        })
        .collect();
    let best = eps
        .iter()
        .filter(|e| e.controller == Controller::Policy)
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .map(|e| e.index);
    Summary {
        total_wall_s: episodes.iter().map(|e| e.wall_seconds).sum(),
        episodes: eps,
        optimum,
        best_episode: best,
        timing,
        target_region: region,
        complete: episodes.len() >= total,
        plugin_changes: Vec::new(),
    }
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}
