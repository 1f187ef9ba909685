//! The study's RBF policy's `moments` (100 centres, D = 2, E = 1), natively, repeated: prints a
//! checksum of every output's bits and the time per call. For `valgrind --tool=callgrind`:
//! `cargo build --release -p pilco-gauss --example rbf_calls`, then
//! `valgrind --tool=callgrind target/release/examples/rbf_calls REPS [jac]`.

use pilco_gauss::rbf::RbfController;
use pilco_gauss::rng::Rng;
use pilco_gauss::{DMatrix, DVector};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let reps: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(200);
    let jac = args.get(2).is_some_and(|a| a == "jac");
    let ctrl = RbfController::weights(2, 1, 100, vec![4.0]);
    let mut rng = Rng::new(3);
    let mut p: Vec<f64> = (0..ctrl.n_params()).map(|_| 0.3 * rng.normal()).collect();
    for v in p.iter_mut().take(2) {
        *v = 0.5;
    }
    let prepared = ctrl.prepare(&p).expect("finite parameters");
    let m = DVector::from_column_slice(&[0.2, 0.1]);
    let s = DMatrix::from_column_slice(2, 2, &[0.05, 0.01, 0.01, 0.08]);
    let mut sum = 0xcbf2_9ce4_8422_2325u64;
    let t = Instant::now();
    for _ in 0..reps {
        let mo = prepared.moments(&m, &s, jac).expect("the moments");
        let mut fold = |x: &[f64]| {
            for v in x {
                sum = (sum ^ v.to_bits()).wrapping_mul(0x0000_0100_0000_01b3);
            }
        };
        fold(mo.m.as_slice());
        fold(mo.s.as_slice());
        fold(mo.c.as_slice());
        if let Some(j) = mo.jac.as_ref() {
            for x in [&j.dm_dm, &j.dm_ds, &j.ds_dm, &j.ds_ds, &j.dc_dm, &j.dc_ds] {
                fold(x.as_slice());
            }
            for x in [&j.dm_dp, &j.ds_dp, &j.dc_dp] {
                fold(x.as_slice());
            }
        }
    }
    let per = t.elapsed().as_secs_f64() / reps as f64;
    println!("checksum {sum:016x}, {:.1} µs per call", per * 1e6);
}
