//! One J + dJ/dθ of the default study's real episode (`benches/data/study-seed1.json`), native
//! policy and cost, repeated: prints a checksum of J and the gradient's bits (equal before and
//! after a change that keeps the numerics) and the time per evaluation. Small enough to run
//! under `valgrind --tool=callgrind`, whose instruction counts do not depend on the machine's
//! load: `cargo build --release -p pilco-core --example one_eval`, then
//! `valgrind --tool=callgrind target/release/examples/one_eval N REPS [sparse]`.

#[path = "../benches/common/mod.rs"]
#[allow(dead_code)]
mod common;

use common::{real_episode, study_task};
use pilco_core::gp::{GpConfig, fit};
use pilco_core::predict::synthetic::policy;
use pilco_core::predict::{Dynamics, Layout, value};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(200);
    let reps: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(20);
    let sparse = args.get(3).is_some_and(|a| a == "sparse");
    let (mut pol, _) = policy(100, 1);
    let (mut cost, m0, s0) = study_task();
    let (x, y, p) = real_episode(n);
    let cfg = GpConfig {
        sparse_above: if sparse { 200 } else { 0 },
        inducing: 200,
        ..GpConfig::default()
    };
    let dynamics = Dynamics {
        gp: fit(&x, &y, None, &cfg).expect("the fixture fits").0,
    };
    let layout = Layout::plain(2, 1);
    let mut sum = 0u64;
    let t = Instant::now();
    for _ in 0..reps {
        let r = value(
            &p, &m0, &s0, &layout, &dynamics, &mut pol, &mut cost, 40, 1.0, true,
        )
        .expect("J");
        let g = r.djdp.expect("gradient");
        sum = g
            .iter()
            .chain(std::iter::once(&r.j))
            .fold(sum, |h, v| h.rotate_left(5) ^ (v + 0.0).to_bits());
    }
    let per = t.elapsed().as_secs_f64() / reps as f64;
    println!(
        "n = {n}{}: {:.3} ms per J + dJ/dθ, checksum {sum:016x}",
        if sparse { " (FITC 200)" } else { "" },
        per * 1e3
    );
}
