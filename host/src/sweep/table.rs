//! The sweep's results: every run's per-episode steps to the target region, settle step and
//! cost from its `summary.json`, whether it meets the bar, and the fractions that do.
//! Written as `results.csv` (one row per run and episode) and `results.json`.

use super::exec::Status;
use super::{Layout, Run};
use anyhow::{Context, Result};
use serde::Serialize;
use serde_json::Value;

/// The bar: the run settles within `settle_within` steps (the settle step: in the target
/// region from then to the end) by learning episode `by_episode`, and stays within it in every
/// learning episode from then on.
#[derive(Clone, Debug, Serialize)]
pub struct Bar {
    /// Steps; `None`: each run's into-region discrete-time minimum + 1 when its plant declares
    /// a linear model (under its limits, when it has any), else no bar for that run.
    pub settle_within: Option<usize>,
    pub by_episode: u32,
    /// ... and, for that, an episode must not leave a limit in force (`--no-violations`).
    #[serde(default)]
    pub no_violations: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct EpisodeRow {
    pub index: u64,
    pub controller: String,
    /// Learning episode number (1, 2, ...) for episodes of the learned policy.
    pub learning_episode: Option<u32>,
    pub cost: Option<f64>,
    pub predicted_cost: Option<f64>,
    pub steps_to_target: Option<u64>,
    pub settle_step: Option<u64>,
    /// With limits in force: how many observations left one (noise-free where known).
    pub violations: Option<u64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct RunRow {
    pub label: String,
    pub seed: u64,
    /// The run's `--set` values.
    pub set: serde_json::Map<String, Value>,
    /// `finished`, `done` or `failed: ...`.
    pub status: String,
    pub episodes: Vec<EpisodeRow>,
    /// The bar's step count for this run, if any.
    pub bar_steps: Option<usize>,
    /// Settled within the bar by learning episode `by_episode`.
    pub meets_by: Option<bool>,
    /// ... and in every learning episode from `by_episode` on.
    pub stays: Option<bool>,
    pub wall_s: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Results {
    pub bar: Bar,
    pub runs: Vec<RunRow>,
    /// Runs with a bar, and of them how many meet it by the episode / stay within it.
    pub judged: usize,
    pub meet_by: usize,
    pub stay: usize,
}

fn json_value(v: &toml::Value) -> Value {
    serde_json::to_value(v).unwrap_or(Value::Null)
}

fn row(layout: &Layout, run: &Run, status: &Status, bar: &Bar) -> RunRow {
    let dir = layout.run_dir(run);
    let summary: Option<Value> = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let mut learning = 0u32;
    let episodes: Vec<EpisodeRow> = summary
        .as_ref()
        .and_then(|s| s["episodes"].as_array().cloned())
        .unwrap_or_default()
        .iter()
        .map(|e| {
            let controller = e["controller"].as_str().unwrap_or("").to_string();
            let learning_episode = (controller == "policy").then(|| {
                learning += 1;
                learning
            });
            EpisodeRow {
                index: e["index"].as_u64().unwrap_or(0),
                controller,
                learning_episode,
                cost: e["cost"].as_f64(),
                predicted_cost: e["predicted_cost"].as_f64(),
                steps_to_target: e["steps_to_target"].as_u64(),
                settle_step: e["settle_step"].as_u64(),
                violations: e["limit_exits"].as_array().map(|a| a.len() as u64),
            }
        })
        .collect();
    let bar_steps = bar.settle_within.or_else(|| {
        summary.as_ref().and_then(|s| {
            // under limits, the minimum that keeps them
            let o = &s["optimum"];
            o["limited_min_steps_region"]
                .as_u64()
                .or_else(|| o["discrete_min_steps_region"].as_u64())
                .map(|m| m as usize + 1)
        })
    });
    let within = |e: &EpisodeRow, n: usize| {
        e.settle_step.is_some_and(|s| s as usize <= n)
            && !(bar.no_violations && e.violations.is_some_and(|v| v > 0))
    };
    let learned: Vec<&EpisodeRow> = episodes
        .iter()
        .filter(|e| e.learning_episode.is_some())
        .collect();
    let (meets_by, stays) = match bar_steps {
        Some(n) if learned.len() >= bar.by_episode as usize => {
            let by = learned
                .iter()
                .filter(|e| e.learning_episode <= Some(bar.by_episode))
                .any(|e| within(e, n));
            let from = learned
                .iter()
                .filter(|e| e.learning_episode >= Some(bar.by_episode))
                .all(|e| within(e, n));
            (Some(by), Some(from))
        }
        _ => (None, None),
    };
    RunRow {
        label: run.label.clone(),
        seed: run.seed,
        set: run
            .set
            .iter()
            .map(|(k, v)| (k.clone(), json_value(v)))
            .collect(),
        status: match status {
            Status::Finished => "finished".into(),
            Status::Done { .. } => "done".into(),
            Status::Failed { code, reason } => format!(
                "failed (exit {}): {reason}",
                code.map(|c| c.to_string()).unwrap_or("-".into())
            ),
        },
        episodes,
        bar_steps,
        meets_by,
        stays,
        wall_s: summary.as_ref().and_then(|s| s["total_wall_s"].as_f64()),
    }
}

/// Collect the results of `runs` (with their statuses).
pub fn collect(layout: &Layout, runs: &[Run], statuses: &[Status], bar: Bar) -> Results {
    let rows: Vec<RunRow> = runs
        .iter()
        .zip(statuses)
        .map(|(r, s)| row(layout, r, s, &bar))
        .collect();
    let judged = rows.iter().filter(|r| r.meets_by.is_some()).count();
    let meet_by = rows.iter().filter(|r| r.meets_by == Some(true)).count();
    let stay = rows
        .iter()
        .filter(|r| r.meets_by == Some(true) && r.stays == Some(true))
        .count();
    Results {
        bar,
        runs: rows,
        judged,
        meet_by,
        stay,
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

impl Results {
    /// One row per run and episode.
    pub fn csv(&self) -> String {
        let keys: Vec<String> = self
            .runs
            .first()
            .map(|r| r.set.keys().cloned().collect())
            .unwrap_or_default();
        let mut out = String::from("label,seed");
        for k in &keys {
            out.push(',');
            out.push_str(&csv_field(k));
        }
        out.push_str(",status,episode,controller,learning_episode,cost,predicted_cost,steps_to_target,settle_step,violations\n");
        let opt = |v: Option<String>| v.unwrap_or_default();
        for r in &self.runs {
            let mut head = format!("{},{}", csv_field(&r.label), r.seed);
            for k in &keys {
                let v = match r.set.get(k) {
                    Some(Value::String(s)) => s.clone(),
                    Some(v) => v.to_string(),
                    None => String::new(),
                };
                head.push(',');
                head.push_str(&csv_field(&v));
            }
            head.push(',');
            head.push_str(&csv_field(&r.status));
            if r.episodes.is_empty() {
                out.push_str(&format!("{head},,,,,,,,\n"));
            }
            for e in &r.episodes {
                out.push_str(&format!(
                    "{head},{},{},{},{},{},{},{},{}\n",
                    e.index,
                    e.controller,
                    opt(e.learning_episode.map(|v| v.to_string())),
                    opt(e.cost.map(|v| format!("{v:.6}"))),
                    opt(e.predicted_cost.map(|v| format!("{v:.6}"))),
                    opt(e.steps_to_target.map(|v| v.to_string())),
                    opt(e.settle_step.map(|v| v.to_string())),
                    opt(e.violations.map(|v| v.to_string())),
                ));
            }
        }
        out
    }

    /// A one-paragraph account for the terminal.
    pub fn describe(&self) -> String {
        let failed = self
            .runs
            .iter()
            .filter(|r| r.status.starts_with("failed"))
            .count();
        let mut s = format!("{} runs", self.runs.len());
        if failed > 0 {
            s.push_str(&format!(", {failed} failed (see logs/)"));
        }
        if self.judged > 0 {
            let mut bar = match self.bar.settle_within {
                Some(n) => format!("within {n} steps"),
                None => "within the discrete-time minimum + 1".into(),
            };
            if self.bar.no_violations {
                bar.push_str(" without leaving a limit");
            }
            s.push_str(&format!(
                "; settled {bar} by learning episode {}: {} of {}; and in every later episode: {} of {}",
                self.bar.by_episode, self.meet_by, self.judged, self.stay, self.judged
            ));
        } else {
            s.push_str("; no bar (give --settle-within N to judge the runs)");
        }
        s
    }

    pub fn write(&self, layout: &Layout) -> Result<()> {
        let csv = layout.dir.join("results.csv");
        std::fs::write(&csv, self.csv()).with_context(|| format!("writing {}", csv.display()))?;
        let json = layout.dir.join("results.json");
        std::fs::write(&json, serde_json::to_string_pretty(self)?)
            .with_context(|| format!("writing {}", json.display()))?;
        Ok(())
    }
}
