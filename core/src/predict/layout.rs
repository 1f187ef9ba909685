//! Which entries the policy, the dynamics model and the cost see (pilco's index sets).
//!
//! The **augmented state** of a D-dimensional state x with angles at `angles` (pilco's `angi`,
//! A of them) has D + 2A entries: x itself, then sin and cos of each angle in order
//! (`[x_0 .. x_{D-1}, sin x_{a_1}, cos x_{a_1}, …]`). `policy_inputs` (`poli`) and `model_inputs`
//! (`dyni`) are 0-based indices into it; the dynamics model takes `model_inputs` followed by the U
//! controls. `differences` (`difi`) are the state entries the model learns as x_{t+1} − x_t; the
//! others it learns as x_{t+1} itself. The cost sees the whole augmented state.
//!
//! Cart-pole, state (x, x', θ', θ): angles [3], augmented (x, x', θ', θ, sin θ, cos θ),
//! policy and model inputs [0, 1, 2, 4, 5], differences [0, 1, 2, 3].

use super::joint::Joint;
use anyhow::{Result, bail};
use pilco_gauss::{DMatrix, DVector, trig};

#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// State dimension D.
    pub d: usize,
    /// Control dimension U.
    pub u: usize,
    pub angles: Vec<usize>,
    pub policy_inputs: Vec<usize>,
    pub model_inputs: Vec<usize>,
    pub differences: Vec<usize>,
}

/// The Gaussian of the augmented state and, when asked, the Jacobians of its mean M (D1) and
/// covariance S (D1 x D1) with respect to the state's mean m and covariance s: `mdm` D1 x D,
/// `mds` D1 x D², `sdm` D1² x D, `sds` D1² x D² (s-columns and S-rows symmetric-split).
pub struct Augmented {
    pub m: DVector<f64>,
    pub s: DMatrix<f64>,
    pub jac: Option<[DMatrix<f64>; 4]>,
}

impl Layout {
    /// A state without angles whose every entry the policy and the model see, learned as
    /// differences (the double integrator's layout).
    pub fn plain(d: usize, u: usize) -> Self {
        Layout {
            d,
            u,
            angles: Vec::new(),
            policy_inputs: (0..d).collect(),
            model_inputs: (0..d).collect(),
            differences: (0..d).collect(),
        }
    }

    /// The default index sets for `angles`: every entry that is not an angle, then sin and cos
    /// of every angle, for the policy and the model; every entry learned as a difference.
    pub fn with_angles(d: usize, u: usize, angles: Vec<usize>) -> Self {
        let seen: Vec<usize> = (0..d)
            .filter(|i| !angles.contains(i))
            .chain(d..d + 2 * angles.len())
            .collect();
        Layout {
            d,
            u,
            policy_inputs: seen.clone(),
            model_inputs: seen,
            differences: (0..d).collect(),
            angles,
        }
    }

    /// Length of the augmented state, D + 2A.
    pub fn d1(&self) -> usize {
        self.d + 2 * self.angles.len()
    }

    /// Indices in range and without repeats; the error names the set.
    pub fn check(&self) -> Result<()> {
        let d1 = self.d1();
        for (name, set, n) in [
            ("angles", &self.angles, self.d),
            ("policy inputs", &self.policy_inputs, d1),
            ("model inputs", &self.model_inputs, d1),
            ("differences", &self.differences, self.d),
        ] {
            if let Some(i) = set.iter().find(|&&i| i >= n) {
                bail!("{name}: index {i} is out of range (0..{n})");
            }
            let mut sorted = set.clone();
            sorted.sort_unstable();
            if sorted.windows(2).any(|w| w[0] == w[1]) {
                bail!("{name}: an index appears twice ({set:?})");
            }
        }
        if self.policy_inputs.is_empty() {
            bail!("policy inputs: the policy must see at least one entry");
        }
        Ok(())
    }

    /// The augmented state of a known state.
    pub fn augment(&self, x: &[f64]) -> Vec<f64> {
        trig::augment(x, &self.angles)
    }

    /// What the policy reads of a known state.
    pub fn policy_input(&self, x: &[f64]) -> Vec<f64> {
        let a = self.augment(x);
        self.policy_inputs.iter().map(|&i| a[i]).collect()
    }

    /// One transition as the model learns it: the input row (model inputs, then controls) and
    /// the target row (per state entry the change, or the next value).
    pub fn transition(&self, x: &[f64], u: &[f64], next: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let a = self.augment(x);
        let input = self
            .model_inputs
            .iter()
            .map(|&i| a[i])
            .chain(u.iter().copied())
            .collect();
        let target = (0..self.d)
            .map(|k| {
                if self.differences.contains(&k) {
                    next[k] - x[k]
                } else {
                    next[k]
                }
            })
            .collect();
        (input, target)
    }

    /// The Gaussian of the augmented state for x ~ N(m, s) (exact trigonometric moments,
    /// pilco's gTrig and fillIn), with its Jacobians when `want_jac`.
    pub fn augment_gaussian(
        &self,
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jac: bool,
    ) -> Augmented {
        let (d, d1) = (self.d, self.d1());
        let mut joint = Joint::new(m, s, d1, 0, want_jac);
        if !self.angles.is_empty() {
            let ones = vec![1.0; self.angles.len()];
            let tr = trig::gtrig(m, s, &self.angles, &ones, want_jac);
            let i: Vec<usize> = (0..d).collect();
            let k: Vec<usize> = (d..d1).collect();
            joint.fill_in(&i, &k, &tr, false);
        }
        let jac = joint.jac.map(|j| [j.mdm, j.mds, j.sdm, j.sds]);
        Augmented {
            m: joint.m,
            s: joint.s,
            jac,
        }
    }
}
