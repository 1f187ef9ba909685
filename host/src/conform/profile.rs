//! Conformance suite of the `profile` interface.

use super::{Check, Suite, expect_guest_error};
use crate::bindings::profile::{Breakpoint, ProfileLimits, VelocityProfile};
use crate::bindings::types::{PluginError as WitError, Setting, SettingValue};
use crate::conform::cases::Cases;
use crate::plugin::{CallError, Cause, LoadError, PluginFile, ProfilePlugin, Runtime, Sandbox};
use std::sync::Arc;

fn profile(points: &[[f64; 2]]) -> VelocityProfile {
    VelocityProfile {
        points: points
            .iter()
            .map(|p| Breakpoint { t: p[0], v: p[1] })
            .collect(),
        label: "input".into(),
    }
}

/// Distance (area) of a profile.
pub fn distance(p: &VelocityProfile) -> f64 {
    p.points
        .windows(2)
        .map(|w| (w[1].t - w[0].t) * (w[0].v + w[1].v) / 2.0)
        .sum()
}

/// Invariants of a transformed rest-to-rest profile; Ok(summary) or Err(violation).
pub fn invariants(
    input: &VelocityProfile,
    out: &VelocityProfile,
    lim: &ProfileLimits,
    rel: f64,
) -> Result<String, String> {
    let (l_in, l_out) = (distance(input), distance(out));
    let peak = out.points.iter().fold(0.0f64, |m, b| m.max(b.v.abs()));
    let (first, last) = (out.points[0].v, out.points[out.points.len() - 1].v);
    if first.abs() > 1e-12 * peak.max(1.0) || last.abs() > 1e-12 * peak.max(1.0) {
        return Err(format!(
            "not rest-to-rest: starts at v = {first}, ends at v = {last}"
        ));
    }
    if (l_out - l_in).abs() > rel * l_in.abs().max(1e-300) {
        return Err(format!(
            "distance {l_out} differs from the input's {l_in} by {:.2e} relative",
            (l_out - l_in).abs() / l_in
        ));
    }
    let mut max_slope = 0.0f64;
    for w in out.points.windows(2) {
        max_slope = max_slope.max(((w[1].v - w[0].v) / (w[1].t - w[0].t)).abs());
    }
    if max_slope > lim.a_max * (1.0 + 1e-9) {
        return Err(format!("slope {max_slope} exceeds a-max = {}", lim.a_max));
    }
    if let Some(v) = lim.v_max
        && peak > v * (1.0 + 1e-12)
    {
        return Err(format!("peak {peak} exceeds v-max = {v}"));
    }
    Ok(format!(
        "{}: T = {:.6} s, peak {peak:.6} m/s, distance {l_out:.9} m (input {l_in:.9}), max slope {max_slope:.6}",
        out.label,
        out.points[out.points.len() - 1].t - out.points[0].t
    ))
}

pub fn suite(
    rt: &Arc<Runtime>,
    file: &Arc<PluginFile>,
    cases: &Cases,
    sandbox: &Sandbox,
) -> Result<Vec<Check>, LoadError> {
    let pc = &cases.profile;
    let mut s = Suite::new();
    let mut p = ProfilePlugin::new(rt, file, sandbox.clone())?;
    let info = p.info().clone();
    s.check("describe.valid", || {
        Ok(format!(
            "{} v{}, {} request keys",
            info.name,
            info.version,
            info.settings.len()
        ))
    });
    let lim = ProfileLimits {
        a_max: pc.a_max,
        v_max: pc.v_max,
    };
    let declared = |k: &str| info.settings.iter().any(|s| s.key == k);
    for (i, pts) in pc.inputs.iter().enumerate() {
        let input = profile(pts);
        for (r, req) in pc.requests.iter().enumerate() {
            if !req.keys().all(|k| declared(k)) {
                continue;
            }
            let settings = match crate::settings::from_table(req) {
                Ok(s) => s,
                Err(e) => {
                    s.check(&format!("transform[{i}][{r}]"), || {
                        Err(format!("bad request in the cases: {e}"))
                    });
                    continue;
                }
            };
            s.check(&format!("transform[{i}][{r}]"), || {
                match p.transform(&input, lim, &settings) {
                    Ok(out) => invariants(&input, &out, &lim, pc.distance_rel),
                    // A refusal is a valid answer; it must be a plugin-error, never a trap.
                    Err(CallError {
                        cause: Cause::Guest(e),
                        ..
                    }) => Ok(format!(
                        "refused: {}",
                        crate::plugin::error::describe_guest_error(&e)
                    )),
                    Err(e) => Err(e.to_string()),
                }
            });
        }
    }
    let input = profile(&pc.inputs[0]);
    s.check("transform.unknown-key", || {
        match p.transform(
            &input,
            lim,
            &[Setting {
                key: "no-such-key".into(),
                value: SettingValue::Number(1.0),
            }],
        ) {
            Err(CallError {
                cause: Cause::Guest(WitError::UnknownSetting(k)),
                ..
            }) if k == "no-such-key" => Ok("refused with unknown-setting".into()),
            Err(e) => Err(format!("expected unknown-setting, got: {e}")),
            Ok(_) => Err("accepted an unknown request key".into()),
        }
    });
    s.check("transform.bad-input", || {
        let mut back = input.clone();
        back.points.reverse();
        expect_guest_error(
            p.transform(&back, lim, &[]),
            "breakpoints with decreasing times",
        )?;
        let mut nan = input.clone();
        nan.points[1].v = f64::NAN;
        expect_guest_error(p.transform(&nan, lim, &[]), "a NaN breakpoint")?;
        expect_guest_error(
            p.transform(
                &input,
                ProfileLimits {
                    a_max: -1.0,
                    v_max: None,
                },
                &[],
            ),
            "a negative a-max",
        )
    });
    Ok(s.checks)
}
