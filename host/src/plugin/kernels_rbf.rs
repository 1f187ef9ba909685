//! The host's side of `pilco:plugin/kernels` `rbf-moments` (`wit/kernels.wit`): a policy's
//! whole squashed RBF network, its moments and Jacobians computed natively on copies of what
//! the plugin sends, with the bits the plugin would get itself: the SDK's own
//! [`Prepared::moments`] run inside [`pilco_gauss::portable::as_plugin`] (products rounded as
//! in wasm, the n² kernel in one block of rows per pair).
//!
//! Every field is checked before anything is computed (lengths against D, E and n_b, finite
//! values, the limits), and one call is bounded ([`MAX_ENTRIES`] of n² work), since the
//! plugin's time limit cannot cut a host function off. A refusal is an `Err` naming the field;
//! the SDK then computes the moments itself. Nothing here traps or panics on what a plugin
//! sends: the computation runs under `catch_unwind` as a last guard.

use crate::bindings::kernels::{RbfJacobians, RbfNetwork, RbfOutput};
use crate::plugin::kernels::MAX_ENTRIES;
use pilco_gauss::gp::GpSet;
use pilco_gauss::rbf::{Parametrization, Prepared, RbfController};
use pilco_gauss::{DMatrix, DVector, Moments};

/// Largest state dimension D (the Jacobians with respect to s have D² columns).
pub const MAX_D: u32 = 32;
/// Most controls E.
pub const MAX_E: u32 = 8;

/// `what` has `len` entries, all finite.
fn field(what: &str, v: &[f64], len: usize) -> Result<(), String> {
    if v.len() != len {
        return Err(format!("{what} has {} entries, expected {len}", v.len()));
    }
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(format!("{what}[{i}] is {}, expected a finite number", v[i])),
        None => Ok(()),
    }
}

/// Per-control n_b x n_b matrices: E of them, or none.
fn squares(what: &str, v: Vec<Vec<f64>>, e: usize, nb: usize) -> Result<Vec<DMatrix<f64>>, String> {
    if v.len() != e {
        return Err(format!(
            "net.{what} has {} matrices, expected {e} (one per control)",
            v.len()
        ));
    }
    v.into_iter()
        .enumerate()
        .map(|(a, m)| {
            field(&format!("net.{what}[{a}]"), &m, nb * nb)?;
            Ok(DMatrix::from_vec(nb, nb, m))
        })
        .collect()
}

/// The network as the SDK prepared it, checked.
fn prepared(net: RbfNetwork, want: bool) -> Result<Prepared, String> {
    if !(1..=MAX_D).contains(&net.d) {
        return Err(format!("net.d is {}, expected 1..={MAX_D}", net.d));
    }
    if !(1..=MAX_E).contains(&net.e) {
        return Err(format!("net.e is {}, expected 1..={MAX_E}", net.e));
    }
    let (d, e) = (net.d as usize, net.e as usize);
    if net.inputs.is_empty() || !net.inputs.len().is_multiple_of(d) {
        return Err(format!(
            "net.inputs has {} entries, expected n_b x D = n_b x {d} with n_b >= 1",
            net.inputs.len()
        ));
    }
    let nb = net.inputs.len() / d;
    let entries = (e * (e + 1) / 2) as u64 * (nb as u64).pow(2);
    if entries > MAX_ENTRIES {
        return Err(format!(
            "{entries} n² entries (n_b = {nb}, E = {e}) is above the host's limit of {MAX_ENTRIES} per call"
        ));
    }
    field("net.umax", &net.umax, e)?;
    field("net.hyp", &net.hyp, (d + 2) * e)?;
    field("net.inputs", &net.inputs, nb * d)?;
    field("net.beta", &net.beta, nb * e)?;
    let (ik, k) = if net.pseudo_targets && want {
        (squares("ik", net.ik, e, nb)?, squares("k", net.k, e, nb)?)
    } else {
        for (what, v) in [("ik", &net.ik), ("k", &net.k)] {
            if !v.is_empty() {
                return Err(format!(
                    "net.{what} is given, but only pseudo-targets with Jacobians use it"
                ));
            }
        }
        (Vec::new(), Vec::new())
    };
    let param = if net.pseudo_targets {
        Parametrization::PseudoTargets
    } else {
        Parametrization::Weights
    };
    Ok(Prepared {
        ctrl: RbfController {
            d,
            e,
            nb,
            umax: net.umax,
            param,
        },
        gp: GpSet {
            inputs: DMatrix::from_vec(nb, d, net.inputs),
            targets: DMatrix::zeros(nb, e),
            hyp: DMatrix::from_vec(d + 2, e, net.hyp),
            beta: DMatrix::from_vec(nb, e, net.beta),
            ik,
            k,
            jitter: vec![0.0; e],
        },
    })
}

/// The moments of `net` at N(m, s), or why not.
pub fn rbf_moments(
    net: RbfNetwork,
    m: Vec<f64>,
    s: Vec<f64>,
    want: bool,
) -> Result<RbfOutput, String> {
    let prep = prepared(net, want)?;
    let d = prep.ctrl.d;
    field("m", &m, d)?;
    field("s", &s, d * d)?;
    let (m, s) = (DVector::from_vec(m), DMatrix::from_vec(d, d, s));
    let run = std::panic::AssertUnwindSafe(|| {
        pilco_gauss::portable::as_plugin(|| prep.moments(&m, &s, want))
    });
    match std::panic::catch_unwind(run) {
        Ok(Ok(mo)) => Ok(output(mo)),
        Ok(Err(e)) => Err(e.to_string()),
        Err(_) => Err("the host's RBF moments failed on this input (a bug of the host: the plugin computes them itself)".into()),
    }
}

fn output(mo: Moments) -> RbfOutput {
    let v = |x: DMatrix<f64>| -> Vec<f64> { x.data.into() };
    RbfOutput {
        m: mo.m.data.into(),
        s: v(mo.s),
        c: v(mo.c),
        jacobians: mo.jac.map(|j| RbfJacobians {
            dm_dm: v(j.dm_dm),
            ds_dm: v(j.ds_dm),
            dc_dm: v(j.dc_dm),
            dm_ds: v(j.dm_ds),
            ds_ds: v(j.ds_ds),
            dc_ds: v(j.dc_ds),
            dm_dp: v(j.dm_dp),
            ds_dp: v(j.ds_dp),
            dc_dp: v(j.dc_dp),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pilco_gauss::rng::Rng;

    /// A weights network with D = 2, E = 1 and `nb` centres, and an input N(m, s).
    fn call(nb: usize) -> (RbfNetwork, Vec<f64>, Vec<f64>) {
        let mut rng = Rng::new(4);
        let mut v = |len: usize| (0..len).map(|_| rng.normal()).collect::<Vec<f64>>();
        let net = RbfNetwork {
            d: 2,
            e: 1,
            pseudo_targets: false,
            umax: vec![4.0],
            hyp: vec![0.1, -0.2, 0.0, pilco_gauss::rbf::LOG_SN],
            inputs: v(nb * 2),
            beta: v(nb),
            ik: Vec::new(),
            k: Vec::new(),
        };
        (net, vec![0.3, -0.1], vec![0.05, 0.01, 0.01, 0.08])
    }

    fn refused(edit: impl FnOnce(&mut RbfNetwork, &mut Vec<f64>, &mut Vec<f64>)) -> String {
        let (mut net, mut m, mut s) = call(5);
        edit(&mut net, &mut m, &mut s);
        match rbf_moments(net, m, s, true) {
            Ok(_) => panic!("accepted"),
            Err(e) => e,
        }
    }

    #[test]
    fn answers_with_the_moments_the_sdk_computes_as_a_plugin() {
        let (net, m, s) = call(30);
        let prep = prepared(net.clone(), true).unwrap();
        let want = pilco_gauss::portable::as_plugin(|| {
            prep.moments(
                &DVector::from_vec(m.clone()),
                &DMatrix::from_vec(2, 2, s.clone()),
                true,
            )
        })
        .unwrap();
        let got = rbf_moments(net, m, s, true).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&got.m), bits(want.m.as_slice()));
        assert_eq!(bits(&got.s), bits(want.s.as_slice()));
        let (gj, wj) = (got.jacobians.unwrap(), want.jac.unwrap());
        assert_eq!(bits(&gj.dc_dp), bits(wj.dc_dp.as_slice()));
        assert_eq!(gj.dm_dp.len(), 2 + 30 * 2 + 30);
    }

    #[test]
    fn refuses_what_it_cannot_run_and_names_the_field() {
        assert_eq!(refused(|n, _, _| n.d = 0), "net.d is 0, expected 1..=32");
        assert_eq!(refused(|n, _, _| n.d = 33), "net.d is 33, expected 1..=32");
        assert_eq!(refused(|n, _, _| n.e = 9), "net.e is 9, expected 1..=8");
        assert_eq!(
            refused(|n, _, _| n.inputs.push(1.0)),
            "net.inputs has 11 entries, expected n_b x D = n_b x 2 with n_b >= 1"
        );
        assert_eq!(
            refused(|n, _, _| n.inputs.clear()),
            "net.inputs has 0 entries, expected n_b x D = n_b x 2 with n_b >= 1"
        );
        assert_eq!(
            refused(|n, _, _| n.beta.pop().map(drop).unwrap()),
            "net.beta has 4 entries, expected 5"
        );
        assert_eq!(
            refused(|n, _, _| n.umax = vec![1.0, 2.0]),
            "net.umax has 2 entries, expected 1"
        );
        assert_eq!(
            refused(|n, _, _| n.hyp[1] = f64::NAN),
            "net.hyp[1] is NaN, expected a finite number"
        );
        assert_eq!(
            refused(|n, _, _| n.inputs[7] = f64::INFINITY),
            "net.inputs[7] is inf, expected a finite number"
        );
        assert_eq!(
            refused(|n, _, _| n.ik = vec![vec![0.0; 25]]),
            "net.ik is given, but only pseudo-targets with Jacobians use it"
        );
        assert_eq!(
            refused(|n, _, _| n.pseudo_targets = true),
            "net.ik has 0 matrices, expected 1 (one per control)"
        );
        assert_eq!(
            refused(|n, _, _| {
                n.pseudo_targets = true;
                n.ik = vec![vec![0.0; 25]];
                n.k = vec![vec![0.0; 24]];
            }),
            "net.k[0] has 24 entries, expected 25"
        );
        assert_eq!(
            refused(|_, m, _| m.push(0.0)),
            "m has 3 entries, expected 2"
        );
        assert_eq!(
            refused(|_, _, s| s[3] = f64::NEG_INFINITY),
            "s[3] is -inf, expected a finite number"
        );
        // an input covariance that is not positive definite: the computation's own error
        let e = refused(|_, _, s| *s = vec![-1.0, 0.0, 0.0, -1.0]);
        assert!(e.contains("not positive definite"), "{e}");
        // the limit, checked before anything is shaped
        let (mut net, m, s) = call(2049);
        net.hyp.push(0.0);
        let e = rbf_moments(net, m, s, false).unwrap_err();
        assert_eq!(
            e,
            "4198401 n² entries (n_b = 2049, E = 1) is above the host's limit of 4194304 per call"
        );
    }
}
