//! `pilco-host report RUN`: one self-contained HTML page of a run folder (or a sweep folder)
//! written into it as `report.html` — no network at view time. The live page of `watch`
//! (`live.rs`) is the same page with a script that keeps it current.

pub mod html;
pub mod live;
pub mod run;
pub mod sweep;

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// The page of `dir`: a sweep's when it holds `results.json`, else a run's. `live` adds the
/// live page's progress line and script.
pub fn page(dir: &Path, live: bool) -> Result<String> {
    if !dir.is_dir() {
        anyhow::bail!("{} is not a folder", dir.display());
    }
    let script = if live { live::SCRIPT } else { "" };
    if dir.join("results.json").is_file() {
        let body = sweep::body(dir)?;
        return Ok(html::page("pilco-host sweep", &body, script));
    }
    let files = run::RunFiles::read(dir)?;
    let body = run::body(dir, &files, live)?;
    let title = format!(
        "pilco-host: {}",
        files.run["plant"]["name"].as_str().unwrap_or("run")
    );
    Ok(html::page(&title, &body, script))
}

/// Write `dir/report.html` (atomically) and return its path.
pub fn write(dir: &Path) -> Result<PathBuf> {
    let text = page(dir, false)?;
    let out = dir.join("report.html");
    pilco_files::write_atomic(&out, text.as_bytes())
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(out)
}
