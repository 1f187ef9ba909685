//! The blocks against outputs of the original pilco-matlab functions (tests/golden/).

mod common;
use common::*;
use nalgebra::{DMatrix, DVector};
use pilco_gauss::gp::GpSet;
use pilco_gauss::gp_moments::{MomentOptions, gp_moments};
use pilco_gauss::rbf::RbfController;
use pilco_gauss::{Moments, concat, loss_sat, squash};

const TOL: f64 = 1e-9;

fn check_moments(tag: &str, mo: &Moments, case: &serde_json::Value, names: [&str; 9], c_key: &str) {
    let j = mo.jac.as_ref().expect("jacobians");
    assert_close(
        &format!("{tag} M"),
        &DMatrix::from_column_slice(mo.m.len(), 1, mo.m.as_slice()),
        &mat(&case["M"]),
        TOL,
    );
    assert_close(&format!("{tag} S"), &mo.s, &mat(&case["S"]), TOL);
    assert_close(&format!("{tag} {c_key}"), &mo.c, &mat(&case[c_key]), TOL);
    let ours = [&j.dm_dm, &j.ds_dm, &j.dc_dm, &j.dm_ds, &j.ds_ds, &j.dc_ds];
    for (k, o) in ours.iter().enumerate() {
        assert_close(
            &format!("{tag} {}", names[k]),
            o,
            &mat(&case[names[k]]),
            TOL,
        );
    }
}

#[test]
fn gp0d_matches_pilco() {
    let g = load("gp0d.json");
    let gp = GpSet::new(mat(&g["inputs"]), mat(&g["targets"]), mat(&g["hyp"]), true).unwrap();
    assert_close("beta", &gp.beta, &mat(&g["beta"]), TOL);
    let opt = MomentOptions {
        model_variance: true,
        jacobians: true,
        param_jacobians: false,
        jitter: 0.0,
        beta_free: false,
    };
    for (k, case) in g["cases"].as_array().unwrap().iter().enumerate() {
        let (mo, _) = gp_moments(&gp, &vector(&case["m"]), &mat(&case["s"]), &opt).unwrap();
        check_moments(
            &format!("gp0d case {k}"),
            &mo,
            case,
            ["dMdm", "dSdm", "dVdm", "dMds", "dSds", "dVds", "", "", ""],
            "V",
        );
    }
}

#[test]
fn gp2d_matches_pilco_including_training_data_derivatives() {
    let g = load("gp2d.json");
    let gp = GpSet::new(mat(&g["inputs"]), mat(&g["targets"]), mat(&g["hyp"]), true).unwrap();
    let opt = MomentOptions {
        model_variance: false,
        jacobians: true,
        param_jacobians: true,
        jitter: 1e-6,
        beta_free: false,
    };
    let (mo, pj) = gp_moments(&gp, &vector(&g["m"]), &mat(&g["s"]), &opt).unwrap();
    check_moments(
        "gp2d",
        &mo,
        &g,
        ["dMdm", "dSdm", "dVdm", "dMds", "dSds", "dVds", "", "", ""],
        "V",
    );
    let pj = pj.unwrap();
    for (name, ours) in [
        ("dMdi", &pj.dm_di),
        ("dSdi", &pj.ds_di),
        ("dVdi", &pj.dc_di),
        ("dMdt", &pj.dm_dt),
        ("dSdt", &pj.ds_dt),
        ("dVdt", &pj.dc_dt),
        ("dMdX", &pj.dm_dh),
        ("dSdX", &pj.ds_dh),
        ("dVdX", &pj.dc_dh),
    ] {
        assert_close(&format!("gp2d {name}"), ours, &mat(&g[name]), TOL);
    }
}

fn check_p(tag: &str, mo: &Moments, case: &serde_json::Value) {
    let j = mo.jac.as_ref().unwrap();
    for (name, ours) in [("dMdp", &j.dm_dp), ("dSdp", &j.ds_dp), ("dCdp", &j.dc_dp)] {
        assert_close(&format!("{tag} {name}"), ours, &mat(&case[name]), TOL);
    }
}

#[test]
fn congp_matches_pilco() {
    let g = load("congp.json");
    for (pi, pol) in g["policies"].as_array().unwrap().iter().enumerate() {
        let e = pol["E"].as_u64().unwrap() as usize;
        let ctrl = RbfController::pilco(2, e, 10, vec![1.0; e]);
        let p = vector(&pol["p_vec"]);
        for (k, case) in pol["cases"].as_array().unwrap().iter().enumerate() {
            let tag = format!("congp policy {pi} case {k}");
            let mo = ctrl
                .congp(p.as_slice(), &vector(&case["m"]), &mat(&case["s"]), true)
                .unwrap();
            check_moments(
                &tag,
                &mo,
                case,
                ["dMdm", "dSdm", "dCdm", "dMds", "dSds", "dCds", "", "", ""],
                "C",
            );
            check_p(&tag, &mo, case);
        }
    }
}

#[test]
fn gsat_matches_pilco() {
    let g = load("gSat.json");
    for (k, case) in g["cases"].as_array().unwrap().iter().enumerate() {
        let m = vector(&case["m"]);
        let s = mat(&case["s"]);
        let i = (num(&case["i"]) as usize) - 1;
        let e = num(&case["e"]);
        let mo = squash::gsat(&m, &s, &[i], &[e], true);
        check_moments(
            &format!("gSat case {k}"),
            &mo,
            case,
            ["dMdm", "dSdm", "dCdm", "dMds", "dSds", "dCds", "", "", ""],
            "C",
        );
    }
}

#[test]
fn concat_congp_gsat_matches_pilco() {
    let g = load("conCat_congp_gSat.json");
    let ctrl = RbfController::pilco(2, 1, 10, vec![num(&g["maxU"])]);
    let p = vector(&g["p_vec"]);
    for (k, case) in g["cases"].as_array().unwrap().iter().enumerate() {
        let tag = format!("conCat case {k}");
        let (m, s) = (vector(&case["m"]), mat(&case["s"]));
        let mo = ctrl.moments(p.as_slice(), &m, &s, true).unwrap();
        check_moments(
            &tag,
            &mo,
            case,
            ["dMdm", "dSdm", "dCdm", "dMds", "dSds", "dCds", "", "", ""],
            "C",
        );
        check_p(&tag, &mo, case);
        // The same through the generic concatenation of congp's own output.
        let con = ctrl.congp(p.as_slice(), &m, &s, true).unwrap();
        let again = concat::concat_squash(&con, &m, &s, &ctrl.umax, true);
        assert_eq!(again, mo);
    }
}

#[test]
fn loss_sat_matches_pilco() {
    let g = load("lossSat.json");
    let z = vector(&g["z"]);
    let w = mat(&g["W"]);
    for (k, case) in g["cases"].as_array().unwrap().iter().enumerate() {
        let tag = format!("lossSat case {k}");
        let mo = loss_sat::loss_sat(&vector(&case["m"]), &mat(&case["s"]), &z, &w, true);
        let j = mo.jac.as_ref().unwrap();
        let d = 2;
        assert_close(
            &format!("{tag} L"),
            &DMatrix::from_element(1, 1, mo.m[0]),
            &mat(&case["L"]),
            1e-12,
        );
        assert_close(&format!("{tag} S"), &mo.s, &mat(&case["S"]), 1e-12);
        assert_close(&format!("{tag} C"), &mo.c, &mat(&case["C"]), 1e-12);
        assert_close(&format!("{tag} dLdm"), &j.dm_dm, &mat(&case["dLdm"]), 1e-12);
        // lossSat returns dLds and dSds as D x D matrices.
        assert_close(
            &format!("{tag} dLds"),
            &DMatrix::from_column_slice(d, d, j.dm_ds.as_slice()),
            &mat(&case["dLds"]),
            1e-12,
        );
        assert_close(&format!("{tag} dSdm"), &j.ds_dm, &mat(&case["dSdm"]), 1e-12);
        assert_close(
            &format!("{tag} dSds"),
            &DMatrix::from_column_slice(d, d, j.ds_ds.as_slice()),
            &mat(&case["dSds"]),
            1e-12,
        );
        assert_close(&format!("{tag} dCdm"), &j.dc_dm, &mat(&case["dCdm"]), 1e-12);
        assert_close(&format!("{tag} dCds"), &j.dc_ds, &mat(&case["dCds"]), 1e-12);
    }
}

#[test]
fn rbf_act_equals_moments_at_zero_covariance() {
    let g = load("conCat_congp_gSat.json");
    let ctrl = RbfController::pilco(2, 1, 10, vec![4.0]);
    let p = vector(&g["p_vec"]);
    for x in [[1.0, 0.5], [3.0, -1.0], [0.0, 0.0]] {
        let u = ctrl.act(p.as_slice(), &x).unwrap();
        let mo = ctrl
            .moments(
                p.as_slice(),
                &DVector::from_column_slice(&x),
                &DMatrix::zeros(2, 2),
                false,
            )
            .unwrap();
        // congp adds 1e-6 to the control variance, which the squash turns into a ~1e-5 shift.
        assert!(
            (u[0] - mo.m[0]).abs() < 3e-5,
            "act {} vs moments {}",
            u[0],
            mo.m[0]
        );
    }
}

#[test]
fn gtrig_matches_pilco() {
    // tools/octave/golden_gtrig.m: pilco-matlab's gTrig under Octave
    let g = load("gTrig.json");
    for (k, case) in g["cases"].as_array().unwrap().iter().enumerate() {
        let m = vector(&case["m"]);
        let v = mat(&case["v"]);
        let idx: Vec<usize> = mat(&case["idx"]).iter().map(|x| *x as usize).collect();
        let e: Vec<f64> = mat(&case["e"]).iter().copied().collect();
        let mo = pilco_gauss::trig::gtrig(&m, &v, &idx, &e, true);
        let tag = format!("gTrig case {k}");
        // pilco's gTrig puts a cross-covariance derivative into one of (i, j), (j, i) for I > 1
        // (as its gSin does, see golden/README.md): symmetrise its v-columns before comparing
        let mut case = case.clone();
        let d = m.len();
        for key in ["dMdv", "dSdv", "dCdv"] {
            let mut g = mat(&case[key]);
            pilco_gauss::layout::sym_cols(&mut g, d);
            case[key] = serde_json::Value::Array(
                (0..g.nrows())
                    .map(|r| serde_json::json!(g.row(r).iter().collect::<Vec<_>>()))
                    .collect(),
            );
        }
        check_moments(
            &tag,
            &mo,
            &case,
            ["dMdm", "dSdm", "dCdm", "dMdv", "dSdv", "dCdv", "", "", ""],
            "C",
        );
    }
}
