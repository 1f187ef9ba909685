//! The calibration file `alphabot-daemon calibrate` writes: `[car]` is a complete parameter set
//! (what `--params` reads, so a simulated daemon can run that car), then the fit's quality,
//! every fitted parameter with its standard deviation, and the direct measurements (steady
//! speed per duty, ultrasonic noise and dropouts, time constant, braking deceleration).

use crate::calibrate::{DUTIES, Recording};
use crate::calibrate_fit::Fit;
use crate::car::CarParams;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "kebab-case")]
pub struct Estimate {
    pub value: f64,
    /// Standard deviation; absent when the data do not determine it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sd: Option<f64>,
    pub unit: String,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "kebab-case")]
pub struct FitQuality {
    /// Periods fitted, rms residual of the position (m) and of the speed (m/s).
    pub periods: usize,
    pub rms_x: f64,
    pub rms_v: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "kebab-case")]
pub struct Measured {
    /// Per duty of the procedure: [duty, steady speed (m/s), its sd over the last 4 periods].
    pub speed_per_duty: Vec<[f64; 3]>,
    /// Ranges at rest at the start: mean (m), sd (m), fraction of pings unanswered.
    pub start_range: f64,
    pub ultrasonic_std: f64,
    pub ultrasonic_dropout: f64,
    /// From the fitted model: top speed (m/s), time constant mass/(back-emf + viscous) (s),
    /// deceleration when braking from top speed (m/s²).
    pub top_speed: f64,
    pub time_constant: f64,
    pub braking_decel: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "kebab-case")]
pub struct Calibration {
    pub car: CarParams,
    pub fit: FitQuality,
    pub estimates: BTreeMap<String, Estimate>,
    pub measured: Measured,
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, var.sqrt())
}

impl Calibration {
    pub fn new(nominal: &CarParams, rec: &Recording, fit: &Fit) -> Self {
        let ranges: Vec<f64> = rec.pings.iter().flatten().copied().collect();
        let (start_range, us_std) = mean_sd(&ranges);
        let dropout = 1.0 - ranges.len() as f64 / rec.pings.len().max(1) as f64;
        let car = CarParams {
            ultrasonic_std: us_std.clamp(0.0, 1.0),
            ultrasonic_dropout: dropout.clamp(0.0, 0.99),
            ..fit.car.clone()
        };
        let estimates = estimates(fit);
        let speed_per_duty = rec
            .runs
            .iter()
            .take(DUTIES.len())
            .map(|r| {
                let drive = &r.periods[..r.drive_len];
                let tail: Vec<f64> = drive.iter().rev().take(4).map(|q| q.2).collect();
                let (m, sd) = mean_sd(&tail);
                [r.duty, m, sd]
            })
            .collect();
        let k = car.back_emf + car.viscous;
        let top = car.top_speed();
        Calibration {
            fit: FitQuality {
                periods: fit.periods,
                rms_x: fit.rms_x,
                rms_v: fit.rms_v,
            },
            estimates,
            measured: Measured {
                speed_per_duty,
                start_range,
                ultrasonic_std: us_std,
                ultrasonic_dropout: dropout,
                top_speed: top,
                time_constant: nominal.mass / k,
                braking_decel: (car.brake + car.viscous) * top / car.mass,
            },
            car,
        }
    }

    pub fn to_toml(&self) -> Result<String, String> {
        let body = toml::to_string(self).map_err(|e| e.to_string())?;
        Ok(format!(
            "# alphabot-daemon calibrate: [car] is the fitted car (usable as --params); the mass\n\
             # is not observable from motion and stays nominal, the forces are per that mass.\n{body}"
        ))
    }
}

/// Car parameters from a file: a parameter set, or a calibration file (its `[car]`).
pub fn params_from_toml(text: &str, origin: &str) -> Result<CarParams, String> {
    let v: toml::Table = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
    match v.get("car") {
        Some(car) if v.contains_key("estimates") => {
            let text = toml::to_string(car).map_err(|e| format!("{origin}: [car]: {e}"))?;
            CarParams::from_toml(&text, &format!("{origin} [car]"))
        }
        _ => CarParams::from_toml(text, origin),
    }
}

/// The fitted parameters by name, each with its unit and its standard deviation (left out
/// where the data do not determine it).
pub fn estimates(fit: &Fit) -> std::collections::BTreeMap<String, Estimate> {
    crate::calibrate_fit::FITTED
        .iter()
        .enumerate()
        .map(|(j, name)| {
            let e = Estimate {
                value: fit.theta[j],
                sd: fit.sd[j].is_finite().then_some(fit.sd[j]),
                unit: crate::calibrate_fit::UNITS[j].into(),
            };
            (name.to_string(), e)
        })
        .collect()
}
