//! The policy search's progress (an [`Observer`] of the minimisation): episode, what is being
//! searched, iterations out of the limit and the best J so far — as a bar on the terminal (only
//! there and when not quiet; cleared when the search ends) and in the run folder's
//! `progress.json` (at most every half second and at the end), where `pilco-host watch` reads
//! it, from this process or another.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pilco_core::optim::Observer;
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The progress file's name in the run folder.
pub const PROGRESS_FILE: &str = "progress.json";

/// One search's bar (hidden when `shown` is false).
pub(super) struct SearchProgress {
    bar: ProgressBar,
    label: String,
    episode: u32,
    max_iters: usize,
    /// The run folder's progress file, and when it was last written.
    file: Option<(PathBuf, Option<Instant>)>,
    last: (usize, f64),
}

impl SearchProgress {
    pub fn new(
        shown: bool,
        episode: u32,
        label: &str,
        max_iters: usize,
        file: Option<PathBuf>,
    ) -> Self {
        let bar = if shown {
            let bar = ProgressBar::with_draw_target(
                Some(max_iters.max(1) as u64),
                ProgressDrawTarget::stderr(),
            );
            bar.set_style(
                ProgressStyle::with_template(
                    "  episode {prefix}: {msg} [{bar:30}] iteration {pos:>3}/{len}",
                )
                .expect("a valid template")
                .progress_chars("#> "),
            );
            bar.set_prefix(format!("{episode:>3}"));
            bar.set_message(label.to_string());
            bar
        } else {
            ProgressBar::hidden()
        };
        SearchProgress {
            bar,
            label: label.to_string(),
            episode,
            max_iters,
            file: file.map(|f| (f, None)),
            last: (0, f64::NAN),
        }
    }

    /// Write the progress file (a temporary file renamed over it: a reader sees the old or the
    /// new one whole). Progress is a convenience: a failed write is ignored.
    fn write(&mut self, done: bool) {
        let Some((path, when)) = &mut self.file else {
            return;
        };
        let now = Instant::now();
        if !done && when.is_some_and(|t| now.duration_since(t) < Duration::from_millis(500)) {
            return;
        }
        *when = Some(now);
        let unix_ms = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_millis() as u64);
        let (iter, j) = self.last;
        let text = serde_json::json!({
            "episode": self.episode,
            "search": self.label,
            "iteration": iter,
            "max_iterations": self.max_iters,
            "j": if j.is_finite() { Some(j) } else { None },
            "done": done,
            "unix_ms": unix_ms,
        })
        .to_string();
        let tmp = path.with_extension("json.tmp");
        if std::fs::write(&tmp, text).is_ok() {
            let _ = std::fs::rename(&tmp, &*path);
        }
    }
}

impl Observer for SearchProgress {
    fn iteration(&mut self, iter: usize, f: f64) {
        self.bar.set_position(iter as u64);
        self.bar.set_message(format!("{} J = {f:.4}", self.label));
        self.last = (iter, f);
        self.write(false);
    }
}

impl Drop for SearchProgress {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
        self.write(true);
    }
}
