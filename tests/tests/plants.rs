//! The classic PILCO benchmarks as plugins, end to end through `pilco-host run`: a plant with an
//! angle needs no host change. The pendulum swings up and stays upright (seed 1, deterministic),
//! the mass–spring–damper reaches its region at its discrete-time minimum, the cart-pole runs
//! with pilco's own cost (its example configuration), and their run folders hold the generic
//! figures but not the double integrator's.

use pilco_tests::{ROOT, plugin, run_host, scratch_dir};
use serde_json::Value;
use std::path::Path;

fn run(plant: &str, out: &Path, config: Option<&Path>, extra: &[&str]) -> Value {
    let p = plugin(plant);
    let mut args = vec![
        "run",
        "--plant",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    if let Some(c) = config {
        args.extend(["--config", c.to_str().unwrap()]);
    }
    args.extend_from_slice(extra);
    let (code, _, err) = run_host(&args);
    assert_eq!(code, 0, "{plant}: {err}");
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn the_pendulum_swings_up_and_stays_upright() {
    let out = scratch_dir("pendulum").join("run");
    let s = run("pendulum", &out, None, &["--episodes", "4", "--seed", "1"]);
    // settled: in the region (|θ − π| <= 0.1π around the circle, |θ'| <= 1.5) from this step to
    // the end; 30 or earlier = the last second upright
    let settled: Vec<Option<u64>> = s["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["settle_step"].as_u64())
        .collect();
    assert!(
        settled.iter().skip(1).any(|s| s.is_some_and(|s| s <= 30)),
        "never upright for the last second: {settled:?}"
    );
    assert!(
        s["optimum"].is_null(),
        "no double-integrator optimum for a pendulum"
    );
    for f in ["cost.png", "states.png", "episode-001.svg"] {
        assert!(out.join("figures").join(f).exists(), "{f}");
    }
    assert!(!out.join("figures/position.png").exists());
    // the policy sees (θ', sin θ, cos θ): 3 inputs; the model 3 + the torque
    let ep: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("episodes/ep-001.json")).unwrap())
            .unwrap();
    assert_eq!(
        ep["learned"]["gp_hyp"].as_array().unwrap().len(),
        (4 + 2) * 2
    );
}

#[test]
fn the_mass_spring_damper_reaches_its_region_at_the_discrete_minimum() {
    let out = scratch_dir("msd").join("run");
    let s = run(
        "mass_spring_damper",
        &out,
        None,
        &["--episodes", "3", "--seed", "2"],
    );
    let min = s["optimum"]["discrete_min_steps_region"].as_u64().unwrap();
    assert_eq!(min, 9, "m = 1, k = 1, c = 0.5, u-max = 5 over 1 m");
    assert!(
        s["optimum"]["t_star"].is_null(),
        "no closed form with a spring"
    );
    let best = s["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| e["steps_to_target"].as_u64())
        .min()
        .unwrap();
    assert!(best <= min + 1, "best {best}, minimum {min}");
}

#[test]
fn the_cart_pole_runs_with_pilcos_own_cost() {
    let dir = scratch_dir("cart-pole");
    let text = std::fs::read_to_string(Path::new(ROOT).join("examples/cart-pole.toml")).unwrap();
    let cfg = dir.join("cp.toml");
    // one short learning episode: the pipeline with four states, an angle and a full weight
    // matrix (learning quality is in BENCHMARKS.md)
    std::fs::write(
        &cfg,
        text.replace("learning-episodes = 15", "learning-episodes = 1")
            .replace("[learning]", "[learning]\nmax-evals = 8\nmax-iters = 8")
            + "\n[policy]\nbasis = 10\n",
    )
    .unwrap();
    let out = dir.join("run");
    let s = run("cart_pole", &out, Some(&cfg), &[]);
    assert_eq!(s["episodes"].as_array().unwrap().len(), 2);
    let used = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(
        used.contains("weights") && used.contains("width = 0.25"),
        "{used}"
    );
}
