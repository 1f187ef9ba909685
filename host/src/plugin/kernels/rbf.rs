//! The host's side of `pilco:plugin/kernels` `rbf-moments` (`wit/kernels.wit`): a policy's
//! whole squashed RBF network, its moments and Jacobians computed natively on copies of what
//! the plugin sends, with the bits the plugin would get itself: the SDK's own
//! [`Prepared::moments`] run inside [`pilco_gauss::bits::portable::as_plugin`] (products rounded as
//! in wasm, the n² kernel in one block of rows per pair).
//!
//! Every field is checked before anything is computed (lengths against D, E and n_b, finite
//! values, the limits), and one call is bounded ([`MAX_ENTRIES`] of n² work), since the
//! plugin's time limit cannot cut a host function off. A refusal is an `Err` naming the field;
//! the SDK then computes the moments itself. Nothing here traps or panics on what a plugin
//! sends: the computation runs under `catch_unwind` as a last guard.

use super::MAX_ENTRIES;
use crate::bindings::kernels::{RbfJacobians, RbfNetwork, RbfOutput};
use pilco_gauss::gp::GpSet;
use pilco_gauss::rbf::{Parametrization, Prepared, RbfController};
use pilco_gauss::{DMatrix, DVector, Moments};

/// Largest state dimension D (the Jacobians with respect to s have D² columns).
pub const MAX_D: u32 = 16;
/// Most controls E.
pub const MAX_E: u32 = 4;
/// Most multiply-adds the Jacobians of one call may take besides the n² kernel (estimated by
/// [`work`]; 2^25: tens of milliseconds on a slow core, `serves_the_largest_networks_its_limits_allow`).
pub const MAX_CHAIN: u64 = 1 << 25;

/// The work of one call's Jacobians besides the n² kernel, in multiply-adds (the largest
/// products, from their shapes): the squash's chain rule carries the joint's (D+E)² entries
/// through its (D+E) E x (D+E)² Jacobian, for the D² entries of s and for all P parameters
/// (as a dense product once (D+E)² exceeds 256, the sparse one's limit); with pseudo-targets,
/// each of the E + E² + DE outputs' partials goes through (K + sn² I)⁻¹ and K (n_b² each, for
/// the weights and their D products with the inputs) per control.
fn work(d: u64, e: u64, nb: u64, pseudo: bool) -> u64 {
    let f = d + e;
    let p = if pseudo { (d + 2) * e } else { d * e } + nb * d + nb * e;
    let through_s = f * e * f * f * d * d;
    let through_p = p * f * e * f * f;
    let through_k = if pseudo {
        e * nb * nb * (e + e * e + d * e) * (d + 2)
    } else {
        0
    };
    through_s + through_p + through_k
}

/// `what` has `len` entries, all finite.
fn field(what: &str, v: &[f64], len: usize) -> Result<(), String> {
    if v.len() != len {
        return Err(format!("{what} has {} entries, expected {len}", v.len()));
    }
    // one branch-free pass (it vectorises); the position only for the message
    if v.iter().fold(true, |ok, x| ok & x.is_finite()) {
        return Ok(());
    }
    let i = v.iter().position(|x| !x.is_finite()).unwrap_or(0);
    Err(format!("{what}[{i}] is {}, expected a finite number", v[i]))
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
    if want {
        let w = work(d as u64, e as u64, nb as u64, net.pseudo_targets);
        if w > MAX_CHAIN {
            return Err(format!(
                "the Jacobians of this network (D = {d}, E = {e}, n_b = {nb}) take about {w} multiply-adds, above the host's limit of {MAX_CHAIN} per call"
            ));
        }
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
        pilco_gauss::bits::portable::as_plugin(|| prep.moments(&m, &s, want))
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
#[path = "rbf_tests.rs"]
mod tests;
