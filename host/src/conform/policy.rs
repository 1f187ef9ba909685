//! Conformance suite of the `policy` interface.

use super::names::{Wrt, column, entry, moment_row};
use super::same_bits::{flat, same_values, same_with_host_kernels};
use super::{Check, Suite, expect_guest_error, mc, settings_checks};
use crate::conform::cases::{Cases, Context, GaussianCase, Numerics};
use crate::plugin::{LoadError, PluginFile, PolicyPlugin, Runtime, Sandbox};
use pilco_gauss::rng::Rng;
use pilco_gauss::{DMatrix, Moments, fd};
use std::cell::RefCell;
use std::sync::Arc;

/// Stack three Jacobian blocks (M, S, C rows) into one matrix.
fn stack(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(a.nrows() + b.nrows() + c.nrows(), a.ncols());
    out.rows_mut(0, a.nrows()).copy_from(a);
    out.rows_mut(a.nrows(), b.nrows()).copy_from(b);
    out.rows_mut(a.nrows() + b.nrows(), c.nrows()).copy_from(c);
    out
}

/// Monte Carlo check of (M, S, C) against `f` applied to samples of N(m, s).
pub(crate) fn monte_carlo(
    case: &GaussianCase,
    mo: &Moments,
    num: &Numerics,
    rng: &mut Rng,
    mut f: impl FnMut(&[f64]) -> Result<Vec<f64>, String>,
) -> Result<String, String> {
    let d = case.mean.len();
    let xs = mc::sample(&case.mean, &case.cov, num.mc_samples, rng);
    let ys = xs.iter().map(|x| f(x)).collect::<Result<Vec<_>, _>>()?;
    let n = num.mc_samples as f64;
    let e = ys[0].len();
    let my = mc::mean(&ys);
    let sy = mc::cross_cov(&ys, &ys);
    let sxy = mc::cross_cov(&xs, &ys);
    let s = DMatrix::from_column_slice(d, d, &case.cov);
    let cov_xu = &s * &mo.c; // D x E
    let mut worst = (0.0f64, String::new());
    for a in 0..e {
        let var = sy[a + a * e].max(mo.s[(a, a)]);
        let z = (my[a] - mo.m[a]).abs() / ((var / n).sqrt() + num.mc_abs);
        if z > worst.0 {
            worst = (z, format!("mean[{a}]: MC {:.6} vs {:.6}", my[a], mo.m[a]));
        }
        for b in 0..e {
            let se = ((sy[a + a * e] * sy[b + b * e] + sy[a + b * e].powi(2)) / n).sqrt();
            let z = (sy[a + b * e] - mo.s[(a, b)]).abs() / (se + num.mc_abs);
            if z > worst.0 {
                worst = (
                    z,
                    format!(
                        "cov[{a},{b}]: MC {:.6} vs {:.6}",
                        sy[a + b * e],
                        mo.s[(a, b)]
                    ),
                );
            }
        }
        for k in 0..d {
            let se = (s[(k, k)] * sy[a + a * e] / n).sqrt();
            let z = (sxy[k + a * d] - cov_xu[(k, a)]).abs() / (se + num.mc_abs);
            if z > worst.0 {
                worst = (
                    z,
                    format!(
                        "cov[x{k},y{a}]: MC {:.6} vs {:.6}",
                        sxy[k + a * d],
                        cov_xu[(k, a)]
                    ),
                );
            }
        }
    }
    let msg = format!(
        "{} samples, worst deviation {:.2} standard errors ({}); limit {} SE",
        num.mc_samples, worst.0, worst.1, num.mc_sigmas
    );
    if worst.0 <= num.mc_sigmas {
        Ok(msg)
    } else {
        Err(msg)
    }
}

/// Run a finite-difference check at the configured step and at 10x and 0.1x of it, and judge
/// the best: rounding noise in ill-conditioned plugins (an RBF network's weights can reach 1e4)
/// favours larger steps, curvature smaller ones; a wrong derivative fails at every step.
/// A finite-difference verdict: the measured errors next to the thresholds, and the worst entry
/// by name with its analytic and numerical value. Tries a larger and a smaller step when the
/// configured one fails (the best of the three counts).
pub(crate) fn fd_verdict(
    what: &str,
    num: &Numerics,
    name: impl Fn(usize, usize) -> String,
    run: impl Fn(f64) -> fd::FdReport,
) -> Result<String, String> {
    let score = |r: &fd::FdReport| r.max_rel.min(r.max_abs / num.fd_abs * num.fd_rel);
    let mut best = (num.fd_step, run(num.fd_step));
    if !best.1.passes(num.fd_rel, num.fd_abs) {
        for h in [num.fd_step * 10.0, num.fd_step / 10.0] {
            let r = run(h);
            if score(&r) < score(&best.1) {
                best = (h, r);
            }
        }
    }
    let (h, rep) = best;
    let (numeric, analytic) = rep.worst_values;
    let msg = format!(
        "{what}: relative error {:.1e} (limit {:.0e}) or absolute {:.1e} (limit {:.0e}); largest at {}: analytic {analytic:.6e}, numeric {numeric:.6e} (step {h:.0e})",
        rep.max_rel,
        num.fd_rel,
        rep.max_abs,
        num.fd_abs,
        name(rep.worst.0, rep.worst.1)
    );
    if rep.passes(num.fd_rel, num.fd_abs) {
        Ok(msg)
    } else {
        Err(msg)
    }
}

pub fn suite(
    rt: &Arc<Runtime>,
    file: &Arc<PluginFile>,
    cases: &Cases,
    sandbox: &Sandbox,
    plant_ctx: Option<&Context>,
) -> Result<Vec<Check>, LoadError> {
    let pc = &cases.policy;
    let cx = plant_ctx.unwrap_or(&pc.context);
    let ctx = cx.policy();
    let (d, u) = (cx.state_dim as usize, cx.control_min.len());
    let mut s = Suite::new();
    let mut p = PolicyPlugin::new(rt, file, sandbox.clone())?;
    let info0 = p.info().clone();
    s.check("describe.valid", || {
        Ok(format!(
            "{} v{}, {} settings",
            info0.name,
            info0.version,
            info0.settings.len()
        ))
    });
    {
        let mut fresh = PolicyPlugin::new(rt, file, sandbox.clone())?;
        s.check("act.before-configure", || {
            expect_guest_error(fresh.act(&[0.0], &vec![0.0; d]), "act before configure")
        });
    }
    settings_checks(&mut s, &info0.settings, |st| {
        p.configure(&ctx, st).map(|_| ())
    });
    let Some(cs) = super::case_settings(&mut s, &cases.policy.settings) else {
        return Ok(s.checks);
    };
    let configured = s.check("configure.context", || {
        let i = p.configure(&ctx, &cs).map_err(|e| e.to_string())?;
        Ok(format!(
            "bound to D={d}, U={u}: P={} parameters in {} blocks",
            i.param_count,
            i.params.len()
        ))
    });
    if !configured {
        return Ok(s.checks);
    }
    // A second instance that computes everything in the sandbox, for the kernels' contract.
    let mut inside = if sandbox.host_kernels {
        let sb = Sandbox {
            host_kernels: false,
            ..sandbox.clone()
        };
        let mut q = PolicyPlugin::new(rt, file, sb)?;
        q.configure(&ctx, &cs).ok().map(|_| q)
    } else {
        None
    };
    let np = p.param_count();
    let info_blocks = p.info().params.clone();
    let params = match p.init_params(cases.seed) {
        Ok(v) => v,
        Err(e) => {
            s.check("init-params", || Err(e.to_string()));
            return Ok(s.checks);
        }
    };
    s.check("init-params.deterministic", || {
        let again = p.init_params(cases.seed).map_err(|e| e.to_string())?;
        if again == params {
            Ok(format!("{np} parameters, same for the same seed"))
        } else {
            Err("init-params(seed) differs between calls".into())
        }
    });
    let states = cx.states(&pc.states, d, false);
    if states.is_empty() {
        s.not_run(
            "act.outputs",
            format!("no case state has the policy's D = {d} inputs (give `[policy] states`, or `--plant`)"),
        );
    } else {
        s.check("act.outputs", || {
            let mut out = Vec::new();
            for x in &states {
                let a = p.act(&params, x).map_err(|e| e.to_string())?;
                let b = p.act(&params, x).map_err(|e| e.to_string())?;
                if a != b {
                    return Err(format!("act({x:?}) is not deterministic: {a:?} then {b:?}"));
                }
                out.push(format!("{a:.3?}"));
            }
            Ok(format!(
                "{} states, controls within bounds: {}",
                out.len(),
                out.join(" ")
            ))
        });
    }
    let x0 = cx.initial_mean.clone();
    s.check("act.grid", || {
        let target = ctx.target.clone();
        let (states, desc) = super::state_grid(&x0, &target, 20, cases.seed);
        for x in &states {
            p.act(&params, x)
                .map_err(|e| format!("at the state {x:?} (of the grid: {desc}): {e}"))?;
        }
        Ok(format!("controls finite and within bounds at {desc}"))
    });
    s.check("act.wrong-length", || {
        expect_guest_error(p.act(&params, &vec![0.0; d + 1]), "a state of length D+1")?;
        expect_guest_error(
            p.act(&params[..np.saturating_sub(1)], &x0),
            "params of length P-1",
        )
    });
    s.check("act.nan", || {
        expect_guest_error(p.act(&params, &vec![f64::NAN; d]), "a NaN state")
    });
    s.check("moments.wrong-length", || {
        expect_guest_error(
            p.moments(
                &params,
                &vec![0.0; d + 1],
                &vec![0.0; (d + 1) * (d + 1)],
                false,
            ),
            "a Gaussian of dimension D+1",
        )
    });
    let inputs: Vec<GaussianCase> = cx.inputs(&pc.inputs, d, false);
    if inputs.is_empty() {
        s.not_run(
            "moments",
            format!(
                "no case input has the policy's D = {d} inputs: the moment, Monte Carlo and Jacobian checks did not run (give `[[policy.inputs]]`, or `--plant` for inputs in a plant's range)"
            ),
        );
    }
    let mut rng = Rng::new(cases.seed ^ 0x5eed);
    for (k, g) in inputs.iter().enumerate() {
        let mo = match p.moments(&params, &g.mean, &g.cov, true) {
            Ok(m) => m,
            Err(e) => {
                s.check(&format!("moments.outputs[{k}]"), || Err(e.to_string()));
                continue;
            }
        };
        s.check(&format!("moments.outputs[{k}]"), || {
            Ok(format!(
                "M = {:.4?}, S = {:.4?}: finite, S symmetric PSD, Jacobians of the declared shapes",
                mo.m.as_slice(),
                mo.s.as_slice()
            ))
        });
        s.check(&format!("moments.same-without-jacobians[{k}]"), || {
            let v = p
                .moments(&params, &g.mean, &g.cov, false)
                .map_err(|e| e.to_string())?;
            same_values(&mo, &v)
        });
        if let Some(q) = inside.as_mut() {
            s.check(&format!("moments.same-without-host-kernels[{k}]"), || {
                let v = q
                    .moments(&params, &g.mean, &g.cov, true)
                    .map_err(|e| format!("without the host's kernels: {e}"))?;
                same_with_host_kernels(&mo, &v, p.kernel_calls() + p.rbf_calls())
            });
        }
        s.check(&format!("moments.monte-carlo[{k}]"), || {
            monte_carlo(g, &mo, &pc.numerics, &mut rng, |x| {
                p.act(&params, x).map_err(|e| e.to_string())
            })
        });
        let j = mo.jac.clone().expect("validated");
        let cell = RefCell::new(&mut p);
        let eval = |pp: &[f64], m: &[f64], sv: &[f64]| -> Vec<f64> {
            match cell.borrow_mut().moments(pp, m, sv, false) {
                Ok(mo) => flat(&mo),
                Err(_) => vec![f64::NAN; u + u * u + d * u],
            }
        };
        let num = &pc.numerics;
        let blocks = info_blocks.clone();
        let named = |wrt: Wrt, r: usize, c: usize| entry(&moment_row(r, u, d), &column(c, wrt, d));
        s.check(&format!("moments.jacobians-m[{k}]"), || {
            let ana = stack(&j.dm_dm, &j.ds_dm, &j.dc_dm);
            fd_verdict(
                "d(M,S,C)/dm vs finite differences",
                num,
                |r, c| named(Wrt::Mean, r, c),
                |h| fd::check(&|m| eval(&params, m, &g.cov), &g.mean, &ana, h),
            )
        });
        s.check(&format!("moments.jacobians-s[{k}]"), || {
            let ana = stack(&j.dm_ds, &j.ds_ds, &j.dc_ds);
            fd_verdict(
                "d(M,S,C)/ds vs finite differences",
                num,
                |r, c| named(Wrt::Cov, r, c),
                |h| fd::check_sym(&|sv| eval(&params, &g.mean, sv), &g.cov, d, &ana, h),
            )
        });
        s.check(&format!("moments.jacobians-p[{k}]"), || {
            let ana = stack(&j.dm_dp, &j.ds_dp, &j.dc_dp);
            fd_verdict(
                &format!("d(M,S,C)/dp ({np} parameters) vs finite differences"),
                num,
                |r, c| named(Wrt::Params(&blocks), r, c),
                |h| fd::check(&|pp| eval(pp, &g.mean, &g.cov), &params, &ana, h),
            )
        });
    }
    s.check("moments.point-mass", || {
        let mo = p
            .moments(&params, &x0, &vec![0.0; d * d], false)
            .map_err(|e| e.to_string())?;
        let a = p.act(&params, &x0).map_err(|e| e.to_string())?;
        let range = (0..u)
            .map(|i| cx.control_max[i] - cx.control_min[i])
            .fold(0.0, f64::max);
        let diff = (0..u).map(|i| (mo.m[i] - a[i]).abs()).fold(0.0, f64::max);
        let msg = format!("|moments(x0, 0).M - act(x0)| = {diff:.2e} (control range {range})");
        if diff <= 1e-3 * range.max(1e-12) {
            Ok(msg)
        } else {
            Err(msg)
        }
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
