//! How good is the sparse (FITC) dynamics model against the full GP on a real run's data?
//! `cargo run --release -p pilco-core --example fitc_quality -- RUN_DIR N_TRAIN [M ...]`
//! trains on the transitions of the first N_TRAIN episodes of a cart-pole run folder, tests on
//! the rest: RMSE and NLPD of the one-step predictions, and J of the last trained-on episode's
//! policy under each model.

use pilco_core::gp::{GpConfig, fit};
use pilco_core::predict::{Dynamics, Layout, NativeRbf, NativeSaturating, value};
use pilco_gauss::gp_moments::{MomentOptions, gp_moments};
use pilco_gauss::rbf::RbfController;
use pilco_gauss::{DMatrix, DVector};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::Path::new(&args[1]);
    let n_train: usize = args[2].parse().unwrap();
    let ms: Vec<usize> = args[3..].iter().map(|a| a.parse().unwrap()).collect();
    let layout = Layout::with_angles(4, 1, vec![3]);
    let mut eps = Vec::new();
    for i in 0.. {
        let p = dir.join(format!("episodes/ep-{i:03}.json"));
        if !p.exists() {
            break;
        }
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        eps.push(v);
    }
    let rows = |range: std::ops::Range<usize>| {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for e in &eps[range] {
            let s: Vec<Vec<f64>> = serde_json::from_value(e["states"].clone()).unwrap();
            let u: Vec<Vec<f64>> = serde_json::from_value(e["controls"].clone()).unwrap();
            for t in 0..u.len() {
                let (i, o) = layout.transition(&s[t], &u[t], &s[t + 1]);
                x.push(i);
                y.push(o);
            }
        }
        (
            DMatrix::from_fn(x.len(), x[0].len(), |r, c| x[r][c]),
            DMatrix::from_fn(y.len(), y[0].len(), |r, c| y[r][c]),
        )
    };
    let (xtr, ytr) = rows(0..n_train);
    let (xte, yte) = rows(n_train..eps.len());
    println!("train {} transitions, test {}", xtr.nrows(), xte.nrows());
    let params: Vec<f64> =
        serde_json::from_value(eps[n_train - 1]["learned"]["policy_params"].clone()).unwrap();
    let mut models = vec![(
        "full".to_string(),
        GpConfig {
            sparse_above: 0,
            ..GpConfig::default()
        },
    )];
    for &m in &ms {
        models.push((
            format!("fitc {m}"),
            GpConfig {
                sparse_above: 400.min(xtr.nrows() - 1),
                inducing: m,
                ..GpConfig::default()
            },
        ));
    }
    let opt = MomentOptions {
        model_variance: true,
        jacobians: false,
        param_jacobians: false,
        jitter: 0.0,
        beta_free: false,
    };
    for (name, cfg) in models {
        let t0 = std::time::Instant::now();
        let (gp, _) = fit(&xtr, &ytr, None, &cfg).unwrap();
        let fit_s = t0.elapsed().as_secs_f64();
        let (mut se, mut nlpd) = (vec![0.0; 4], vec![0.0; 4]);
        for r in 0..xte.nrows() {
            let x = DVector::from_fn(xte.ncols(), |c, _| xte[(r, c)]);
            let (mo, _) = gp_moments(&gp, &x, &DMatrix::zeros(x.len(), x.len()), &opt).unwrap();
            for a in 0..4 {
                let v = mo.s[(a, a)].max(0.0) + gp.sn2(a);
                let d = yte[(r, a)] - mo.m[a];
                se[a] += d * d;
                nlpd[a] += 0.5 * (d * d / v + (2.0 * std::f64::consts::PI * v).ln());
            }
        }
        let n = xte.nrows() as f64;
        let dynamics = Dynamics { gp };
        let mut pol = NativeRbf::new(RbfController::weights(5, 1, 100, vec![10.0]));
        let mut cost = NativeSaturating {
            z: DVector::from_vec(vec![0.0, 0.0, 0.0, std::f64::consts::PI, 0.0, -1.0]),
            w: DMatrix::from_diagonal(&DVector::from_vec(vec![16.0, 0.01, 0.0025, 0.0, 4.0, 4.0])),
        };
        let m0 = DVector::zeros(4);
        let s0 = DMatrix::identity(4, 4) * 0.01;
        let t1 = std::time::Instant::now();
        let pred = value(
            &params, &m0, &s0, &layout, &dynamics, &mut pol, &mut cost, 40, 1.0, true,
        )
        .unwrap();
        println!(
            "{name:<10} fit {fit_s:.2} s; test RMSE {:?}; NLPD/point {:.3}; J of the last policy {:.3} (J + dJ {:.3} s)",
            se.iter()
                .map(|s| format!("{:.4}", (s / n).sqrt()))
                .collect::<Vec<_>>(),
            nlpd.iter().sum::<f64>() / n,
            pred.j,
            t1.elapsed().as_secs_f64()
        );
    }
}
