//! Where cold GP training's time goes, on the objective bench's data (`transitions(n, 3,
//! 0.002)`: the double integrator, 3 inputs, 2 outputs, full GP):
//! `cargo run --release -p pilco-core --example gp_fit -- [N [REPS [FITS]]]` (640 20 3).
//!
//! Prints the mean time of one negative log marginal likelihood of the second output at
//! pilco's initial hyper-parameters, without and with its gradient (REPS calls each); of faer's
//! Cholesky factorisation and inverse of an n x n kernel matrix (unit length-scales, 1e-4 on
//! the diagonal; REPS each); then FITS cold `fit`s with the evaluations each output used and
//! their nlml (whose bits are the check that a change kept the results).

use pilco_core::gp::linalg::LltWork;
use pilco_core::gp::train::{NlmlWork, column_std, initial_hyp, nlml_in};
use pilco_core::gp::{GpConfig, fit};
use pilco_core::predict::synthetic::transitions;
use pilco_gauss::DMatrix;
use std::time::Instant;

fn arg(k: usize, default: usize) -> usize {
    match std::env::args().nth(k) {
        None => default,
        Some(s) => s.parse().unwrap_or_else(|_| {
            eprintln!("gp_fit: argument {k} must be a whole number, not {s:?}");
            std::process::exit(2)
        }),
    }
}

fn ms_per(t: Instant, reps: usize) -> f64 {
    t.elapsed().as_secs_f64() * 1e3 / reps as f64
}

fn main() {
    let (n, reps, fits) = (arg(1, 640), arg(2, 20).max(1), arg(3, 3));
    let (x, y) = transitions(n, 3, 0.002);
    let x_std = column_std(&x);
    let y1 = y.column(1).into_owned();
    let y_std = column_std(&DMatrix::from_column_slice(n, 1, y1.as_slice()))[0];
    let lh = initial_hyp(&x_std, y_std);
    let mut work = NlmlWork::new(n);
    let mut g = vec![0.0; lh.len()];
    for grad in [false, true] {
        let t = Instant::now();
        for _ in 0..reps {
            let g = if grad { Some(&mut g[..]) } else { None };
            nlml_in(&mut work, &lh, &x, &y1, None, g).expect("the bench's data factorise");
        }
        let what = if grad {
            "with its gradient"
        } else {
            "value only"
        };
        println!("nlml, n = {n}, {what}: {:.2} ms", ms_per(t, reps));
    }
    let mut a = vec![0.0; n * n];
    for j in 0..n {
        for i in 0..n {
            let s: f64 = (0..3).map(|k| (x[(i, k)] - x[(j, k)]).powi(2)).sum();
            a[j * n + i] = (-0.5 * s).exp();
        }
    }
    let mut llt = LltWork::new(n);
    let t = Instant::now();
    for _ in 0..reps {
        llt.factor("the kernel matrix", &a, 1e-4, 1e-10)
            .expect("a kernel matrix with 1e-4 on its diagonal factorises");
    }
    println!("faer Cholesky, {n} x {n}: {:.2} ms", ms_per(t, reps));
    let t = Instant::now();
    for _ in 0..reps {
        let _ = llt.inverse_lower();
    }
    println!("faer inverse from the factor: {:.2} ms", ms_per(t, reps));
    let cfg = GpConfig {
        sparse_above: 0,
        ..GpConfig::default()
    };
    for _ in 0..fits {
        let t = Instant::now();
        let (_, r) = fit(&x, &y, None, &cfg).expect("the bench's data fit");
        println!(
            "cold fit: {:.1} ms, evaluations per output {:?}, nlml {:?}",
            ms_per(t, 1),
            r.evals,
            r.nlml
        );
    }
}
