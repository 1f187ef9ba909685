//! The prediction with an angle (pilco's pendulum: state (θ', θ), the policy and the model see
//! (θ', sin θ, cos θ)): the step's Jacobians and dJ/dθ against finite differences, one step
//! against Monte Carlo, and the cost on the augmented state chained back to the state.

use pilco_core::gp::GpConfig;
use pilco_core::predict::cost_at::cost_at;
use pilco_core::predict::synthetic::{pendulum_dynamics, pendulum_layout, pendulum_policy};
use pilco_core::predict::{
    CostModel, Dynamics, NativeRbf, NativeSaturating, Objective, Options, PolicyMismatch,
    PolicyModel, Threads, propagate, value,
};
use pilco_gauss::Moments;
use pilco_gauss::rng::Rng;
use pilco_gauss::{DMatrix, DVector, fd};

/// Noise 0.1 on 40 points: with a much better conditioned fit the GP's (K + sn² I)⁻¹ makes the
/// predicted variances carry rounding noise that finite differences amplify (see objective.rs).
fn dynamics() -> Dynamics {
    pendulum_dynamics(
        40,
        7,
        0.1,
        &GpConfig {
            sparse_above: 0,
            ..GpConfig::default()
        },
    )
}

/// The pendulum's cost: the tip's distance to the upright tip, on (sin θ, cos θ).
fn cost() -> NativeSaturating {
    NativeSaturating {
        z: DVector::from_vec(vec![0.0, std::f64::consts::PI, 0.0, -1.0]),
        w: DMatrix::from_diagonal(&DVector::from_vec(vec![0.0, 0.0, 4.0, 4.0])),
    }
}

fn start() -> (DVector<f64>, DMatrix<f64>) {
    (
        DVector::from_vec(vec![0.3, 0.8]),
        DMatrix::from_column_slice(2, 2, &[0.05, 0.01, 0.01, 0.08]),
    )
}

#[test]
fn step_jacobians_match_finite_differences() {
    let dynamics = dynamics();
    let layout = pendulum_layout();
    let (pol, p) = pendulum_policy(12, 3);
    let (m, s) = start();
    let cell = std::cell::RefCell::new(pol);
    let flat = |m: &[f64], s: &[f64]| -> Vec<f64> {
        let st = propagate(
            &DVector::from_column_slice(m),
            &DMatrix::from_column_slice(2, 2, s),
            &layout,
            &dynamics,
            &mut *cell.borrow_mut(),
            &p,
            false,
        )
        .unwrap();
        st.m.iter().chain(st.s.iter()).copied().collect()
    };
    let st = propagate(
        &m,
        &s,
        &layout,
        &dynamics,
        &mut *cell.borrow_mut(),
        &p,
        true,
    )
    .unwrap();
    let j = st.jac.unwrap();
    let stack = |a: &DMatrix<f64>, b: &DMatrix<f64>| {
        let mut out = DMatrix::zeros(a.nrows() + b.nrows(), a.ncols());
        out.rows_mut(0, a.nrows()).copy_from(a);
        out.rows_mut(a.nrows(), b.nrows()).copy_from(b);
        out
    };
    let rm = fd::check(
        &|x| flat(x, s.as_slice()),
        m.as_slice(),
        &stack(&j.dm_dm, &j.ds_dm),
        1e-3,
    );
    assert!(
        rm.max_rel < 1e-5,
        "d/dm: rel {:.2e} at {:?}",
        rm.max_rel,
        rm.worst
    );
    let rs = fd::check_sym(
        &|x| flat(m.as_slice(), x),
        s.as_slice(),
        2,
        &stack(&j.dm_ds, &j.ds_ds),
        1e-3,
    );
    assert!(
        rs.max_rel < 1e-5,
        "d/ds: rel {:.2e} at {:?}",
        rs.max_rel,
        rs.worst
    );
    let flat_p = |q: &[f64]| -> Vec<f64> {
        let st = propagate(
            &m,
            &s,
            &layout,
            &dynamics,
            &mut *cell.borrow_mut(),
            q,
            false,
        )
        .unwrap();
        st.m.iter().chain(st.s.iter()).copied().collect()
    };
    let rp = fd::check(&flat_p, &p, &stack(&j.dm_dp, &j.ds_dp), 1e-3);
    assert!(
        rp.max_rel < 1e-5,
        "d/dp: rel {:.2e} at {:?}",
        rp.max_rel,
        rp.worst
    );
}

#[test]
fn cost_on_the_augmented_state_chains_back_to_the_state() {
    let layout = pendulum_layout();
    let (m, s) = start();
    let mut c = cost();
    let at = cost_at(&mut c, &layout, &m, &s, true).unwrap();
    let (dm, ds) = at.grad.unwrap();
    let cell = std::cell::RefCell::new(cost());
    let e = |m: &[f64], s: &[f64]| {
        vec![
            cost_at(
                &mut *cell.borrow_mut(),
                &layout,
                &DVector::from_column_slice(m),
                &DMatrix::from_column_slice(2, 2, s),
                false,
            )
            .unwrap()
            .mean,
        ]
    };
    let rm = fd::check(&|x| e(x, s.as_slice()), m.as_slice(), &dm, 1e-5);
    assert!(rm.max_rel < 1e-7, "dE/dm: rel {:.2e}", rm.max_rel);
    let rs = fd::check_sym(&|x| e(m.as_slice(), x), s.as_slice(), 2, &ds, 1e-5);
    assert!(rs.max_rel < 1e-7, "dE/ds: rel {:.2e}", rs.max_rel);
    // the augmented state's moments (what the cost is given) are exact: Monte Carlo
    let aug = layout.augment_gaussian(&m, &s, false);
    let l = s.clone().cholesky().unwrap().l();
    let mut rng = Rng::new(5);
    let n = 40_000;
    let zs: Vec<Vec<f64>> = (0..n)
        .map(|_| layout.augment((&m + &l * DVector::from_fn(2, |_, _| rng.normal())).as_slice()))
        .collect();
    for a in 0..4 {
        let mean = zs.iter().map(|z| z[a]).sum::<f64>() / n as f64;
        let var = zs.iter().map(|z| (z[a] - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        assert!(
            (mean - aug.m[a]).abs() < 5.0 * (var / n as f64).sqrt() + 1e-12,
            "augmented mean[{a}]: MC {mean} vs {}",
            aug.m[a]
        );
        for b in 0..4 {
            let mb = zs.iter().map(|z| z[b]).sum::<f64>() / n as f64;
            let cov = zs.iter().map(|z| (z[a] - mean) * (z[b] - mb)).sum::<f64>() / (n - 1) as f64;
            let vb = zs.iter().map(|z| (z[b] - mb).powi(2)).sum::<f64>() / (n - 1) as f64;
            let se = ((var * vb + cov * cov) / n as f64).sqrt();
            assert!(
                (cov - aug.s[(a, b)]).abs() < 5.0 * se + 1e-12,
                "augmented cov[{a},{b}]: MC {cov} vs {}",
                aug.s[(a, b)]
            );
        }
    }
}

#[test]
fn objective_gradient_matches_finite_differences() {
    let dynamics = dynamics();
    let layout = pendulum_layout();
    let (pol, p) = pendulum_policy(12, 3);
    let (m0, s0) = (
        DVector::from_vec(vec![0.0, 0.0]),
        DMatrix::identity(2, 2) * 0.01,
    );
    let cell = std::cell::RefCell::new((pol, cost()));
    let pred = {
        let (pol, c) = &mut *cell.borrow_mut();
        value(&p, &m0, &s0, &layout, &dynamics, pol, c, 10, 1.0, true).unwrap()
    };
    let ana = DMatrix::from_row_slice(1, p.len(), pred.djdp.as_ref().unwrap());
    let j = |q: &[f64]| {
        let (pol, c) = &mut *cell.borrow_mut();
        vec![
            value(q, &m0, &s0, &layout, &dynamics, pol, c, 10, 1.0, false)
                .unwrap()
                .j,
        ]
    };
    let rep = fd::check(&j, &p, &ana, 1e-3);
    assert!(
        rep.max_rel < 1e-5,
        "dJ/dp: rel {:.2e}, abs {:.2e} at {:?}",
        rep.max_rel,
        rep.max_abs,
        rep.worst
    );
    assert!(pred.j > 0.0 && pred.j <= 10.0);
}

#[test]
fn one_step_matches_monte_carlo() {
    let dynamics = dynamics();
    let layout = pendulum_layout();
    let (mut pol, p) = pendulum_policy(12, 3);
    let (m, s) = (
        DVector::from_vec(vec![0.5, 2.0]),
        DMatrix::from_column_slice(2, 2, &[0.02, 0.004, 0.004, 0.01]),
    );
    let step = propagate(&m, &s, &layout, &dynamics, &mut pol, &p, false).unwrap();
    let opt = pilco_gauss::gp_moments::MomentOptions {
        model_variance: true,
        jacobians: false,
        param_jacobians: false,
        jitter: 0.0,
        beta_free: false,
    };
    let l = s.clone().cholesky().unwrap().l();
    let mut rng = Rng::new(17);
    let n = 20_000;
    let mut xs = Vec::with_capacity(n);
    for _ in 0..n {
        let x = &m + &l * DVector::from_fn(2, |_, _| rng.normal());
        let u = pol.act(&p, &layout.policy_input(x.as_slice())).unwrap()[0];
        let (input, _) = layout.transition(x.as_slice(), &[u], x.as_slice());
        let (pt, _) = pilco_gauss::gp_moments::gp_moments(
            &dynamics.gp,
            &DVector::from_vec(input),
            &DMatrix::zeros(4, 4),
            &opt,
        )
        .unwrap();
        xs.push([
            x[0] + pt.m[0] + pt.s[(0, 0)].max(0.0).sqrt() * rng.normal(),
            x[1] + pt.m[1] + pt.s[(1, 1)].max(0.0).sqrt() * rng.normal(),
        ]);
    }
    for a in 0..2 {
        let mean = xs.iter().map(|v| v[a]).sum::<f64>() / n as f64;
        let var = xs.iter().map(|v| (v[a] - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        assert!(
            (mean - step.m[a]).abs() < 5.0 * (var / n as f64).sqrt() + 1e-3 * var.sqrt(),
            "mean[{a}]: MC {mean} vs {}",
            step.m[a]
        );
        assert!(
            (var - step.s[(a, a)]).abs() < 0.08 * var,
            "var[{a}]: MC {var} vs {}",
            step.s[(a, a)]
        );
    }
}

#[test]
fn augmented_gaussian_jacobians_match_finite_differences() {
    let layout = pendulum_layout();
    let (m, s) = start();
    let aug = layout.augment_gaussian(&m, &s, true);
    let [mdm, mds, sdm, sds] = aug.jac.unwrap();
    let flat = |m: &[f64], s: &[f64]| -> Vec<f64> {
        let a = layout.augment_gaussian(
            &DVector::from_column_slice(m),
            &DMatrix::from_column_slice(2, 2, s),
            false,
        );
        a.m.iter().chain(a.s.iter()).copied().collect()
    };
    let stack = |a: &DMatrix<f64>, b: &DMatrix<f64>| {
        let mut out = DMatrix::zeros(a.nrows() + b.nrows(), a.ncols());
        out.rows_mut(0, a.nrows()).copy_from(a);
        out.rows_mut(a.nrows(), b.nrows()).copy_from(b);
        out
    };
    let rm = fd::check(
        &|x| flat(x, s.as_slice()),
        m.as_slice(),
        &stack(&mdm, &sdm),
        1e-5,
    );
    assert!(
        rm.max_rel < 1e-7,
        "d/dm: rel {:.2e} at {:?}",
        rm.max_rel,
        rm.worst
    );
    let rs = fd::check_sym(
        &|x| flat(m.as_slice(), x),
        s.as_slice(),
        2,
        &stack(&mds, &sds),
        1e-5,
    );
    assert!(
        rs.max_rel < 1e-7,
        "d/ds: rel {:.2e} at {:?}",
        rs.max_rel,
        rs.worst
    );
}

/// The chain rule on a second thread (one step behind the moments), also with the policy's
/// Jacobians from a second instance there (or those alone), gives the bits of the serial
/// prediction: J, dJ/dθ
/// (with the variance term) and every predicted moment.
#[test]
fn the_pipelined_chain_rule_has_the_serial_bits() {
    let dynamics = dynamics();
    let layout = pendulum_layout();
    let (mut pol, p) = pendulum_policy(12, 3);
    let (mut twin, _) = pendulum_policy(12, 3);
    let (mut twin2, _) = pendulum_policy(12, 3);
    let (m0, s0) = start();
    let mut c = cost();
    let mut run = |threads: Threads<'_>| {
        Objective {
            m0: &m0,
            s0: &s0,
            layout: &layout,
            dynamics: &dynamics,
            policy: &mut pol,
            cost: &mut c,
            horizon: 15,
            options: Options {
                gamma: 0.97,
                risk: 0.5,
                penalty: None,
            },
        }
        .eval(&p, true, threads)
        .unwrap()
    };
    let serial = run(Threads::One);
    let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let runs = [
        run(Threads::Two),
        run(Threads::TwoWithTwin(&mut twin)),
        run(Threads::TwinServes(&mut twin2)),
    ];
    for piped in runs {
        assert_eq!(serial.j.to_bits(), piped.j.to_bits());
        assert_eq!(
            bits(serial.djdp.as_ref().unwrap()),
            bits(piped.djdp.as_ref().unwrap())
        );
        assert_eq!(bits(&serial.cost_var), bits(&piped.cost_var));
        for (a, b) in serial.covs.iter().zip(&piped.covs) {
            assert_eq!(bits(a.as_slice()), bits(b.as_slice()));
        }
        assert_eq!(piped.u_mean.len(), 15);
    }
    assert_eq!(serial.means.len(), 16);
}

/// A policy whose control variance moves by one ulp when its Jacobians are asked for.
struct WobblyPolicy(NativeRbf);

impl PolicyModel for WobblyPolicy {
    fn n_params(&self) -> usize {
        self.0.n_params()
    }
    fn moments(
        &mut self,
        p: &[f64],
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jac: bool,
    ) -> anyhow::Result<Moments> {
        let mut out = self.0.moments(p, m, s, want_jac)?;
        if want_jac {
            out.s[(0, 0)] = f64::from_bits(out.s[(0, 0)].to_bits() + 1);
        }
        Ok(out)
    }
}

/// A twin whose values depend on want-jacobians is caught on the second thread: a
/// [`PolicyMismatch`] naming the entry and both values, not a silently different gradient.
#[test]
fn a_twin_whose_values_depend_on_the_jacobians_is_caught() {
    let dynamics = dynamics();
    let layout = pendulum_layout();
    let (mut pol, p) = pendulum_policy(12, 3);
    let mut twin = WobblyPolicy(pendulum_policy(12, 3).0);
    let mut twin2 = WobblyPolicy(pendulum_policy(12, 3).0);
    let (m0, s0) = start();
    let mut c = cost();
    for threads in [
        Threads::TwoWithTwin(&mut twin),
        Threads::TwinServes(&mut twin2),
    ] {
        let err = Objective {
            m0: &m0,
            s0: &s0,
            layout: &layout,
            dynamics: &dynamics,
            policy: &mut pol,
            cost: &mut c,
            horizon: 15,
            options: Options {
                gamma: 0.97,
                risk: 0.0,
                penalty: None,
            },
        }
        .eval(&p, true, threads)
        .expect_err("the mismatch");
        let mismatch = err
            .downcast_ref::<PolicyMismatch>()
            .unwrap_or_else(|| panic!("not a PolicyMismatch: {err:#}"));
        assert_eq!(mismatch.what, "covariance S entry 0");
        assert_eq!(mismatch.with.to_bits(), mismatch.without.to_bits() + 1);
        assert!(err.to_string().contains("without its Jacobians"), "{err}");
    }
}

/// A cost that fails at its `fail_at`-th call.
struct FailingCost {
    inner: NativeSaturating,
    calls: usize,
    fail_at: usize,
}

impl CostModel for FailingCost {
    fn expected(
        &mut self,
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jac: bool,
    ) -> anyhow::Result<Moments> {
        self.calls += 1;
        anyhow::ensure!(
            self.calls != self.fail_at,
            "the cost fails at call {}",
            self.calls
        );
        self.inner.expected(m, s, want_jac)
    }
}

/// A cost that fails on the chain rule's thread (or one step behind on the moments' thread,
/// with the policy's Jacobians served from a twin) is reported as it is serially, and the
/// prediction stops.
#[test]
fn a_failing_cost_is_reported_from_the_pipelined_chain_rule() {
    let dynamics = dynamics();
    let layout = pendulum_layout();
    let (mut pol, p) = pendulum_policy(12, 3);
    let (m0, s0) = start();
    let (mut twin, _) = pendulum_policy(12, 3);
    for mode in 0..3 {
        let threads = match mode {
            0 => Threads::One,
            1 => Threads::Two,
            _ => Threads::TwinServes(&mut twin),
        };
        let mut c = FailingCost {
            inner: cost(),
            calls: 0,
            fail_at: 6,
        };
        let err = Objective {
            m0: &m0,
            s0: &s0,
            layout: &layout,
            dynamics: &dynamics,
            policy: &mut pol,
            cost: &mut c,
            horizon: 15,
            options: Options {
                gamma: 1.0,
                risk: 0.0,
                penalty: None,
            },
        }
        .eval(&p, true, threads)
        .expect_err("the cost's error");
        assert!(
            err.to_string().contains("fails at call 6"),
            "mode {mode}: {err:#}"
        );
        assert_eq!(c.calls, 6, "mode {mode}: the prediction went on");
    }
}
