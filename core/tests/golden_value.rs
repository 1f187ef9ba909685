//! One full policy evaluation against pilco-matlab's `value`/`propagated` (golden file
//! value_propagated.json): every step's predicted state distribution, the per-step Jacobians,
//! J and dJ/dp.

use pilco_core::predict::{Dynamics, Layout, NativeRbf, NativeSaturating, propagate, value};
use pilco_gauss::gp::GpSet;
use pilco_gauss::rbf::RbfController;
use pilco_gauss::{DMatrix, DVector};
use serde_json::Value;

fn load() -> Value {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../gauss/tests/golden/value_propagated.json"
    );
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn mat(v: &Value) -> DMatrix<f64> {
    match v {
        Value::Number(x) => DMatrix::from_element(1, 1, x.as_f64().unwrap()),
        Value::Array(rows) => {
            let c = rows[0].as_array().unwrap().len();
            DMatrix::from_fn(rows.len(), c, |i, j| rows[i][j].as_f64().unwrap())
        }
        _ => panic!("not numeric"),
    }
}

fn vecd(v: &Value) -> DVector<f64> {
    DVector::from_column_slice(mat(v).as_slice())
}

fn close(what: &str, a: &DMatrix<f64>, b: &DMatrix<f64>) {
    assert_eq!(a.shape(), b.shape(), "{what}");
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let err = a
        .iter()
        .zip(b.iter())
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(
        err <= 1e-9 * scale,
        "{what}: max |diff| {err:.3e} (scale {scale})\nours {a}\ngolden {b}"
    );
}

fn setup(g: &Value) -> (Dynamics, NativeRbf, NativeSaturating, Vec<f64>) {
    let gp = GpSet::new(
        mat(&g["dyn_inputs"]),
        mat(&g["dyn_targets"]),
        mat(&g["dyn_hyp"]),
        true,
    )
    .unwrap();
    let ctrl = RbfController::pilco(2, 1, 10, vec![g["policy_maxU"].as_f64().unwrap()]);
    let cost = NativeSaturating {
        z: vecd(&g["cost_z"]),
        w: mat(&g["cost_W"]),
    };
    (
        Dynamics { gp },
        NativeRbf::new(ctrl),
        cost,
        vecd(&g["p_vec"]).as_slice().to_vec(),
    )
}

#[test]
fn propagated_steps_match_pilco() {
    let g = load();
    let (dynamics, mut policy, _, p) = setup(&g);
    for step in g["traj"].as_array().unwrap() {
        let t = step["t"].as_u64().unwrap();
        let (m, s) = (vecd(&step["m_in"]), mat(&step["s_in"]));
        let layout = Layout::plain(m.len(), 1);
        let out = propagate(&m, &s, &layout, &dynamics, &mut policy, &p, true).unwrap();
        close(
            &format!("t={t} m_next"),
            &DMatrix::from_column_slice(2, 1, out.m.as_slice()),
            &mat(&step["m_next"]),
        );
        close(&format!("t={t} s_next"), &out.s, &mat(&step["s_next"]));
        if t <= 2 {
            let j = out.jac.unwrap();
            for (name, ours) in [
                ("dMdm", &j.dm_dm),
                ("dSdm", &j.ds_dm),
                ("dMds", &j.dm_ds),
                ("dSds", &j.ds_ds),
                ("dMdp", &j.dm_dp),
                ("dSdp", &j.ds_dp),
            ] {
                close(&format!("t={t} {name}"), ours, &mat(&step[name]));
            }
        }
    }
}

#[test]
fn value_and_gradient_match_pilco() {
    let g = load();
    let (dynamics, mut policy, mut cost, p) = setup(&g);
    let h = g["H"].as_u64().unwrap() as usize;
    let pred = value(
        &p,
        &vecd(&g["m0"]),
        &mat(&g["S0"]),
        &Layout::plain(2, 1),
        &dynamics,
        &mut policy,
        &mut cost,
        h,
        g["gamma"].as_f64().unwrap(),
        true,
    )
    .unwrap();
    let j = g["J"].as_f64().unwrap();
    assert!(
        (pred.j - j).abs() <= 1e-9 * j.abs().max(1.0),
        "J {} vs {j}",
        pred.j
    );
    close(
        "dJdp",
        &DMatrix::from_column_slice(p.len(), 1, pred.djdp.as_ref().unwrap()),
        &mat(&g["dJdp"]),
    );
    for (t, step) in g["traj"].as_array().unwrap().iter().enumerate() {
        let loss = step["loss"].as_f64().unwrap();
        assert!(
            (pred.cost_mean[t + 1] - loss).abs() <= 1e-9,
            "loss at t={}: {} vs {loss}",
            t + 1,
            pred.cost_mean[t + 1]
        );
    }
}
