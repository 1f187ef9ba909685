//! Tests of the host's `rbf-moments` (`kernels/rbf.rs`): its answers, its refusals, and the
//! largest calls its limits let through (their times printed).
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
    let want = pilco_gauss::bits::portable::as_plugin(|| {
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

/// A network of this shape with random entries (pseudo-targets: ik = I, k = I).
fn shaped(d: usize, e: usize, nb: usize, pseudo: bool) -> (RbfNetwork, Vec<f64>, Vec<f64>) {
    let mut rng = Rng::new(8);
    let mut v = |len: usize, sd: f64| (0..len).map(|_| sd * rng.normal()).collect::<Vec<f64>>();
    let eye: Vec<f64> = (0..nb * nb)
        .map(|i| if i % (nb + 1) == 0 { 1.0 } else { 0.0 })
        .collect();
    let mut hyp = vec![0.0; (d + 2) * e];
    for a in 0..e {
        hyp[a * (d + 2) + d + 1] = pilco_gauss::rbf::LOG_SN;
    }
    let net = RbfNetwork {
        d: d as u32,
        e: e as u32,
        pseudo_targets: pseudo,
        umax: vec![1.0; e],
        hyp,
        inputs: v(nb * d, 0.5),
        beta: v(nb * e, 1.0),
        ik: if pseudo {
            vec![eye.clone(); e]
        } else {
            Vec::new()
        },
        k: if pseudo { vec![eye; e] } else { Vec::new() },
    };
    let mut s = vec![0.0; d * d];
    for k in 0..d {
        s[k + k * d] = 0.01;
    }
    (net, v(d, 0.3), s)
}

/// The most centres a network of D inputs and E controls may have with Jacobians: the
/// n² entries within [`MAX_ENTRIES`] and the chain rule's [`work`] within [`MAX_CHAIN`].
fn largest(d: usize, e: usize, pseudo: bool) -> usize {
    let fits = |nb: u64| {
        (e * (e + 1) / 2) as u64 * nb * nb <= MAX_ENTRIES
            && work(d as u64, e as u64, nb, pseudo) <= MAX_CHAIN
    };
    let mut nb = 1;
    while fits(nb + 1) {
        nb += 1;
    }
    nb as usize
}

/// The largest networks the limits let through are served and one centre more is refused
/// by its limit, for shapes at each limit (the n² entries; the chain rule through s, through
/// the parameters, through (K + sn² I)⁻¹ with pseudo-targets). Each call's time is printed
/// (`cargo test --release -p pilco-host --lib kernels::rbf -- --nocapture`; `RBF_CASE=k` for
/// one case): each must stay short, since the plugin's time limit cannot cut it off.
#[test]
fn serves_the_largest_networks_its_limits_allow() {
    let only: Option<usize> = std::env::var("RBF_CASE").ok().and_then(|v| v.parse().ok());
    for (case, (d, e, pseudo)) in [
        (2, 1, false),
        (5, 1, false),
        (12, 1, false),
        (16, 1, false),
        (16, 4, false),
        (8, 2, false),
        (16, 1, true),
        (16, 4, true),
        (8, 2, true),
    ]
    .into_iter()
    .enumerate()
    {
        if only.is_some_and(|o| o != case) {
            continue;
        }
        let nb = largest(d, e, pseudo);
        let (net, m, s) = shaped(d, e, nb, pseudo);
        let w = work(d as u64, e as u64, nb as u64, pseudo);
        let t = std::time::Instant::now();
        let r = rbf_moments(net, m, s, true);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        println!(
            "D = {d}, E = {e}, n_b = {nb}, pseudo-targets: {pseudo}: work {w} ({:.2} of the limit), {ms:.1} ms",
            w as f64 / MAX_CHAIN as f64,
        );
        let out = r.unwrap_or_else(|e| panic!("case {case} (n_b = {nb}) refused: {e}"));
        assert_eq!(out.m.len(), e, "case {case}");
        assert!(
            out.m.iter().chain(&out.s).all(|v| v.is_finite()),
            "case {case}"
        );
        let (net, m, s) = shaped(d, e, nb + 1, pseudo);
        let e1 = rbf_moments(net, m, s, true).err();
        assert!(
            e1.as_ref()
                .is_some_and(|e| e.contains("above the host's limit")),
            "case {case}: n_b = {} should be above a limit, got {e1:?}",
            nb + 1
        );
    }
}

#[test]
fn refuses_what_it_cannot_run_and_names_the_field() {
    assert_eq!(refused(|n, _, _| n.d = 0), "net.d is 0, expected 1..=16");
    assert_eq!(refused(|n, _, _| n.d = 17), "net.d is 17, expected 1..=16");
    assert_eq!(refused(|n, _, _| n.e = 5), "net.e is 5, expected 1..=4");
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
    // the Jacobians' work: refused with them, computed without
    let (net, m, s) = shaped(16, 4, 60, false);
    assert_eq!(
        rbf_moments(net.clone(), m.clone(), s.clone(), true).unwrap_err(),
        "the Jacobians of this network (D = 16, E = 4, n_b = 60) take about 48640000 multiply-adds, above the host's limit of 33554432 per call"
    );
    assert!(rbf_moments(net, m, s, false).unwrap().jacobians.is_none());
    // the n² limit, checked before anything is shaped
    let (mut net, m, s) = call(2049);
    net.hyp.push(0.0);
    let e = rbf_moments(net, m, s, false).unwrap_err();
    assert_eq!(
        e,
        "4198401 n² entries (n_b = 2049, E = 1) is above the host's limit of 4194304 per call"
    );
}
