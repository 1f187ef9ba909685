//! The run configuration (TOML). Every field is optional; an unknown field or a value of the
//! wrong type is an error naming it (with its line). The `[plant]`, `[policy]` and `[cost]`
//! tables are handed to the plugins as settings, which check their own keys.

use crate::plugin::Sandbox;
use pilco_core::gp::{GpConfig, TrainConfig};
use serde::{Deserialize, Serialize};

/// The whole configuration of a study.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct StudyConfig {
    /// Seed of every random draw (plant noise, initial policy, random episode).
    pub seed: u64,
    /// Episodes with random controls before learning starts.
    pub random_episodes: u32,
    /// Learning episodes after them.
    pub learning_episodes: u32,
    /// Start from the policy of this run folder's best episode (e.g. learned in simulation):
    /// the first `random-episodes` episodes run it instead of random controls, and learning
    /// starts from its parameters. The plant's state and control must match.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub init_policy: Option<std::path::PathBuf>,
    /// Settings of the plant plugin (its own keys; see `pilco-host inspect`).
    pub plant: toml::Table,
    /// Settings of the policy plugin.
    pub policy: toml::Table,
    /// Settings of the cost plugin.
    pub cost: toml::Table,
    pub learning: Learning,
    pub gp: GpSection,
    pub target_region: TargetRegion,
    pub stabilizer: Stabilizer,
    pub sandbox: SandboxSection,
    /// Limits on the state over the plant's own (`[[limit]]`, by entry name).
    #[serde(rename = "limit", skip_serializing_if = "Vec::is_empty")]
    pub limits: Vec<super::limits::LimitConfig>,
    /// The chance-constrained policy search.
    pub constraints: super::limits::Constraints,
}

/// Policy learning.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct Learning {
    /// Steps of every episode and of the long-term prediction (0: the plant's horizon).
    pub horizon: u32,
    /// Discount γ of J = Σ_{t=1..H} γ^t E[c(x_t)], in (0, 1].
    pub gamma: f64,
    /// Largest number of L-BFGS iterations per policy optimisation.
    pub max_iters: usize,
    /// Largest number of J + dJ/dθ evaluations per policy optimisation.
    pub max_evals: usize,
    /// Largest change of any one policy parameter in one L-BFGS iteration (0: no bound).
    pub max_step: f64,
    /// When a quasi-Newton step of the policy search fails, reset the L-BFGS memory and try
    /// steepest descent before stopping (see docs/benchmarks-history.md, issue 12).
    pub retry_steepest: bool,
    /// The warm-up stage: while the policy has not yet reached the target region, a first
    /// optimisation (with half the evaluations) runs under a wider cost — the task's scales in
    /// the cost's context multiplied by this factor — because a narrow cost is flat far from the
    /// target. 1: no warm-up. In [1, 100].
    pub warmup_scale: f64,
    /// Cost settings over `[cost]` for the warm-up stage (for a cost that does not widen with its
    /// context's scales); a non-empty table turns the warm-up on even at `warmup-scale = 1`.
    pub warmup_cost: toml::Table,
    /// When a warm-up search finds J flat (no iteration, or less than 0.1 % decrease — the
    /// policy drives the plant where even the widened cost is saturated), widen the scales
    /// another 3x and search again, at most this many times. In [0, 10].
    pub warmup_widen: usize,
    /// The warm-up's cost is left in this many stages: after the warm-up at factor f, the
    /// searches under f^((n-1)/n), …, f^(1/n) (each with the warm-up's budget, from the last
    /// one's policy) come before the search under the task's cost, so that a policy at the
    /// wide cost's optimum meets a cost that still has a slope where its predictions are. In
    /// [1, 10]; 1: the task's cost follows the warm-up at once.
    pub warmup_stages: usize,
    /// A first arrival is stuck when no episode has yet settled in the target region (stayed
    /// in it to the end) and each of the last this many learning episodes cost at least 95 %
    /// of the lowest cost before them (e.g. a cart-pole at the wide cost's optimum, or one
    /// spinning its pole through the top). A stuck episode's search runs as one before the
    /// first arrival (the declared start, no variance term or model check, the warm-up) and
    /// leaves the warm-up in at least 2 stages (`warmup-stages`). Judged after at least 3
    /// learning episodes. In [0, 20]; 0 (the default, until the car's flows and the double
    /// pendulum are measured with it): never stuck.
    pub stuck_after: usize,
    /// When a warm-up search stalls (stops within a fifth of `max-iters` on a failed line
    /// search or no progress), search again from up to this many random policies, keeping the
    /// lowest J under the warm-up cost. In [0, 20].
    pub restarts: usize,
    /// In the first learning episode, try the random policies of `restarts` also when the
    /// warm-up search did not stall: it may have converged to a slow local optimum (a policy
    /// that creeps to the target); the lowest J under the warm-up cost wins either way. Later
    /// warm-ups (and with this off, every one) restart only when they stall.
    pub restart_always: bool,
    /// pilco's variance term, once the target has been reached: every step of J adds
    /// `risk · √Var[c(x_t)]` — above 0 the search avoids policies whose predictions are
    /// uncertain (where a model error can be exploited), below 0 it seeks them. Before the
    /// first arrival J stays the expected cost (aversion would hold the plant where the model
    /// is sure: at the start). In [−1, 10]; 0: J is the expected cost.
    pub risk: f64,
    /// The model check, once the target has been reached: when the new model predicts the
    /// last episode's policy a J above this many times the cost that episode actually had, the
    /// model cannot reproduce what was just observed: the model is fitted again from pilco's
    /// initial hyper-parameters (not warm-started), and if that one fails too, the episode runs
    /// the best policy so far (lowest actual cost) again instead of a policy optimised on a
    /// wrong model. 0: off.
    /// In {0} ∪ [1, 100].
    pub model_check: f64,
    /// The start split (`core::predict::start`): the search under the task's cost minimises
    /// the mean J of a mixture that splits the start N(m0, s0) along its Cholesky columns,
    /// with this fraction of each split column's variance moved into the components' means.
    /// A column is split when splitting along it alone changes J at the search's start by
    /// more than `start-split-above` (relative): where moment matching from the whole start
    /// misjudges the policy. Not with limits in the search. In {0} ∪ (0, 0.95]; 0 (the
    /// default, until it is measured a gain): never. 0.5 splits a pendulum's start at ± 1 σ.
    pub start_split: f64,
    /// The relative change of J that makes a column of the start split; in [0, 1].
    pub start_split_above: f64,
    /// Once the target was reached, the searches plan from N(m0, start-widen x s0): moment
    /// matching carries one Gaussian from the whole start and weighs its tails too little, so
    /// that a policy failing from 2-3 % of the draws (those 2-3 σ out) looks as good as one
    /// that fails from none. The model check (it judges the model against an episode drawn
    /// from the declared start) and the recorded prediction keep the declared start. In
    /// [1, 100]; 1 (pilco): off; 4 (the default): the start's σ doubled.
    pub start_widen: f64,
    /// Learn also from the transitions of aborted episodes (before the failure).
    pub use_aborted: bool,
}

/// The GP dynamics model.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct GpSection {
    /// Likelihood evaluations of a cold hyper-parameter fit (pilco: 500).
    pub max_evals: usize,
    /// ... and of a fit warm-started from the previous episode.
    pub warm_max_evals: usize,
    /// Extra random restarts of the hyper-parameter fit.
    pub restarts: usize,
    /// Signal-to-noise curb (pilco: 1000).
    pub snr: f64,
    /// Length-scale curb: within this factor of the data's spread (pilco: 100).
    pub ls: f64,
    /// ... but at most this factor below it (0: `ls`): for data with many near-identical
    /// transitions (a plant at rest), which pull a length-scale to their tiny spread.
    pub ls_short: f64,
    /// Switch to the sparse (FITC) model above this many transitions (0: never).
    pub sparse_above: usize,
    /// Inducing inputs of the sparse model.
    pub inducing: usize,
    /// FITC likelihood evaluations spent training the inducing inputs from their
    /// farthest-point start, as pilco does (0: farthest points only). In 0..=10000.
    pub inducing_evals: usize,
    /// Run folders of a plant like this one (e.g. the simulation runs a car was trained in)
    /// whose transitions the model also learns from, where this run has none of its own
    /// (`study::prior`). Copied into the run folder when it is created.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub prior_data: Vec<std::path::PathBuf>,
    /// A prior transition is left out once one of this run's starts within this distance of it
    /// (states in the task's scales, controls in half their range). In (0, 100].
    pub prior_radius: f64,
    /// The prior transitions are a second source with their own noise level (per output,
    /// trained with the hyper-parameters): all of them are kept (no `prior-radius`), and the
    /// model trusts them less than this run's own where the two disagree.
    pub prior_noise: bool,
}

/// The target region used for `steps_to_target` and `settle_step`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct TargetRegion {
    /// Half-widths per state entry: in the region when |x_d − target_d| <= tolerance[d]
    /// (angles: around the circle). Empty: the plant's declared tolerance.
    pub tolerance: Vec<f64>,
}

/// The study's suggested cure for residual oscillation: near the target, hand over to a linear
/// (LQR) controller identified from the data.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct Stabilizer {
    pub enabled: bool,
    /// Hand over only if the linear model's one-step RMS error near the target is at most this
    /// fraction of the target region's half-width, for every state entry (a plant a linear
    /// model does not describe, e.g. a pendulum, is left to the policy). In (0, 1e6].
    pub max_fit_error: f64,
    /// Hand over when |x_d − target_d| <= radius[d] for every d (empty: twice the target region).
    pub radius: Vec<f64>,
    /// State weights of the LQR cost (empty: 1 / tolerance²).
    pub q: Vec<f64>,
    /// Control weight of the LQR cost (relative to 1 / u_max²).
    pub r: f64,
}

/// Per-plugin sandbox limits and grants.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct SandboxConfig {
    /// Per-call time limit (ms), 1 ..= 3 600 000.
    pub timeout_ms: u64,
    /// Time limit of a plant's `reset` (ms; 0: `timeout-ms`), e.g. a car driving back to its
    /// start. Plants only.
    pub reset_timeout_ms: u64,
    /// Memory cap (MiB), 16 ..= 4096.
    pub memory_mib: u64,
    /// TCP addresses ("host:port") the plugin may connect to; empty: no network.
    pub network: Vec<String>,
    /// Pass the plugin's stderr through (debugging).
    pub inherit_stderr: bool,
    /// Let the plugin hand its n² kernels and RBF moments to the host's native code
    /// (`pilco:plugin/kernels`); false keeps every computation in the sandbox (the same
    /// results, slower).
    pub host_kernels: bool,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct SandboxSection {
    pub plant: SandboxConfig,
    pub policy: SandboxConfig,
    pub cost: SandboxConfig,
}

impl Default for StudyConfig {
    fn default() -> Self {
        StudyConfig {
            seed: 1,
            random_episodes: 1,
            learning_episodes: 15,
            init_policy: None,
            plant: toml::Table::new(),
            policy: toml::Table::new(),
            cost: toml::Table::new(),
            learning: Learning::default(),
            gp: GpSection::default(),
            target_region: TargetRegion::default(),
            stabilizer: Stabilizer::default(),
            sandbox: SandboxSection::default(),
            limits: Vec::new(),
            constraints: super::limits::Constraints::default(),
        }
    }
}

/// Default bound on a policy parameter's change per iteration (see docs/benchmarks-history.md).
pub const DEFAULT_MAX_STEP: f64 = 0.0;

/// Default bound on the stabiliser's linear-model error, relative to the target region.
pub const DEFAULT_MAX_FIT_ERROR: f64 = 0.1;

/// The warm-up's default factor on the task's scales (see the README for the choice).
pub const DEFAULT_WARMUP_SCALE: f64 = 3.0;

impl Default for Learning {
    fn default() -> Self {
        Learning {
            horizon: 0,
            gamma: 1.0,
            max_iters: 100,
            max_evals: 150,
            max_step: DEFAULT_MAX_STEP,
            retry_steepest: false,
            warmup_scale: DEFAULT_WARMUP_SCALE,
            warmup_cost: toml::Table::new(),
            warmup_widen: 2,
            warmup_stages: 1,
            stuck_after: 0,
            restarts: 2,
            restart_always: true,
            risk: 0.0,
            model_check: 1.5,
            start_split: 0.0,
            start_split_above: 1e-4,
            start_widen: 4.0,
            use_aborted: false,
        }
    }
}

impl Default for GpSection {
    fn default() -> Self {
        let t = TrainConfig::default();
        let g = GpConfig::default();
        GpSection {
            max_evals: t.max_evals,
            warm_max_evals: t.warm_max_evals,
            restarts: t.restarts,
            snr: t.snr,
            ls: t.ls,
            ls_short: t.ls_short,
            sparse_above: g.sparse_above,
            inducing: g.inducing,
            inducing_evals: 0,
            prior_data: Vec::new(),
            prior_radius: 0.5,
            prior_noise: false,
        }
    }
}

impl Default for Stabilizer {
    fn default() -> Self {
        Stabilizer {
            enabled: true,
            max_fit_error: DEFAULT_MAX_FIT_ERROR,
            radius: Vec::new(),
            q: Vec::new(),
            r: 1.0,
        }
    }
}

impl Default for SandboxConfig {
    fn default() -> Self {
        let s = Sandbox::default();
        SandboxConfig {
            timeout_ms: s.timeout.as_millis() as u64,
            reset_timeout_ms: 0,
            memory_mib: (s.memory_bytes >> 20) as u64,
            network: Vec::new(),
            inherit_stderr: false,
            host_kernels: s.host_kernels,
        }
    }
}

impl SandboxConfig {
    /// The sandbox for this plugin; `role` names it in errors.
    pub fn sandbox(&self, role: &str) -> Result<Sandbox, String> {
        let network = self
            .network
            .iter()
            .map(|a| {
                a.parse().map_err(|e| {
                    format!(
                        "sandbox.{role}.network: `{a}` is not an address like 127.0.0.1:7777 ({e})"
                    )
                })
            })
            .collect::<Result<_, _>>()?;
        let mut sb = Sandbox::with_limits(
            &format!("sandbox.{role}."),
            self.timeout_ms,
            self.memory_mib,
        )?;
        if self.reset_timeout_ms > 0 {
            if role != "plant" {
                return Err(format!(
                    "sandbox.{role}.reset-timeout-ms: only a plant has a `reset`"
                ));
            }
            sb.set_limit(
                "reset",
                crate::plugin::runtime::check_timeout(
                    &format!("sandbox.{role}.reset-timeout-ms"),
                    self.reset_timeout_ms,
                )?,
            );
        }
        sb.network = network;
        sb.inherit_stderr = self.inherit_stderr;
        sb.host_kernels = self.host_kernels;
        Ok(sb)
    }
}

impl StudyConfig {
    /// Parse a configuration file's text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, String> {
        let cfg: StudyConfig = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        cfg.validate().map_err(|e| format!("{origin}: {e}"))?;
        Ok(cfg)
    }

    /// Checks that serde cannot express: every number finite and within its documented range
    /// (the error names the key, the value and the range); sizes are checked before any
    /// arithmetic on them.
    pub fn validate(&self) -> Result<(), String> {
        fn int(key: &str, v: u64, lo: u64, hi: u64) -> Result<(), String> {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(format!("{key} must be in {lo}..={hi}, got {v}"))
            }
        }
        fn real(key: &str, v: f64, lo: f64, hi: f64, lo_closed: bool) -> Result<(), String> {
            let above = if lo_closed { v >= lo } else { v > lo };
            if v.is_finite() && above && v <= hi {
                Ok(())
            } else {
                Err(format!(
                    "{key} must be in {}{lo}, {}], got {v}",
                    if lo_closed { "[" } else { "(" },
                    crate::plugin::validate::bound(hi)
                ))
            }
        }
        fn positive_list(key: &str, v: &[f64]) -> Result<(), String> {
            match v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
                Some(i) => Err(format!(
                    "{key}[{i}] must be a finite number > 0, got {}",
                    v[i]
                )),
                None if v.len() > 64 => Err(format!(
                    "{key} has {} entries; a state has at most 64",
                    v.len()
                )),
                None => Ok(()),
            }
        }
        int("random-episodes", self.random_episodes as u64, 1, 1000).map_err(|e| {
            if self.random_episodes == 0 {
                "random-episodes must be at least 1 (the GP needs data to start from)".into()
            } else {
                e
            }
        })?;
        int(
            "learning-episodes",
            self.learning_episodes as u64,
            0,
            10_000,
        )?;
        let l = &self.learning;
        int("learning.horizon", l.horizon as u64, 0, 10_000)?;
        real("learning.gamma", l.gamma, 0.0, 1.0, false)?;
        real("learning.warmup-scale", l.warmup_scale, 1.0, 100.0, true)?;
        int("learning.warmup-widen", l.warmup_widen as u64, 0, 10)?;
        int("learning.warmup-stages", l.warmup_stages as u64, 1, 10)?;
        int("learning.stuck-after", l.stuck_after as u64, 0, 20)?;
        int("learning.restarts", l.restarts as u64, 0, 20)?;
        real("learning.risk", l.risk, -1.0, 10.0, true)?;
        if l.model_check != 0.0 {
            real("learning.model-check", l.model_check, 1.0, 100.0, true)?;
        }
        if l.start_split != 0.0 {
            real("learning.start-split", l.start_split, 0.0, 0.95, false)?;
        }
        real(
            "learning.start-split-above",
            l.start_split_above,
            0.0,
            1.0,
            true,
        )?;
        real("learning.start-widen", l.start_widen, 1.0, 100.0, true)?;
        int("learning.max-iters", l.max_iters as u64, 1, 100_000)?;
        int("learning.max-evals", l.max_evals as u64, 1, 100_000)?;
        if l.max_step != 0.0 {
            real("learning.max-step", l.max_step, 0.0, 1e6, false)?;
        }
        let g = &self.gp;
        int("gp.max-evals", g.max_evals as u64, 1, 100_000)?;
        int("gp.warm-max-evals", g.warm_max_evals as u64, 1, 100_000)?;
        int("gp.restarts", g.restarts as u64, 0, 100)?;
        real("gp.snr", g.snr, 1.0, 1e12, false)?;
        real("gp.ls", g.ls, 1.0, 1e12, false)?;
        if g.ls_short != 0.0 {
            real("gp.ls-short", g.ls_short, 1.0, 1e12, false)?;
        }
        int("gp.sparse-above", g.sparse_above as u64, 0, 1_000_000)?;
        int("gp.inducing", g.inducing as u64, 10, 5000)?;
        int("gp.inducing-evals", g.inducing_evals as u64, 0, 10_000)?;
        real("gp.prior-radius", g.prior_radius, 0.0, 100.0, false)?;
        if g.prior_data.len() > 64 {
            return Err(format!(
                "gp.prior-data lists {} run folders (at most 64)",
                g.prior_data.len()
            ));
        }
        positive_list("target-region.tolerance", &self.target_region.tolerance)?;
        let st = &self.stabilizer;
        real("stabilizer.r", st.r, 0.0, 1e12, false)?;
        real(
            "stabilizer.max-fit-error",
            st.max_fit_error,
            0.0,
            1e6,
            false,
        )?;
        positive_list("stabilizer.radius", &st.radius)?;
        positive_list("stabilizer.q", &st.q)?;
        for (role, s) in [
            ("plant", &self.sandbox.plant),
            ("policy", &self.sandbox.policy),
            ("cost", &self.sandbox.cost),
        ] {
            s.sandbox(role)?;
        }
        self.constraints.validate()?;
        super::limits::validate(&self.limits)?;
        Ok(())
    }

    /// Checks against the plant: per-state lists of the state's length (D entries).
    pub fn validate_for(&self, d: usize, names: &[String]) -> Result<(), String> {
        let named = || names.join(", ");
        for (key, v, may_be_empty) in [
            (
                "target-region.tolerance",
                &self.target_region.tolerance,
                true,
            ),
            ("stabilizer.radius", &self.stabilizer.radius, true),
            ("stabilizer.q", &self.stabilizer.q, true),
        ] {
            if v.len() != d && !(may_be_empty && v.is_empty()) {
                return Err(format!(
                    "{key} has {} entries but the plant's state has {d} ({}){}",
                    v.len(),
                    named(),
                    if may_be_empty {
                        "; leave it out for the plant's default"
                    } else {
                        ""
                    }
                ));
            }
        }
        Ok(())
    }

    /// Whether the warm-up stage runs (while the target has not been reached).
    pub fn warmup_enabled(&self) -> bool {
        self.learning.warmup_scale > 1.0 || !self.learning.warmup_cost.is_empty()
    }

    /// The GP settings.
    pub fn gp_config(&self) -> GpConfig {
        let g = &self.gp;
        GpConfig {
            train: TrainConfig {
                max_evals: g.max_evals,
                warm_max_evals: g.warm_max_evals,
                restarts: g.restarts,
                snr: g.snr,
                ls: g.ls,
                ls_short: g.ls_short,
                seed: self.seed,
                ..TrainConfig::default()
            },
            sparse_above: g.sparse_above,
            inducing: g.inducing,
            inducing_evals: g.inducing_evals,
        }
    }

    /// The configuration as TOML (every field, defaults filled in).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a study configuration serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_errors_name_the_field() {
        let c = StudyConfig::from_toml("", "x.toml").unwrap();
        assert_eq!(c, StudyConfig::default());
        let again = StudyConfig::from_toml(&c.to_toml(), "y.toml").unwrap();
        assert_eq!(again, c);
        let e = StudyConfig::from_toml("seeed = 3", "x.toml").unwrap_err();
        assert!(e.contains("unknown field `seeed`"), "{e}");
        let e = StudyConfig::from_toml("[learning]\ngamma = \"high\"", "x.toml").unwrap_err();
        assert!(e.contains("gamma") && e.contains("invalid type"), "{e}");
        let e = StudyConfig::from_toml("[learning]\ngamma = 1.5", "x.toml").unwrap_err();
        assert!(
            e.contains("learning.gamma must be in (0, 1], got 1.5"),
            "{e}"
        );
        let e = StudyConfig::from_toml("[sandbox.plant]\nnetwork = [\"car:80\"]", "x.toml")
            .unwrap_err();
        assert!(
            e.contains("sandbox.plant.network") && e.contains("car:80"),
            "{e}"
        );
        let c = StudyConfig::from_toml(
            "seed = 9\n[plant]\nmass = 0.6\n[cost]\nwidth = 0.5",
            "x.toml",
        )
        .unwrap();
        assert_eq!(c.seed, 9);
        assert_eq!(c.plant["mass"].as_float(), Some(0.6));
    }
}
