//! The study's Figs. 3–4 for a plant whose declared linear model has the double-integrator form
//! (one input, two states, rest to rest; with a spring, without the continuous optimum):
//! `position` (position over time, every episode, with the time optimum), `phase` (predicted
//! mean ± 2 std and actual trajectories in the phase plane), `best` (the best episode's
//! position, velocity and control next to the analytic optimum).

use super::{color, e, range, states};
use crate::linear::OptimumSummary;
use crate::linear::closed_form::{Continuous, Params, optimal_control, optimal_state};
use crate::study::Study;
use crate::study::episode::{Controller, Episode};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

/// What the figures show, extracted once from the study.
struct Data<'a> {
    /// The optimum's breakpoints and parameters (none with a spring).
    episodes: &'a [Episode],
    state_names: Vec<String>,
    control_name: String,
    target: Vec<f64>,
    tol: Vec<f64>,
    optimum: Option<(Continuous, Params)>,
    best: Option<usize>,
    u_bounds: (f64, f64),
}

fn position_chart<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, d: &Data) -> Result<()> {
    root.fill(&WHITE).map_err(e)?;
    let tmax = d
        .episodes
        .iter()
        .map(|ep| ep.dt * ep.controls.len() as f64)
        .fold(1.0, f64::max);
    let (lo, hi) = range(
        d.episodes
            .iter()
            .flat_map(|ep| states(ep).iter().map(|x| x[0]))
            .chain([d.target[0] + d.tol[0]]),
        0.05,
    );
    let mut c = ChartBuilder::on(&root)
        .caption(
            format!("{} per episode", d.state_names[0]),
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..tmax, lo..hi)
        .map_err(e)?;
    c.configure_mesh()
        .x_desc("time [s]")
        .y_desc(d.state_names[0].as_str())
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(e)?;
    let band = [
        (0.0, d.target[0] - d.tol[0]),
        (tmax, d.target[0] + d.tol[0]),
    ];
    c.draw_series(std::iter::once(Rectangle::new(
        band,
        GREEN.mix(0.15).filled(),
    )))
    .map_err(e)?
    .label("target region")
    .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], GREEN.mix(0.3).filled()));
    let n = d.episodes.len();
    for (i, ep) in d.episodes.iter().enumerate() {
        let pts: Vec<(f64, f64)> = states(ep)
            .iter()
            .enumerate()
            .map(|(t, x)| (t as f64 * ep.dt, x[0]))
            .collect();
        let style = if ep.controller == Controller::Random {
            BLACK.mix(0.4).stroke_width(1)
        } else {
            color(i, n).stroke_width(2)
        };
        let s = c.draw_series(LineSeries::new(pts, style)).map_err(e)?;
        if i == 0 || i == 1 || i + 1 == n {
            let col = if ep.controller == Controller::Random {
                BLACK.mix(0.4)
            } else {
                color(i, n).to_rgba()
            };
            s.label(format!(
                "episode {}{}",
                ep.index,
                if ep.controller == Controller::Random {
                    " (random)"
                } else {
                    ""
                }
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
        }
    }
    if let Some((o, p)) = &d.optimum {
        let pts: Vec<(f64, f64)> = (0..=400)
            .map(|k| k as f64 * tmax / 400.0)
            .map(|t| (t, optimal_state(t.min(o.t_star), o, p).0))
            .collect();
        c.draw_series(DashedLineSeries::new(pts, 6, 4, BLACK.stroke_width(2)))
            .map_err(e)?
            .label(format!("time optimum (T* = {:.3} s)", o.t_star))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    }
    c.configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

fn phase_chart<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, d: &Data) -> Result<()> {
    root.fill(&WHITE).map_err(e)?;
    let learned: Vec<&Episode> = d
        .episodes
        .iter()
        .filter(|ep| ep.learned.is_some())
        .collect();
    // Up to six panels: the first three learning episodes, the best, and the last.
    let mut pick: Vec<&Episode> = learned.iter().take(3).copied().collect();
    for idx in [d.best, learned.last().map(|e| e.index as usize)]
        .into_iter()
        .flatten()
    {
        if let Some(ep) = learned.iter().find(|e| e.index as usize == idx)
            && !pick.iter().any(|p| p.index == ep.index)
        {
            pick.push(ep);
        }
    }
    if pick.is_empty() || d.state_names.len() < 2 {
        root.titled("Phase plane: no learning episodes yet", ("sans-serif", 22))
            .map_err(e)?;
        root.present().map_err(e)?;
        return Ok(());
    }
    let area = root
        .titled(
            &format!(
                "Predicted (mean ± 2 std) and actual trajectories: {} vs {}",
                d.state_names[1], d.state_names[0]
            ),
            ("sans-serif", 20),
        )
        .map_err(e)?;
    let cols = pick.len().min(3);
    let rows = pick.len().div_ceil(cols);
    let panels = area.split_evenly((rows, cols));
    let xs = range(
        pick.iter().flat_map(|ep| {
            states(ep).iter().map(|x| x[0]).chain(
                ep.learned
                    .as_ref()
                    .unwrap()
                    .predicted_mean
                    .iter()
                    .map(|m| m[0]),
            )
        }),
        0.05,
    );
    let vs = range(
        pick.iter().flat_map(|ep| {
            states(ep).iter().map(|x| x[1]).chain(
                ep.learned
                    .as_ref()
                    .unwrap()
                    .predicted_mean
                    .iter()
                    .map(|m| m[1]),
            )
        }),
        0.1,
    );
    for (panel, ep) in panels.iter().zip(&pick) {
        let l = ep.learned.as_ref().expect("picked learned episodes");
        let mut c = ChartBuilder::on(panel)
            .caption(format!("episode {}", ep.index), ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(xs.0..xs.1, vs.0..vs.1)
            .map_err(e)?;
        c.configure_mesh()
            .x_desc(d.state_names[0].as_str())
            .y_desc(d.state_names[1].as_str())
            .label_style(("sans-serif", 11))
            .draw()
            .map_err(e)?;
        // ±2 std boxes around the predicted means
        c.draw_series(l.predicted_mean.iter().zip(&l.predicted_var).map(|(m, v)| {
            let (sx, sv) = (2.0 * v[0].max(0.0).sqrt(), 2.0 * v[1].max(0.0).sqrt());
            Rectangle::new(
                [(m[0] - sx, m[1] - sv), (m[0] + sx, m[1] + sv)],
                RED.mix(0.12).filled(),
            )
        }))
        .map_err(e)?;
        let pm: Vec<(f64, f64)> = l.predicted_mean.iter().map(|m| (m[0], m[1])).collect();
        c.draw_series(LineSeries::new(pm, RED.stroke_width(2)))
            .map_err(e)?
            .label("predicted mean ± 2 std")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RED.stroke_width(2)));
        let act: Vec<(f64, f64)> = states(ep).iter().map(|x| (x[0], x[1])).collect();
        c.draw_series(LineSeries::new(act.clone(), BLUE.stroke_width(2)))
            .map_err(e)?
            .label("actual")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(2)));
        c.draw_series(act.iter().map(|p| Circle::new(*p, 2, BLUE.filled())))
            .map_err(e)?;
        c.draw_series(std::iter::once(Cross::new(
            (d.target[0], d.target[1]),
            6,
            BLACK.stroke_width(2),
        )))
        .map_err(e)?;
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 11))
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

fn best_chart<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, d: &Data) -> Result<()> {
    root.fill(&WHITE).map_err(e)?;
    let Some(ep) = d
        .best
        .and_then(|b| d.episodes.iter().find(|e| e.index as usize == b))
    else {
        root.titled("No learning episode yet", ("sans-serif", 22))
            .map_err(e)?;
        root.present().map_err(e)?;
        return Ok(());
    };
    let title = match &d.optimum {
        Some((o, _)) => format!(
            "Best episode ({}) next to the time optimum (t_sw = {:.3} s, T* = {:.3} s)",
            ep.index, o.t_switch, o.t_star
        ),
        None => format!("Best episode ({})", ep.index),
    };
    let area = root.titled(&title, ("sans-serif", 20)).map_err(e)?;
    let panels = area.split_evenly((3, 1));
    let tmax = ep.dt * ep.controls.len() as f64;
    let xs = states(ep);
    let nplot = d.state_names.len().min(2);
    for k in 0..nplot {
        let opt_vals: Vec<f64> = d
            .optimum
            .iter()
            .flat_map(|(o, p)| {
                (0..=200).map(move |i| {
                    let (x, v) = optimal_state((i as f64 * tmax / 200.0).min(o.t_star), o, p);
                    if k == 0 { x } else { v }
                })
            })
            .collect();
        let (lo, hi) = range(
            xs.iter().map(|x| x[k]).chain(opt_vals.iter().copied()),
            0.08,
        );
        let mut c = ChartBuilder::on(&panels[k])
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..tmax, lo..hi)
            .map_err(e)?;
        c.configure_mesh()
            .x_desc("time [s]")
            .y_desc(d.state_names[k].as_str())
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(e)?;
        let pts: Vec<(f64, f64)> = xs
            .iter()
            .enumerate()
            .map(|(t, x)| (t as f64 * ep.dt, x[k]))
            .collect();
        c.draw_series(LineSeries::new(pts.clone(), BLUE.stroke_width(2)))
            .map_err(e)?
            .label("learned")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(2)));
        c.draw_series(pts.iter().map(|p| Circle::new(*p, 2, BLUE.filled())))
            .map_err(e)?;
        if let Some((o, p)) = &d.optimum {
            let opt: Vec<(f64, f64)> = (0..=400)
                .map(|i| i as f64 * tmax / 400.0)
                .map(|t| {
                    let (x, v) = optimal_state(t.min(o.t_star), o, p);
                    (t, if k == 0 { x } else { v })
                })
                .collect();
            c.draw_series(DashedLineSeries::new(opt, 6, 4, BLACK.stroke_width(2)))
                .map_err(e)?
                .label("time optimum")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(2))
                });
        }
        c.configure_series_labels()
            .position(if k == 0 {
                SeriesLabelPosition::LowerRight
            } else {
                SeriesLabelPosition::UpperRight
            })
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(e)?;
    }
    let (ulo, uhi) = (d.u_bounds.0 * 1.15, d.u_bounds.1 * 1.15);
    let mut c = ChartBuilder::on(&panels[2])
        .margin(8)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..tmax, ulo..uhi)
        .map_err(e)?;
    c.configure_mesh()
        .x_desc("time [s]")
        .y_desc(d.control_name.as_str())
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(e)?;
    // zero-order hold: a staircase
    let mut stairs = Vec::new();
    for (t, u) in ep.controls.iter().enumerate() {
        stairs.push((t as f64 * ep.dt, u[0]));
        stairs.push(((t + 1) as f64 * ep.dt, u[0]));
    }
    c.draw_series(LineSeries::new(stairs, BLUE.stroke_width(2)))
        .map_err(e)?
        .label("learned (held for dt)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(2)));
    if let Some((o, p)) = &d.optimum {
        let opt: Vec<(f64, f64)> = (0..=800)
            .map(|i| i as f64 * tmax / 800.0)
            .map(|t| (t, optimal_control(t, o, p.u_max)))
            .collect();
        c.draw_series(DashedLineSeries::new(opt, 6, 4, BLACK.stroke_width(2)))
            .map_err(e)?
            .label("time optimum (bang-bang)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(2)));
    }
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// Draw the scenario's figures of `study` into `dir`.
pub fn write(study: &Study, optimum: &OptimumSummary, dir: &std::path::Path) -> Result<()> {
    let summary = study.summary();
    let label = |name: &str, unit: &str| {
        if unit.is_empty() {
            name.to_string()
        } else {
            format!("{name} [{unit}]")
        }
    };
    let d = Data {
        episodes: &study.episodes,
        state_names: study
            .info
            .state
            .iter()
            .map(|v| label(&v.name, &v.unit))
            .collect(),
        control_name: study
            .info
            .control
            .first()
            .map(|v| label(&v.name, &v.unit))
            .unwrap_or_default(),
        target: study.task.target.clone(),
        tol: study.tolerance.clone(),
        optimum: optimum.params.and_then(|p| {
            crate::linear::closed_form::continuous(&p)
                .ok()
                .map(|c| (c, p))
        }),
        best: summary.best_episode.map(|b| b as usize),
        u_bounds: (study.info.control_min[0], study.info.control_max[0]),
    };
    crate::draw_both!(dir, "position", (900, 560), &d, position_chart);
    crate::draw_both!(dir, "phase", (1200, 760), &d, phase_chart);
    crate::draw_both!(dir, "best", (900, 900), &d, best_chart);
    Ok(())
}
