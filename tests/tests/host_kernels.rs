//! The host's native kernels behind a policy plugin (`pilco:plugin/kernels`): the RBF policy's
//! moments through the sandbox have the bits of the same policy run natively, whether the host
//! computes the n² kernel or the plugin does (`host-kernels = false`), and the plugin does hand
//! it to the host when allowed.

use pilco_gauss::rbf::RbfController;
use pilco_gauss::{DMatrix, DVector, Moments};
use pilco_host::bindings::types::{Setting, SettingValue};
use pilco_host::plugin::{PolicyPlugin, Runtime, Sandbox};
use pilco_tests::plugin;
use std::sync::Arc;

/// Every number of the moments and their Jacobians, as bits.
fn bits(mo: &Moments) -> Vec<u64> {
    let mut all = vec![mo.m.as_slice(), mo.s.as_slice(), mo.c.as_slice()];
    if let Some(j) = &mo.jac {
        all.extend(
            [
                &j.dm_dm, &j.ds_dm, &j.dc_dm, &j.dm_ds, &j.ds_ds, &j.dc_ds, &j.dm_dp, &j.ds_dp,
                &j.dc_dp,
            ]
            .map(|m| m.as_slice()),
        );
    }
    all.concat().iter().map(|x| x.to_bits()).collect()
}

/// The RBF policy with `basis` centres, configured; host kernels on or off.
fn policy(rt: &Arc<Runtime>, basis: i64, host_kernels: bool) -> PolicyPlugin {
    let file = rt.load(&plugin("rbf_policy")).unwrap();
    let sb = Sandbox {
        host_kernels,
        ..Sandbox::default()
    };
    let mut pol = PolicyPlugin::new(rt, &file, sb).unwrap();
    let set = Setting {
        key: "basis".into(),
        value: SettingValue::Integer(basis),
    };
    pol.configure(&pilco_tests::policy_context(), &[set])
        .unwrap();
    pol
}

const INPUTS: [([f64; 2], [f64; 4]); 3] = [
    ([2.0, 1.0], [0.05, 0.01, 0.01, 0.08]),
    ([0.0, 0.0], [1e-4, 0.0, 0.0, 1e-4]),
    ([4.5, -0.3], [0.3, -0.02, -0.02, 0.01]),
];

#[test]
fn the_policy_in_the_sandbox_has_the_native_bits_through_the_hosts_kernels() {
    let rt = Arc::new(Runtime::new(None).unwrap());
    let mut pol = policy(&rt, 100, true);
    let p = pol.init_params(3).unwrap();
    let native = RbfController::weights(2, 1, 100, vec![4.0])
        .prepare(&p)
        .unwrap();
    for (m, s) in INPUTS {
        let (mv, sm) = (
            DVector::from_column_slice(&m),
            DMatrix::from_column_slice(2, 2, &s),
        );
        for want in [false, true] {
            let got = pol.moments(&p, &m, &s, want).unwrap();
            let expected = native.moments(&mv, &sm, want).unwrap();
            assert_eq!(bits(&got), bits(&expected), "m = {m:?}, jacobians: {want}");
        }
    }
    // one call of the host's kernels per `moments` (the policy's one output pair)
    assert_eq!(pol.kernel_calls(), 2 * INPUTS.len() as u64);
}

#[test]
fn the_kernels_computed_in_the_sandbox_have_the_bits_of_the_hosts() {
    // 300 centres: above the size where the host's own kernel would split rows between threads
    let rt = Arc::new(Runtime::new(None).unwrap());
    let (mut on, mut off) = (policy(&rt, 300, true), policy(&rt, 300, false));
    let p = on.init_params(8).unwrap();
    for (m, s) in INPUTS {
        for want in [false, true] {
            let a = on.moments(&p, &m, &s, want).unwrap();
            let b = off.moments(&p, &m, &s, want).unwrap();
            assert_eq!(bits(&a), bits(&b), "m = {m:?}, jacobians: {want}");
        }
    }
    assert_eq!(on.kernel_calls(), 2 * INPUTS.len() as u64);
    assert_eq!(off.kernel_calls(), 0);
}
