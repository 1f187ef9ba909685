//! The policy objective on a realistic setup (a GP learned from double-integrator data, an RBF
//! policy, the saturating cost): dJ/dθ against finite differences of J, and one propagation
//! step against Monte Carlo.

use pilco_core::gp::GpConfig;
use pilco_core::predict::synthetic::policy;
use pilco_core::predict::{
    Dynamics, Layout, NativeSaturating, Objective, Options, propagate, value,
};
use pilco_gauss::rng::Rng;
use pilco_gauss::{DMatrix, DVector, fd};

fn dynamics(n: usize, seed: u64, noise: f64) -> Dynamics {
    pilco_core::predict::synthetic::dynamics(
        n,
        seed,
        noise,
        &GpConfig {
            sparse_above: 0,
            ..GpConfig::default()
        },
    )
}

#[test]
fn gradient_matches_finite_differences() {
    gradient_matches_finite_differences_with(0.0, 5.0, 1e-4);
}

/// With pilco's variance term (`J = Σ E[c] + b √Var[c]`), averse and seeking; the target near
/// the start and a wider start distribution, so that the cost's predicted spread is not ~0.
#[test]
fn gradient_with_the_variance_term_matches_finite_differences() {
    gradient_matches_finite_differences_with(0.5, 0.5, 0.05);
    gradient_matches_finite_differences_with(-0.2, 0.5, 0.05);
}

/// dJ/dθ against finite differences for the variance term's weight `risk`, the cost's target
/// position and the start's variance.
fn gradient_matches_finite_differences_with(risk: f64, target: f64, var0: f64) {
    // Noise 0.02: with much smaller noise the GP's (K + sn² I)⁻¹ reaches 1e5 and J carries
    // rounding noise of ~1e-8 that finite differences amplify (the analytic gradient is exact,
    // see golden_value.rs); this keeps the check meaningful at 1e-6.
    let dynamics = dynamics(60, 3, 0.02);
    let (mut pol, p) = policy(15, 5);
    let mut cost = NativeSaturating {
        z: DVector::from_vec(vec![target, 0.0]),
        w: DMatrix::identity(2, 2),
    };
    let (m0, s0) = (
        DVector::from_vec(vec![0.0, 0.0]),
        DMatrix::identity(2, 2) * var0,
    );
    let pred = Objective {
        m0: &m0,
        s0: &s0,
        layout: &Layout::plain(2, 1),
        dynamics: &dynamics,
        policy: &mut pol,
        cost: &mut cost,
        horizon: 15,
        options: Options {
            gamma: 1.0,
            risk: risk,
            penalty: None,
        },
    }
    .value_and_grad(&p)
    .unwrap();
    let plain = value(
        &p,
        &m0,
        &s0,
        &Layout::plain(2, 1),
        &dynamics,
        &mut pol,
        &mut cost,
        15,
        1.0,
        false,
    )
    .unwrap();
    let spread: f64 = plain
        .cost_var
        .iter()
        .skip(1)
        .map(|v| v.max(0.0).sqrt())
        .sum();
    assert!(
        risk == 0.0 || spread > 0.1,
        "the cost's predicted spread is too small to test: {spread}"
    );
    // J adds exactly risk · Σ √Var[c_t]
    assert!(
        (pred.j - plain.j - risk * spread).abs() <= 1e-12 * plain.j.abs().max(1.0),
        "J {} vs E-part {} + {risk} x {spread}",
        pred.j,
        plain.j
    );
    let g = pred.djdp.unwrap();
    let ana = DMatrix::from_row_slice(1, p.len(), &g);
    let cell = std::cell::RefCell::new((pol, cost));
    let j = |q: &[f64]| {
        let (pol, cost) = &mut *cell.borrow_mut();
        vec![
            Objective {
                m0: &m0,
                s0: &s0,
                layout: &Layout::plain(2, 1),
                dynamics: &dynamics,
                policy: pol,
                cost,
                horizon: 15,
                options: Options {
                    gamma: 1.0,
                    risk: risk,
                    penalty: None,
                },
            }
            .value(q)
            .unwrap()
            .j,
        ]
    };
    // Step 1e-3: the discrepancy scales as 1/h below it (rounding noise of J ~1e-11), so this
    // is where finite differences are most accurate here.
    let rep = fd::check(&j, &p, &ana, 1e-3);
    assert!(
        rep.max_rel < 1e-6,
        "risk {risk}: dJ/dp vs finite differences: rel {:.2e}, abs {:.2e} at {:?}",
        rep.max_rel,
        rep.max_abs,
        rep.worst
    );
    assert!(plain.j > 0.0 && plain.j < 15.0);
}

/// J over 15 steps from N(m0, s0), undiscounted, with neither the variance term nor limits.
fn plain_objective<'a, 'm>(
    m0: &'a DVector<f64>,
    s0: &'a DMatrix<f64>,
    layout: &'a Layout,
    dynamics: &'a Dynamics,
    policy: &'a mut (dyn pilco_core::predict::PolicyModel + 'm),
    cost: &'a mut (dyn pilco_core::predict::CostModel + Send + 'm),
) -> Objective<'a, 'm> {
    Objective {
        m0,
        s0,
        layout,
        dynamics,
        policy,
        cost,
        horizon: 15,
        options: Options {
            gamma: 1.0,
            risk: 0.0,
            penalty: None,
        },
    }
}

/// J of a split start (`predict::start`): the mean of its components' J, and its gradient
/// against finite differences of that mean.
#[test]
fn a_split_start_gives_the_mean_j_of_its_components_and_its_gradient() {
    use pilco_core::predict::Threads;
    use pilco_core::predict::start::{factor, split};
    let dynamics = dynamics(60, 3, 0.02);
    let (pol, p) = policy(15, 5);
    let cost = NativeSaturating {
        z: DVector::from_vec(vec![0.5, 0.0]),
        w: DMatrix::identity(2, 2),
    };
    let m0 = DVector::from_vec(vec![0.0, 0.0]);
    let s0 = DMatrix::from_row_slice(2, 2, &[0.05, 0.01, 0.01, 0.03]);
    let comps = split(&m0, &s0, &factor(&s0).unwrap(), &[0, 1], 0.5).unwrap();
    let layout = Layout::plain(2, 1);
    let cell = std::cell::RefCell::new((pol, cost));
    let mixture = |q: &[f64], grad: bool| {
        let (pol, cost) = &mut *cell.borrow_mut();
        plain_objective(&m0, &s0, &layout, &dynamics, pol, cost)
            .eval_mixture(&comps, q, grad, Threads::One)
            .unwrap()
    };
    let pred = mixture(&p, true);
    let mut mean = 0.0;
    for c in &comps {
        let (pol, cost) = &mut *cell.borrow_mut();
        mean += value(
            &p, &c.m, &c.s, &layout, &dynamics, pol, cost, 15, 1.0, false,
        )
        .unwrap()
        .j / comps.len() as f64;
    }
    assert!(
        (pred.j - mean).abs() <= 1e-12 * mean,
        "{} vs {mean}",
        pred.j
    );
    // the split is not the start: the components' predictions differ from the whole one's
    let whole = {
        let (pol, cost) = &mut *cell.borrow_mut();
        value(&p, &m0, &s0, &layout, &dynamics, pol, cost, 15, 1.0, false)
            .unwrap()
            .j
    };
    assert!((pred.j - whole).abs() > 1e-6, "{} vs {whole}", pred.j);
    let ana = DMatrix::from_row_slice(1, p.len(), pred.djdp.as_ref().unwrap());
    let rep = fd::check(&|q: &[f64]| vec![mixture(q, false).j], &p, &ana, 1e-3);
    assert!(
        rep.max_rel < 1e-6,
        "mixture dJ/dp vs finite differences: rel {:.2e} at {:?}",
        rep.max_rel,
        rep.worst
    );
    // and on two threads, the same bits
    let two = {
        let (pol, cost) = &mut *cell.borrow_mut();
        rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap()
            .install(|| {
                plain_objective(&m0, &s0, &layout, &dynamics, pol, cost)
                    .eval_mixture(&comps, &p, true, Threads::Two)
                    .unwrap()
            })
    };
    assert_eq!(two.j.to_bits(), pred.j.to_bits());
    assert_eq!(two.djdp, pred.djdp);
}

#[test]
fn one_step_matches_monte_carlo() {
    let dynamics = dynamics(80, 11, 0.002);
    let (mut pol, p) = policy(20, 2);
    let m = DVector::from_vec(vec![1.0, 2.0]);
    let s = DMatrix::from_column_slice(2, 2, &[0.01, 0.002, 0.002, 0.02]);
    let step = propagate(&m, &s, &Layout::plain(2, 1), &dynamics, &mut pol, &p, false).unwrap();
    // Monte Carlo: x ~ N(m, s), u = π(x), Δ ~ GP posterior at (x, u).
    let opt = pilco_gauss::gp_moments::MomentOptions {
        model_variance: true,
        jacobians: false,
        param_jacobians: false,
        jitter: 0.0,
        beta_free: false,
    };
    let l = s.clone().cholesky().unwrap().l();
    let mut rng = Rng::new(99);
    let n = 20000;
    let mut xs = Vec::with_capacity(n);
    for _ in 0..n {
        let z = DVector::from_fn(2, |_, _| rng.normal());
        let x = &m + &l * z;
        let u = pol.act(&p, x.as_slice()).unwrap()[0];
        let xu = DVector::from_vec(vec![x[0], x[1], u]);
        let (pt, _) =
            pilco_gauss::gp_moments::gp_moments(&dynamics.gp, &xu, &DMatrix::zeros(3, 3), &opt)
                .unwrap();
        xs.push([
            x[0] + pt.m[0] + pt.s[(0, 0)].max(0.0).sqrt() * rng.normal(),
            x[1] + pt.m[1] + pt.s[(1, 1)].max(0.0).sqrt() * rng.normal(),
        ]);
    }
    let mean = [
        xs.iter().map(|v| v[0]).sum::<f64>() / n as f64,
        xs.iter().map(|v| v[1]).sum::<f64>() / n as f64,
    ];
    for a in 0..2 {
        let var = xs.iter().map(|v| (v[a] - mean[a]).powi(2)).sum::<f64>() / (n - 1) as f64;
        let se = (var / n as f64).sqrt();
        assert!(
            (mean[a] - step.m[a]).abs() < 5.0 * se,
            "mean[{a}]: MC {} vs {} (se {se:.1e})",
            mean[a],
            step.m[a]
        );
        assert!(
            (var - step.s[(a, a)]).abs() < 0.05 * var,
            "var[{a}]: MC {var} vs {}",
            step.s[(a, a)]
        );
    }
}
