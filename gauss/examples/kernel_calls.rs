//! One prediction step's kernel (the `kernel` bench's inputs: the study's dynamics GP, D = 3,
//! all reductions) on the calling thread, repeated: prints the outputs' checksum and the time
//! per step. For counting instructions per visited entry, which this VM's timings are too noisy
//! to compare: `cargo build --release -p pilco-gauss --example kernel_calls`, then
//! `valgrind --tool=callgrind --toggle-collect='*kernel::pass*' target/release/examples/kernel_calls N REPS [PAIRS]`
//! (instructions divided by REPS times the entries printed).

#[path = "../benches/common/mod.rs"]
mod common;

use pilco_gauss::kernel::KernelInput;
use pilco_gauss::kernel::offload::pair_kernels_serial;
use std::time::Instant;

/// Argument `i` parsed, `default` when absent; a bad one ends the program with its name.
fn arg<T: std::str::FromStr>(args: &[String], i: usize, name: &str, default: T) -> T {
    match args.get(i) {
        None => default,
        Some(a) => a.parse().unwrap_or_else(|_| {
            eprintln!("kernel_calls: {name} must be a non-negative integer, not {a:?}");
            std::process::exit(2)
        }),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = arg(&args, 1, "N (training inputs)", 200);
    let reps: usize = arg(&args, 2, "REPS", 10);
    // The pairs to run (all three by default; `0`, `1`, `2` for one: (0,0), (1,0), (1,1)).
    let pick: Vec<usize> = match args.get(3) {
        None => vec![0, 1, 2],
        Some(a) => a
            .split(',')
            .map(|p| match p.parse::<usize>() {
                Ok(k) if k < 3 => k,
                _ => {
                    eprintln!("kernel_calls: PAIRS are 0, 1 or 2, comma-separated, not {a:?}");
                    std::process::exit(2)
                }
            })
            .collect(),
    };
    let mut pairs = common::step(n, 5);
    let mut k = 0;
    pairs.retain(|_| {
        k += 1;
        pick.contains(&(k - 1))
    });
    let inputs: Vec<KernelInput<'_>> = pairs.iter().map(|p| p.input()).collect();
    let entries: u64 = pairs.iter().map(|p| p.entries()).sum();
    let mut sum = 0;
    let t = Instant::now();
    for _ in 0..reps {
        sum = common::checksum(&pair_kernels_serial(&inputs));
    }
    let per = t.elapsed().as_secs_f64() / reps as f64;
    println!(
        "kernel n = {n}: checksum {sum:016x}, {entries} entries per step, {:.1} µs per step",
        per * 1e6
    );
}
