//! The task a plant declares (WIT `plant-info.state` and `.task`), checked and turned into what
//! the learner uses: the core's [`Layout`] (angles, policy and model inputs, differences), the
//! augmented state's entries, the contexts the policy and the cost are configured with, and the
//! target region (angles measured around the circle).

use crate::bindings::cost::CostContext;
use crate::bindings::plant::PlantInfo;
use crate::bindings::policy::PolicyContext;
use crate::bindings::types::{AugmentedEntry, EntryKind, Gaussian};
use pilco_core::predict::Layout;
use pilco_gauss::{DMatrix, DVector};

/// A plant's task, checked.
#[derive(Clone, Debug)]
pub struct Task {
    pub layout: Layout,
    /// Per state entry: name, unit, whether it is an angle, the characteristic scale.
    pub names: Vec<String>,
    pub units: Vec<String>,
    pub angle: Vec<bool>,
    pub scales: Vec<f64>,
    /// The target and the target region's half-widths (D each).
    pub target: Vec<f64>,
    pub tolerance: Vec<f64>,
    /// The augmented state's entries (D + 2A).
    pub entries: Vec<AugmentedEntry>,
    /// The limits the plant declares (before the run configuration's `[[limit]]`).
    pub limits: Vec<crate::plugin::declared::DeclaredLimit>,
    /// The plant's linear model, if it declares one.
    pub linear: Option<crate::plugin::declared::Linear>,
}

fn indices(what: &str, v: &Option<Vec<u32>>, default: &[usize]) -> Vec<usize> {
    let _ = what;
    match v {
        Some(v) => v.iter().map(|&i| i as usize).collect(),
        None => default.to_vec(),
    }
}

impl Task {
    /// The task of `info`; the error names the field at fault.
    pub fn from_info(info: &PlantInfo) -> Result<Task, String> {
        let d = info.state.len();
        let t = &info.task;
        for (what, v) in [("task.target", &t.target), ("task.tolerance", &t.tolerance)] {
            crate::plugin::validate::vector(&format!("describe().{what}"), v, d)?;
        }
        if let Some(i) = t.tolerance.iter().position(|x| !(*x > 0.0)) {
            return Err(format!(
                "describe().task.tolerance[{i}] must be > 0, got {}",
                t.tolerance[i]
            ));
        }
        for (i, e) in info.state.iter().enumerate() {
            if !(e.scale.is_finite() && e.scale > 0.0) {
                return Err(format!(
                    "describe().state[{i}] (`{}`): scale must be a finite number > 0, got {}",
                    e.name, e.scale
                ));
            }
        }
        if t.suggested.len() > 64 {
            return Err(format!(
                "describe().task.suggested has {} entries (at most 64)",
                t.suggested.len()
            ));
        }
        for (i, s) in t.suggested.iter().enumerate() {
            let key = &s.setting.key;
            if key.is_empty() || key.len() > 100 || key.chars().any(|c| c.is_control()) {
                return Err(format!(
                    "describe().task.suggested[{i}].setting.key must be 1 to 100 printable characters"
                ));
            }
            use crate::bindings::types::SettingValue as V;
            let finite = match &s.setting.value {
                V::Number(x) => x.is_finite(),
                V::Numbers(xs) => xs.iter().all(|x| x.is_finite()),
                _ => true,
            };
            if !finite {
                return Err(format!(
                    "describe().task.suggested[{i}] (`{key}`) holds a non-finite number"
                ));
            }
        }
        let angles: Vec<usize> = (0..d).filter(|&i| info.state[i].angle).collect();
        let base = Layout::with_angles(d, info.control.len(), angles.clone());
        let layout = Layout {
            policy_inputs: indices("policy-inputs", &t.policy_inputs, &base.policy_inputs),
            model_inputs: indices("model-inputs", &t.model_inputs, &base.model_inputs),
            differences: indices("differences", &t.differences, &base.differences),
            ..base
        };
        layout
            .check()
            .map_err(|e| format!("describe().task: {e}"))?;
        let mut entries: Vec<AugmentedEntry> = info
            .state
            .iter()
            .enumerate()
            .map(|(i, e)| AugmentedEntry {
                name: e.name.clone(),
                unit: e.unit.clone(),
                source: i as u32,
                kind: EntryKind::Value,
            })
            .collect();
        for &a in &angles {
            for (kind, f) in [(EntryKind::Sine, "sin"), (EntryKind::Cosine, "cos")] {
                entries.push(AugmentedEntry {
                    name: format!("{f}({})", info.state[a].name),
                    unit: String::new(),
                    source: a as u32,
                    kind,
                });
            }
        }
        let (limits, linear) = crate::plugin::declared::from_info(info)?;
        Ok(Task {
            limits,
            linear,
            layout,
            names: info.state.iter().map(|e| e.name.clone()).collect(),
            units: info.state.iter().map(|e| e.unit.clone()).collect(),
            angle: info.state.iter().map(|e| e.angle).collect(),
            scales: info.state.iter().map(|e| e.scale).collect(),
            target: t.target.clone(),
            tolerance: t.tolerance.clone(),
            entries,
        })
    }

    /// A task without angles over `target.len()` entries named `x0`, `x1`, … with scales 1 and
    /// `u` controls (for checking a policy or a cost without a plant).
    pub fn plain(target: Vec<f64>, tolerance: Vec<f64>, u: usize) -> Task {
        let d = target.len();
        Task {
            limits: Vec::new(),
            linear: None,
            layout: Layout::plain(d, u),
            names: (0..d).map(|i| format!("x{i}")).collect(),
            units: vec![String::new(); d],
            angle: vec![false; d],
            scales: vec![1.0; d],
            target,
            tolerance,
            entries: (0..d)
                .map(|i| AugmentedEntry {
                    name: format!("x{i}"),
                    unit: String::new(),
                    source: i as u32,
                    kind: EntryKind::Value,
                })
                .collect(),
        }
    }

    /// The target region for people: `name target ± tolerance unit` per entry.
    pub fn region_text(&self, tolerance: &[f64]) -> String {
        (0..self.target.len())
            .map(|k| {
                let unit = if self.units[k].is_empty() {
                    String::new()
                } else {
                    format!(" {}", self.units[k])
                };
                format!(
                    "{} {} ± {}{unit}{}",
                    self.names[k],
                    self.target[k],
                    tolerance[k],
                    if self.angle[k] {
                        " (around the circle)"
                    } else {
                        ""
                    }
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The augmented target.
    pub fn augmented_target(&self) -> Vec<f64> {
        self.layout.augment(&self.target)
    }

    /// Per augmented entry, the scale of the state entry it comes from, times `factor`.
    pub fn augmented_scales(&self, factor: f64) -> Vec<f64> {
        self.entries
            .iter()
            .map(|e| self.scales[e.source as usize] * factor)
            .collect()
    }

    /// The cost's context, its scales multiplied by `factor` (> 1 in the warm-up stage).
    pub fn cost_context(&self, factor: f64) -> CostContext {
        CostContext {
            state_dim: self.entries.len() as u32,
            entries: self.entries.clone(),
            target: self.augmented_target(),
            scales: self.augmented_scales(factor),
        }
    }

    /// The policy's context: its inputs, the control bounds, the inputs' initial distribution
    /// (exact moments of the augmented initial state), target and scales.
    pub fn policy_context(&self, info: &PlantInfo) -> PolicyContext {
        let d = self.layout.d;
        let m0 = DVector::from_column_slice(&info.initial_state.mean);
        let s0 = DMatrix::from_column_slice(d, d, &info.initial_state.cov);
        let aug = self.layout.augment_gaussian(&m0, &s0, false);
        let pi = &self.layout.policy_inputs;
        let target = self.augmented_target();
        let scales = self.augmented_scales(1.0);
        PolicyContext {
            state_dim: pi.len() as u32,
            inputs: pi.iter().map(|&i| self.entries[i].clone()).collect(),
            control_min: info.control_min.clone(),
            control_max: info.control_max.clone(),
            initial_state: Gaussian {
                mean: pi.iter().map(|&i| aug.m[i]).collect(),
                cov: pi
                    .iter()
                    .flat_map(|&c| pi.iter().map(move |&r| (r, c)))
                    .map(|(r, c)| 0.5 * (aug.s[(r, c)] + aug.s[(c, r)]))
                    .collect(),
            },
            target: pi.iter().map(|&i| target[i]).collect(),
            scales: pi.iter().map(|&i| scales[i]).collect(),
        }
    }

    /// The policy context of a task without a plant (no angles: the inputs are the state):
    /// the task's inputs, target and scales with the given bounds and initial distribution.
    pub fn plain_policy_context(
        &self,
        control_min: Vec<f64>,
        control_max: Vec<f64>,
        initial_state: Gaussian,
    ) -> PolicyContext {
        PolicyContext {
            state_dim: self.layout.d as u32,
            inputs: self.entries.clone(),
            control_min,
            control_max,
            initial_state,
            target: self.target.clone(),
            scales: self.scales.clone(),
        }
    }

    /// The distance of entry `d` of `x` from the target: around the circle for an angle.
    pub fn deviation(&self, d: usize, x: f64) -> f64 {
        let e = x - self.target[d];
        if self.angle[d] {
            let tau = std::f64::consts::TAU;
            let w = e.rem_euclid(tau);
            if w > std::f64::consts::PI { w - tau } else { w }
        } else {
            e
        }
    }

    /// In the region |deviation_d| <= tol_d for every d.
    pub fn in_region(&self, x: &[f64], tol: &[f64]) -> bool {
        (0..self.layout.d).all(|d| self.deviation(d, x[d]).abs() <= tol[d])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_wrap_around_the_circle() {
        let task = Task {
            layout: Layout::with_angles(2, 1, vec![1]),
            names: vec!["w".into(), "theta".into()],
            units: vec!["rad/s".into(), "rad".into()],
            angle: vec![false, true],
            scales: vec![1.0, 0.5],
            target: vec![0.0, std::f64::consts::PI],
            tolerance: vec![0.5, 0.1],
            entries: vec![],
            limits: vec![],
            linear: None,
        };
        let pi = std::f64::consts::PI;
        assert!(task.in_region(&[0.1, pi + 0.05], &task.tolerance));
        assert!(
            task.in_region(&[0.1, -pi + 0.05], &task.tolerance),
            "−π is π"
        );
        assert!(
            task.in_region(&[0.1, 3.0 * pi - 0.05], &task.tolerance),
            "unwrapped"
        );
        assert!(!task.in_region(&[0.1, 0.0], &task.tolerance));
        assert!(!task.in_region(&[0.6, pi], &task.tolerance));
        assert!((task.deviation(1, -pi + 0.05) - 0.05).abs() < 1e-12);
    }
}
