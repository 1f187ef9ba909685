//! The policy checks that compare bits: M, S and C with and without the Jacobians, and every
//! number with and without the host's kernels.

use pilco_gauss::Moments;

/// M, S and C with Jacobians (`with`) and without (`without`) are the same bits: the host
/// forms a prediction's moments from the call without and takes the Jacobians from a second
/// instance beside it.
pub(super) fn same_values(with: &Moments, without: &Moments) -> Result<String, String> {
    let (a, b) = (flat(without), flat(with));
    if a.len() != b.len() {
        return Err(format!(
            "(M, S, C) has {} entries without the Jacobians but {} with them",
            a.len(),
            b.len()
        ));
    }
    match (0..a.len()).find(|&k| a[k].to_bits() != b[k].to_bits()) {
        None => Ok("M, S and C are the same bits with and without the Jacobians".into()),
        Some(k) => Err(format!(
            "entry {k} of vec([M; S; C]) is {:e} without the Jacobians but {:e} with them: the \
             moments must not depend on want-jacobians (the host then computes the Jacobians \
             with the moments, on one thread)",
            a[k], b[k]
        )),
    }
}

/// Every number of the moments and their Jacobians, in a fixed order (M, S, C, then dM/dm,
/// dS/dm, dC/dm, dM/ds, dS/ds, dC/ds, dM/dp, dS/dp, dC/dp).
fn all_numbers(mo: &Moments) -> Vec<f64> {
    let mut v = flat(mo);
    if let Some(j) = &mo.jac {
        for (_, x) in j.named() {
            v.extend_from_slice(x.as_slice());
        }
    }
    v
}

/// The contract of `pilco:plugin/kernels`: a policy's moments and Jacobians have the same bits
/// whether the host's kernels serve it (`with`) or not (`inside`).
pub(super) fn same_with_host_kernels(
    with: &Moments,
    inside: &Moments,
    served: u64,
) -> Result<String, String> {
    let (a, b) = (all_numbers(with), all_numbers(inside));
    if a.len() != b.len() {
        return Err(format!(
            "the moments and Jacobians have {} numbers with the host's kernels but {} without",
            a.len(),
            b.len()
        ));
    }
    match (0..a.len()).find(|&k| a[k].to_bits() != b[k].to_bits()) {
        None => Ok(format!(
            "the same bits with and without the host's kernels ({served} calls of them so far)"
        )),
        Some(k) => Err(format!(
            "number {k} of (M, S, C and the Jacobians, in the order of policy-moments) is {:e} \
             with the host's kernels but {:e} without them: a policy's results must not depend \
             on whether the host serves it (`pilco:plugin/kernels`)",
            a[k], b[k]
        )),
    }
}

/// vec([M; S; C]) of policy moments.
pub(super) fn flat(mo: &Moments) -> Vec<f64> {
    mo.m.iter()
        .chain(mo.s.iter())
        .chain(mo.c.iter())
        .copied()
        .collect()
}
