//! The page of a sweep folder: the bar, one row per run with its settle step in each learning
//! episode (`results.json`), and the sweep's settle figure.

use super::html::{cell, esc, figure, table};
use super::run::read_json;
use anyhow::{Context, Result};
use std::fmt::Write;
use std::path::Path;

/// The body of a sweep's page.
pub fn body(dir: &Path) -> Result<String> {
    let path = dir.join("results.json");
    let results = read_json(&path)?.with_context(|| format!("{} is missing", path.display()))?;
    let runs = results["runs"]
        .as_array()
        .with_context(|| format!("{} has no `runs` list", path.display()))?;
    let episodes = runs
        .iter()
        .filter_map(|r| r["episodes"].as_array())
        .flat_map(|eps| eps.iter().filter_map(|e| e["learning_episode"].as_u64()))
        .max()
        .unwrap_or(0);
    let bar = &results["bar"];
    let mut head: Vec<String> = vec!["run".into(), "seed".into(), "status".into()];
    head.extend((1..=episodes).map(|k| format!("ep {k}")));
    let rows: Vec<Vec<String>> = runs
        .iter()
        .map(|r| {
            let mut row = vec![
                cell(&r["label"], 0),
                cell(&r["seed"], 0),
                cell(&r["status"], 0),
            ];
            let eps = r["episodes"].as_array().map_or(&[][..], |v| v.as_slice());
            for k in 1..=episodes {
                let e = eps
                    .iter()
                    .find(|e| e["learning_episode"].as_u64() == Some(k));
                row.push(e.map_or(String::new(), |e| cell(&e["settle_step"], 0)));
            }
            row
        })
        .collect();
    let head: Vec<&str> = head.iter().map(String::as_str).collect();
    let name = dir
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let mut b = format!(
        "<h1>sweep — {}</h1>\n<p class=\"meta\">{} runs · bar: settle within {} steps by learning episode {}{}</p>\n",
        esc(&name),
        runs.len(),
        cell(&bar["settle_within"], 0),
        cell(&bar["by_episode"], 0),
        if bar["no_violations"].as_bool() == Some(true) {
            ", with no step outside the limits"
        } else {
            ""
        }
    );
    b.push_str("<h2>Settle step per learning episode</h2>\n");
    b.push_str(&table("settle", &head, &rows));
    if let Ok(bytes) = std::fs::read(dir.join("settle.svg")) {
        b.push_str(&figure(
            "settle.svg",
            &bytes,
            "settle step per learning episode, every run",
        ));
    }
    if let Ok(csv) = std::fs::read_to_string(dir.join("results.csv")) {
        let _ = writeln!(
            b,
            "<h2>results.csv</h2>\n<details><summary>the sweep's table as CSV</summary><pre>{}</pre></details>",
            esc(&csv)
        );
    }
    Ok(b)
}
