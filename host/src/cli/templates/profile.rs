//! {{name}}: a velocity-profile transform. Here it slows a rest-to-rest profile down by a factor
//! k >= 1 — t' = k t, v' = v / k — which keeps the distance, divides the slopes by k² and the
//! peak speed by k; k is the request's `stretch`, raised if needed to respect v-max.

use pilco_sdk::prelude::*;

#[derive(Default)]
struct Model;

impl Profile for Model {
    fn info(&self) -> ProfileInfo {
        ProfileInfo {
            name: "{{name}}".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "time-stretch a profile by k >= 1 (distance kept, slopes / k², speeds / k)".into(),
            settings: vec![settings::number("stretch", 1.5, "", "k, >= 1")],
        }
    }

    fn transform(&self, input: &VelocityProfile, limits: &ProfileLimits, request: &Request<'_>) -> Result<VelocityProfile, PluginError> {
        let k0 = request.with("stretch", |v| {
            let k = v.number()?;
            if k >= 1.0 { Ok(k) } else { Err(format!("must be >= 1, got {k}")) }
        })?;
        let peak = input.points.iter().fold(0.0f64, |m, b| m.max(b.v.abs()));
        let k = match limits.v_max {
            Some(v) if v > 0.0 => k0.max(peak / v),
            _ => k0,
        };
        Ok(VelocityProfile {
            points: input.points.iter().map(|b| Breakpoint { t: k * b.t, v: b.v / k }).collect(),
            label: format!("stretched x{k:.3}"),
        })
    }
}

pilco_sdk::export_profile!(Model);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_distance() {
        let tri = VelocityProfile {
            points: vec![Breakpoint { t: 0.0, v: 0.0 }, Breakpoint { t: 1.0, v: 2.0 }, Breakpoint { t: 2.0, v: 0.0 }],
            label: "triangle".into(),
        };
        let area = |p: &VelocityProfile| p.points.windows(2).map(|w| 0.5 * (w[0].v + w[1].v) * (w[1].t - w[0].t)).sum::<f64>();
        let specs = Model.info().settings;
        let out = Model.transform(&tri, &ProfileLimits { a_max: 2.0, v_max: Some(1.0) }, &Request::new(&specs, &[])).unwrap();
        assert!((area(&out) - area(&tri)).abs() < 1e-12);
        assert!(out.points.iter().all(|b| b.v <= 1.0 + 1e-12));
    }
}
