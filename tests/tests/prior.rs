//! What a run takes from other runs, end to end. Prior data (`gp.prior-data`, `run
//! --prior-data`): a run's model learns also from another run's transitions where it has none of
//! its own — a "simulation" of the double integrator with the wrong mass standing in for the
//! car's — copied into the run folder so a resume after the source is gone learns the same; a
//! source that does not fit the plant is refused naming the key. A transferred policy
//! (`--init-policy`) is held to the model check like a learned one.

use pilco_tests::{episodes_without_timing, plugin, run_host, scratch_dir};
use serde_json::Value;
use std::path::Path;

fn run(out: &Path, cfg: &str, extra: &[&str]) -> (i32, String, String) {
    let c = out.with_extension("toml");
    std::fs::write(&c, cfg).unwrap();
    let plant = plugin("double_integrator");
    let mut args = vec![
        "run",
        "--plant",
        plant.to_str().unwrap(),
        "--config",
        c.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    run_host(&args)
}

fn read(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

const SIM: &str = "seed = 2\nlearning-episodes = 2\n[plant]\nmass = 0.6\n[policy]\nbasis = 30\n[learning]\nmax-evals = 40\nmax-iters = 40\n";
const CAR: &str = "seed = 3\nlearning-episodes = 2\n[policy]\nbasis = 30\n[learning]\nmax-evals = 40\nmax-iters = 40\n";

#[test]
fn a_model_learns_from_prior_data_where_the_run_has_none() {
    let dir = scratch_dir("prior-data");
    let sim = dir.join("sim");
    let (code, _o, err) = run(&sim, SIM, &[]);
    assert_eq!(code, 0, "{err}");
    let car = dir.join("car");
    let (code, out, err) = run(&car, CAR, &["--prior-data", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let _ = out;
    // the copy: every transition of the source's 3 episodes of 40 steps
    let p = read(&car.join("prior-data.json"));
    assert_eq!(
        p["states"].as_array().unwrap().len(),
        120,
        "{}",
        p["sources"]
    );
    assert_eq!(p["sources"].as_array().unwrap().len(), 1);
    // the model of learning episode 1 has the car's 40 transitions and the prior ones away from
    // them; episode 2's has 80 and no more prior ones than episode 1's
    let n1 = episodes_without_timing(&car)[1]["learned"]["gp_points"]
        .as_u64()
        .unwrap();
    let n2 = episodes_without_timing(&car)[2]["learned"]["gp_points"]
        .as_u64()
        .unwrap();
    assert!(n1 > 40 && n1 < 160, "{n1} points at episode 1");
    assert!(
        n2 > 80 && n2 - 80 <= n1 - 40,
        "{n2} points at episode 2 ({n1} at 1)"
    );
    // without it, only the run's own
    let alone = dir.join("alone");
    let (code, _o, err) = run(&alone, CAR, &[]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        episodes_without_timing(&alone)[1]["learned"]["gp_points"],
        40
    );
    assert!(!alone.join("prior-data.json").exists());
    // a resume after the source is gone learns from the copy: the same last episode
    let last = episodes_without_timing(&car)[2].clone();
    std::fs::remove_file(car.join("episodes/ep-002.json")).unwrap();
    std::fs::rename(&sim, dir.join("sim-moved")).unwrap();
    let (code, _o, err) = run_host(&["resume", car.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(episodes_without_timing(&car)[2], last);
    // a copy that lost it is refused, naming the file
    std::fs::remove_file(car.join("episodes/ep-002.json")).unwrap();
    std::fs::remove_file(car.join("prior-data.json")).unwrap();
    let (code, _o, err) = run_host(&["resume", car.to_str().unwrap(), "--quiet"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("gp.prior-data") && err.contains("prior-data.json"),
        "{err}"
    );
}

#[test]
fn prior_data_that_does_not_fit_the_plant_is_refused() {
    let dir = scratch_dir("prior-data-bad");
    // not a run folder
    let (code, _o, err) = run(
        &dir.join("a"),
        CAR,
        &["--prior-data", dir.to_str().unwrap()],
    );
    assert_ne!(code, 0);
    assert!(
        err.contains("gp.prior-data") && err.contains("not a readable run folder"),
        "{err}"
    );
    assert!(!dir.join("a").exists(), "no run folder left behind");
    // a run of another plant (4 state entries)
    let cp = dir.join("cp");
    let c = dir.join("cp.toml");
    std::fs::write(&c, "learning-episodes = 0\n").unwrap();
    let cart = plugin("cart_pole");
    let (code, _o, err) = run_host(&[
        "run",
        "--plant",
        cart.to_str().unwrap(),
        "--config",
        c.to_str().unwrap(),
        "--out",
        cp.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _o, err) = run(&dir.join("b"), CAR, &["--prior-data", cp.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("gp.prior-data"), "{err}");
    assert!(err.contains("dt") || err.contains("state entries"), "{err}");
    // a bad radius names its key
    let (code, _o, err) = run(
        &dir.join("c"),
        &format!("{CAR}[gp]\nprior-radius = 0.0\n"),
        &[],
    );
    assert_ne!(code, 0);
    assert!(err.contains("gp.prior-radius"), "{err}");
}

#[test]
fn the_model_check_covers_a_transferred_policy() {
    let dir = scratch_dir("prior-transfer-check");
    let sim = dir.join("sim");
    let (code, _o, err) = run(&sim, "seed = 4\nlearning-episodes = 3\n", &[]);
    assert_eq!(code, 0, "{err}");
    // the "car" is heavier than the simulation; the strictest check (J of the last policy at
    // most its actual cost) fails on the model of the transferred episode alone, so learning
    // episode 1 runs the best policy so far — the transferred one — instead of a search's
    let car = dir.join("car");
    let cfg =
        "seed = 5\nlearning-episodes = 2\n[plant]\nmass = 0.8\n[learning]\nmodel-check = 1.0\n";
    let (code, _o, err) = run(&car, cfg, &["--init-policy", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let init = read(&car.join("init-policy.json"))["params"].clone();
    let l = &episodes_without_timing(&car)[1]["learned"];
    assert!(
        l["model_check"].as_f64().is_some_and(|r| r > 1.0),
        "{}",
        l["model_check"]
    );
    assert_eq!(
        l["policy_params"], init,
        "episode 1 reran the transferred policy"
    );
}

/// `gp.prior-noise`: every prior transition is kept (the source's 120, no `prior-radius`), as a
/// second source with its own noise level trained with the hyper-parameters (how it splits a
/// disagreement is core's `a_disagreeing_second_source_gets_the_larger_noise`; here the wrong
/// mass is told apart by position, so the sources need not disagree); the episode file records
/// it, learning differs from the default's, and a resume learns the same.
#[test]
fn prior_data_gets_its_own_noise_level_when_asked() {
    let dir = scratch_dir("prior-noise");
    let sim = dir.join("sim");
    let (code, _o, err) = run(&sim, SIM, &[]);
    assert_eq!(code, 0, "{err}");
    let car = dir.join("car");
    let cfg = format!("{CAR}[gp]\nprior-noise = true\n");
    let (code, _o, err) = run(&car, &cfg, &["--prior-data", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let eps = episodes_without_timing(&car);
    for (k, e) in eps[1..].iter().enumerate() {
        let l = &e["learned"];
        let sp = l["gp_prior_noise"].as_array().expect("recorded");
        assert!(
            sp.len() == 2 && sp.iter().all(|v| v.as_f64().unwrap().is_finite()),
            "{sp:?}"
        );
        assert_eq!(l["gp_points"].as_u64().unwrap(), 40 * (k as u64 + 1) + 120);
    }
    let plain = dir.join("plain");
    let (code, _o, err) = run(&plain, CAR, &["--prior-data", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        episodes_without_timing(&plain)[1]["learned"]
            .get("gp_prior_noise")
            .is_none()
    );
    assert_ne!(episodes_without_timing(&plain)[2], eps[2]);
    let last = eps[2].clone();
    std::fs::remove_file(car.join("episodes/ep-002.json")).unwrap();
    let (code, _o, err) = run_host(&["resume", car.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(episodes_without_timing(&car)[2], last);
}
