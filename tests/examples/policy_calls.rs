//! The RBF policy's `moments` (100 centres, D = 2, E = 1, the `plugin_calls` bench's case)
//! through the sandbox or natively, repeated: prints a checksum of every output's bits and the
//! time per call. The two checksums are equal (the sandbox's policy has the native bits).
//!
//! On a machine whose speed varies, count instructions instead of timing:
//! `cargo xtask plugins && cargo build --release -p pilco-tests --example policy_calls`, then
//! `valgrind --tool=callgrind --toggle-collect='*policy_calls::calls*'
//! target/release/examples/policy_calls REPS [jac] [native]` (only the calls are counted, not
//! loading and compiling the component). To name the sandbox's functions in that profile, build
//! with `--features pilco-host/perfmap` and run with `PILCO_PERFMAP=1`: wasmtime then writes
//! `/tmp/perf-PID.map` (docs/benchmarks-history.md, issue 13, "counting a plugin call's instructions").
//!
//! `plugin=PATH` runs another build of the policy component (e.g. an older one, for A/B runs
//! with the same host); `host-kernels=off` lets the plugin compute everything itself.

use pilco_gauss::rbf::RbfController;
use pilco_gauss::{DMatrix, DVector, Moments};
use pilco_host::plugin::{PolicyPlugin, Runtime, Sandbox};
use std::sync::Arc;
use std::time::Instant;

/// FNV-1a over the bits of every output.
fn fold(sum: &mut u64, mo: &Moments) {
    let mut add = |x: &[f64]| {
        for v in x {
            *sum = (*sum ^ v.to_bits()).wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    add(mo.m.as_slice());
    add(mo.s.as_slice());
    add(mo.c.as_slice());
    if let Some(j) = mo.jac.as_ref() {
        for x in [&j.dm_dm, &j.dm_ds, &j.ds_dm, &j.ds_ds, &j.dc_dm, &j.dc_ds] {
            add(x.as_slice());
        }
        for x in [&j.dm_dp, &j.ds_dp, &j.dc_dp] {
            add(x.as_slice());
        }
    }
}

/// The repeated calls (the function callgrind's `--toggle-collect` names).
#[inline(never)]
fn calls(reps: usize, mut call: impl FnMut() -> Moments) -> u64 {
    let mut sum = 0xcbf2_9ce4_8422_2325u64;
    for _ in 0..reps {
        fold(&mut sum, &call());
    }
    sum
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let reps: usize = match args.get(1).map(|a| a.parse()) {
        None => 200,
        Some(Ok(r)) => r,
        Some(Err(_)) => {
            eprintln!(
                "policy_calls: REPS must be a whole number, not {:?}",
                args[1]
            );
            std::process::exit(2)
        }
    };
    let jac = args.iter().any(|a| a == "jac");
    let native = args.iter().any(|a| a == "native");
    let host_kernels = !args.iter().any(|a| a == "host-kernels=off");
    let path = args
        .iter()
        .find_map(|a| a.strip_prefix("plugin="))
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| pilco_tests::plugin("rbf_policy"));
    let rt = Arc::new(Runtime::new(None).unwrap_or_else(|e| fail(&e)));
    let file = rt.load(&path).unwrap_or_else(|e| fail(&e));
    let sandbox = Sandbox {
        host_kernels,
        ..Sandbox::default()
    };
    let mut pol = PolicyPlugin::new(&rt, &file, sandbox).unwrap_or_else(|e| fail(&e));
    pol.configure(&pilco_tests::policy_context(), &[])
        .unwrap_or_else(|e| fail(&e));
    let p = pol.init_params(3).unwrap_or_else(|e| fail(&e));
    let (m, s) = (vec![2.0, 1.0], vec![0.05, 0.01, 0.01, 0.08]);
    let t = Instant::now();
    let sum = if native {
        let ctrl = RbfController::weights(2, 1, 100, vec![4.0]);
        let prepared = ctrl.prepare(&p).unwrap_or_else(|e| fail(&e));
        let (mv, sm) = (
            DVector::from_column_slice(&m),
            DMatrix::from_column_slice(2, 2, &s),
        );
        calls(reps, || {
            prepared.moments(&mv, &sm, jac).unwrap_or_else(|e| fail(&e))
        })
    } else {
        calls(reps, || {
            pol.moments(&p, &m, &s, jac).unwrap_or_else(|e| fail(&e))
        })
    };
    let per = t.elapsed().as_secs_f64() / reps.max(1) as f64;
    let what = if native { "native" } else { "sandbox" };
    println!("{what}: checksum {sum:016x}, {:.1} µs per call", per * 1e6);
}

fn fail(e: &dyn std::fmt::Display) -> ! {
    eprintln!("policy_calls: {e:#}");
    std::process::exit(1)
}
