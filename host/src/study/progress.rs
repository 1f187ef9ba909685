//! The policy search's progress bar on the terminal (an [`Observer`] of the minimisation):
//! episode, what is being searched, iterations out of the limit and the best J so far. Drawn
//! only on a terminal and when not quiet; cleared when the search ends.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use pilco_core::optim::Observer;

/// One search's bar (hidden when `shown` is false).
pub(super) struct SearchProgress {
    bar: ProgressBar,
    label: String,
}

impl SearchProgress {
    pub fn new(shown: bool, episode: u32, label: &str, max_iters: usize) -> Self {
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
        }
    }
}

impl Observer for SearchProgress {
    fn iteration(&mut self, iter: usize, f: f64) {
        self.bar.set_position(iter as u64);
        self.bar.set_message(format!("{} J = {f:.4}", self.label));
    }
}

impl Drop for SearchProgress {
    fn drop(&mut self) {
        self.bar.finish_and_clear();
    }
}
