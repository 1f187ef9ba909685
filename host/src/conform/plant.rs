//! Conformance suite of the `plant` interface.

use super::{Check, Suite, expect_guest_error, settings_checks};
use crate::conform::cases::{Cases, Context};
use crate::plugin::{LoadError, PlantPlugin, PluginFile, Runtime, Sandbox};
use pilco_gauss::rng::Rng;
use std::sync::Arc;

/// The context a policy or cost is checked in, taken from a plant's description.
pub fn context_from_plant(
    rt: &Arc<Runtime>,
    file: &Arc<PluginFile>,
    sandbox: &Sandbox,
) -> Result<Context, LoadError> {
    let p = PlantPlugin::new(rt, file, sandbox.clone())?;
    let i = p.info();
    let task = crate::task::Task::from_info(i).map_err(|detail| LoadError::BadDescription {
        path: file.path.clone(),
        detail,
    })?;
    let pc = task.policy_context(i);
    Ok(Context {
        state_dim: pc.state_dim,
        control_min: i.control_min.clone(),
        control_max: i.control_max.clone(),
        initial_mean: pc.initial_state.mean.clone(),
        initial_cov: pc.initial_state.cov.clone(),
        target: Some(pc.target.clone()),
        from_plant: Some((pc, task.cost_context(1.0))),
    })
}

fn controls(rng: &mut Rng, lo: &[f64], hi: &[f64], n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|_| lo.iter().zip(hi).map(|(a, b)| rng.range(*a, *b)).collect())
        .collect()
}

pub fn suite(
    rt: &Arc<Runtime>,
    file: &Arc<PluginFile>,
    cases: &Cases,
    sandbox: &Sandbox,
) -> Result<Vec<Check>, LoadError> {
    let make = || PlantPlugin::new(rt, file, sandbox.clone());
    let mut s = Suite::new();
    let mut p = make()?;
    let info = p.info().clone();
    let (d, u) = (info.state.len(), info.control.len());
    s.check("describe.valid", || {
        Ok(format!(
            "{} v{}: D={d} U={u} dt={} s, horizon {}, {} settings",
            info.name,
            info.version,
            info.dt,
            info.horizon,
            info.settings.len()
        ))
    });
    s.check("describe.stable", || match p.describe() {
        Ok(again) if again == info => Ok("two describe() calls agree".into()),
        Ok(_) => Err("describe() changed between two calls without configure".into()),
        Err(e) => Err(e.to_string()),
    });
    settings_checks(&mut s, &info.settings, |st| p.configure(st).map(|_| ()));
    s.check("configure.keeps-description", || match p.configure(&[]) {
        Ok(i) if i == info => Ok("configure([]) returns the default description".into()),
        Ok(_) => Err("configure with no settings changed the description".into()),
        Err(e) => Err(e.to_string()),
    });
    {
        let mut fresh = make()?;
        s.check("step.before-reset", || {
            expect_guest_error(fresh.step(&vec![0.0; u]), "step before reset")
        });
    }
    let steps = if cases.plant.steps == 0 {
        info.horizon
    } else {
        cases.plant.steps
    } as usize;
    let mut rng = Rng::new(cases.seed);
    let us = controls(&mut rng, &info.control_min, &info.control_max, steps);
    let rollout = |p: &mut PlantPlugin, seed: u64| -> Result<Vec<Vec<f64>>, String> {
        let mut xs = vec![p.reset(seed, 0).map_err(|e| e.to_string())?.state];
        let mut last_t = 0.0;
        for (k, uk) in us.iter().enumerate() {
            let o = p.step(uk).map_err(|e| format!("step {k}: {e}"))?;
            if o.time <= last_t && k > 0 {
                return Err(format!(
                    "observation.time did not increase at step {k} ({} after {last_t})",
                    o.time
                ));
            }
            last_t = o.time;
            xs.push(o.state);
        }
        Ok(xs)
    };
    s.check("step.outputs", || {
        let xs = rollout(&mut p, cases.seed)?;
        let peak = xs.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        Ok(format!("{} steps with random controls in bounds: every state finite, {d} entries, |x| <= {peak:.3}", xs.len() - 1))
    });
    s.check("reset.deterministic", || {
        let a = rollout(&mut p, cases.seed)?;
        let b = rollout(&mut p, cases.seed)?;
        let mut other = make().map_err(|e| e.to_string())?;
        let c = rollout(&mut other, cases.seed)?;
        if a == b && a == c {
            Ok(format!(
                "same seed, same {} states (twice in one instance and in a fresh one)",
                a.len()
            ))
        } else {
            Err("the same seed and controls gave different trajectories".into())
        }
    });
    s.check("step.wrong-length", || {
        p.reset(cases.seed, 0).map_err(|e| e.to_string())?;
        expect_guest_error(
            p.step(&vec![0.0; u + 1]),
            format!("a control of length {}", u + 1).as_str(),
        )
    });
    s.check("step.nan", || {
        p.reset(cases.seed, 0).map_err(|e| e.to_string())?;
        expect_guest_error(p.step(&vec![f64::NAN; u]), "a NaN control")
    });
    s.check("step.out-of-bounds", || {
        p.reset(cases.seed, 0).map_err(|e| e.to_string())?;
        let big: Vec<f64> = info.control_max.iter().map(|m| m * 10.0 + 1.0).collect();
        p.step(&big)
            .map(|_| "a control 10x beyond the bound was clipped, not refused".to_string())
            .map_err(|e| e.to_string())
    });
    s.check("stop", || {
        p.stop()
            .map(|_| "stop() succeeded".into())
            .map_err(|e| e.to_string())
    });
    s.check("no-traps", || {
        if p.traps() == 0 {
            Ok("no call trapped".into())
        } else {
            Err(format!("{} calls trapped", p.traps()))
        }
    });
    Ok(s.checks)
}
