//! One prediction step of a wider plant's dynamics model: the cart-pole's GP (D = 6 inputs
//! x, x', θ', sin θ, cos θ, u; E = 4 outputs, so 10 output pairs), fitted on the first N
//! transitions of a pilco-host cart-pole run (`tests/data/cart_pole_transitions.json`), asked
//! for its moments with the model uncertainty and the Jacobians at a Gaussian input, REPS
//! times on this thread. Prints a checksum of every number of the moments and Jacobians
//! (equal before and after a change that keeps the numerics) and the time per call. The DI's
//! D = 3 hides what grows with D² and D³; this is the step the cart-pole's J repeats 40 times.
//! `cargo build --release -p pilco-core --example moments_calls`, then
//! `target/release/examples/moments_calls [N [REPS]]` (240 200), or under
//! `valgrind --tool=callgrind` (less a run with REPS = 0: the fit).

#[path = "../benches/common/mod.rs"]
#[allow(dead_code)]
mod common;

use common::cart_pole_transitions;
use pilco_core::gp::{GpConfig, fit};
use pilco_gauss::gp_moments::{MomentOptions, gp_moments};
use pilco_gauss::{DMatrix, DVector};
use std::time::Instant;

fn arg(k: usize, default: usize) -> usize {
    match std::env::args().nth(k) {
        None => default,
        Some(s) => s.parse().unwrap_or_else(|_| {
            eprintln!("moments_calls: argument {k} must be a whole number, not {s:?}");
            std::process::exit(2)
        }),
    }
}

fn main() {
    let (n, reps) = (arg(1, 240), arg(2, 200));
    let (x, y) = cart_pole_transitions(usize::MAX);
    let total = x.nrows();
    if n < 3 || n > total {
        eprintln!("moments_calls: N must be 3..={total} (the fixture's transitions), not {n}");
        std::process::exit(2)
    }
    let (x, y) = (x.rows(0, n).into_owned(), y.rows(0, n).into_owned());
    let cfg = GpConfig {
        sparse_above: 0,
        ..GpConfig::default()
    };
    let (gp, _) = fit(&x, &y, None, &cfg).expect("the fixture fits");
    // The input: the mean of the training inputs, covariance a tenth of theirs.
    let d = x.ncols();
    let m = DVector::from_fn(d, |k, _| x.column(k).mean());
    let xc = DMatrix::from_fn(n, d, |i, k| x[(i, k)] - m[k]);
    let s = (xc.transpose() * &xc) * (0.1 / (n - 1) as f64);
    let opt = MomentOptions {
        model_variance: true,
        jacobians: true,
        param_jacobians: false,
        jitter: 0.0,
        beta_free: false,
    };
    let mut sum = 0u64;
    let t = Instant::now();
    for _ in 0..reps {
        let (mo, _) = gp_moments(&gp, &m, &s, &opt).expect("moments");
        let jac = mo.jac.as_ref().expect("Jacobians");
        let blocks = [&mo.m.as_slice(), &mo.s.as_slice(), &mo.c.as_slice()];
        sum = blocks
            .into_iter()
            .flat_map(|b| b.iter())
            .chain(jac.named().into_iter().flat_map(|(_, b)| b.as_slice()))
            .fold(sum, |h, v| h.rotate_left(5) ^ (v + 0.0).to_bits());
    }
    println!(
        "cart-pole GP, n = {n}, D = {d}, E = {}: {:.1} µs per call with Jacobians, checksum {sum:016x}",
        y.ncols(),
        t.elapsed().as_secs_f64() * 1e6 / reps.max(1) as f64
    );
}
