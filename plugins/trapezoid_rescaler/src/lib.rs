//! Rescales a rest-to-rest velocity profile (the learned triangle, or any profile) into a
//! trapezoid (T-profile) or two stacked trapezoids (T²-profile) with the same distance and side
//! slopes equal to the acceleration bound; see `geometry.rs` for the formulas.

mod geometry;

use geometry::{
    Refusal, Triangle, area, height_from_base, r_h_for_duration, t_profile, t2_profile,
};
use pilco_sdk::prelude::*;

#[derive(Default)]
struct Rescaler;

fn infeasible(r: Refusal) -> PluginError {
    PluginError::Infeasible(Infeasibility {
        reason: r.reason,
        limit: r.limit,
        value: r.value,
        bound: r.bound,
    })
}

fn invalid(key: &str, reason: String) -> PluginError {
    PluginError::InvalidSetting(pilco_sdk::types::SettingProblem {
        key: key.into(),
        reason,
    })
}

const T_KEYS: [&str; 4] = ["r-h", "v-cruise", "t-ex", "t-ex-ratio"];
const T2_KEYS: [&str; 5] = ["r-a1", "r-h1", "r-h2", "lambda1", "lambda2"];

impl Profile for Rescaler {
    fn info(&self) -> ProfileInfo {
        ProfileInfo {
            name: "trapezoid-rescaler".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "Rest-to-rest profile -> T-profile (accelerate, cruise, brake) chosen by height ratio, cruise speed or \
                          execution time, or T2-profile (two stacked trapezoids) from area shares and height or bottom ratios. \
                          Distance is preserved, side slopes equal a-max, the peak respects v-max."
                .into(),
            settings: vec![
                settings::text("mode", "t", "t (one trapezoid) or t2 (two stacked trapezoids)"),
                settings::number("r-h", 1.0, "", "T: cruise speed as a fraction of the triangle's peak, in [1e-6, 1]"),
                settings::number("v-cruise", 0.0, "m/s", "T: cruise speed (e.g. a velocity limit), > 0"),
                settings::number("t-ex", 0.0, "s", "T: imposed execution time, >= the triangle's time"),
                settings::number("t-ex-ratio", 1.0, "", "T: execution time as a multiple of the triangle's time, >= 1"),
                settings::number("r-a1", 0.5, "", "T2: area share of the lower trapezoid, in (0, 1); the upper one has 1 - r-a1"),
                settings::number("r-h1", 0.5, "", "T2: height ratio of the lower trapezoid"),
                settings::number("r-h2", 0.3, "", "T2: height ratio of the upper trapezoid"),
                settings::number("lambda1", 0.0, "", "T2: lower base of the lower trapezoid in triangle times (instead of r-h1)"),
                settings::number("lambda2", 0.0, "", "T2: lower base of the upper trapezoid in triangle times (instead of r-h2)"),
            ],
        }
    }

    fn transform(
        &self,
        input: &VelocityProfile,
        limits: &ProfileLimits,
        req: &Request<'_>,
    ) -> Result<VelocityProfile, PluginError> {
        let pts: Vec<(f64, f64)> = input.points.iter().map(|b| (b.t, b.v)).collect();
        let (first, last) = (pts[0].1, pts[pts.len() - 1].1);
        let peak_in = pts.iter().fold(0.0f64, |m, p| m.max(p.1.abs()));
        if first.abs() > 1e-9 * peak_in.max(1e-300) || last.abs() > 1e-9 * peak_in.max(1e-300) {
            return Err(PluginError::Other(format!(
                "the input profile must start and end at rest, got v = {first} and {last}"
            )));
        }
        let l = area(&pts);
        if !(l > 0.0) {
            return Err(PluginError::Other(format!(
                "the input profile covers no forward distance (area {l} m)"
            )));
        }
        let duration = pts[pts.len() - 1].0 - pts[0].0;
        let tri = Triangle::by_newton(l, limits.a_max, duration);
        let mode = req.with("mode", |v| v.text())?;
        let (points, label) = match mode.as_str() {
            "t" => {
                if let Some(k) = T2_KEYS.iter().find(|k| req.given(k)) {
                    return Err(invalid(k, "only applies to mode = t2".into()));
                }
                let given: Vec<&str> = T_KEYS.iter().copied().filter(|k| req.given(k)).collect();
                if given.len() > 1 {
                    return Err(invalid(
                        given[1],
                        format!(
                            "give only one of r-h, v-cruise, t-ex, t-ex-ratio (got {})",
                            given.join(", ")
                        ),
                    ));
                }
                let r_h = match given.first().copied() {
                    Some("r-h") => req.with("r-h", |v| v.positive())?,
                    Some("v-cruise") => req.with("v-cruise", |v| v.positive())? / tri.h,
                    Some("t-ex") => r_h_for_duration(req.with("t-ex", |v| v.positive())? / tri.t)
                        .map_err(infeasible)?,
                    Some(_) => r_h_for_duration(req.with("t-ex-ratio", |v| v.positive())?)
                        .map_err(infeasible)?,
                    // No selector: cruise at the velocity limit if the triangle exceeds it.
                    None => limits.v_max.map(|v| (v / tri.h).min(1.0)).unwrap_or(1.0),
                };
                (
                    t_profile(&tri, r_h).map_err(infeasible)?,
                    format!("t-profile r-h={r_h:.6}"),
                )
            }
            "t2" => {
                if let Some(k) = T_KEYS.iter().find(|k| req.given(k)) {
                    return Err(invalid(k, "only applies to mode = t".into()));
                }
                let r_a1 = req.with("r-a1", |v| v.positive())?;
                let r_h1 = if req.given("lambda1") {
                    height_from_base(req.with("lambda1", |v| v.positive())?, r_a1)
                        .map_err(infeasible)?
                } else {
                    req.with("r-h1", |v| v.positive())?
                };
                let r_h2 = if req.given("lambda2") {
                    height_from_base(req.with("lambda2", |v| v.positive())?, 1.0 - r_a1)
                        .map_err(infeasible)?
                } else {
                    req.with("r-h2", |v| v.positive())?
                };
                (
                    t2_profile(&tri, r_a1, r_h1, r_h2).map_err(infeasible)?,
                    format!("t2-profile r-a1={r_a1:.6} r-h1={r_h1:.6} r-h2={r_h2:.6}"),
                )
            }
            other => {
                return Err(invalid(
                    "mode",
                    format!("expected \"t\" or \"t2\", got {other:?}"),
                ));
            }
        };
        let peak = points.iter().fold(0.0f64, |m, p| m.max(p.1));
        if let Some(vmax) = limits.v_max
            && peak > vmax * (1.0 + 1e-12)
        {
            return Err(infeasible(Refusal {
                reason: format!(
                    "the requested profile peaks at {peak:.6} m/s, above the velocity limit"
                ),
                limit: "v-max".into(),
                value: peak,
                bound: vmax,
            }));
        }
        Ok(VelocityProfile {
            points: points
                .into_iter()
                .map(|(t, v)| Breakpoint { t, v })
                .collect(),
            label,
        })
    }
}

pilco_sdk::export_profile!(Rescaler);
