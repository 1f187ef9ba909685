//! The host's native numerics behind a policy plugin (`pilco:plugin/kernels`): the RBF policy's
//! moments through the sandbox have the bits the plugin computes itself, whether the host
//! computes the whole network (`rbf-moments`), only the n² kernel (`pair-kernels`, when it
//! declines the network) or nothing (`host-kernels = false`); and the plugin does hand its work
//! to the host when allowed. The study's shape (D = 2, E = 1) also has the bits of the same
//! policy run natively; a larger one (D = 6, E = 2, products nalgebra would fuse on a CPU with
//! FMA) has them only as the host runs it for a plugin (`pilco_gauss::bits::portable::as_plugin`).

use pilco_gauss::rbf::{Parametrization, RbfController};
use pilco_gauss::rng::Rng;
use pilco_gauss::{DMatrix, DVector, Moments};
use pilco_host::bindings::policy::PolicyContext;
use pilco_host::bindings::types::{Gaussian, Setting, SettingValue};
use pilco_host::plugin::{PolicyPlugin, Runtime, Sandbox};
use pilco_tests::plugin;
use std::sync::Arc;

/// The moments and their Jacobians by name, each as bits.
fn named_bits(mo: &Moments) -> Vec<(&'static str, Vec<u64>)> {
    let mut all = vec![
        ("m", &mo.m.as_slice()),
        ("s", &mo.s.as_slice()),
        ("c", &mo.c.as_slice()),
    ]
    .into_iter()
    .map(|(n, v)| (n, v.to_vec()))
    .collect::<Vec<_>>();
    if let Some(j) = &mo.jac {
        for (n, m) in j.named() {
            all.push((n, m.as_slice().to_vec()));
        }
    }
    all.into_iter()
        .map(|(n, v)| (n, v.iter().map(|x| x.to_bits()).collect()))
        .collect()
}

/// Every number of the moments and their Jacobians, as bits.
fn bits(mo: &Moments) -> Vec<u64> {
    named_bits(mo).into_iter().flat_map(|(_, v)| v).collect()
}

/// Where two results' bits differ: per block, how many entries and the first (empty: none).
fn differences(a: &Moments, b: &Moments) -> String {
    let (na, nb) = (named_bits(a), named_bits(b));
    if na.len() != nb.len() {
        return format!("{} blocks against {}", na.len(), nb.len());
    }
    let mut out = String::new();
    for ((n, x), (_, y)) in na.iter().zip(&nb) {
        if x.len() != y.len() {
            out += &format!("{n}: {} entries against {}; ", x.len(), y.len());
            continue;
        }
        let diff: Vec<usize> = (0..x.len()).filter(|&i| x[i] != y[i]).collect();
        if let Some(&i) = diff.first() {
            out += &format!(
                "{n}: {} of {} differ, first [{i}] {} against {}; ",
                diff.len(),
                x.len(),
                f64::from_bits(x[i]),
                f64::from_bits(y[i])
            );
        }
    }
    out
}

/// The RBF policy for `ctx` with these settings; host kernels on or off.
fn policy_for(
    rt: &Arc<Runtime>,
    ctx: &PolicyContext,
    settings: &[(&str, SettingValue)],
    host_kernels: bool,
) -> PolicyPlugin {
    let file = rt.load(&plugin("rbf_policy")).unwrap();
    let sb = Sandbox {
        host_kernels,
        ..Sandbox::default()
    };
    let mut pol = PolicyPlugin::new(rt, &file, sb).unwrap();
    let settings: Vec<Setting> = settings
        .iter()
        .map(|(k, v)| Setting {
            key: (*k).into(),
            value: v.clone(),
        })
        .collect();
    pol.configure(ctx, &settings).unwrap();
    pol
}

/// The study's RBF policy (D = 2, E = 1) with `basis` centres.
fn policy(rt: &Arc<Runtime>, basis: i64, host_kernels: bool) -> PolicyPlugin {
    let basis = ("basis", SettingValue::Integer(basis));
    policy_for(rt, &pilco_tests::policy_context(), &[basis], host_kernels)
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
    // one call of the host's RBF moments per `moments`, and the n² kernel inside it
    assert_eq!(pol.rbf_calls(), 2 * INPUTS.len() as u64);
    assert_eq!(pol.kernel_calls(), 0);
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
    assert_eq!(on.rbf_calls(), 2 * INPUTS.len() as u64);
    assert_eq!((off.rbf_calls(), off.kernel_calls()), (0, 0));
}

/// A plain task with D = 6 state entries and E = 2 controls.
fn wide_context() -> PolicyContext {
    let d = 6;
    let mut cov = vec![0.0; d * d];
    for k in 0..d {
        cov[k + k * d] = 1e-3;
    }
    pilco_host::plugin::task::Task::plain(vec![1.0; d], vec![0.1; d], 2).plain_policy_context(
        vec![-4.0, -2.0],
        vec![4.0, 2.0],
        Gaussian {
            mean: vec![0.0; d],
            cov,
        },
    )
}

/// Inputs N(m, s) for D = 6 with correlated entries.
fn wide_inputs() -> Vec<(Vec<f64>, Vec<f64>)> {
    let mut rng = Rng::new(41);
    (0..2)
        .map(|_| {
            let m: Vec<f64> = (0..6).map(|_| 0.5 + 0.4 * rng.normal()).collect();
            let a = DMatrix::from_fn(6, 6, |_, _| 0.2 * rng.normal());
            let s = &a * a.transpose() + DMatrix::identity(6, 6) * 0.01;
            (m, s.as_slice().to_vec())
        })
        .collect()
}

#[test]
fn a_network_the_host_computes_has_the_plugins_bits_where_native_products_fuse() {
    let rt = Arc::new(Runtime::new(None).unwrap());
    let ctx = wide_context();
    // 260 pseudo-inputs: products with K (260 x 260) sum their inner index in two blocks
    for (param, basis) in [("weights", 40), ("pseudo-targets", 260)] {
        let settings = [
            ("basis", SettingValue::Integer(basis)),
            ("parametrization", SettingValue::Text(param.into())),
        ];
        let (mut on, mut off) = (
            policy_for(&rt, &ctx, &settings, true),
            policy_for(&rt, &ctx, &settings, false),
        );
        let p = on.init_params(5).unwrap();
        let parametrization = if param == "weights" {
            Parametrization::Weights
        } else {
            Parametrization::PseudoTargets
        };
        let ctrl = RbfController {
            d: 6,
            e: 2,
            nb: basis as usize,
            umax: vec![4.0, 2.0],
            param: parametrization,
        };
        let native = pilco_gauss::bits::portable::as_plugin(|| ctrl.prepare(&p)).unwrap();
        let mut differs = false;
        for (m, s) in wide_inputs() {
            for want in [false, true] {
                let a = on.moments(&p, &m, &s, want).unwrap();
                let b = off.moments(&p, &m, &s, want).unwrap();
                let d = differences(&a, &b);
                assert!(d.is_empty(), "{param}, m = {m:?}, jacobians: {want}: {d}");
                // the host's answer is the SDK's blocks run as a plugin runs them, natively
                let (mv, sm) = (
                    DVector::from_column_slice(&m),
                    DMatrix::from_column_slice(6, 6, &s),
                );
                let plugin_bits =
                    pilco_gauss::bits::portable::as_plugin(|| native.moments(&mv, &sm, want))
                        .unwrap();
                // the policy adds the middle of the control bounds (0 for both here)
                let mut shifted = plugin_bits;
                shifted.m.iter_mut().for_each(|x| *x += 0.0);
                let d = differences(&a, &shifted);
                assert!(d.is_empty(), "{param}, m = {m:?}, jacobians: {want}: {d}");
                let own = native.moments(&mv, &sm, want).unwrap();
                differs |= bits(&own) != bits(&a);
            }
        }
        // Where nalgebra's large products fuse, the host's own bits differ (which is why it
        // computes as a plugin does); elsewhere they are the same.
        assert_eq!(
            differs,
            pilco_gauss::bits::fused::nalgebra_fuses(),
            "{param}"
        );
        assert_eq!(on.rbf_calls(), 4);
        assert_eq!((off.rbf_calls(), off.kernel_calls()), (0, 0));
    }
}

#[test]
fn a_network_above_the_hosts_limit_is_computed_in_the_sandbox() {
    // 2049 centres: E(E+1)/2 n_b² = 4 198 401 is above the host's 2^22 for the network and for
    // its one pair of n² kernels, so the plugin computes everything itself
    let rt = Arc::new(Runtime::new(None).unwrap());
    let (mut on, mut off) = (policy(&rt, 2049, true), policy(&rt, 2049, false));
    let p = on.init_params(9).unwrap();
    let (m, s) = INPUTS[0];
    let a = on.moments(&p, &m, &s, false).unwrap();
    let b = off.moments(&p, &m, &s, false).unwrap();
    assert_eq!(bits(&a), bits(&b));
    // asked once each, declined both times
    assert_eq!((on.rbf_calls(), on.kernel_calls()), (1, 1));
}
