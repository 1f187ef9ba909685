//! Conformance suite of the `cost` interface.

use super::names::{Wrt, column, cost_row, entry};
use super::policy::fd_verdict;
use super::{Check, Suite, expect_guest_error, mc, settings_checks};
use crate::conform::cases::{Cases, Context};
use crate::plugin::{CostPlugin, LoadError, PluginFile, Runtime, Sandbox};
use pilco_gauss::fd;
use pilco_gauss::rng::Rng;
use std::cell::RefCell;
use std::sync::Arc;

pub fn suite(
    rt: &Arc<Runtime>,
    file: &Arc<PluginFile>,
    cases: &Cases,
    sandbox: &Sandbox,
    plant_ctx: Option<&Context>,
) -> Result<Vec<Check>, LoadError> {
    let cc = &cases.cost;
    let cx = plant_ctx.unwrap_or(&cc.context);
    let ctx = cx.cost();
    let d = ctx.state_dim as usize;
    let mut s = Suite::new();
    let mut c = CostPlugin::new(rt, file, sandbox.clone())?;
    let info0 = c.info().clone();
    s.check("describe.valid", || {
        Ok(format!(
            "{} v{}, {} settings",
            info0.name,
            info0.version,
            info0.settings.len()
        ))
    });
    {
        let mut fresh = CostPlugin::new(rt, file, sandbox.clone())?;
        s.check("eval.before-configure", || {
            expect_guest_error(fresh.eval(&vec![0.0; d]), "eval before configure")
        });
    }
    settings_checks(&mut s, &info0.settings, |st| {
        c.configure(&ctx, st).map(|_| ())
    });
    let Some(cs) = super::case_settings(&mut s, &cases.cost.settings) else {
        return Ok(s.checks);
    };
    let ok = s.check("configure.context", || {
        let i = c.configure(&ctx, &cs).map_err(|e| e.to_string())?;
        Ok(format!(
            "bound to D={d}; declared range [{}, {}]",
            i.range.0, i.range.1
        ))
    });
    if !ok {
        return Ok(s.checks);
    }
    let (lo, hi) = c.info().range;
    let states = cx.states(&cc.states, d, true);
    let inputs = cx.inputs(&cc.inputs, d, true);
    if inputs.is_empty() {
        s.not_run(
            "expected",
            format!(
                "no case input has the cost's D = {d} entries: the moment, Monte Carlo and Jacobian checks did not run (give `[[cost.inputs]]`, or `--plant` for inputs in a plant's range)"
            ),
        );
    }
    if states.is_empty() {
        s.not_run(
            "eval.outputs",
            format!(
                "no case state has the cost's D = {d} entries (give `[cost] states`, or `--plant`)"
            ),
        );
    } else {
        s.check("eval.outputs", || {
            let mut vals = Vec::new();
            for x in &states {
                let v = c.eval(x).map_err(|e| e.to_string())?;
                if v < lo - 1e-12 || v > hi + 1e-12 {
                    return Err(format!(
                        "eval({x:?}) = {v} is outside the declared range [{lo}, {hi}]"
                    ));
                }
                vals.push(format!("{v:.4}"));
            }
            Ok(format!("{} states: {}", vals.len(), vals.join(" ")))
        });
    }
    s.check("eval.grid", || {
        let far: Vec<f64> = ctx
            .target
            .iter()
            .zip(&ctx.scales)
            .map(|(t, s)| t + 3.0 * s)
            .collect();
        let (states, desc) = super::state_grid(&ctx.target, &far, 20, cases.seed);
        for x in &states {
            let v = c
                .eval(x)
                .map_err(|e| format!("at the state {x:?} (of the grid: {desc}): {e}"))?;
            if v < lo - 1e-12 || v > hi + 1e-12 {
                return Err(format!(
                    "eval({x:?}) = {v} is outside the declared range [{lo}, {hi}] (grid: {desc})"
                ));
            }
        }
        Ok(format!("finite and within [{lo}, {hi}] at {desc}"))
    });
    s.check("eval.wrong-length", || {
        expect_guest_error(c.eval(&vec![0.0; d + 1]), "a state of length D+1")
    });
    s.check("eval.nan", || {
        expect_guest_error(c.eval(&vec![f64::NAN; d]), "a NaN state")
    });
    let mut rng = Rng::new(cases.seed ^ 0xc057);
    for (k, g) in inputs.iter().enumerate() {
        let mo = match c.expected(&g.mean, &g.cov, true) {
            Ok(m) => m,
            Err(e) => {
                s.check(&format!("expected.outputs[{k}]"), || Err(e.to_string()));
                continue;
            }
        };
        s.check(&format!("expected.outputs[{k}]"), || {
            Ok(format!(
                "E[c] = {:.6}, Var[c] = {:.6}",
                mo.m[0],
                mo.s[(0, 0)]
            ))
        });
        s.check(&format!("expected.monte-carlo[{k}]"), || {
            let n = cc.numerics.mc_samples;
            let xs = mc::sample(&g.mean, &g.cov, n, &mut rng);
            let ys = xs
                .iter()
                .map(|x| c.eval(x).map(|v| vec![v]).map_err(|e| e.to_string()))
                .collect::<Result<Vec<_>, _>>()?;
            let (m, v) = (mc::mean(&ys)[0], mc::cross_cov(&ys, &ys)[0]);
            let z_m = (m - mo.m[0]).abs()
                / ((v.max(mo.s[(0, 0)]) / n as f64).sqrt() + cc.numerics.mc_abs);
            // Standard error of the sample variance from the sample's fourth central moment.
            let m4 = ys.iter().map(|y| (y[0] - m).powi(4)).sum::<f64>() / n as f64;
            let z_v = (v - mo.s[(0, 0)]).abs()
                / (((m4 - v * v).max(0.0) / n as f64).sqrt() + cc.numerics.mc_abs);
            let msg = format!(
                "{n} samples: E {m:.6} vs {:.6} ({z_m:.2} SE), Var {v:.6} vs {:.6} ({z_v:.2} SE); limit {} SE",
                mo.m[0],
                mo.s[(0, 0)],
                cc.numerics.mc_sigmas
            );
            if z_m.max(z_v) <= cc.numerics.mc_sigmas {
                Ok(msg)
            } else {
                Err(msg)
            }
        });
        s.check(&format!("expected.point-mass[{k}]"), || {
            let z = c
                .expected(&g.mean, &vec![0.0; d * d], false)
                .map_err(|e| e.to_string())?;
            let e = c.eval(&g.mean).map_err(|e| e.to_string())?;
            let msg = format!(
                "expected(m, 0) = {:.9} vs eval(m) = {e:.9}, Var = {:.1e}",
                z.m[0],
                z.s[(0, 0)]
            );
            if (z.m[0] - e).abs() <= 1e-9 && z.s[(0, 0)] <= 1e-9 {
                Ok(msg)
            } else {
                Err(msg)
            }
        });
        let j = mo.jac.clone().expect("validated");
        let cell = RefCell::new(&mut c);
        let eval = |m: &[f64], sv: &[f64]| -> Vec<f64> {
            match cell.borrow_mut().expected(m, sv, false) {
                Ok(mo) => vec![mo.m[0], mo.s[(0, 0)]],
                Err(_) => vec![f64::NAN; 2],
            }
        };
        let stack = |a: &pilco_gauss::DMatrix<f64>, b: &pilco_gauss::DMatrix<f64>| {
            let mut out = pilco_gauss::DMatrix::zeros(2, a.ncols());
            out.row_mut(0).copy_from(&a.row(0));
            out.row_mut(1).copy_from(&b.row(0));
            out
        };
        let num = &cc.numerics;
        s.check(&format!("expected.jacobians-m[{k}]"), || {
            let ana = stack(&j.dm_dm, &j.ds_dm);
            fd_verdict(
                "d(E,Var)/dm vs finite differences",
                num,
                |r, c| entry(&cost_row(r), &column(c, Wrt::Mean, d)),
                |h| fd::check(&|m| eval(m, &g.cov), &g.mean, &ana, h),
            )
        });
        s.check(&format!("expected.jacobians-s[{k}]"), || {
            let ana = stack(&j.dm_ds, &j.ds_ds);
            fd_verdict(
                "d(E,Var)/ds vs finite differences",
                num,
                |r, c| entry(&cost_row(r), &column(c, Wrt::Cov, d)),
                |h| fd::check_sym(&|sv| eval(&g.mean, sv), &g.cov, d, &ana, h),
            )
        });
    }
    s.check("no-traps", || {
        if c.traps() == 0 {
            Ok("no call trapped".into())
        } else {
            Err(format!("{} calls trapped", c.traps()))
        }
    });
    Ok(s.checks)
}
