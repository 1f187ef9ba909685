//! What a recorded episode must be to be learned from: the run's plant (dimensions, control
//! bounds, time step), the run's seed and horizon, consistent lengths, finite numbers. `resume`
//! checks every episode file with this before it learns from it; the error names the field.

use super::episode::Episode;

/// What the run's episodes must fit.
pub struct EpisodeShape<'a> {
    /// State dimension D and control dimension U.
    pub d: usize,
    pub u: usize,
    pub control_min: &'a [f64],
    pub control_max: &'a [f64],
    /// The plant's time step (s).
    pub dt: f64,
    /// Steps of an episode.
    pub horizon: usize,
    /// The run's seed (each episode records the seed its plant was reset with).
    pub seed: u64,
    /// The policy's parameter count.
    pub policy_params: usize,
}

fn rows(what: &str, rows: &[Vec<f64>], n: usize, width: usize) -> Result<(), String> {
    if rows.len() != n {
        return Err(format!("`{what}` has {} rows, expected {n}", rows.len()));
    }
    match rows.iter().position(|r| r.len() != width) {
        Some(t) => Err(format!(
            "`{what}[{t}]` has {} entries, expected {width}",
            rows[t].len()
        )),
        None => Ok(()),
    }
}

fn length(what: &str, got: usize, expected: usize) -> Result<(), String> {
    if got == expected {
        Ok(())
    } else {
        Err(format!("`{what}` has {got} entries, expected {expected}"))
    }
}

impl EpisodeShape<'_> {
    /// Check one episode of the sequence (`index` its position).
    pub fn check(&self, ep: &Episode, index: usize) -> Result<(), String> {
        if ep.index as usize != index {
            return Err(format!("`index` is {}, expected {index}", ep.index));
        }
        if ep.seed != self.seed {
            return Err(format!(
                "`seed` is {}, the run's is {} (an episode of another run?)",
                ep.seed, self.seed
            ));
        }
        if ep.aborted.is_some() {
            return Err("`aborted` is set: an aborted episode belongs in aborted/".into());
        }
        if (ep.dt - self.dt).abs() > 1e-12 * self.dt.abs().max(1.0) {
            return Err(format!("`dt` is {}, the plant's is {}", ep.dt, self.dt));
        }
        let h = ep.controls.len();
        if h == 0 || h > self.horizon {
            return Err(format!(
                "`controls` has {h} rows; an episode has 1 to {} (the horizon)",
                self.horizon
            ));
        }
        rows("states", &ep.states, h + 1, self.d)?;
        rows("controls", &ep.controls, h, self.u)?;
        if let Some(t) = &ep.truth {
            rows("truth", t, h + 1, self.d)?;
        }
        length("times", ep.times.len(), h + 1)?;
        length("costs", ep.costs.len(), h + 1)?;
        length("stabilized", ep.stabilized.len(), h)?;
        ep.check_finite().map_err(|e| format!("`{e}`"))?;
        if let Some(w) = ep.shielded.windows(2).find(|w| w[1] <= w[0]) {
            return Err(format!(
                "`shielded` is not increasing: {} after {}",
                w[1], w[0]
            ));
        }
        if let Some(t) = ep.shielded.iter().find(|t| **t >= h) {
            return Err(format!(
                "`shielded` names step {t}; the episode has {h} controls"
            ));
        }
        if let Some(t) = ep.times.windows(2).position(|w| w[1] < w[0]) {
            return Err(format!(
                "`times` runs backwards at {}: {} after {}",
                t + 1,
                ep.times[t + 1],
                ep.times[t]
            ));
        }
        for (t, u) in ep.controls.iter().enumerate() {
            for (k, v) in u.iter().enumerate() {
                let (lo, hi) = (self.control_min[k], self.control_max[k]);
                let slack = 1e-9 * lo.abs().max(hi.abs()).max(1.0);
                if *v < lo - slack || *v > hi + slack {
                    return Err(format!(
                        "`controls[{t}][{k}]` is {v}, outside the plant's bounds [{lo}, {hi}]"
                    ));
                }
            }
        }
        for (what, s) in [
            ("steps_to_target", ep.steps_to_target),
            ("settle_step", ep.settle_step),
            ("halted_from", ep.halted_from),
        ] {
            if let Some(s) = s
                && s > h
            {
                return Err(format!("`{what}` is {s}, past the episode's last step {h}"));
            }
        }
        if let Some(l) = &ep.learned {
            if l.policy_params.len() != self.policy_params {
                return Err(format!(
                    "`learned.policy_params` has {} entries, the policy has {} parameters",
                    l.policy_params.len(),
                    self.policy_params
                ));
            }
            if l.predicted_mean.len() > self.horizon + 1
                || l.predicted_var.len() != l.predicted_mean.len()
            {
                return Err(format!(
                    "`learned.predicted_mean` / `predicted_var` have {} / {} rows; at most {} and as many",
                    l.predicted_mean.len(),
                    l.predicted_var.len(),
                    self.horizon + 1
                ));
            }
            let n = l.predicted_mean.len();
            rows("learned.predicted_mean", &l.predicted_mean, n, self.d)?;
            rows("learned.predicted_var", &l.predicted_var, n, self.d)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::episode::Controller;

    fn episode() -> Episode {
        Episode {
            index: 2,
            controller: Controller::Random,
            seed: 7,
            dt: 0.1,
            states: vec![vec![0.0, 0.0]; 4],
            truth: Some(vec![vec![0.0, 0.0]; 4]),
            controls: vec![vec![1.0]; 3],
            stabilized: vec![false; 3],
            stabilizer_fit: None,
            shielded: vec![],
            times: vec![0.0, 0.1, 0.2, 0.3],
            costs: vec![1.0; 4],
            cost: 3.0,
            steps_to_target: None,
            settle_step: None,
            learned: None,
            rollout_seconds: 0.0,
            wall_seconds: 0.0,
            aborted: None,
            halted_from: None,
            limit_exits: None,
        }
    }

    const SHAPE: EpisodeShape<'static> = EpisodeShape {
        d: 2,
        u: 1,
        control_min: &[-4.0],
        control_max: &[4.0],
        dt: 0.1,
        horizon: 3,
        seed: 7,
        policy_params: 10,
    };

    fn refused(f: impl FnOnce(&mut Episode), needle: &str) {
        let mut e = episode();
        f(&mut e);
        let err = SHAPE.check(&e, 2).expect_err(needle);
        assert!(err.contains(needle), "`{needle}` not in: {err}");
    }

    #[test]
    fn a_sound_episode_passes() {
        SHAPE.check(&episode(), 2).unwrap();
    }

    #[test]
    fn tampered_episodes_are_refused_naming_the_field() {
        refused(
            |e| e.states[1] = vec![0.0],
            "`states[1]` has 1 entries, expected 2",
        );
        refused(
            |e| {
                e.controls.pop();
            },
            "`states` has 4 rows, expected 3",
        );
        refused(
            |e| e.controls[2] = vec![1e6],
            "`controls[2][0]` is 1000000, outside",
        );
        refused(
            |e| {
                e.states.extend(vec![vec![0.0, 0.0]; 3_000]);
                e.controls.extend(vec![vec![0.0]; 3_000]);
            },
            "1 to 3 (the horizon)",
        );
        refused(|e| e.seed = 8, "`seed` is 8, the run's is 7");
        refused(|e| e.index = 3, "`index` is 3, expected 2");
        refused(|e| e.dt = 0.2, "`dt` is 0.2");
        refused(|e| e.times[2] = 0.05, "`times` runs backwards at 2");
        refused(|e| e.costs[0] = f64::INFINITY, "`costs[0] is inf`");
        refused(
            |e| {
                e.truth.as_mut().unwrap().pop();
            },
            "`truth` has 3 rows",
        );
        refused(
            |e| {
                e.stabilized.pop();
            },
            "`stabilized` has 2 entries",
        );
        refused(|e| e.settle_step = Some(9), "`settle_step` is 9");
        refused(
            |e| {
                e.aborted = Some(crate::study::episode::Aborted {
                    step: 1,
                    error: "x".into(),
                })
            },
            "belongs in aborted/",
        );
    }
}
