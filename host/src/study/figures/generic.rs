//! The figures every run gets, whatever the plant: cost per episode, every state entry and the
//! control over time, and per learning episode the prediction next to what happened.

use super::{color, e, range, states};
use crate::study::Study;
use crate::study::episode::Episode;
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

/// What the generic figures show.
struct Data<'a> {
    episodes: &'a [Episode],
    /// "name [unit]" of every state entry, then of every control.
    state_names: Vec<String>,
    control_names: Vec<String>,
    target: Vec<f64>,
    tol: Vec<f64>,
    /// Per state entry, the bounds of the limit in force on it (drawn red, dashed).
    limits: Vec<(Option<f64>, Option<f64>)>,
}

fn label(name: &str, unit: &str) -> String {
    if unit.is_empty() {
        name.to_string()
    } else {
        format!("{name} [{unit}]")
    }
}

fn cost_chart<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, d: &Data) -> Result<()> {
    root.fill(&WHITE).map_err(e)?;
    let n = d.episodes.len();
    let preds: Vec<(f64, f64)> = d
        .episodes
        .iter()
        .filter_map(|ep| ep.learned.as_ref().map(|l| (ep.index as f64, l.j_final)))
        .collect();
    let (lo, hi) = range(
        d.episodes
            .iter()
            .map(|ep| ep.cost)
            .chain(preds.iter().map(|p| p.1)),
        0.08,
    );
    let mut c = ChartBuilder::on(&root)
        .caption("Cost per episode", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), lo.min(0.0)..hi)
        .map_err(e)?;
    // one tick per episode (at most 20), labelled as whole numbers
    let step = n.div_ceil(20).max(1);
    c.configure_mesh()
        .x_desc("episode")
        .y_desc("cost  Σ γ^t c(x_t), t = 1..H")
        .x_labels(n.div_ceil(step) + 1)
        .x_label_formatter(&|x| {
            if (x - x.round()).abs() < 1e-9 && x.round() >= 0.0 {
                format!("{}", x.round() as i64)
            } else {
                String::new()
            }
        })
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(e)?;
    let actual: Vec<(f64, f64)> = d
        .episodes
        .iter()
        .map(|ep| (ep.index as f64, ep.cost))
        .collect();
    c.draw_series(LineSeries::new(actual.clone(), BLUE.stroke_width(2)))
        .map_err(e)?
        .label("actual (executed)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    c.draw_series(actual.iter().map(|p| Circle::new(*p, 4, BLUE.filled())))
        .map_err(e)?;
    c.draw_series(LineSeries::new(preds.clone(), RED.stroke_width(2)))
        .map_err(e)?
        .label("predicted by the model")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
    c.draw_series(
        preds
            .iter()
            .map(|p| TriangleMarker::new(*p, 5, RED.filled())),
    )
    .map_err(e)?;
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// One panel: entry `k` over time for `eps` (colours early to late), the target ± tolerance
/// for a state entry, and the predicted mean ± 2 std of `pred_of` if given.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    d: &Data,
    eps: &[&Episode],
    k: usize,
    pred_of: Option<&Episode>,
) -> Result<()> {
    let nd = d.state_names.len();
    let is_state = k < nd;
    let value = |ep: &Episode| -> Vec<(f64, f64)> {
        if is_state {
            states(ep)
                .iter()
                .enumerate()
                .map(|(t, x)| (t as f64 * ep.dt, x[k]))
                .collect()
        } else {
            // zero-order hold: a staircase
            ep.controls
                .iter()
                .enumerate()
                .flat_map(|(t, u)| {
                    [
                        (t as f64 * ep.dt, u[k - nd]),
                        ((t + 1) as f64 * ep.dt, u[k - nd]),
                    ]
                })
                .collect()
        }
    };
    let band: Vec<(f64, f64, f64)> = match (is_state, pred_of.and_then(|p| p.learned.as_ref())) {
        (true, Some(l)) => l
            .predicted_mean
            .iter()
            .zip(&l.predicted_var)
            .enumerate()
            .map(|(t, (m, v))| {
                let sd = 2.0 * v[k].max(0.0).sqrt();
                (
                    t as f64 * pred_of.map(|p| p.dt).unwrap_or(0.1),
                    m[k] - sd,
                    m[k] + sd,
                )
            })
            .collect(),
        _ => Vec::new(),
    };
    let tmax = eps
        .iter()
        .map(|ep| ep.dt * ep.controls.len().max(1) as f64)
        .fold(0.1, f64::max);
    let mut vals: Vec<f64> = eps
        .iter()
        .flat_map(|ep| value(ep).into_iter().map(|p| p.1))
        .collect();
    vals.extend(band.iter().flat_map(|b| [b.1, b.2]));
    if is_state {
        vals.push(d.target[k]);
        // a limit near the data is in view (one far beyond it would squash the plot)
        let (lo0, hi0) = range(vals.iter().copied(), 0.0);
        let span = (hi0 - lo0).max(1e-9);
        let (a, b) = d.limits[k];
        vals.extend(
            [a, b]
                .into_iter()
                .flatten()
                .filter(|x| *x > lo0 - span && *x < hi0 + span),
        );
    }
    let (lo, hi) = range(vals.into_iter(), 0.06);
    let name = if is_state {
        &d.state_names[k]
    } else {
        &d.control_names[k - nd]
    };
    let mut c = ChartBuilder::on(area)
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..tmax, lo..hi)
        .map_err(e)?;
    c.configure_mesh()
        .x_desc("time [s]")
        .y_desc(name.as_str())
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(e)?;
    if is_state {
        let (t0, t1) = (d.target[k] - d.tol[k], d.target[k] + d.tol[k]);
        c.draw_series(std::iter::once(Rectangle::new(
            [(0.0, t0.max(lo)), (tmax, t1.min(hi))],
            GREEN.mix(0.15).filled(),
        )))
        .map_err(e)?;
        c.draw_series(LineSeries::new(
            vec![(0.0, d.target[k]), (tmax, d.target[k])],
            GREEN.mix(0.8).stroke_width(1),
        ))
        .map_err(e)?;
        let (a, b) = d.limits[k];
        for y in [a, b]
            .into_iter()
            .flatten()
            .filter(|y| *y >= lo && *y <= hi)
        {
            c.draw_series(DashedLineSeries::new(
                vec![(0.0, y), (tmax, y)],
                6,
                4,
                RED.mix(0.9).stroke_width(2),
            ))
            .map_err(e)?;
        }
    }
    if !band.is_empty() {
        let poly: Vec<(f64, f64)> = band
            .iter()
            .map(|b| (b.0, b.2))
            .chain(band.iter().rev().map(|b| (b.0, b.1)))
            .collect();
        c.draw_series(std::iter::once(Polygon::new(
            poly,
            BLACK.mix(0.12).filled(),
        )))
        .map_err(e)?;
        c.draw_series(DashedLineSeries::new(
            band.iter().map(|b| (b.0, 0.5 * (b.1 + b.2))),
            5,
            3,
            BLACK.stroke_width(2),
        ))
        .map_err(e)?;
    }
    let n = eps.len();
    for (i, ep) in eps.iter().enumerate() {
        let col = if n == 1 { BLUE } else { color(i, n) };
        c.draw_series(LineSeries::new(value(ep), col.stroke_width(2)))
            .map_err(e)?;
    }
    Ok(())
}

fn states_chart<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, d: &Data) -> Result<()> {
    root.fill(&WHITE).map_err(e)?;
    let last = d.episodes.iter().rev().find(|ep| ep.learned.is_some());
    let area = root
        .titled(
            "Every episode (blue: early, red: late); target region green; limits red dashed; the last learning episode's prediction, mean (dashed) ± 2 std (grey)",
            ("sans-serif", 16),
        )
        .map_err(e)?;
    let rows = d.state_names.len() + d.control_names.len();
    let panels = area.split_evenly((rows, 1));
    let eps: Vec<&Episode> = d.episodes.iter().collect();
    for (k, p) in panels.iter().enumerate() {
        panel(p, d, &eps, k, last)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

fn episode_chart<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    d: &(&Data, &Episode),
) -> Result<()> {
    let (d, ep) = *d;
    root.fill(&WHITE).map_err(e)?;
    let area = root
        .titled(
            &format!(
                "Episode {}: actual (blue), predicted mean (dashed) ± 2 std (grey), target region (green); cost {:.3}, predicted {:.3}",
                ep.index,
                ep.cost,
                ep.learned.as_ref().map(|l| l.j_final).unwrap_or(f64::NAN)
            ),
            ("sans-serif", 16),
        )
        .map_err(e)?;
    let rows = d.state_names.len() + d.control_names.len();
    let panels = area.split_evenly((rows, 1));
    for (k, p) in panels.iter().enumerate() {
        panel(p, d, &[ep], k, Some(ep))?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Draw the generic figures of `study` into `dir`.
pub fn write(study: &Study, dir: &std::path::Path) -> Result<()> {
    let d = Data {
        episodes: &study.episodes,
        state_names: study
            .info
            .state
            .iter()
            .map(|v| label(&v.name, &v.unit))
            .collect(),
        control_names: study
            .info
            .control
            .iter()
            .map(|v| label(&v.name, &v.unit))
            .collect(),
        target: study.task.target.clone(),
        tol: study.tolerance.clone(),
        limits: (0..study.task.target.len())
            .map(|k| {
                study
                    .limits
                    .iter()
                    .find(|l| l.limit.entry == k)
                    .map_or((None, None), |l| (l.limit.lower, l.limit.upper))
            })
            .collect(),
    };
    crate::draw_both!(dir, "cost", (900, 560), &d, cost_chart);
    let rows = d.state_names.len() + d.control_names.len();
    crate::draw_both!(
        dir,
        "states",
        (1000, 220 * rows as u32 + 40),
        &d,
        states_chart
    );
    for ep in study.episodes.iter().filter(|ep| ep.learned.is_some()) {
        let p = dir.join(format!("episode-{:03}.svg", ep.index));
        episode_chart(
            SVGBackend::new(&p, (1000, 200 * rows as u32 + 40)).into_drawing_area(),
            &(&d, ep),
        )?;
    }
    Ok(())
}
