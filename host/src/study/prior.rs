//! Prior data: transitions of other runs of a plant like this one — the simulation runs a car
//! was trained in before its policy was transferred — that the dynamics model learns from
//! *where this run has no data of its own* (`gp.prior-data`, `gp.prior-radius`).
//!
//! A prior transition is left out of the model's data once one of this run's transitions starts
//! within `prior-radius` of it (distance of the states in the task's scales and of the controls
//! in half the control range, Euclidean). So the first car episodes' model is the simulation's
//! wherever the car has not been, and the car's own data take over where it has: no
//! per-source noise level to learn, and a simulation that is wrong somewhere stops mattering
//! there as soon as the car has driven there once.
//!
//! The transitions are copied into the run folder (`prior-data.json`) when the run is created,
//! so that the run stays self-contained and a resume learns from the same data.

use super::runfolder::{MAX_META_BYTES, RunFolder, read_own};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

pub const FILE: &str = "prior-data.json";

/// At most this many prior transitions (the model's data grows with them).
pub const MAX_TRANSITIONS: usize = 20_000;

/// Transitions x → next under u, from the run folders in `sources`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PriorData {
    pub sources: Vec<PathBuf>,
    pub states: Vec<Vec<f64>>,
    pub controls: Vec<Vec<f64>>,
    pub next: Vec<Vec<f64>>,
}

/// What prior transitions must match: the plant's state and control sizes, its control bounds
/// and its time step.
pub struct Fit<'a> {
    pub d: usize,
    pub u: usize,
    pub control_min: &'a [f64],
    pub control_max: &'a [f64],
    pub dt: f64,
}

impl<'a> Fit<'a> {
    /// What the plant `info` describes.
    pub fn of(info: &'a crate::bindings::plant::PlantInfo) -> Self {
        Fit {
            d: info.state.len(),
            u: info.control.len(),
            control_min: &info.control_min,
            control_max: &info.control_max,
            dt: info.dt,
        }
    }
}

/// Read the learnable transitions of every episode of the run folders `dirs`.
pub fn from_runs(dirs: &[PathBuf], fit: &Fit<'_>) -> Result<PriorData> {
    let mut p = PriorData {
        sources: Vec::new(),
        states: Vec::new(),
        controls: Vec::new(),
        next: Vec::new(),
    };
    for dir in dirs {
        let (folder, _cfg, _manifest) = RunFolder::open(dir).with_context(|| {
            format!(
                "gp.prior-data: {} is not a readable run folder",
                dir.display()
            )
        })?;
        let episodes = folder.load_episodes()?;
        if episodes.is_empty() {
            bail!("gp.prior-data: the run {} has no episodes", dir.display());
        }
        for e in &episodes {
            if (e.dt - fit.dt).abs() > 1e-12 * fit.dt.abs().max(1.0) {
                bail!(
                    "gp.prior-data: episode {} of {} has dt = {} s, this plant's is {} s",
                    e.index,
                    dir.display(),
                    e.dt,
                    fit.dt
                );
            }
            for t in 0..e.learnable() {
                p.states.push(e.states[t].clone());
                p.controls.push(e.controls[t].clone());
                p.next.push(e.states[t + 1].clone());
            }
        }
        p.sources
            .push(std::fs::canonicalize(dir).unwrap_or_else(|_| dir.clone()));
    }
    p.check(fit)
        .map_err(|m| anyhow::anyhow!("gp.prior-data: {m}"))?;
    Ok(p)
}

impl PriorData {
    /// Sizes, bounds and finiteness, naming the first transition at fault.
    pub fn check(&self, fit: &Fit<'_>) -> Result<(), String> {
        let n = self.states.len();
        if self.controls.len() != n || self.next.len() != n {
            return Err(format!(
                "{n} states, {} controls and {} next states (they must pair up)",
                self.controls.len(),
                self.next.len()
            ));
        }
        if n > MAX_TRANSITIONS {
            return Err(format!("{n} transitions (at most {MAX_TRANSITIONS})"));
        }
        for i in 0..n {
            let (x, u, y) = (&self.states[i], &self.controls[i], &self.next[i]);
            if x.len() != fit.d || y.len() != fit.d || u.len() != fit.u {
                return Err(format!(
                    "transition {i} has {} + {} state entries and {} controls; this plant has {} and {}",
                    x.len(),
                    y.len(),
                    u.len(),
                    fit.d,
                    fit.u
                ));
            }
            if let Some(v) = x.iter().chain(y).chain(u).find(|v| !v.is_finite()) {
                return Err(format!("transition {i} holds {v}"));
            }
            for (k, v) in u.iter().enumerate() {
                let (lo, hi) = (fit.control_min[k], fit.control_max[k]);
                let slack = 1e-9 * lo.abs().max(hi.abs()).max(1.0);
                if *v < lo - slack || *v > hi + slack {
                    return Err(format!(
                        "transition {i}: control {k} is {v}, outside this plant's bounds [{lo}, {hi}]"
                    ));
                }
            }
        }
        Ok(())
    }

    /// The copy kept in a run folder, checked against the plant (None: the run has none).
    pub fn load(folder: &RunFolder, fit: &Fit<'_>) -> Result<Option<PriorData>> {
        let p = folder.dir.join(FILE);
        if !p.exists() {
            return Ok(None);
        }
        let s = read_own(&p, MAX_META_BYTES)?;
        let d: PriorData =
            serde_json::from_str(&s).with_context(|| format!("{} is damaged", p.display()))?;
        d.check(fit)
            .map_err(|m| anyhow::anyhow!("{}: {m}", p.display()))?;
        Ok(Some(d))
    }

    /// The indices of the prior transitions no transition of `own` (states, controls) starts
    /// within `radius` of, in the metric `scale` (per state entry) and `half_range` (per control).
    pub fn unvisited(
        &self,
        own: &[(&[f64], &[f64])],
        scale: &[f64],
        half_range: &[f64],
        radius: f64,
    ) -> Vec<usize> {
        let r2 = radius * radius;
        (0..self.states.len())
            .filter(|&i| {
                !own.iter().any(|(x, u)| {
                    let dx: f64 = x
                        .iter()
                        .zip(&self.states[i])
                        .zip(scale)
                        .map(|((a, b), s)| ((a - b) / s).powi(2))
                        .sum();
                    let du: f64 = u
                        .iter()
                        .zip(&self.controls[i])
                        .zip(half_range)
                        .map(|((a, b), s)| ((a - b) / s).powi(2))
                        .sum();
                    dx + du <= r2
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data() -> PriorData {
        PriorData {
            sources: vec![],
            states: vec![vec![0.0, 0.0], vec![1.0, 0.5], vec![2.0, 1.0]],
            controls: vec![vec![0.0], vec![1.0], vec![-1.0]],
            next: vec![vec![0.0, 0.1], vec![1.05, 0.6], vec![2.1, 0.9]],
        }
    }

    fn fit() -> Fit<'static> {
        Fit {
            d: 2,
            u: 1,
            control_min: &[-2.0],
            control_max: &[2.0],
            dt: 0.1,
        }
    }

    #[test]
    fn checks_name_the_transition_at_fault() {
        assert!(data().check(&fit()).is_ok());
        let mut d = data();
        d.controls[1] = vec![3.0];
        let e = d.check(&fit()).unwrap_err();
        assert!(e.contains("transition 1") && e.contains("[-2, 2]"), "{e}");
        let mut d = data();
        d.next[2] = vec![1.0];
        assert!(d.check(&fit()).unwrap_err().contains("transition 2"));
        let mut d = data();
        d.states[0][1] = f64::NAN;
        assert!(d.check(&fit()).unwrap_err().contains("NaN"));
        let mut d = data();
        d.next.pop();
        assert!(d.check(&fit()).unwrap_err().contains("pair up"));
    }

    #[test]
    fn own_data_pushes_prior_data_out_where_it_lies() {
        let d = data();
        let (scale, half) = ([0.5, 0.5], [2.0]);
        assert_eq!(d.unvisited(&[], &scale, &half, 0.5), vec![0, 1, 2]);
        // a transition of its own at (1.1, 0.5) under 1.2: 0.2 + 0.1 away from prior 1
        let own: Vec<(&[f64], &[f64])> = vec![(&[1.1, 0.5], &[1.2])];
        assert_eq!(d.unvisited(&own, &scale, &half, 0.5), vec![0, 2]);
        // the same state under the opposite control is elsewhere in the model's input space
        let own: Vec<(&[f64], &[f64])> = vec![(&[1.1, 0.5], &[-1.0])];
        assert_eq!(d.unvisited(&own, &scale, &half, 0.5), vec![0, 1, 2]);
    }
}
