//! Synthetic problems for tests and benchmarks: a GP learned from random transitions of the
//! study's double integrator (native, exact zero-order hold), and a smooth RBF policy.

use super::models::{Dynamics, NativeRbf};
use crate::gp::{GpConfig, fit};
use pilco_gauss::DMatrix;
use pilco_gauss::rbf::RbfController;
use pilco_gauss::rng::Rng;

/// One exact zero-order-hold step of m dv/dt = −c v + u (m = 0.5, c = 0.1, dt = 0.1).
pub fn zoh(x: [f64; 2], u: f64) -> [f64; 2] {
    let (m, c, dt) = (0.5f64, 0.1f64, 0.1f64);
    let a = c / m;
    let phi1 = -(-a * dt).exp_m1() / a;
    let phi2 = (dt - phi1) / a;
    [
        x[0] + x[1] * phi1 + u / m * phi2,
        x[1] * (-a * dt).exp() + u / m * phi1,
    ]
}

/// `n` random transitions (inputs [x, v, u], targets Δx) with target noise `noise`.
pub fn transitions(n: usize, seed: u64, noise: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut rng = Rng::new(seed);
    let mut x = DMatrix::zeros(n, 3);
    let mut y = DMatrix::zeros(n, 2);
    for i in 0..n {
        let s = [rng.range(-0.5, 5.5), rng.range(-6.0, 6.0)];
        let u = rng.range(-4.0, 4.0);
        let next = zoh(s, u);
        x[(i, 0)] = s[0];
        x[(i, 1)] = s[1];
        x[(i, 2)] = u;
        for a in 0..2 {
            y[(i, a)] = next[a] - s[a] + noise * rng.normal();
        }
    }
    (x, y)
}

/// A GP of the double integrator from `n` random transitions.
pub fn dynamics(n: usize, seed: u64, noise: f64, cfg: &GpConfig) -> Dynamics {
    let (x, y) = transitions(n, seed, noise);
    let (gp, _) = fit(&x, &y, None, cfg).expect("synthetic data fit");
    Dynamics { gp }
}

/// An RBF policy (weights form) over [position, velocity], u_max = 4, that roughly drives the
/// car towards 2.5 m.
pub fn policy(nb: usize, seed: u64) -> (NativeRbf, Vec<f64>) {
    let c = RbfController::weights(2, 1, nb, vec![4.0]);
    let mut rng = Rng::new(seed);
    let mut p = vec![0.0; c.n_params()];
    let [_, oi, ot] = c.offsets();
    p[0] = 1.5f64.ln();
    p[1] = 2.0f64.ln();
    for i in 0..nb {
        p[oi + i] = rng.range(-0.5, 5.5);
        p[oi + nb + i] = rng.range(-4.0, 4.0);
        p[ot + i] = 0.3 * ((2.5 - p[oi + i]) * 0.6).tanh() - 0.05 * p[oi + nb + i];
    }
    (NativeRbf::new(c), p)
}

/// One Euler-integrated step (10 substeps) of pilco's pendulum, state (θ', θ), θ an angle,
/// hanging at 0: θ'' = (u − b θ' − m g l sin θ / 2) / (m l² / 3), l = 1, m = 1, b = 0.01.
pub fn pendulum_step(x: [f64; 2], u: f64, dt: f64) -> [f64; 2] {
    let (l, m, b, g) = (1.0f64, 1.0f64, 0.01f64, 9.82f64);
    let (mut w, mut th) = (x[0], x[1]);
    let h = dt / 10.0;
    for _ in 0..10 {
        let acc = (u - b * w - m * g * l * th.sin() / 2.0) / (m * l * l / 3.0);
        th += h * w;
        w += h * acc;
    }
    [w, th]
}

/// The pendulum's layout: angle θ (entry 1); policy and model see (θ', sin θ, cos θ).
pub fn pendulum_layout() -> super::Layout {
    super::Layout::with_angles(2, 1, vec![1])
}

/// `n` random transitions of the pendulum (states θ' ∈ [−6, 6], θ ∈ [−4, 4], u ∈ [−2.5, 2.5]):
/// inputs θ', sin θ, cos θ, u (n x 4); targets the changes of θ' and θ (n x 2) plus N(0, noise²).
pub fn pendulum_transitions(n: usize, seed: u64, noise: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let layout = pendulum_layout();
    let mut rng = Rng::new(seed);
    let mut x = DMatrix::zeros(n, 4);
    let mut y = DMatrix::zeros(n, 2);
    for i in 0..n {
        let s = [rng.range(-6.0, 6.0), rng.range(-4.0, 4.0)];
        let u = rng.range(-2.5, 2.5);
        let next = pendulum_step(s, u, 0.1);
        let (input, target) = layout.transition(&s, &[u], &next);
        for k in 0..4 {
            x[(i, k)] = input[k];
        }
        for k in 0..2 {
            y[(i, k)] = target[k] + noise * rng.normal();
        }
    }
    (x, y)
}

/// A GP of the pendulum from `n` random transitions ([`pendulum_transitions`]).
pub fn pendulum_dynamics(n: usize, seed: u64, noise: f64, cfg: &GpConfig) -> Dynamics {
    let (x, y) = pendulum_transitions(n, seed, noise);
    let (gp, _) = fit(&x, &y, None, cfg).expect("synthetic pendulum fit");
    Dynamics { gp }
}

/// An RBF policy (weights form) over (θ', sin θ, cos θ), u_max = 2.5.
pub fn pendulum_policy(nb: usize, seed: u64) -> (NativeRbf, Vec<f64>) {
    let c = RbfController::weights(3, 1, nb, vec![2.5]);
    let mut rng = Rng::new(seed);
    let mut p = vec![0.0; c.n_params()];
    let [_, oi, ot] = c.offsets();
    p[0] = 2.0f64.ln();
    p[1] = 0.7f64.ln();
    p[2] = 0.7f64.ln();
    for i in 0..nb {
        let th = rng.range(-3.0, 3.0);
        p[oi + i] = rng.range(-3.0, 3.0);
        p[oi + nb + i] = th.sin();
        p[oi + 2 * nb + i] = th.cos();
        p[ot + i] = 0.5 * rng.normal();
    }
    (NativeRbf::new(c), p)
}
