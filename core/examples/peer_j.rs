//! pilco-host's J + dJ/dθ at pilco-matlab's own hyper-parameters, for the side-by-side of
//! `tools/octave/objective_side_by_side.m` (which writes them with `HYP_OUT=FILE`): the same
//! data (`benches/data/study-seed1.json`), policy, cost and horizon, the full GP built from the
//! given hyper-parameters (no training). Prints per case J (to compare with pilco's) and the
//! median time of `REPS` evaluations on one thread (`RAYON_NUM_THREADS=1`, as Octave's) and
//! on the machine's threads.
//!
//!     cargo run --release -p pilco-core --example peer_j -- HYP.json [REPS]

#[path = "../benches/common/mod.rs"]
#[allow(dead_code)]
mod common;

use common::{real_episode, study_task};
use pilco_core::predict::synthetic::policy;
use pilco_core::predict::{Dynamics, Layout, value};
use pilco_gauss::DMatrix;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).expect("usage: peer_j HYP.json [REPS]");
    let reps: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(9);
    let cases: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("read HYP.json")).expect("JSON");
    let cases = match cases {
        serde_json::Value::Array(a) => a,
        one => vec![one],
    };
    let (mut pol, _) = policy(100, 1);
    let (mut cost, m0, s0) = study_task();
    println!("    n   J (pilco-matlab)   J (pilco-host)   |ΔJ|        ms (median of {reps})");
    for c in cases {
        let n = c["n"].as_u64().expect("n") as usize;
        let hyp: Vec<f64> = c["hyp"]
            .as_array()
            .expect("hyp")
            .iter()
            .flat_map(|r| match r {
                serde_json::Value::Array(a) => a.iter().map(|x| x.as_f64().unwrap()).collect(),
                x => vec![x.as_f64().unwrap()],
            })
            .collect();
        // Octave's jsonencode writes a matrix row by row: (D+2) rows of E values
        let e = 2;
        let hyp = DMatrix::from_row_slice(hyp.len() / e, e, &hyp);
        let (x, y, p) = real_episode(n);
        let gp =
            pilco_core::gp::model::full(&x, &y, &hyp).expect("the GP at pilco's hyper-parameters");
        let dynamics = Dynamics { gp };
        let mut times = Vec::new();
        let mut j = 0.0;
        for _ in 0..reps {
            let t = Instant::now();
            let r = value(
                &p,
                &m0,
                &s0,
                &Layout::plain(2, 1),
                &dynamics,
                &mut pol,
                &mut cost,
                40,
                1.0,
                true,
            )
            .expect("J");
            times.push(t.elapsed().as_secs_f64() * 1e3);
            j = r.j;
        }
        times.sort_by(f64::total_cmp);
        let pj = c["J"].as_f64().unwrap_or(f64::NAN);
        println!(
            "{n:>5}   {pj:>16.6}   {j:>14.6}   {:.1e}    {:.1}",
            (pj - j).abs(),
            times[reps / 2]
        );
    }
}
