//! The velocity profiles of `pilco-host profile` in one figure (`profiles.svg`, `.png`): the
//! learned, rescaled and optimal profiles over time, with the speed limit.

use crate::study::figures::{color, e, fonts};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

fn profiles_chart<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    d: &(&[(String, Vec<(f64, f64)>)], Option<f64>),
) -> Result<()> {
    let (profiles, v_max) = *d;
    root.fill(&WHITE).map_err(e)?;
    let tmax = profiles
        .iter()
        .flat_map(|(_, p)| p.iter().map(|q| q.0))
        .fold(0.1, f64::max)
        * 1.05;
    let vmax = profiles
        .iter()
        .flat_map(|(_, p)| p.iter().map(|q| q.1))
        .fold(0.1, f64::max)
        * 1.1;
    let mut c = ChartBuilder::on(&root)
        .caption(
            "Velocity profiles (distance preserved, slopes = acceleration bound)",
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..tmax, 0.0..vmax)
        .map_err(e)?;
    c.configure_mesh()
        .x_desc("time [s]")
        .y_desc("velocity [m/s]")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(e)?;
    if let Some(v) = v_max {
        c.draw_series(LineSeries::new(
            vec![(0.0, v), (tmax, v)],
            RED.mix(0.6).stroke_width(1),
        ))
        .map_err(e)?
        .label(format!("v-max = {v} m/s"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.mix(0.6)));
    }
    let n = profiles.len();
    for (i, (label, pts)) in profiles.iter().enumerate() {
        let last = i + 1 == n;
        let col = if i == 0 {
            BLACK.to_rgba()
        } else if last {
            RGBColor(120, 120, 120).to_rgba()
        } else {
            color(i - 1, n.saturating_sub(2).max(1)).to_rgba()
        };
        let s = if last {
            c.draw_series(DashedLineSeries::new(
                pts.clone(),
                6,
                4,
                col.stroke_width(2),
            ))
            .map_err(e)?
        } else {
            c.draw_series(LineSeries::new(
                pts.clone(),
                col.stroke_width(if i == 0 { 3 } else { 2 }),
            ))
            .map_err(e)?
        };
        s.label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
    }
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// The study's Fig. 7: the triangle and its rescaled profiles on one velocity–time plot
/// (`profiles.svg` and `.png` in `dir`); the last profile is drawn dashed (the optimum).
pub fn profile_figure(
    dir: &std::path::Path,
    profiles: &[(String, Vec<(f64, f64)>)],
    v_max: Option<f64>,
) -> Result<()> {
    fonts()?;
    let d = (profiles, v_max);
    crate::draw_both!(dir, "profiles", (1000, 600), &d, profiles_chart);
    Ok(())
}
