//! Checks for a plugin's own native tests (`cargo test`, with `crate-type = ["cdylib", "rlib"]`):
//! the Jacobians of a policy's or a cost's moments against finite differences, and the
//! moments against Monte Carlo samples of `act` / `eval`. `pilco-host conform` runs the same
//! kind of checks on the built component; these find a wrong derivative before you build it.
//!
//! ```ignore
//! #[test]
//! fn jacobians_and_moments() {
//!     let mut c = MyCost::default();
//!     c.bind(&pilco_sdk::testing::cost_context(&[1.0, 0.0], &[0.5, 0.5])).unwrap();
//!     let (m, s) = pilco_sdk::testing::gaussian(&[0.8, 0.1], &[0.04, 0.01]);
//!     pilco_sdk::testing::check_cost(&c, &m, &s).unwrap();
//! }
//! ```

use crate::cost::{Cost, CostContext};
use crate::policy::{Policy, PolicyContext};
use crate::types::{AugmentedEntry, EntryKind, Gaussian};
use pilco_gauss::rng::Rng;
use pilco_gauss::{DMatrix, DVector, Moments, fd};

/// Relative tolerance of the finite-difference checks (pilco's checkgrad metric).
pub const FD_TOLERANCE: f64 = 1e-6;
/// Monte Carlo samples, and how many standard errors a moment may be off.
pub const MC_SAMPLES: usize = 40_000;
pub const MC_SIGMAS: f64 = 5.0;

/// A Gaussian with mean `m` and a diagonal covariance `var`.
pub fn gaussian(m: &[f64], var: &[f64]) -> (DVector<f64>, DMatrix<f64>) {
    (
        DVector::from_column_slice(m),
        DMatrix::from_diagonal(&DVector::from_column_slice(var)),
    )
}

fn entries(d: usize) -> Vec<AugmentedEntry> {
    (0..d)
        .map(|i| AugmentedEntry {
            name: format!("x{i}"),
            unit: String::new(),
            source: i as u32,
            kind: EntryKind::Value,
        })
        .collect()
}

/// A cost context for a state without angles: `target` and the task's `scales`.
pub fn cost_context(target: &[f64], scales: &[f64]) -> CostContext {
    CostContext {
        state_dim: target.len() as u32,
        entries: entries(target.len()),
        target: target.to_vec(),
        scales: scales.to_vec(),
    }
}

/// A policy context for a state without angles: control bounds ±`u_max`, the initial state
/// N(`initial`, 0.01² I), `target`, scales 1.
pub fn policy_context(initial: &[f64], target: &[f64], u_max: &[f64]) -> PolicyContext {
    let d = initial.len();
    PolicyContext {
        state_dim: d as u32,
        inputs: entries(d),
        control_min: u_max.iter().map(|u| -u).collect(),
        control_max: u_max.to_vec(),
        initial_state: Gaussian {
            mean: initial.to_vec(),
            cov: DMatrix::<f64>::from_diagonal_element(d, d, 1e-4)
                .as_slice()
                .to_vec(),
        },
        target: target.to_vec(),
        scales: vec![1.0; d],
    }
}

fn flat(mo: &Moments) -> Vec<f64> {
    mo.m.iter()
        .chain(mo.s.iter())
        .chain(mo.c.iter())
        .copied()
        .collect()
}

fn stack(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(a.nrows() + b.nrows() + c.nrows(), a.ncols());
    out.rows_mut(0, a.nrows()).copy_from(a);
    out.rows_mut(a.nrows(), b.nrows()).copy_from(b);
    out.rows_mut(a.nrows() + b.nrows(), c.nrows()).copy_from(c);
    out
}

fn verdict(what: &str, r: &fd::FdReport) -> Result<(), String> {
    if r.max_rel < FD_TOLERANCE {
        Ok(())
    } else {
        Err(format!(
            "{what}: relative error {:.2e} (tolerance {FD_TOLERANCE:.0e}), absolute {:.2e}; worst entry {:?} (row, column): analytic {:.6e}, numeric {:.6e}",
            r.max_rel, r.max_abs, r.worst, r.worst_values.1, r.worst_values.0
        ))
    }
}

/// The Jacobians of a block `f(p, m, s)` with respect to m, s (symmetric perturbations) and
/// p (when `p` is not empty) against finite differences.
pub fn check_block(
    name: &str,
    f: &dyn Fn(&[f64], &DVector<f64>, &DMatrix<f64>, bool) -> Moments,
    p: &[f64],
    m: &DVector<f64>,
    s: &DMatrix<f64>,
) -> Result<(), String> {
    let d = m.len();
    let mo = f(p, m, s, true);
    let j = mo
        .jac
        .as_ref()
        .ok_or_else(|| format!("{name}: no Jacobians returned"))?;
    let eval = |pp: &[f64], mm: &[f64], ss: &[f64]| {
        flat(&f(
            pp,
            &DVector::from_column_slice(mm),
            &DMatrix::from_column_slice(d, d, ss),
            false,
        ))
    };
    let h = 1e-5;
    verdict(
        &format!("{name} d/dm"),
        &fd::check(
            &|x| eval(p, x, s.as_slice()),
            m.as_slice(),
            &stack(&j.dm_dm, &j.ds_dm, &j.dc_dm),
            h,
        ),
    )?;
    verdict(
        &format!("{name} d/ds"),
        &fd::check_sym(
            &|x| eval(p, m.as_slice(), x),
            s.as_slice(),
            d,
            &stack(&j.dm_ds, &j.ds_ds, &j.dc_ds),
            h,
        ),
    )?;
    if !p.is_empty() {
        verdict(
            &format!("{name} d/dp"),
            &fd::check(
                &|x| eval(x, m.as_slice(), s.as_slice()),
                p,
                &stack(&j.dm_dp, &j.ds_dp, &j.dc_dp),
                h,
            ),
        )?;
    }
    Ok(())
}

/// The mean, covariance and inv(s)·cov[x, y] of `mo` against Monte Carlo samples of
/// y = `sample(x)`, x ~ N(m, s), within [`MC_SIGMAS`] standard errors.
pub fn monte_carlo(
    name: &str,
    mo: &Moments,
    m: &DVector<f64>,
    s: &DMatrix<f64>,
    sample: &dyn Fn(&[f64]) -> Vec<f64>,
) -> Result<(), String> {
    let (d, e, n) = (m.len(), mo.m.len(), MC_SAMPLES);
    let l = s
        .clone()
        .cholesky()
        .ok_or_else(|| format!("{name}: the input covariance is not positive definite"))?
        .l();
    let mut rng = Rng::new(42);
    let (mut xs, mut ys) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        let z = DVector::from_fn(d, |_, _| rng.normal());
        let x = m + &l * z;
        ys.push(sample(x.as_slice()));
        xs.push(x);
    }
    let ybar: Vec<f64> = (0..e)
        .map(|a| ys.iter().map(|y| y[a]).sum::<f64>() / n as f64)
        .collect();
    let xbar = xs.iter().fold(DVector::zeros(d), |acc, x| acc + x) / n as f64;
    let cov = |a: usize, b: usize| {
        ys.iter()
            .map(|y| (y[a] - ybar[a]) * (y[b] - ybar[b]))
            .sum::<f64>()
            / (n - 1) as f64
    };
    let cxy = s * &mo.c;
    for a in 0..e {
        let se = (cov(a, a) / n as f64).sqrt();
        if (ybar[a] - mo.m[a]).abs() > MC_SIGMAS * se + 1e-9 {
            return Err(format!(
                "{name}: mean[{a}] is {} but Monte Carlo gives {} (standard error {se:.1e})",
                mo.m[a], ybar[a]
            ));
        }
        for b in 0..e {
            let se = ((cov(a, a) * cov(b, b) + cov(a, b).powi(2)) / n as f64).sqrt();
            if (cov(a, b) - mo.s[(a, b)]).abs() > MC_SIGMAS * se + 1e-9 {
                return Err(format!(
                    "{name}: cov[{a},{b}] is {} but Monte Carlo gives {} (standard error {se:.1e})",
                    mo.s[(a, b)],
                    cov(a, b)
                ));
            }
        }
        for k in 0..d {
            let xy = xs
                .iter()
                .zip(&ys)
                .map(|(x, y)| (x[k] - xbar[k]) * (y[a] - ybar[a]))
                .sum::<f64>()
                / (n - 1) as f64;
            let se = (s[(k, k)] * cov(a, a) / n as f64).sqrt();
            if (xy - cxy[(k, a)]).abs() > MC_SIGMAS * se + 1e-9 {
                return Err(format!(
                    "{name}: cov[x{k}, y{a}] is {} but Monte Carlo gives {xy} (standard error {se:.1e})",
                    cxy[(k, a)]
                ));
            }
        }
    }
    Ok(())
}

/// A bound policy's `moments` at x ~ N(m, s): Jacobians against finite differences, and the
/// moments against Monte Carlo samples of `act` (take a narrow s for a squashed policy: its
/// moments treat the unsquashed control as Gaussian, as pilco's do).
pub fn check_policy<P: Policy>(
    policy: &P,
    params: &[f64],
    m: &DVector<f64>,
    s: &DMatrix<f64>,
) -> Result<(), String> {
    let f = |p: &[f64], m: &DVector<f64>, s: &DMatrix<f64>, jac: bool| {
        policy
            .moments(p, m, s, jac)
            .unwrap_or_else(|e| panic!("policy moments failed: {e:?}"))
    };
    check_block("policy moments", &f, params, m, s)?;
    let mo = f(params, m, s, false);
    monte_carlo("policy moments", &mo, m, s, &|x| {
        policy
            .act(params, x)
            .unwrap_or_else(|e| panic!("act failed: {e:?}"))
    })
}

/// A bound cost's `expected` at x ~ N(m, s): Jacobians against finite differences, and the
/// mean and variance against Monte Carlo samples of `eval`.
pub fn check_cost<C: Cost>(cost: &C, m: &DVector<f64>, s: &DMatrix<f64>) -> Result<(), String> {
    let f = |_: &[f64], m: &DVector<f64>, s: &DMatrix<f64>, jac: bool| {
        cost.expected(m, s, jac)
            .unwrap_or_else(|e| panic!("expected failed: {e:?}"))
    };
    let mo = f(&[], m, s, true);
    let j = mo.jac.as_ref().ok_or("cost: no Jacobians returned")?;
    let d = m.len();
    let eval = |mm: &[f64], ss: &[f64]| {
        let o = f(
            &[],
            &DVector::from_column_slice(mm),
            &DMatrix::from_column_slice(d, d, ss),
            false,
        );
        vec![o.m[0], o.s[(0, 0)]]
    };
    let two = |a: &DMatrix<f64>, b: &DMatrix<f64>| {
        let mut out = DMatrix::zeros(2, a.ncols());
        out.row_mut(0).copy_from(&a.row(0));
        out.row_mut(1).copy_from(&b.row(0));
        out
    };
    verdict(
        "cost d/dm",
        &fd::check(
            &|x| eval(x, s.as_slice()),
            m.as_slice(),
            &two(&j.dm_dm, &j.ds_dm),
            1e-5,
        ),
    )?;
    verdict(
        "cost d/ds",
        &fd::check_sym(
            &|x| eval(m.as_slice(), x),
            s.as_slice(),
            d,
            &two(&j.dm_ds, &j.ds_ds),
            1e-5,
        ),
    )?;
    // a cost's C is not part of its contract: compare the mean and the variance
    monte_carlo_mean_var("cost", mo.m[0], mo.s[(0, 0)], m, s, &|x| {
        cost.eval(x)
            .unwrap_or_else(|e| panic!("eval failed: {e:?}"))
    })
}

fn monte_carlo_mean_var(
    name: &str,
    mean: f64,
    var: f64,
    m: &DVector<f64>,
    s: &DMatrix<f64>,
    sample: &dyn Fn(&[f64]) -> f64,
) -> Result<(), String> {
    let (d, n) = (m.len(), MC_SAMPLES);
    let l = s
        .clone()
        .cholesky()
        .ok_or_else(|| format!("{name}: the input covariance is not positive definite"))?
        .l();
    let mut rng = Rng::new(42);
    let ys: Vec<f64> = (0..n)
        .map(|_| {
            let x = m + &l * DVector::from_fn(d, |_, _| rng.normal());
            sample(x.as_slice())
        })
        .collect();
    let ybar = ys.iter().sum::<f64>() / n as f64;
    let v = ys.iter().map(|y| (y - ybar).powi(2)).sum::<f64>() / (n - 1) as f64;
    let m4 = ys.iter().map(|y| (y - ybar).powi(4)).sum::<f64>() / n as f64;
    let (se_m, se_v) = (
        (v / n as f64).sqrt(),
        ((m4 - v * v).max(0.0) / n as f64).sqrt(),
    );
    if (ybar - mean).abs() > MC_SIGMAS * se_m + 1e-9 {
        return Err(format!(
            "{name}: the expected cost is {mean} but Monte Carlo gives {ybar} (standard error {se_m:.1e})"
        ));
    }
    if (v - var).abs() > MC_SIGMAS * se_v + 1e-9 {
        return Err(format!(
            "{name}: the cost's variance is {var} but Monte Carlo gives {v} (standard error {se_v:.1e})"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use pilco_gauss::Jacobians;

    #[test]
    fn a_wrong_jacobian_is_reported_with_both_values() {
        // M = 2 m (one input, one output), with the sign of dM/dm wrong
        let f = |_p: &[f64], m: &DVector<f64>, _s: &DMatrix<f64>, want: bool| -> Moments {
            let mut jac = Jacobians::zeros(1, 1, 0);
            jac.dm_dm[(0, 0)] = -2.0;
            Moments {
                m: DVector::from_element(1, 2.0 * m[0]),
                s: DMatrix::zeros(1, 1),
                c: DMatrix::zeros(1, 1),
                jac: want.then_some(jac),
            }
        };
        let (m, s) = gaussian(&[0.3], &[0.01]);
        let e = check_block("doubling", &f, &[], &m, &s).unwrap_err();
        assert!(
            e.contains("doubling d/dm") && e.contains("analytic -2.0") && e.contains("numeric 2.0"),
            "{e}"
        );
    }
}
