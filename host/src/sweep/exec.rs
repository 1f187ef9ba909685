//! Executing a sweep's runs: each as its own `pilco-host run` process (or `resume`, for a run
//! folder left unfinished), up to `jobs` at a time, output to the run's log file.

use super::{Layout, Run};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// The plugins every run of the sweep uses (absolute paths, so the commands run anywhere).
#[derive(Clone, Debug)]
pub struct Plugins {
    pub plant: PathBuf,
    pub policy: PathBuf,
    pub cost: PathBuf,
}

/// What happened to a run.
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    /// Its run folder was complete already.
    Finished,
    /// Ran (or resumed) now and completed.
    Done { seconds: f64 },
    /// The process failed: its exit code and the last line of its log.
    Failed { code: Option<i32>, reason: String },
}

/// Whether `dir` holds a complete run (its summary says so).
pub fn complete(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v["complete"] == true)
}

/// The arguments of the `pilco-host` invocation for `run`: `run` for a new run folder,
/// `resume` for one that exists.
pub fn args(plugins: &Plugins, layout: &Layout, run: &Run, no_cache: bool) -> Vec<String> {
    let dir = layout.run_dir(run);
    let mut a: Vec<String> = if dir.join("run.json").exists() {
        vec!["resume".into(), dir.display().to_string()]
    } else {
        vec![
            "run".into(),
            "--plant".into(),
            plugins.plant.display().to_string(),
            "--policy".into(),
            plugins.policy.display().to_string(),
            "--cost".into(),
            plugins.cost.display().to_string(),
            "--config".into(),
            layout.config(run).display().to_string(),
            "--out".into(),
            dir.display().to_string(),
        ]
    };
    a.push("--quiet".into());
    if no_cache {
        a.push("--no-cache".into());
    }
    a
}

/// A shell-quoted command line.
pub fn shell_line(exe: &Path, args: &[String]) -> String {
    std::iter::once(exe.display().to_string())
        .chain(args.iter().cloned())
        .map(|s| {
            if !s.is_empty()
                && s.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "/._-=+:,@".contains(c))
            {
                s
            } else {
                format!("'{}'", s.replace('\'', "'\\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

fn last_line(log: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let line = text
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("(no output)");
    crate::plugin::pipe::sanitize(line, 300)
}

fn execute_one(
    exe: &Path,
    plugins: &Plugins,
    layout: &Layout,
    run: &Run,
    no_cache: bool,
) -> Status {
    let dir = layout.run_dir(run);
    if complete(&dir) {
        return Status::Finished;
    }
    let log_path = layout.log(run);
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path);
    let (out, err) = match log.and_then(|f| Ok((f.try_clone()?, f))) {
        Ok(p) => p,
        Err(e) => {
            return Status::Failed {
                code: None,
                reason: format!("cannot open {}: {e}", log_path.display()),
            };
        }
    };
    let t0 = Instant::now();
    let status = Command::new(exe)
        .args(args(plugins, layout, run, no_cache))
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .status();
    match status {
        Ok(s) if s.success() && complete(&dir) => Status::Done {
            seconds: t0.elapsed().as_secs_f64(),
        },
        Ok(s) => Status::Failed {
            code: s.code(),
            reason: last_line(&log_path),
        },
        Err(e) => Status::Failed {
            code: None,
            reason: format!("cannot start {}: {e}", exe.display()),
        },
    }
}

/// Execute `runs` with up to `jobs` processes at a time; `report(i, run, status)` is called as
/// each finishes. Returns the statuses in `runs` order.
pub fn execute(
    exe: &Path,
    plugins: &Plugins,
    layout: &Layout,
    runs: &[Run],
    jobs: usize,
    no_cache: bool,
    report: &(dyn Fn(usize, &Run, &Status) + Sync),
) -> Vec<Status> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Status>>> = Mutex::new(vec![None; runs.len()]);
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, runs.len().max(1)) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(run) = runs.get(i) else { break };
                    let st = execute_one(exe, plugins, layout, run, no_cache);
                    let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                    report(n, run, &st);
                    if let Ok(mut r) = results.lock() {
                        r[i] = Some(st);
                    }
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .map(|s| {
            s.unwrap_or(Status::Failed {
                code: None,
                reason: "not run".into(),
            })
        })
        .collect()
}
