//! What the core benches share: the study's task and the real learning episode of
//! `data/study-seed1.json` (made by `tools/bench/objective_fixture.py`), and a cart-pole run's
//! transitions (`tests/data/cart_pole_transitions.json`).

use pilco_core::predict::NativeSaturating;
use pilco_gauss::{DMatrix, DVector};

/// The study's cost (saturating, target [5, 0], W = I) and start N([0, 0], 1e-4 I).
pub fn study_task() -> (NativeSaturating, DVector<f64>, DMatrix<f64>) {
    let cost = NativeSaturating {
        z: DVector::from_vec(vec![5.0, 0.0]),
        w: DMatrix::identity(2, 2),
    };
    (
        cost,
        DVector::from_vec(vec![0.0, 0.0]),
        DMatrix::identity(2, 2) * 1e-4,
    )
}

/// The study's last policy search: its training data (first `n` transitions) and the policy it
/// started from.
pub fn real_episode(n: usize) -> (DMatrix<f64>, DMatrix<f64>, Vec<f64>) {
    let text = include_str!("../data/study-seed1.json");
    let v: serde_json::Value = serde_json::from_str(text).expect("the fixture is JSON");
    let rows = |key: &str, cols: usize| {
        let a = v[key].as_array().expect("rows");
        let n = n.min(a.len());
        DMatrix::from_fn(n, cols, |i, j| a[i][j].as_f64().expect("a number"))
    };
    let p = v["policy_params"]
        .as_array()
        .expect("parameters")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect();
    (rows("inputs", 3), rows("targets", 2), p)
}

/// The first `n` (at most all 640) transitions of a pilco-host cart-pole run (seed 1, 16
/// episodes of 40 steps): inputs (x, x', θ', sin θ, cos θ, u), n x 6, and targets, the
/// changes of (x, x', θ', θ), n x 4.
pub fn cart_pole_transitions(n: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let text = include_str!("../../tests/data/cart_pole_transitions.json");
    let v: serde_json::Value = serde_json::from_str(text).expect("the fixture is JSON");
    let rows = |key: &str| {
        let a = v[key].as_array().expect("rows");
        let n = n.min(a.len());
        let cols = a[0].as_array().expect("a row").len();
        DMatrix::from_fn(n, cols, |i, j| a[i][j].as_f64().expect("a number"))
    };
    (rows("inputs"), rows("targets"))
}
