//! The limits' penalty on the objective: d(J + Σ ψ)/dθ against finite differences on a
//! realistic setup (a GP learned from double-integrator data, an RBF policy), each step's
//! probability of leaving the limits against Monte Carlo of the predicted marginal, the same
//! bits on one thread and two, and nothing changed without limits.

use pilco_core::gp::GpConfig;
use pilco_core::predict::limits::outside;
use pilco_core::predict::synthetic::policy;
use pilco_core::predict::{
    Dynamics, Layout, NativeSaturating, Objective, Options, Penalty, StateLimit, Threads,
};
use pilco_gauss::{DMatrix, DVector, fd};

fn dynamics() -> Dynamics {
    pilco_core::predict::synthetic::dynamics(
        60,
        3,
        0.02,
        &GpConfig {
            sparse_above: 0,
            ..GpConfig::default()
        },
    )
}

fn cost() -> NativeSaturating {
    NativeSaturating {
        z: DVector::from_vec(vec![5.0, 0.0]),
        w: DMatrix::identity(2, 2),
    }
}

/// A speed limit the policy's prediction comes near (|v| <= 1.2) and a position limit, with
/// every multiplier `lambda`.
fn options(lambda: f64) -> Options {
    let mut pen = Penalty::new(
        vec![
            StateLimit {
                entry: 1,
                lower: Some(-1.2),
                upper: Some(1.2),
                risk: 0.05,
            },
            StateLimit {
                entry: 0,
                lower: None,
                upper: Some(5.2),
                risk: 0.1,
            },
        ],
        15,
        20.0,
    );
    for l in &mut pen.lambda {
        l.iter_mut().for_each(|x| *x = lambda);
    }
    // the speed's predicted variance widened by what the model missed (a constant)
    pen.extra_var = vec![1e-3, 0.0];
    Options {
        gamma: 1.0,
        risk: 0.0,
        penalty: Some(pen),
    }
}

fn eval(
    p: &[f64],
    opts: &Options,
    want: bool,
    threads: Threads<'_>,
) -> pilco_core::predict::Prediction {
    let (mut pol, _) = policy(15, 5);
    let mut c = cost();
    let (m0, s0) = (
        DVector::from_vec(vec![0.0, 0.0]),
        DMatrix::identity(2, 2) * 1e-2,
    );
    Objective {
        m0: &m0,
        s0: &s0,
        layout: &Layout::plain(2, 1),
        dynamics: &dynamics(),
        policy: &mut pol,
        cost: &mut c,
        horizon: 15,
        options: opts.clone(),
    }
    .eval(p, want, threads)
    .unwrap()
}

#[test]
fn the_penalised_gradient_matches_finite_differences() {
    let (_, p) = policy(15, 5);
    for lambda in [0.0, 3.0] {
        let opts = options(lambda);
        let pred = eval(&p, &opts, true, Threads::One);
        let worst = pred.violation.iter().flatten().cloned().fold(0.0, f64::max);
        assert!(
            worst > 0.05 && pred.penalty > 0.0,
            "the limits must bind to test anything: {:?}",
            pred.violation
        );
        let ana = DMatrix::from_row_slice(1, p.len(), pred.djdp.as_ref().unwrap());
        let f = |q: &[f64]| vec![eval(q, &opts, false, Threads::One).objective()];
        // The penalty's curvature (ρ = 20 on probabilities) and its size limit central
        // differences here: the discrepancy falls as h² from h = 1e-2 (1.3e-3) to 1e-3 and rises
        // as 1/h below (rounding: 3e-6 at 3e-4, 1e-5 at 1e-4) — the analytic gradient is exact
        // to what finite differences can tell, 1e-6 at their best step.
        let rep = fd::check(&f, &p, &ana, 1e-3);
        assert!(
            rep.max_rel < 2e-6,
            "λ {lambda}: d(J + penalty)/dp vs finite differences: rel {:.2e}, abs {:.2e} at {:?}",
            rep.max_rel,
            rep.max_abs,
            rep.worst
        );
    }
}

#[test]
fn each_steps_probability_is_that_of_the_predicted_marginals() {
    let (_, p) = policy(15, 5);
    let pred = eval(&p, &options(1.0), false, Threads::One);
    assert_eq!(pred.violation.len(), 15);
    for t in 1..=15 {
        let (m, s) = (&pred.means[t], &pred.covs[t]);
        let want = [
            outside(m[1], s[(1, 1)] + 1e-3, Some(-1.2), Some(1.2)).0,
            outside(m[0], s[(0, 0)], None, Some(5.2)).0,
        ];
        assert_eq!(pred.violation[t - 1], want, "step {t}");
    }
    // the marginal's probability against samples of the predicted Gaussian
    let mut rng = pilco_gauss::rng::Rng::new(3);
    let t = pred
        .violation
        .iter()
        .enumerate()
        .max_by(|a, b| a.1[0].total_cmp(&b.1[0]))
        .unwrap()
        .0
        + 1;
    let (m, s) = (&pred.means[t], &pred.covs[t]);
    let n = 100_000;
    let sd = (s[(1, 1)] + 1e-3).sqrt();
    let hits = (0..n)
        .filter(|_| (m[1] + sd * rng.normal()).abs() > 1.2)
        .count() as f64
        / n as f64;
    let p1 = outside(m[1], s[(1, 1)] + 1e-3, Some(-1.2), Some(1.2)).0;
    assert!(
        (hits - p1).abs() < 5.0 * (p1 * (1.0 - p1) / n as f64).sqrt() + 1e-4,
        "{hits} vs {p1}"
    );
}

#[test]
fn the_same_bits_on_two_threads_and_nothing_changed_without_limits() {
    let (_, p) = policy(15, 5);
    let opts = options(2.0);
    let one = eval(&p, &opts, true, Threads::One);
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(|| eval(&p, &opts, true, Threads::Two));
    assert_eq!(one.djdp, two.djdp);
    assert_eq!(one.violation, two.violation);
    assert_eq!(one.penalty.to_bits(), two.penalty.to_bits());
    // without limits: value_risk's J and gradient, bit for bit
    let plain = Options {
        gamma: 1.0,
        risk: 0.0,
        penalty: None,
    };
    let a = eval(&p, &plain, true, Threads::One);
    let (mut pol, _) = policy(15, 5);
    let mut c = cost();
    let b = Objective {
        m0: &DVector::from_vec(vec![0.0, 0.0]),
        s0: &(DMatrix::identity(2, 2) * 1e-2),
        layout: &Layout::plain(2, 1),
        dynamics: &dynamics(),
        policy: &mut pol,
        cost: &mut c,
        horizon: 15,
        options: Options {
            gamma: 1.0,
            risk: 0.0,
            penalty: None,
        },
    }
    .value_and_grad(&p)
    .unwrap();
    assert_eq!(a.j.to_bits(), b.j.to_bits());
    assert_eq!(a.djdp, b.djdp);
    assert!(a.violation.is_empty() && a.penalty == 0.0);
    // the penalty leaves J itself alone
    assert_eq!(one.j.to_bits(), a.j.to_bits());
}
