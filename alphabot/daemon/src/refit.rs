//! `alphabot-daemon refit`: fit the car model to a learning run's episodes on the car, and say
//! how far the calibrated simulation was from them. Each episode file (`episodes/ep-NNN.json`
//! of a `pilco-host` run through the bridge) holds the estimated states and the controls; the
//! duties the daemon applied are rebuilt from them as the daemon computes them (its duty mode,
//! `duty-per-u`, and the hold-speed duty of the daemon's parameters, `--params`). Steps after an
//! emergency stop are left out.

use crate::calibrate::{Ending, Run};
use crate::calibrate_fit::{fit_runs, run_error};
use crate::calibration::{Estimate, FitQuality, estimates};
use crate::car::{CarParams, DutyMode};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Per episode: its index, and the rms position (m) / speed (m/s) error of the simulation
/// before (the calibration's car) and after the refit.
#[derive(Clone, Debug, Serialize)]
#[serde(rename_all = "kebab-case")]
pub struct EpisodeFit {
    pub episode: usize,
    pub before: [f64; 2],
    pub after: [f64; 2],
}

#[derive(Clone, Debug, Serialize)]
#[serde(rename_all = "kebab-case")]
pub struct Refit {
    pub car: CarParams,
    pub fit: FitQuality,
    pub estimates: BTreeMap<String, Estimate>,
    pub episodes: Vec<EpisodeFit>,
}

fn field<'a>(
    v: &'a serde_json::Value,
    key: &str,
    f: &Path,
) -> Result<&'a serde_json::Value, String> {
    v.get(key)
        .ok_or_else(|| format!("{}: no `{key}`", f.display()))
}

/// The plant a car run's `run.json` names: the bridge plugin's.
pub const BRIDGE_NAME: &str = "alphabot-bridge";

/// A run folder whose plant was the car (through the bridge); anything else is refused.
pub fn check_car_run(run: &Path) -> Result<(), String> {
    let man = run.join("run.json");
    let text = pilco_files::read_regular_text(&man, crate::MAX_INPUT)
        .map_err(|e| format!("--run {}: not a pilco-host run folder ({e})", run.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", man.display()))?;
    let plant = v
        .get("plant")
        .and_then(|p| p.get("name"))
        .and_then(|n| n.as_str())
        .unwrap_or("");
    if plant != BRIDGE_NAME {
        return Err(format!(
            "--run {}: its plant is `{plant}`, not the car (`{BRIDGE_NAME}`); refit needs a run on the car",
            run.display()
        ));
    }
    Ok(())
}

/// The episodes of a run folder as runs of duties, with the daemon's parameters `daemon`.
pub fn episodes(run: &Path, daemon: &CarParams, u_max: f64) -> Result<Vec<(usize, Run)>, String> {
    check_car_run(run)?;
    let dir = run.join("episodes");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let text =
            pilco_files::read_regular_text(&f, crate::MAX_INPUT).map_err(|e| e.to_string())?;
        let v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", f.display()))?;
        let num = |x: &serde_json::Value| {
            x.as_f64()
                .ok_or_else(|| format!("{}: a non-number where a number belongs", f.display()))
        };
        let index = field(&v, "index", &f)?.as_u64().unwrap_or(0) as usize;
        let dt = num(field(&v, "dt", &f)?)?;
        let states = field(&v, "states", &f)?
            .as_array()
            .cloned()
            .unwrap_or_default();
        let controls = field(&v, "controls", &f)?
            .as_array()
            .cloned()
            .unwrap_or_default();
        let halted = v
            .get("halted_from")
            .and_then(|h| h.as_u64())
            .map(|h| h as usize);
        let n = controls.len().min(states.len().saturating_sub(1));
        let n = halted.map_or(n, |h| n.min(h.saturating_sub(1)));
        if n < 3 || dt.is_nan() || dt <= 0.0 {
            continue;
        }
        let mut periods = Vec::with_capacity(n);
        let mut duty: f64 = 0.0;
        for k in 0..n {
            let v_k = num(&states[k][1])?;
            let u = num(&controls[k][0])?.clamp(-u_max, u_max);
            let from = match daemon.duty_mode {
                DutyMode::HoldSpeed => daemon.hold_duty(v_k),
                DutyMode::Integrate => duty,
            };
            duty = (from + daemon.duty_per_u * u).clamp(-1.0, 1.0);
            let next = &states[k + 1];
            periods.push((duty, num(&next[0])?, num(&next[1])?));
        }
        out.push((
            index,
            Run {
                duty: 0.0,
                dt,
                ending: Ending::Coast,
                drive_len: n,
                cut_short: false,
                periods,
            },
        ));
    }
    if out.is_empty() {
        return Err(format!("{}: no episodes with steps", dir.display()));
    }
    Ok(out)
}

/// Refit from the calibrated car `cal` on the episodes.
pub fn refit(cal: &CarParams, eps: &[(usize, Run)]) -> Refit {
    let runs: Vec<Run> = eps.iter().map(|e| e.1.clone()).collect();
    let fit = fit_runs(cal, &runs);
    let episodes = eps
        .iter()
        .map(|(i, r)| {
            let (bx, bv) = run_error(cal, r);
            let (ax, av) = run_error(&fit.car, r);
            EpisodeFit {
                episode: *i,
                before: [bx, bv],
                after: [ax, av],
            }
        })
        .collect();
    Refit {
        car: fit.car.clone(),
        fit: FitQuality {
            periods: fit.periods,
            rms_x: fit.rms_x,
            rms_v: fit.rms_v,
        },
        estimates: estimates(&fit),
        episodes,
    }
}
