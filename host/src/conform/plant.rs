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
    let task = p.task();
    let pc = task.policy_context(i);
    Ok(Context {
        state_dim: pc.state_dim,
        control_min: i.control_min.clone(),
        control_max: i.control_max.clone(),
        initial_mean: pc.initial_state.mean.clone(),
        initial_cov: pc.initial_state.cov.clone(),
        target: Some(pc.target.clone()),
        from_plant: Some((pc, task.cost_context(1.0))),
        generated: Some(super::plant_cases::generated(&task, &i.initial_state.mean)),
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
    let Some(cs) = super::case_settings(&mut s, &cases.plant.settings) else {
        return Ok(s.checks);
    };
    // the description the behavioural checks run under (the defaults' unless the case data
    // gives settings)
    let mut info_c = info.clone();
    if !cs.is_empty() {
        let ok = s.check("configure.with-case-settings", || match p.configure(&cs) {
            Ok(i) => {
                info_c = i.clone();
                Ok(format!(
                    "D={} U={} dt={} s, horizon {}",
                    i.state.len(),
                    i.control.len(),
                    i.dt,
                    i.horizon
                ))
            }
            Err(e) => Err(e.to_string()),
        });
        if !ok {
            return Ok(s.checks);
        }
    }
    let info_c = info_c;
    let make_c = || -> Result<PlantPlugin, String> {
        let mut q = make().map_err(|e| e.to_string())?;
        if !cs.is_empty() {
            q.configure(&cs).map_err(|e| e.to_string())?;
        }
        Ok(q)
    };
    {
        let mut fresh = make()?;
        s.check("step.before-reset", || {
            expect_guest_error(fresh.step(&vec![0.0; u]), "step before reset")
        });
    }
    let (d, u) = (info_c.state.len(), info_c.control.len());
    let steps = if cases.plant.steps == 0 {
        info_c.horizon
    } else {
        cases.plant.steps
    } as usize;
    let mut rng = Rng::new(cases.seed);
    let us = controls(&mut rng, &info_c.control_min, &info_c.control_max, steps);
    // A rollout under `us`; an error names the step, the control and the state it started from.
    let rollout_ep = |p: &mut PlantPlugin,
                      seed: u64,
                      episode: u32,
                      us: &[Vec<f64>]|
     -> Result<Vec<Vec<f64>>, String> {
        let mut xs = vec![
            p.reset(seed, episode)
                .map_err(|e| format!("reset: {e}"))?
                .state,
        ];
        let mut last_t = 0.0;
        for (k, uk) in us.iter().enumerate() {
            let from = xs.last().expect("a state").clone();
            let o = p
                .step(uk)
                .map_err(|e| format!("step {k}, control {uk:?} from state {from:?}: {e}"))?;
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
    let rollout = |p: &mut PlantPlugin, seed: u64, us: &[Vec<f64>]| rollout_ep(p, seed, 0, us);
    s.check("step.outputs", || {
        // a stated grid of control sequences, then random ones
        let (lo, hi) = (&info_c.control_min, &info_c.control_max);
        let mid: Vec<f64> = lo.iter().zip(hi).map(|(a, b)| 0.5 * (a + b)).collect();
        let mut seqs: Vec<(String, Vec<Vec<f64>>)> = vec![
            ("constant at control-min".into(), vec![lo.clone(); steps]),
            ("constant at control-max".into(), vec![hi.clone(); steps]),
            ("constant in the middle".into(), vec![mid; steps]),
            (
                "alternating between the bounds".into(),
                (0..steps).map(|k| if k % 2 == 0 { lo.clone() } else { hi.clone() }).collect(),
            ),
        ];
        let mut rr = Rng::new(cases.seed ^ 0xc0ffee);
        for k in 0..cases.plant.random_sequences {
            seqs.push((format!("random sequence {k}"), controls(&mut rr, lo, hi, steps)));
        }
        let mut peak = 0.0f64;
        for (name, seq) in &seqs {
            let xs = rollout(&mut p, cases.seed, seq).map_err(|e| format!("{name}: {e}"))?;
            peak = xs.iter().flatten().fold(peak, |m, v| m.max(v.abs()));
        }
        Ok(format!(
            "{} sequences of {steps} steps (each bound, the middle, alternating, {} random): every state finite, {d} entries, |x| <= {peak:.3}",
            seqs.len(),
            cases.plant.random_sequences
        ))
    });
    s.check("configure.defaults-are-the-defaults", || {
        // setting every declared default explicitly (over the case data's settings) must
        // change nothing: a declared default that differs from the value used would otherwise
        // show as a plant that changes when a user writes out its defaults
        let mut all: Vec<crate::bindings::types::Setting> = info
            .settings
            .iter()
            .filter(|st| !cs.iter().any(|c| c.key == st.key))
            .map(|st| crate::bindings::types::Setting {
                key: st.key.clone(),
                value: st.default.clone(),
            })
            .collect();
        let n = all.len();
        all.extend(cs.iter().cloned());
        let mut explicit = make().map_err(|e| e.to_string())?;
        let i2 = explicit.configure(&all).map_err(|e| e.to_string())?;
        if i2 != info_c {
            return Err("describe() after configuring every declared default differs from the description without them: a declared default is not the value used".into());
        }
        let a = rollout(&mut explicit, cases.seed, &us)?;
        let b = rollout(&mut make_c()?, cases.seed, &us)?;
        if a != b {
            let k = a.iter().zip(&b).position(|(x, y)| x != y).unwrap_or(0);
            return Err(format!(
                "the same seed gives different trajectories with the declared defaults set explicitly and left out: a declared default is not the value used (first difference at step {k}: {:?} vs {:?})",
                a[k], b[k]
            ));
        }
        Ok(format!("{n} declared defaults set explicitly: same description, same trajectory"))
    });
    s.check("reset.deterministic", || {
        let a = rollout(&mut p, cases.seed, &us)?;
        let b = rollout(&mut p, cases.seed, &us)?;
        let mut other = make_c()?;
        let c = rollout(&mut other, cases.seed, &us)?;
        for (what, y) in [
            ("again in the same instance", &b),
            ("in a fresh instance", &c),
        ] {
            if let Some(diff) = first_difference(&a, y) {
                return Err(format!(
                    "the same seed and controls gave a different trajectory {what}: {diff}"
                ));
            }
        }
        Ok(format!(
            "same seed, same {} states (twice in one instance and in a fresh one)",
            a.len()
        ))
    });
    // every episode is reset, not only the first, and the seed drives the draws
    let short = &us[..us.len().min(10)];
    s.check("reset.episodes", || {
        let mut n = 0;
        for ep in 0..4u32 {
            rollout_ep(&mut p, cases.seed, ep, short)
                .map_err(|e| format!("seed {}, episode {ep}: {e}", cases.seed))?;
            n += 1;
        }
        Ok(format!(
            "episodes 0 to {} of seed {} reset and stepped",
            n - 1,
            cases.seed
        ))
    });
    s.check("reset.seed", || {
        let spread: f64 = (0..d).map(|k| info_c.initial_state.cov[k + k * d]).sum();
        let runs = (0..3u64)
            .map(|k| {
                rollout_ep(&mut p, cases.seed + k, 0, short)
                    .map_err(|e| format!("seed {}: {e}", cases.seed + k))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let all_same = runs.windows(2).all(|w| w[0] == w[1]);
        if !all_same {
            return Ok(format!(
                "seeds {}, {}, {} give different trajectories",
                cases.seed,
                cases.seed + 1,
                cases.seed + 2
            ));
        }
        if spread > 0.0 {
            return Err(format!(
                "seeds {}, {} and {} give the same trajectory although the plant declares an initial spread (trace of initial-state.cov = {spread:.3e}): it ignores the seed — draw every random number from Rng::with_stream(seed, episode)",
                cases.seed,
                cases.seed + 1,
                cases.seed + 2
            ));
        }
        Ok("a deterministic plant (no initial spread declared): every seed gives the same trajectory".into())
    });
    s.check("configure.settings-observable", || {
        observable_settings(
            &info_c.settings,
            &cs,
            &info_c,
            &make,
            &rollout,
            cases.seed,
            short,
        )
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
        let big: Vec<f64> = info_c.control_max.iter().map(|m| m * 10.0 + 1.0).collect();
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

/// Where two trajectories first differ: the step, the entry and both values.
fn first_difference(a: &[Vec<f64>], b: &[Vec<f64>]) -> Option<String> {
    if a.len() != b.len() {
        return Some(format!("{} states against {}", a.len(), b.len()));
    }
    for (t, (x, y)) in a.iter().zip(b).enumerate() {
        if let Some(k) =
            (0..x.len().min(y.len())).find(|&k| x[k] != y[k] && !(x[k].is_nan() && y[k].is_nan()))
        {
            return Some(format!(
                "first at step {t}, entry {k}: {:e} against {:e}",
                x[k], y[k]
            ));
        }
    }
    None
}

/// Nearby values of a setting to try (none for text: no nearby text is meaningful).
fn perturbations(
    v: &crate::bindings::types::SettingValue,
) -> Vec<crate::bindings::types::SettingValue> {
    use crate::bindings::types::SettingValue as V;
    let num = |x: f64| -> Vec<f64> {
        if x == 0.0 {
            vec![0.1, -0.1, 1.0]
        } else {
            vec![x * 1.1, x * 0.9, x + 0.1, x - 0.1]
        }
    };
    match v {
        V::Number(x) => num(*x).into_iter().map(V::Number).collect(),
        V::Integer(n) => vec![V::Integer(n + 1), V::Integer(n - 1)],
        V::Flag(b) => vec![V::Flag(!b)],
        V::Numbers(xs) if !xs.is_empty() => (0..4)
            .map(|k| {
                V::Numbers(
                    xs.iter()
                        .map(|x| num(*x)[k.min(num(*x).len() - 1)])
                        .collect(),
                )
            })
            .collect(),
        _ => Vec::new(),
    }
}

/// Every observable setting, moved to a nearby value the plant accepts, changes its
/// description or a trajectory of the same seed and controls; the error names the first that
/// changes nothing (validated, never applied).
#[allow(clippy::too_many_arguments)]
fn observable_settings(
    specs: &[crate::bindings::types::SettingSpec],
    cs: &[crate::bindings::types::Setting],
    info_c: &crate::bindings::plant::PlantInfo,
    make: &dyn Fn() -> Result<PlantPlugin, LoadError>,
    rollout: &dyn Fn(&mut PlantPlugin, u64, &[Vec<f64>]) -> Result<Vec<Vec<f64>>, String>,
    seed: u64,
    us: &[Vec<f64>],
) -> Result<String, String> {
    use crate::bindings::types::Setting;
    let fresh =
        |settings: &[Setting]| -> Result<(PlantPlugin, crate::bindings::plant::PlantInfo), String> {
            let mut q = make().map_err(|e| e.to_string())?;
            let i = q.configure(settings).map_err(|e| e.to_string())?;
            Ok((q, i))
        };
    let (mut base, _) = fresh(cs)?;
    let base_traj = rollout(&mut base, seed, us)?;
    let (mut checked, mut skipped) = (Vec::new(), Vec::new());
    for spec in specs.iter().filter(|s| s.observable) {
        let value = cs
            .iter()
            .find(|c| c.key == spec.key)
            .map(|c| c.value.clone())
            .unwrap_or_else(|| spec.default.clone());
        let tries = perturbations(&value);
        if tries.is_empty() {
            skipped.push(format!("`{}` (text or an empty list)", spec.key));
            continue;
        }
        let (mut accepted, mut changed) = (Vec::new(), false);
        for v in tries {
            let mut settings: Vec<Setting> =
                cs.iter().filter(|c| c.key != spec.key).cloned().collect();
            settings.push(Setting {
                key: spec.key.clone(),
                value: v.clone(),
            });
            let Ok((mut q, i)) = fresh(&settings) else {
                continue;
            };
            accepted.push(crate::settings::show(&v));
            if &i != info_c || rollout(&mut q, seed, us)? != base_traj {
                changed = true;
                break;
            }
        }
        match (accepted.is_empty(), changed) {
            (true, _) => skipped.push(format!("`{}` (no nearby value accepted)", spec.key)),
            (false, true) => checked.push(spec.key.clone()),
            (false, false) => {
                return Err(format!(
                    "setting `{}` is accepted as {} (it was {}) but changes nothing: the description and a trajectory of the same seed and controls are identical — it is validated but never applied (if it only says how to reach or pace the plant, declare it with settings::unobserved)",
                    spec.key,
                    accepted.join(", "),
                    crate::settings::show(&value)
                ));
            }
        }
    }
    Ok(format!(
        "{} settings each change the description or a trajectory ({}){}",
        checked.len(),
        checked.join(", "),
        if skipped.is_empty() {
            String::new()
        } else {
            format!("; not tried: {}", skipped.join(", "))
        }
    ))
}
