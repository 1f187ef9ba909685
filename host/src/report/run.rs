//! The page of one run folder: what ran (plant, seed, status), the episode table, the figures,
//! the plugins with their hashes and versions, the timings and the configuration. Read from
//! the folder alone (`run.json`, `summary.json`, `config.toml`, `figures/`, `progress.json`), so
//! it works for a finished run, one still going in another process, and one resumed.

use super::html::{cell, esc, figure, table};
use anyhow::{Context, Result};
use serde_json::Value;
use std::fmt::Write;
use std::path::Path;

/// The figures every run has, then those of a plant with the double-integrator form, with
/// their captions (`study/figures`).
const FIGURES: [(&str, &str); 5] = [
    ("cost", "cost per episode: actual and predicted"),
    (
        "states",
        "every state entry and the control over time, each episode, with the target region and the last learning episode's prediction ± 2 std",
    ),
    ("best", "the best episode beside the analytic time optimum"),
    (
        "position",
        "position over time, each episode, with the time optimum",
    ),
    (
        "phase",
        "the phase plane: predicted mean ± 2 std and actual trajectories",
    ),
];

/// A JSON file of the run folder, or None when it is not there yet; an error names the file.
pub fn read_json(path: &Path) -> Result<Option<Value>> {
    match std::fs::read(path) {
        Ok(bytes) => serde_json::from_slice(&bytes)
            .map(Some)
            .with_context(|| format!("{} is not valid JSON", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

/// What a page is made of: the run's record and summary (absent before the first episode).
pub struct RunFiles {
    pub run: Value,
    pub summary: Option<Value>,
    pub progress: Option<Value>,
}

impl RunFiles {
    /// Read a run folder; an error says why it is not one.
    pub fn read(dir: &Path) -> Result<Self> {
        let run = read_json(&dir.join("run.json"))?.with_context(|| {
            format!(
                "{} is not a run folder (no run.json; a sweep folder has results.json)",
                dir.display()
            )
        })?;
        Ok(RunFiles {
            run,
            summary: read_json(&dir.join("summary.json"))?,
            // written while a search goes; a half-written one is skipped, not an error
            progress: read_json(&dir.join("progress.json")).ok().flatten(),
        })
    }

    pub fn episodes(&self) -> &[Value] {
        self.summary
            .as_ref()
            .and_then(|s| s["episodes"].as_array())
            .map_or(&[], |v| v.as_slice())
    }

    /// Episodes planned: the random ones plus the learning ones.
    pub fn planned(&self) -> Option<u64> {
        let c = &self.run["config"];
        Some(c["random-episodes"].as_u64()? + c["learning-episodes"].as_u64()?)
    }

    pub fn complete(&self) -> bool {
        self.summary
            .as_ref()
            .is_some_and(|s| s["complete"].as_bool() == Some(true))
    }

    /// One line on where the run is: complete, or episodes so far and the search going on.
    pub fn status(&self) -> String {
        let n = self.episodes().len();
        let of = self.planned().map_or(String::new(), |p| format!(" of {p}"));
        if self.complete() {
            return format!("complete: {n}{of} episodes");
        }
        let mut s = format!("in progress: {n}{of} episodes written");
        if let Some(p) = &self.progress {
            let _ = write!(
                s,
                "; episode {}: {} iteration {} of {}, J = {}",
                p["episode"],
                p["search"].as_str().unwrap_or("search"),
                p["iteration"],
                p["max_iterations"],
                p["j"].as_f64().map_or("–".into(), |j| format!("{j:.4}"))
            );
        }
        s
    }
}

/// The episode table's columns: (key in `summary.json`, heading, decimals, shown only when some
/// episode has a value — the limits', the halt's and the shield's columns appear for runs that
/// have them).
const COLUMNS: [(&str, &str, usize, bool); 11] = [
    ("index", "episode", 0, false),
    ("controller", "controller", 0, false),
    ("cost", "cost", 3, false),
    ("predicted_cost", "predicted cost", 3, false),
    ("steps_to_target", "first step in the region", 0, false),
    ("settle_step", "settle step", 0, false),
    (
        "max_predicted_violation",
        "largest predicted P(leave limits)",
        4,
        true,
    ),
    ("limit_exits", "steps outside the limits", 0, true),
    ("halted_from", "halted from step", 0, true),
    ("shielded", "controls the shield replaced", 0, true),
    ("wall_s", "wall (s)", 2, false),
];

/// The episode table: one row per episode written.
pub fn episode_table(files: &RunFiles) -> String {
    let eps = files.episodes();
    let cols: Vec<_> = COLUMNS
        .iter()
        .filter(|(key, _, _, optional)| !optional || eps.iter().any(|e| !e[*key].is_null()))
        .collect();
    let rows: Vec<Vec<String>> = eps
        .iter()
        .map(|e| {
            cols.iter()
                .map(|(key, _, d, _)| cell(&e[*key], *d))
                .collect()
        })
        .collect();
    let head: Vec<&str> = cols.iter().map(|c| c.1).collect();
    table("episodes", &head, &rows)
}

/// The figures in the folder, embedded: the run's own first, then each learning episode's
/// predicted-vs-actual figure (the latest open).
pub fn figures(dir: &Path) -> Result<String> {
    let fig = dir.join("figures");
    let mut s = String::new();
    for (name, caption) in FIGURES {
        let p = fig.join(format!("{name}.svg"));
        if let Ok(bytes) = std::fs::read(&p) {
            s.push_str(&figure(&format!("{name}.svg"), &bytes, caption));
        }
    }
    let mut eps: Vec<_> = match std::fs::read_dir(&fig) {
        Ok(rd) => rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("episode-") && n.ends_with(".svg"))
            })
            .collect(),
        Err(_) => Vec::new(),
    };
    eps.sort();
    for (k, p) in eps.iter().enumerate() {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("episode");
        let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
        let open = if k + 1 == eps.len() { " open" } else { "" };
        let _ = write!(
            s,
            "<details{open}><summary>{}: states and control against the model's prediction</summary>{}</details>\n",
            esc(name.trim_end_matches(".svg")),
            figure(name, &bytes, "actual (points) and predicted mean ± 2 std")
        );
    }
    if s.is_empty() {
        s.push_str("<p class=\"meta\">no figures yet (they are drawn as episodes end)</p>\n");
    }
    Ok(s)
}

/// The plugins the run used, with their hashes and versions.
pub fn plugins(files: &RunFiles) -> String {
    let rows: Vec<Vec<String>> = ["plant", "policy", "cost"]
        .iter()
        .filter(|r| files.run[**r].is_object())
        .map(|r| {
            let p = &files.run[*r];
            vec![
                esc(r),
                cell(&p["name"], 0),
                cell(&p["version"], 0),
                format!("<code>{}</code>", cell(&p["sha256"], 0)),
                cell(&p["path"], 0),
            ]
        })
        .collect();
    table(
        "plugins",
        &["role", "name", "version", "sha256", "file"],
        &rows,
    )
}

/// Where the time went (`summary.json` `timing`).
pub fn timing(files: &RunFiles) -> String {
    let Some(s) = &files.summary else {
        return "<p class=\"meta\">no episode yet</p>\n".into();
    };
    let mut rows = vec![vec!["total wall".to_string(), cell(&s["total_wall_s"], 2)]];
    if let Some(t) = s["timing"].as_object() {
        for (k, v) in t {
            rows.push(vec![
                esc(&k.trim_end_matches("_s").replace('_', " ")),
                cell(v, 2),
            ]);
        }
    }
    table("timing", &["part", "seconds"], &rows)
}

/// The body of a run's page (`live`: with the progress line the live page updates).
pub fn body(dir: &Path, files: &RunFiles, live: bool) -> Result<String> {
    let plant = files.run["plant"]["name"].as_str().unwrap_or("plant");
    let name = dir
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let mut b = format!(
        "<h1>{} — {}</h1>\n<p class=\"meta\">seed {} · pilco-host {} · contract {} · <span id=\"status\">{}</span></p>\n",
        esc(plant),
        esc(&name),
        cell(&files.run["config"]["seed"], 0),
        cell(&files.run["host_version"], 0),
        cell(&files.run["wit_package"], 0),
        esc(&files.status())
    );
    if live {
        b.push_str("<p id=\"progress\">waiting for the run…</p>\n");
    }
    if let Some(r) = files.summary.as_ref().map(|s| &s["target_region"]) {
        if r.is_object() {
            let _ = writeln!(
                b,
                "<p class=\"meta\">target {} ± {} (measured on the {} state)</p>",
                cell(&r["target"], 3),
                cell(&r["tolerance"], 3),
                cell(&r["measured_on"], 0)
            );
        }
    }
    b.push_str("<h2>Episodes</h2>\n");
    b.push_str(&episode_table(files));
    b.push_str("<h2>Figures</h2>\n");
    b.push_str(&figures(dir)?);
    b.push_str("<h2>Plugins</h2>\n");
    b.push_str(&plugins(files));
    b.push_str("<h2>Timing</h2>\n");
    b.push_str(&timing(files));
    b.push_str("<h2>Configuration</h2>\n");
    let config = std::fs::read_to_string(dir.join("config.toml"))
        .unwrap_or_else(|_| serde_json::to_string_pretty(&files.run["config"]).unwrap_or_default());
    let _ = writeln!(b, "<pre id=\"config\">{}</pre>", esc(&config));
    Ok(b)
}
