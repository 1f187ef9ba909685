//! The limits in force in a run: the plant's declared ones (`task.limits`) with the run
//! configuration's `[[limit]]` tables over them (by entry name; a table replaces the plant's
//! limit on the same entry or adds one), each with the probability of leaving it the learner
//! may accept per predicted step (`risk`, default `[constraints] risk`); and the
//! `[constraints]` section that tunes the constrained policy search.

use crate::plugin::declared::{DeclaredLimit, check_bounds};
use crate::plugin::task::Task;
use pilco_core::predict::StateLimit;
use serde::{Deserialize, Serialize};

/// One `[[limit]]` table.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct LimitConfig {
    /// The state entry, by the name the plant declares (`pilco-host inspect` lists them).
    pub entry: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper: Option<f64>,
    /// The probability of leaving it allowed at each predicted step, in (0, 0.5] (default:
    /// `[constraints] risk`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub risk: Option<f64>,
    /// A safety limit (default: false; the plant's own limit on the entry keeps its kind).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hard: Option<bool>,
}

/// `[constraints]`: the chance-constrained policy search (see `pilco_core::predict::limits`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct Constraints {
    /// Learn under the limits in force; false: ignore them in the search (they are still
    /// reported).
    pub enabled: bool,
    /// δ of a limit without its own `risk`: the probability of leaving it the learner may
    /// accept at each predicted step, in (0, 0.5]. 0.01: a limit is near for several steps
    /// of an episode, and with 0.05 per step the double integrator's speed passed its limit by
    /// more than 0.01 m/s in 3-9 % of the episodes of four seed sets, with 0.01 in 2-4 % of
    /// three (the history of BENCHMARKS.md, "Scales, risk and ρ under a speed limit").
    pub risk: f64,
    /// The penalty weight ρ each episode's search starts from (a hard limit's: the first
    /// episode's, ×10, and then the one its rounds reached), in (0, 1e6].
    pub rho: f64,
    /// Multiplier updates (extra searches) per episode while a constraint is violated, in
    /// 0..=10.
    pub rounds: usize,
    /// Keep the plant inside its hard limits while it runs (`study::shield`): a control after
    /// which the fitted linear model sees no way to stop before a hard limit is replaced by
    /// the one with the most room; the random episode starts with reflected pairs.
    pub shield: bool,
}

impl Default for Constraints {
    fn default() -> Self {
        Constraints {
            enabled: true,
            risk: 0.01,
            rho: 20.0,
            rounds: 2,
            shield: true,
        }
    }
}

fn risk_ok(key: &str, r: f64) -> Result<(), String> {
    if r.is_finite() && r > 0.0 && r <= 0.5 {
        Ok(())
    } else {
        Err(format!("{key} must be in (0, 0.5], got {r}"))
    }
}

impl Constraints {
    pub fn validate(&self) -> Result<(), String> {
        risk_ok("constraints.risk", self.risk)?;
        if !(self.rho.is_finite() && self.rho > 0.0 && self.rho <= 1e6) {
            return Err(format!(
                "constraints.rho must be in (0, 1e6], got {}",
                self.rho
            ));
        }
        if self.rounds > 10 {
            return Err(format!(
                "constraints.rounds must be in 0..=10, got {}",
                self.rounds
            ));
        }
        Ok(())
    }
}

/// The `[[limit]]` tables on their own: bounds and risk (the entry names are checked against
/// the plant by [`in_force`]).
pub fn validate(limits: &[LimitConfig]) -> Result<(), String> {
    if limits.len() > 64 {
        return Err(format!("{} [[limit]] tables (at most 64)", limits.len()));
    }
    for (i, l) in limits.iter().enumerate() {
        let what = format!("limit[{i}] (`{}`)", l.entry);
        check_bounds(&what, l.lower, l.upper)?;
        if let Some(r) = l.risk {
            risk_ok(&format!("{what}.risk"), r)?;
        }
    }
    Ok(())
}

/// A limit in force: where it comes from, its bounds and kind, and its δ.
#[derive(Clone, Debug, PartialEq)]
pub struct LimitInForce {
    pub limit: DeclaredLimit,
    pub risk: f64,
    /// The entry's name and unit (for reports).
    pub name: String,
    pub unit: String,
    /// `plant` (declared) or `config` (a `[[limit]]` table).
    pub source: &'static str,
}

impl LimitInForce {
    pub fn text(&self) -> String {
        format!(
            "{} (risk {}, from the {})",
            self.limit.text(&self.name, &self.unit),
            self.risk,
            self.source
        )
    }

    /// The core's form, for the search.
    pub fn state_limit(&self) -> StateLimit {
        StateLimit {
            entry: self.limit.entry,
            lower: self.limit.lower,
            upper: self.limit.upper,
            risk: self.risk,
        }
    }
}

/// The plant's limits with the configuration's over them; an entry name the plant does not
/// declare is an error naming the table and the plant's entries.
pub fn in_force(
    task: &Task,
    config: &[LimitConfig],
    c: &Constraints,
) -> Result<Vec<LimitInForce>, String> {
    let mut out: Vec<LimitInForce> = task
        .limits
        .iter()
        .map(|l| LimitInForce {
            limit: l.clone(),
            risk: c.risk,
            name: task.names[l.entry].clone(),
            unit: task.units[l.entry].clone(),
            source: "plant",
        })
        .collect();
    for (i, l) in config.iter().enumerate() {
        let Some(entry) = task.names.iter().position(|n| *n == l.entry) else {
            return Err(format!(
                "limit[{i}].entry: `{}` is not a state entry of the plant ({})",
                crate::plugin::pipe::sanitize(&l.entry, 60),
                task.names.join(", ")
            ));
        };
        if task.angle[entry] {
            return Err(format!(
                "limit[{i}].entry: `{}` is an angle; limits are on entries that are not",
                l.entry
            ));
        }
        if config[..i].iter().any(|o| o.entry == l.entry) {
            return Err(format!("limit[{i}]: a second [[limit]] on `{}`", l.entry));
        }
        let declared_hard = out
            .iter()
            .find(|x| x.limit.entry == entry)
            .map(|x| x.limit.hard);
        out.retain(|x| x.limit.entry != entry);
        out.push(LimitInForce {
            limit: DeclaredLimit {
                entry,
                lower: l.lower,
                upper: l.upper,
                hard: l.hard.or(declared_hard).unwrap_or(false),
            },
            risk: l.risk.unwrap_or(c.risk),
            name: task.names[entry].clone(),
            unit: task.units[entry].clone(),
            source: "configuration",
        });
    }
    out.sort_by_key(|x| x.limit.entry);
    // a limit the target itself leaves cannot be kept by reaching it
    if let Some(l) = out
        .iter()
        .find(|l| l.limit.outside(task.target[l.limit.entry]))
    {
        return Err(format!(
            "the limit {} (from the {}) excludes the target ({} = {}): widen the limit or move the target",
            l.limit.text(&l.name, &l.unit),
            l.source,
            l.name,
            task.target[l.limit.entry]
        ));
    }
    Ok(out)
}

/// The steps (0-based observation indices) at which `states` left any limit.
pub fn exits(limits: &[LimitInForce], states: &[Vec<f64>]) -> Vec<usize> {
    states
        .iter()
        .enumerate()
        .filter(|(_, x)| limits.iter().any(|l| l.limit.outside(x[l.limit.entry])))
        .map(|(t, _)| t)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task() -> Task {
        let mut t = Task::plain(vec![5.0, 0.0], vec![0.1, 0.3], 1);
        t.names = vec!["position".into(), "velocity".into()];
        t.units = vec!["m".into(), "m/s".into()];
        t.limits = vec![DeclaredLimit {
            entry: 0,
            lower: None,
            upper: Some(6.0),
            hard: true,
        }];
        t
    }

    #[test]
    fn the_configuration_adds_and_replaces_by_entry_name() {
        let c = Constraints::default();
        let cfg = vec![
            LimitConfig {
                entry: "velocity".into(),
                upper: Some(4.0),
                risk: Some(0.02),
                ..Default::default()
            },
            LimitConfig {
                entry: "position".into(),
                upper: Some(5.5),
                ..Default::default()
            },
        ];
        validate(&cfg).unwrap();
        let f = in_force(&task(), &cfg, &c).unwrap();
        assert_eq!(f.len(), 2);
        assert_eq!(f[0].limit.upper, Some(5.5));
        assert!(f[0].limit.hard, "a replaced limit keeps the plant's kind");
        assert_eq!((f[0].risk, f[1].risk), (0.01, 0.02));
        assert_eq!(
            f[1].text(),
            "velocity <= 4 m/s (risk 0.02, from the configuration)"
        );
        assert_eq!(
            exits(&f, &[vec![0.0, 3.0], vec![5.6, 1.0], vec![5.0, 4.5]]),
            vec![1, 2]
        );
    }

    #[test]
    fn bad_tables_are_refused_naming_the_key() {
        let c = Constraints::default();
        let bad = |l: LimitConfig| {
            validate(std::slice::from_ref(&l))
                .and_then(|()| in_force(&task(), &[l], &c).map(|_| ()))
                .unwrap_err()
        };
        let e = bad(LimitConfig {
            entry: "speed".into(),
            upper: Some(1.0),
            ..Default::default()
        });
        assert!(
            e.contains("limit[0].entry: `speed` is not a state entry")
                && e.contains("position, velocity"),
            "{e}"
        );
        let e = bad(LimitConfig {
            entry: "velocity".into(),
            lower: Some(2.0),
            upper: Some(1.0),
            ..Default::default()
        });
        assert!(
            e.contains("limit[0] (`velocity`): the bounds are not ordered"),
            "{e}"
        );
        let e = bad(LimitConfig {
            entry: "velocity".into(),
            upper: Some(1.0),
            risk: Some(0.7),
            ..Default::default()
        });
        assert!(
            e.contains("limit[0] (`velocity`).risk must be in (0, 0.5], got 0.7"),
            "{e}"
        );
        let e = bad(LimitConfig {
            entry: "velocity".into(),
            ..Default::default()
        });
        assert!(e.contains("give a lower or an upper bound"), "{e}");
        assert!(
            Constraints {
                risk: 0.0,
                ..c.clone()
            }
            .validate()
            .unwrap_err()
            .contains("constraints.risk")
        );
    }
}
