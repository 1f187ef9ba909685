//! Debug helper: directional-derivative check of J at a run folder's last policy.
use pilco_gauss::{DMatrix, DVector};
use pilco_host::pilco::{Dynamics, value};
use pilco_host::study::Study;
use std::sync::Arc;

fn main() -> anyhow::Result<()> {
    let dir = std::env::args().nth(1).expect("run dir");
    let upto: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(usize::MAX);
    let rt = Arc::new(pilco_host::plugin::Runtime::new(None)?);
    let mut st = Study::resume(&rt, std::path::Path::new(&dir))?;
    st.episodes.truncate(upto);
    let ep = st
        .episodes
        .iter()
        .rev()
        .find_map(|e| e.learned.clone())
        .unwrap();
    let d = st.info.state.len();
    let n: usize = st.episodes.iter().map(|e| e.controls.len()).sum();
    let mut x = DMatrix::zeros(n, 3);
    let mut y = DMatrix::zeros(n, 2);
    let mut r = 0;
    for e in &st.episodes {
        for t in 0..e.controls.len() {
            for k in 0..2 {
                x[(r, k)] = e.states[t][k];
                y[(r, k)] = e.states[t + 1][k] - e.states[t][k];
            }
            x[(r, 2)] = e.controls[t][0];
            r += 1;
        }
    }
    let (gp, _) = pilco_host::gp::fit(&x, &y, None, &st.cfg.gp_config()).unwrap();
    let dy = Dynamics { gp };
    let m0 = DVector::from_column_slice(&st.info.initial_state.mean);
    let s0 = DMatrix::from_column_slice(d, d, &st.info.initial_state.cov);
    let p = ep.policy_params.clone();
    let pred = value(
        &p,
        &m0,
        &s0,
        &dy,
        &mut st.policy,
        &mut st.cost,
        st.horizon,
        1.0,
        true,
    )?;
    let g = pred.djdp.unwrap();
    let gn: f64 = g.iter().map(|v| v * v).sum::<f64>().sqrt();
    println!("J = {} |g| = {gn}", pred.j);
    let dir: Vec<f64> = g.iter().map(|v| -v / gn).collect();
    for h in [1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6] {
        let pp: Vec<f64> = p.iter().zip(&dir).map(|(a, b)| a + h * b).collect();
        let pm: Vec<f64> = p.iter().zip(&dir).map(|(a, b)| a - h * b).collect();
        let jp = value(
            &pp,
            &m0,
            &s0,
            &dy,
            &mut st.policy,
            &mut st.cost,
            st.horizon,
            1.0,
            false,
        )?
        .j;
        let jm = value(
            &pm,
            &m0,
            &s0,
            &dy,
            &mut st.policy,
            &mut st.cost,
            st.horizon,
            1.0,
            false,
        )?
        .j;
        println!(
            "h {h:e}: J(+h) - J = {:.3e}, FD slope {:.6e} vs analytic {:.6e}",
            jp - pred.j,
            (jp - jm) / (2.0 * h),
            -gn
        );
    }
    if std::env::var("OPT").is_ok() {
        // Re-run the optimisation from the episode's start with a trace of every evaluation.
        let start = st
            .episodes
            .iter()
            .rev()
            .skip(1)
            .find_map(|e| e.learned.as_ref().map(|l| l.policy_params.clone()))
            .unwrap_or(p.clone());
        let mut k = 0;
        let out = pilco_host::optim::minimize(
            |q, gr| {
                k += 1;
                let r = value(
                    q,
                    &m0,
                    &s0,
                    &dy,
                    &mut st.policy,
                    &mut st.cost,
                    st.horizon,
                    1.0,
                    true,
                )
                .unwrap();
                gr.copy_from_slice(r.djdp.as_ref().unwrap());
                let gn: f64 = gr.iter().map(|v| v * v).sum::<f64>().sqrt();
                println!("  eval {k}: J = {:.6} |g| = {gn:.3e}", r.j);
                r.j
            },
            &start,
            &pilco_host::optim::LbfgsParams {
                max_evals: 150,
                max_iters: 100,
                ..Default::default()
            },
            |it, f| println!("iteration {it}: J = {f:.6}"),
        );
        println!(
            "stop {:?} after {} iterations, {} evals",
            out.stop, out.iters, out.evals
        );
        return Ok(());
    }
    let mut rng = pilco_gauss::rng::Rng::new(5);
    for scale in [1e-12, 1e-10, 1e-8] {
        let pp: Vec<f64> = p.iter().map(|a| a + scale * rng.normal()).collect();
        let jp = value(
            &pp,
            &m0,
            &s0,
            &dy,
            &mut st.policy,
            &mut st.cost,
            st.horizon,
            1.0,
            false,
        )?;
        println!("perturb {scale:e}: dJ = {:.3e}", jp.j - pred.j);
    }
    // Where along the horizon does it differ?
    let pp: Vec<f64> = p.iter().map(|a| a + 1e-10 * rng.normal()).collect();
    let a = value(
        &p,
        &m0,
        &s0,
        &dy,
        &mut st.policy,
        &mut st.cost,
        st.horizon,
        1.0,
        false,
    )?;
    let b = value(
        &pp,
        &m0,
        &s0,
        &dy,
        &mut st.policy,
        &mut st.cost,
        st.horizon,
        1.0,
        false,
    )?;
    for t in [0, 1, 2, 5, 10, 20, 30, 40] {
        println!(
            "t {t}: mean diff {:.2e} cov diff {:.2e} cov {:.2e} u_var {:.2e}",
            (&a.means[t] - &b.means[t]).amax(),
            (&a.covs[t] - &b.covs[t]).amax(),
            a.covs[t].amax(),
            if t < 40 { a.u_cov[t][(0, 0)] } else { 0.0 }
        );
    }
    Ok(())
}
