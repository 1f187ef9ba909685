//! Figures of a run, each as SVG and PNG in the run folder's `figures/`. For any plant:
//! `cost` (actual and predicted cost per episode), `states` (every state entry and the control
//! over time, every episode, with the target region and the last learning episode's predicted
//! mean ± 2 std) and `episode-NNN` (each learning episode's states and control next to what the
//! model predicted for it, SVG only). For a plant whose declared linear model has the
//! double-integrator form also the study's Figs. 3–4 (`optimum`).

mod generic;
mod optimum;

use super::Study;
use super::episode::Episode;
use anyhow::{Result, anyhow};
use plotters::prelude::*;
use std::sync::Once;

const FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");

pub(crate) fn fonts() -> Result<()> {
    static ONCE: Once = Once::new();
    let mut err = None;
    ONCE.call_once(|| {
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            err = Some(anyhow!("the embedded font is invalid"));
        }
    });
    err.map_or(Ok(()), Err)
}

pub(crate) fn e<T: std::fmt::Debug>(x: T) -> anyhow::Error {
    anyhow!("drawing failed: {x:?}")
}

pub(crate) fn range(vals: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let w = (hi - lo).max(1e-9);
    (lo - pad * w, hi + pad * w)
}

pub(crate) fn color(i: usize, n: usize) -> RGBColor {
    let t = if n <= 1 {
        1.0
    } else {
        i as f64 / (n - 1) as f64
    };
    // light blue (early) to dark red (late)
    RGBColor(
        (40.0 + 200.0 * t) as u8,
        (120.0 - 90.0 * t) as u8,
        (220.0 - 180.0 * t) as u8,
    )
}

/// The episode's noise-free states if the plant reports them, else the observed ones.
pub(crate) fn states(e: &Episode) -> &Vec<Vec<f64>> {
    e.truth.as_ref().unwrap_or(&e.states)
}

/// Draw one figure as SVG and PNG.
#[macro_export]
#[doc(hidden)]
macro_rules! draw_both {
    ($dir:expr, $name:expr, $size:expr, $d:expr, $f:path) => {{
        let p = $dir.join(format!("{}.svg", $name));
        $f(
            plotters::prelude::SVGBackend::new(&p, $size).into_drawing_area(),
            $d,
        )?;
        let p = $dir.join(format!("{}.png", $name));
        $f(
            plotters::prelude::BitMapBackend::new(&p, $size).into_drawing_area(),
            $d,
        )?;
    }};
}

/// Draw every figure into the run folder (`figures/`).
pub fn write_all(study: &Study) -> Result<()> {
    fonts()?;
    // drawn into a private folder, then renamed into `figures/`: a link planted there is
    // replaced, never written through, and no reader sees half a figure
    let staged = pilco_files::Staged::new(&study.folder.dir.join("figures"))?;
    let dir = staged.path().to_path_buf();
    generic::write(study, &dir)?;
    // the motion next to the optimum: for a plant whose declared model has the
    // double-integrator form (two states, one control)
    if let Some(o) = study.optimum.as_ref().filter(|o| o.params.is_some()) {
        optimum::write(study, o, &dir)?;
    }
    staged.commit()?;
    Ok(())
}
