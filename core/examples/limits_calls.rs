//! Instruction counts of J + dJ/dθ with and without limits, for callgrind (which counts the
//! same for the same binary and inputs whatever else the machine does):
//!
//!     cargo build --release -p pilco-core --example limits_calls
//!     valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/limits_calls MODE N
//!
//! MODE: `setup` (fit the GP only), `none`, `speed` (|v| <= 4) or `both` (and 0 <= x <= 5.5);
//! N evaluations at n = 640 transitions, 40 steps, n_b = 100, on one thread. The extra
//! instructions per evaluation are (I(MODE) − I(none)) / N.

use pilco_core::gp::GpConfig;
use pilco_core::predict::synthetic::{dynamics, policy};
use pilco_core::predict::{
    Layout, NativeSaturating, Objective, Options, Penalty, StateLimit, Threads,
};
use pilco_gauss::{DMatrix, DVector};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).map(String::as_str).unwrap_or("none");
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3);
    let dyn_ = dynamics(
        640,
        7,
        0.002,
        &GpConfig {
            sparse_above: 0,
            ..GpConfig::default()
        },
    );
    if mode == "setup" {
        return;
    }
    let (mut pol, p) = policy(100, 1);
    let mut cost = NativeSaturating {
        z: DVector::from_vec(vec![5.0, 0.0]),
        w: DMatrix::identity(2, 2),
    };
    let (m0, s0) = (
        DVector::from_vec(vec![0.0, 0.0]),
        DMatrix::identity(2, 2) * 1e-4,
    );
    let lim = |entry, lower, upper| StateLimit {
        entry,
        lower: Some(lower),
        upper: Some(upper),
        risk: 0.05,
    };
    let limits = match mode {
        "speed" => vec![lim(1, -4.0, 4.0)],
        "both" => vec![lim(1, -4.0, 4.0), lim(0, 0.0, 5.5)],
        _ => vec![],
    };
    let opts = Options {
        gamma: 1.0,
        risk: 0.0,
        penalty: (!limits.is_empty()).then(|| {
            let mut pen = Penalty::new(limits, 40, 20.0);
            // every term active: its gradient is computed at every step
            pen.lambda
                .iter_mut()
                .for_each(|l| l.iter_mut().for_each(|x| *x = 1.0));
            pen
        }),
    };
    let mut j = 0.0;
    for _ in 0..n {
        let pred = Objective {
            m0: &m0,
            s0: &s0,
            layout: &Layout::plain(2, 1),
            dynamics: &dyn_,
            policy: &mut pol,
            cost: &mut cost,
            horizon: 40,
            options: opts.clone(),
        }
        .eval(&p, true, Threads::One)
        .unwrap();
        j += pred.objective();
    }
    println!("{mode}: {n} evaluations, Σ objective {j:.6}");
}
