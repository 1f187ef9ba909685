//! Data for the conformance suites: which inputs to try and the tolerances, from a TOML file
//! (`--cases FILE`) or the built-in `default_cases.toml`. Every field is optional.

use crate::bindings::cost::CostContext;
use crate::bindings::policy::PolicyContext;
use crate::bindings::types::Gaussian;
use serde::Deserialize;

/// All suites' case data.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Cases {
    /// Seed for every random draw of the suites.
    pub seed: u64,
    pub plant: PlantCases,
    pub policy: PolicyCases,
    pub cost: CostCases,
    pub profile: ProfileCases,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct PlantCases {
    /// Steps of the trajectories that are compared and checked (0 = the plant's horizon).
    pub steps: u32,
    /// Random control sequences tried after the stated grid (constant at each bound, at the
    /// middle, and alternating between the bounds), looking for invalid outputs.
    #[serde(default = "three")]
    pub random_sequences: u32,
    /// Settings the plant is configured with for the behavioural checks (its defaults when
    /// empty), as in a run's `[plant]` table.
    #[serde(default)]
    pub settings: toml::Table,
}

fn three() -> u32 {
    3
}

/// The plant a policy or cost is bound to while it is checked (ignored when the suite is given
/// a plant plugin to take them from).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Context {
    pub state_dim: u32,
    pub control_min: Vec<f64>,
    pub control_max: Vec<f64>,
    pub initial_mean: Vec<f64>,
    /// Column-major D x D.
    pub initial_cov: Vec<f64>,
    #[serde(default)]
    pub target: Option<Vec<f64>>,
    /// The contexts a plant's task gives (set when the suite takes them from a plant).
    #[serde(skip)]
    pub from_plant: Option<(PolicyContext, CostContext)>,
    /// Case data in that plant's range, on what the policy and the cost read.
    #[serde(skip)]
    pub generated: Option<Generated>,
}

impl Context {
    fn task(&self) -> crate::plugin::task::Task {
        let d = self.state_dim as usize;
        crate::plugin::task::Task::plain(
            self.target.clone().unwrap_or_else(|| vec![0.0; d]),
            vec![0.1; d],
            self.control_min.len(),
        )
    }

    /// The policy's context: a plant's, or the case data's (no angles, scales 1).
    pub fn policy(&self) -> PolicyContext {
        if let Some((p, _)) = &self.from_plant {
            return p.clone();
        }
        self.task().plain_policy_context(
            self.control_min.clone(),
            self.control_max.clone(),
            Gaussian {
                mean: self.initial_mean.clone(),
                cov: self.initial_cov.clone(),
            },
        )
    }

    /// The cost's context: a plant's, or the case data's.
    pub fn cost(&self) -> CostContext {
        match &self.from_plant {
            Some((_, c)) => c.clone(),
            None => self.task().cost_context(1.0),
        }
    }
}

impl Context {
    /// The states for a role's checks: the case data's that have `d` entries, then (with a
    /// plant) those in the plant's range on what the role reads.
    pub fn states(&self, given: &[Vec<f64>], d: usize, cost: bool) -> Vec<Vec<f64>> {
        let mut out: Vec<Vec<f64>> = given.iter().filter(|x| x.len() == d).cloned().collect();
        if let Some(g) = &self.generated {
            out.extend(
                if cost {
                    &g.cost_states
                } else {
                    &g.policy_states
                }
                .iter()
                .cloned(),
            );
        }
        out
    }

    /// The Gaussian inputs likewise.
    pub fn inputs(&self, given: &[GaussianCase], d: usize, cost: bool) -> Vec<GaussianCase> {
        let mut out: Vec<GaussianCase> = given
            .iter()
            .filter(|g| g.mean.len() == d && g.cov.len() == d * d)
            .cloned()
            .collect();
        if let Some(g) = &self.generated {
            out.extend(
                if cost {
                    &g.cost_inputs
                } else {
                    &g.policy_inputs
                }
                .iter()
                .cloned(),
            );
        }
        out
    }
}

/// A Gaussian test input: mean (D) and column-major covariance (D x D).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct GaussianCase {
    pub mean: Vec<f64>,
    pub cov: Vec<f64>,
}

/// States and Gaussian inputs (generated from a plant's task by `plant_cases`) for the cost (augmented state) and the policy (its inputs).
#[derive(Clone, Debug, Default)]
pub struct Generated {
    pub cost_states: Vec<Vec<f64>>,
    pub cost_inputs: Vec<GaussianCase>,
    pub policy_states: Vec<Vec<f64>>,
    pub policy_inputs: Vec<GaussianCase>,
}

/// Tolerances of the numerical checks.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Numerics {
    /// Monte Carlo samples for the moment checks.
    pub mc_samples: usize,
    /// A Monte Carlo estimate may differ by this many standard errors (plus `mc-abs`).
    pub mc_sigmas: f64,
    /// Absolute slack of the Monte Carlo checks.
    pub mc_abs: f64,
    /// Finite-difference step.
    pub fd_step: f64,
    /// Largest accepted per-row relative Jacobian error (pilco checkgrad's metric) ...
    pub fd_rel: f64,
    /// ... or largest absolute entry error.
    pub fd_abs: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct PolicyCases {
    /// Settings the plugin is configured with for the behavioural checks (its defaults when
    /// empty), as in a run's `[policy]` table.
    #[serde(default)]
    pub settings: toml::Table,
    pub context: Context,
    pub inputs: Vec<GaussianCase>,
    /// States for `act` checks (each of length D).
    pub states: Vec<Vec<f64>>,
    pub numerics: Numerics,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct CostCases {
    /// Settings the plugin is configured with for the behavioural checks (its defaults when
    /// empty), as in a run's `[cost]` table.
    #[serde(default)]
    pub settings: toml::Table,
    pub context: Context,
    pub inputs: Vec<GaussianCase>,
    pub states: Vec<Vec<f64>>,
    pub numerics: Numerics,
}

/// One transform request: a table of request keys (only tried if the plugin declares them).
pub type Request = toml::Table;

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ProfileCases {
    /// Input profiles: each a list of [t, v] breakpoints.
    pub inputs: Vec<Vec<[f64; 2]>>,
    pub a_max: f64,
    #[serde(default)]
    pub v_max: Option<f64>,
    pub requests: Vec<Request>,
    /// Relative tolerance on the preserved distance.
    pub distance_rel: f64,
}

const DEFAULT: &str = include_str!("default_cases.toml");

impl Default for Cases {
    fn default() -> Self {
        toml::from_str(DEFAULT).expect("the built-in conformance cases parse")
    }
}

/// Merge `over` into `base`: tables merge key by key, anything else replaces.
fn merge(base: &mut toml::Value, over: toml::Value) {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

impl Cases {
    /// Read case data from a TOML file over the built-in cases; unknown fields are errors
    /// naming the field.
    pub fn from_file(path: &std::path::Path) -> anyhow::Result<Self> {
        let text = pilco_files::read_regular_text(path, pilco_files::MAX_CONFIG_BYTES)
            .map_err(|e| anyhow::anyhow!("cannot read the cases: {e}"))?;
        let over: toml::Value =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let mut base: toml::Value = toml::from_str(DEFAULT).expect("built-in cases");
        merge(&mut base, over);
        let cases: Cases = base
            .try_into()
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        for (role, table) in [
            ("plant", &cases.plant.settings),
            ("policy", &cases.policy.settings),
            ("cost", &cases.cost.settings),
        ] {
            crate::settings::from_table(table)
                .map_err(|e| anyhow::anyhow!("{}: [{role}.settings]: {e}", path.display()))?;
        }
        Ok(cases)
    }
}
