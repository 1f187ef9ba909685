//! An installed offload takes the n² kernels of `kernel::pair_kernels` (a plugin hands them to
//! its host this way), and when it declines they run here as before. Its own test binary: the
//! offload is installed for the whole process.

use pilco_gauss::DMatrix;
use pilco_gauss::kernel::offload::{pair_kernels_serial, set_offload};
use pilco_gauss::kernel::{KernelInput, KernelOutput, pair_kernels};
use std::sync::atomic::{AtomicUsize, Ordering};

static ASKED: AtomicUsize = AtomicUsize::new(0);

/// Declines pairs of 5 points; marks its answers (sum = 42) otherwise.
fn offload(inps: &[KernelInput<'_>]) -> Option<Vec<KernelOutput>> {
    ASKED.fetch_add(1, Ordering::Relaxed);
    if inps[0].alpha.len() == 5 {
        return None;
    }
    let mut out = pair_kernels_serial(inps);
    out.iter_mut().for_each(|o| o.sum = 42.0);
    Some(out)
}

fn run(n: usize) -> (f64, f64) {
    let v: Vec<f64> = (0..n).map(|i| 0.1 * i as f64 - 0.2).collect();
    let m = DMatrix::from_fn(n, 2, |i, k| 0.05 * (i + k) as f64);
    let inp = KernelInput {
        alpha: &v,
        gamma: &v,
        u: &m,
        xi: &m,
        nu: &m,
        wa: &v,
        wb: &v,
        ik: None,
        symmetric: true,
        reductions: true,
        qb: false,
    };
    let got = pair_kernels(&[inp]).pop().unwrap().sum;
    (got, pair_kernels_serial(&[inp]).pop().unwrap().sum)
}

#[test]
fn an_installed_offload_runs_the_kernels_and_may_decline() {
    let (before, serial) = run(6);
    assert_eq!(before.to_bits(), serial.to_bits());
    assert_ne!(serial, 42.0);
    assert!(set_offload(offload));
    assert!(!set_offload(offload), "the first installation stays");
    assert_eq!(run(6).0, 42.0);
    let (declined, serial) = run(5);
    assert_eq!(declined.to_bits(), serial.to_bits());
    assert_eq!(ASKED.load(Ordering::Relaxed), 2);
}
