//! Data for the conformance suites: which inputs to try and the tolerances, from a TOML file
//! (`--cases FILE`) or the built-in `default_cases.toml`. Every field is optional.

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
}

/// A Gaussian test input: mean (D) and column-major covariance (D x D).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct GaussianCase {
    pub mean: Vec<f64>,
    pub cov: Vec<f64>,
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
    pub context: Context,
    pub inputs: Vec<GaussianCase>,
    /// States for `act` checks (each of length D).
    pub states: Vec<Vec<f64>>,
    pub numerics: Numerics,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct CostCases {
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
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
        let over: toml::Value =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let mut base: toml::Value = toml::from_str(DEFAULT).expect("built-in cases");
        merge(&mut base, over);
        base.try_into()
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
    }
}
