//! `settle.svg` / `settle.png`: the settle step of every learning episode, one line per run;
//! episodes that never settle are drawn on the top row ("never").

use super::table::Results;
use crate::study::figures::{color, e, fonts};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

fn chart<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, r: &Results) -> Result<()> {
    root.fill(&WHITE).map_err(e)?;
    let eps = r
        .runs
        .iter()
        .flat_map(|run| run.episodes.iter().filter_map(|e| e.learning_episode))
        .max()
        .unwrap_or(1);
    let top = r
        .runs
        .iter()
        .flat_map(|run| run.episodes.iter().filter_map(|e| e.settle_step))
        .max()
        .unwrap_or(10) as f64;
    let never = top + 2.0;
    let mut c = ChartBuilder::on(&root)
        .caption(
            format!("Settle step per learning episode, {} runs", r.runs.len()),
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5..(eps as f64 + 0.5), 0.0..(never + 1.0))
        .map_err(e)?;
    c.configure_mesh()
        .x_desc("learning episode")
        .y_desc("settle step (top row: never)")
        .x_labels((eps as usize).min(20) + 1)
        .x_label_formatter(&|x| {
            if (x - x.round()).abs() < 1e-9 && x.round() >= 1.0 {
                format!("{}", x.round() as i64)
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|y| {
            if (y - never).abs() < 0.5 {
                "never".into()
            } else {
                format!("{}", y.round() as i64)
            }
        })
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(e)?;
    let n = r.runs.len();
    for (i, run) in r.runs.iter().enumerate() {
        let pts: Vec<(f64, f64)> = run
            .episodes
            .iter()
            .filter_map(|ep| {
                ep.learning_episode
                    .map(|k| (k as f64, ep.settle_step.map(|s| s as f64).unwrap_or(never)))
            })
            .collect();
        let col = color(i, n);
        c.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
            .map_err(e)?;
        c.draw_series(pts.iter().map(|p| Circle::new(*p, 3, col.filled())))
            .map_err(e)?;
    }
    if let Some(n) = r.runs.iter().find_map(|run| run.bar_steps) {
        c.draw_series(LineSeries::new(
            vec![(0.5, n as f64), (eps as f64 + 0.5, n as f64)],
            BLACK.mix(0.5).stroke_width(1),
        ))
        .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Write `settle.svg` and `settle.png` into `dir`.
pub fn write(dir: &std::path::Path, r: &Results) -> Result<()> {
    fonts()?;
    crate::draw_both!(dir, "settle", (900, 560), r, chart);
    Ok(())
}
