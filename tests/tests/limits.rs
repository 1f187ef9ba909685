//! Limits the learner knows, end to end: a plant declares a speed limit (the double
//! integrator's `v-max`), the configuration adds or replaces limits by entry name and a bad
//! table is refused naming the key, the constrained study keeps the speed and records its
//! multipliers, predicted violations and exits, its summary carries the references under the
//! limit, a resumed constrained run ends bit for bit as an uninterrupted one, and `optimum`
//! computes the minimum under the limit from what a plant declares.

use pilco_tests::{episodes_without_timing, plugin, run_host, scratch_dir};
use serde_json::Value;
use std::path::Path;

const V4: &str = r#"
seed = 7
learning-episodes = 3
[plant]
v-max = 4.0
[policy]
basis = 30
[learning]
max-evals = 60
max-iters = 60
"#;

fn run(out: &Path, cfg: &str, extra: &[&str]) -> (i32, String, String) {
    let c = out.with_extension("toml");
    std::fs::write(&c, cfg).unwrap();
    let mut args = vec![
        "run",
        "--plant",
        plugin("double_integrator")
            .to_str()
            .unwrap()
            .to_string()
            .leak(),
        "--config",
        c.to_str().unwrap().to_string().leak(),
        "--out",
        out.to_str().unwrap().to_string().leak(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    run_host(&args)
}

fn read(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// [`run`] with no extra arguments, which must succeed; its episodes without their timings.
fn run_ok(out: &Path, cfg: &str) -> Vec<Value> {
    let (code, _o, err) = run(out, cfg, &[]);
    assert_eq!(code, 0, "{err}");
    episodes_without_timing(out)
}

/// Each episode's settle step.
fn settle_steps(eps: &[Value]) -> Vec<Option<u64>> {
    eps.iter().map(|e| e["settle_step"].as_u64()).collect()
}

#[test]
fn a_constrained_study_keeps_the_speed_limit_and_reports_it() {
    let dir = scratch_dir("limits-study");
    let out = dir.join("run");
    let (code, _o, err) = run(&out, V4, &[]);
    assert_eq!(code, 0, "{err}");
    let s = read(&out.join("summary.json"));
    let o = &s["optimum"];
    // the references under the limit, from the declared linear model
    assert_eq!(o["discrete_min_steps_region"], 16, "{o}");
    assert_eq!(o["limited_min_steps_region"], 17, "{o}");
    assert_eq!(o["limited_min_steps"], 18, "{o}");
    assert!(
        (o["limited_t_star"].as_f64().unwrap() - 1.7508).abs() < 1e-3,
        "{o}"
    );
    assert!(
        o["limits"][0]
            .as_str()
            .unwrap()
            .contains("|velocity| <= 4 m/s"),
        "{o}"
    );
    let eps = episodes_without_timing(&out);
    for e in &eps[1..] {
        let l = &e["learned"];
        let pv = l["predicted_violation"]
            .as_array()
            .expect("predicted violation per step");
        assert_eq!(pv.len(), 40);
        let m = &l["multipliers"];
        assert_eq!(m["lambda"].as_array().unwrap().len(), 1, "one limit");
        assert!(m["rho"].as_f64().unwrap() > 0.0);
        assert!(e["limit_exits"].is_array(), "exits recorded");
    }
    // the learned motion keeps the limit (to a few cm/s on the noise-free speed)
    let last = eps.last().unwrap();
    let peak = last["truth"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x[1].as_f64().unwrap().abs())
        .fold(0.0, f64::max);
    assert!(peak < 4.05, "peak speed {peak}");
    assert!(
        peak > 3.0,
        "it moves near the limit, not at a crawl: {peak}"
    );
    for e in s["episodes"].as_array().unwrap().iter().skip(1) {
        assert!(e["max_predicted_violation"].as_f64().is_some(), "{e}");
        assert!(e["limit_exits"].is_array(), "{e}");
    }
    assert!(
        std::fs::metadata(out.join("figures/states.svg"))
            .unwrap()
            .len()
            > 1000
    );
    // the unconstrained study reports no limits at all
    let free = dir.join("free");
    let (code, _o, err) = run(&free, &V4.replace("v-max = 4.0", "v-max = 0.0"), &[]);
    assert_eq!(code, 0, "{err}");
    let s = read(&free.join("summary.json"));
    assert!(s["optimum"]["limited_min_steps_region"].is_null());
    assert!(s["episodes"][1].get("max_predicted_violation").is_none());
    assert!(
        episodes_without_timing(&free)[1]["learned"]
            .get("multipliers")
            .is_none()
    );
}

#[test]
fn a_resumed_constrained_run_ends_as_an_uninterrupted_one() {
    let dir = scratch_dir("limits-resume");
    let whole = dir.join("whole");
    let (code, _o, err) = run(&whole, V4, &[]);
    assert_eq!(code, 0, "{err}");
    // the same run stopped after two learning episodes, then resumed with the rest
    let part = dir.join("part");
    let (code, _o, err) = run(
        &part,
        &V4.replace("learning-episodes = 3", "learning-episodes = 2"),
        &[],
    );
    assert_eq!(code, 0, "{err}");
    let cfg = part.join("config.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(
        &cfg,
        text.replacen("learning-episodes = 2", "learning-episodes = 3", 1),
    )
    .unwrap();
    let man = part.join("run.json");
    let mut m = read(&man);
    m["config"]["learning-episodes"] = 3.into();
    m.as_object_mut().unwrap().remove("config_sha256");
    std::fs::write(&man, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    let (code, _o, err) = run_host(&["resume", part.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        episodes_without_timing(&part),
        episodes_without_timing(&whole),
        "the multipliers were read back"
    );
}

#[test]
fn limits_in_the_configuration_are_checked_against_the_plant() {
    let dir = scratch_dir("limits-config");
    for (extra, want) in [
        (
            "[[limit]]\nentry = \"speed\"\nupper = 3.0\n",
            "limit[0].entry: `speed` is not a state entry of the plant (position, velocity)",
        ),
        (
            "[[limit]]\nentry = \"velocity\"\nlower = 3.0\nupper = 1.0\n",
            "limit[0] (`velocity`): the bounds are not ordered",
        ),
        (
            "[[limit]]\nentry = \"velocity\"\nupper = 3.0\nrisk = 0.9\n",
            "limit[0] (`velocity`).risk must be in (0, 0.5], got 0.9",
        ),
        (
            "[[limit]]\nentry = \"position\"\nupper = 4.0\n",
            "excludes the target (position = 5)",
        ),
        (
            "[constraints]\nrisk = 0\n",
            "constraints.risk must be in (0, 0.5], got 0",
        ),
    ] {
        let out = dir.join("x");
        let (code, _o, err) = run(&out, &format!("learning-episodes = 0\n{extra}"), &[]);
        assert_eq!(code, 1, "{extra}: {err}");
        assert!(err.contains(want), "{extra}: {err}");
    }
    // a [[limit]] replaces the plant's own on the same entry
    let out = dir.join("replaced");
    let (code, _o, err) = run(
        &out,
        "learning-episodes = 0\n[plant]\nv-max = 4.0\n[[limit]]\nentry = \"velocity\"\nlower = -3.0\nupper = 3.0\nrisk = 0.02\n",
        &[],
    );
    assert_eq!(code, 0, "{err}");
    let o = &read(&out.join("summary.json"))["optimum"];
    assert_eq!(o["limits"].as_array().unwrap().len(), 1, "{o}");
    assert!(
        o["limits"][0]
            .as_str()
            .unwrap()
            .contains("|velocity| <= 3 m/s (risk 0.02, from the configuration)"),
        "{o}"
    );
    assert_eq!(o["limited_min_steps_region"], 20, "{o}");
}

#[test]
fn optimum_under_a_speed_limit_and_from_a_plugin() {
    let (code, out, err) = run_host(&["optimum", "--v-max", "4", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let l = &v["speed_limit"];
    assert_eq!(l["discrete_min_steps_region"], 17, "{l}");
    assert_eq!(l["discrete_min_steps"], 18, "{l}");
    assert!(
        (l["t_star"].as_f64().unwrap() - 1.750837).abs() < 1e-5,
        "{l}"
    );
    // any plant that declares a linear model: here the mass-spring-damper, with a limit
    let dir = scratch_dir("optimum-plant");
    let cfg = dir.join("msd.toml");
    std::fs::write(&cfg, "[plant]\nv-max = 0.5\n").unwrap();
    let (code, out, err) = run_host(&[
        "optimum",
        "--plant",
        plugin("mass_spring_damper").to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["discrete_min_steps_region"], 9, "{v}");
    assert_eq!(v["limited_min_steps_region"], 21, "{v}");
    // a plant without a linear model has none
    let (code, _o, err) = run_host(&["optimum", "--plant", plugin("pendulum").to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("declares no linear model"), "{err}");
}

/// The double integrator held to a 1.5 m strip behind and 1 m past its target by hard limits:
/// uniform random controls would leave it, learning on one random episode's model might.
const WALLS: &str = r#"
seed = 1
learning-episodes = 2
[[limit]]
entry = "position"
lower = -0.3
upper = 6.0
hard = true
[policy]
basis = 30
[learning]
max-evals = 60
max-iters = 60
"#;

fn exits_and_shielded(dir: &Path) -> (Vec<usize>, Vec<usize>) {
    let eps = episodes_without_timing(dir);
    let exits = eps
        .iter()
        .map(|e| e["limit_exits"].as_array().map_or(0, |a| a.len()))
        .collect();
    let shielded = eps
        .iter()
        .map(|e| {
            e.get("shielded")
                .and_then(|a| a.as_array())
                .map_or(0, |a| a.len())
        })
        .collect();
    (exits, shielded)
}

#[test]
fn the_shield_keeps_hard_limits_while_the_plant_runs() {
    let dir = scratch_dir("limits-shield");
    // without the shield the random episode leaves the strip (the test's premise)
    let off = dir.join("off");
    let cfg_off = format!("{WALLS}[constraints]\nshield = false\n");
    let cfg_off = cfg_off.replace("learning-episodes = 2", "learning-episodes = 0");
    let (code, _o, err) = run(&off, &cfg_off, &[]);
    assert_eq!(code, 0, "{err}");
    let (exits, shielded) = exits_and_shielded(&off);
    assert!(
        exits[0] > 0,
        "unshielded random controls stay inside: {exits:?}"
    );
    assert_eq!(shielded, vec![0]);
    // with it (the default), no episode leaves it, and the random episode was shielded
    let on = dir.join("on");
    let (code, _o, err) = run(&on, WALLS, &[]);
    assert_eq!(code, 0, "{err}");
    let (exits, shielded) = exits_and_shielded(&on);
    assert_eq!(
        exits,
        vec![0, 0, 0],
        "exits per episode (shielded steps {shielded:?})"
    );
    assert!(shielded[0] > 0, "{shielded:?}");
    let s = read(&on.join("summary.json"));
    assert_eq!(
        s["episodes"][0]["shielded"].as_u64(),
        Some(shielded[0] as u64),
        "the summary counts them"
    );
    // the report page shows the column (a run without the shield has none)
    let (code, _o, err) = run_host(&["report", on.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let page = std::fs::read_to_string(on.join("report.html")).unwrap();
    assert!(
        page.contains("controls the shield replaced"),
        "no shield column"
    );
    // the same run again: the same bits
    let again = dir.join("again");
    let (code, _o, err) = run(&again, WALLS, &[]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        episodes_without_timing(&on),
        episodes_without_timing(&again)
    );
}

/// When the search keeps the limits, an earlier learned policy that the new model predicts to
/// keep them at a lower J runs instead (a search pushed off an infeasible start can end in a
/// slower policy): under v-max 3, seed 608's learning episode 6 runs an earlier episode's
/// policy, parameter for parameter. The case this was built for (seed 1 with the free study's
/// scales and a per-step risk of 0.05, the defaults then: a cruise at 2.4 m/s, 29–32 steps for
/// 21, that the later searches did not leave) no longer needs it since the missed variance of a
/// soft limit leaves out the errors a scale or more away from its bound: it settles within 22
/// steps throughout.
#[test]
fn a_search_pushed_into_a_slow_optimum_falls_back_to_a_better_earlier_policy() {
    let dir = scratch_dir("limits-fallback");
    let out = dir.join("run");
    let eps = run_ok(
        &out,
        "seed = 608\nlearning-episodes = 6\n[plant]\nv-max = 3.0\n",
    );
    let stops: Vec<&str> = eps
        .iter()
        .filter_map(|e| e["learned"]["opt_stop"].as_str())
        .collect();
    assert_eq!(stops.last(), Some(&"EarlierPolicy"), "{stops:?}");
    let params = |e: &Value| e["learned"]["policy_params"].clone();
    let rerun = params(&eps[6]);
    assert!(
        eps[1..6].iter().any(|e| params(e) == rerun),
        "not an earlier policy"
    );
    let first = dir.join("first");
    let cfg = "seed = 1\nlearning-episodes = 7\n[plant]\nv-max = 3.0\nscales = [0.5, 0.5]\n[constraints]\nrisk = 0.05\n";
    let settle = settle_steps(&run_ok(&first, cfg));
    // the limited minimum is 20 steps; the slow optimum took 29–32
    assert!(
        settle[1..].iter().all(|s| s.is_some_and(|s| s <= 22)),
        "{settle:?}"
    );
}

/// A soft limit's penalty weight ρ starts each episode from `[constraints] rho` (20): one
/// episode's rounds raise it at most 4× per round (2 rounds: 320). Carried on, seed 407 under
/// v-max 4 reached 1280 by learning episode 3 and stayed stuck in a slow cruise.
#[test]
fn a_soft_limits_penalty_weight_restarts_each_episode() {
    let dir = scratch_dir("limits-rho");
    let out = dir.join("run");
    let eps = run_ok(
        &out,
        "seed = 407\nlearning-episodes = 3\n[plant]\nv-max = 4.0\n",
    );
    let rho: Vec<f64> = eps[1..]
        .iter()
        .map(|e| e["learned"]["multipliers"]["rho"].as_f64().unwrap())
        .collect();
    assert_eq!(rho.len(), 3);
    assert!(rho.iter().all(|r| *r <= 320.0), "{rho:?}");
}

/// The variance the predictions missed near a soft limit leaves out the steps where the plant
/// ended more than a task scale further from the bound than predicted: seed 506's first model
/// did not know the brakes (its predicted speed stayed at the limit while the mass slowed
/// down), which counted gave 1 m/s of missed spread, and under v-max 3 the next two searches
/// found no moving policy feasible and stood still (cost 40, never in the region). Without
/// those steps they settle within one step of the limited minimum (20 steps).
#[test]
fn errors_away_from_a_limit_do_not_widen_its_prediction() {
    let dir = scratch_dir("limits-away");
    let out = dir.join("run");
    let eps = run_ok(
        &out,
        "seed = 506\nlearning-episodes = 3\n[plant]\nv-max = 3.0\n",
    );
    let settle = settle_steps(&eps);
    assert!(
        settle[2..].iter().all(|s| s.is_some_and(|s| s <= 21)),
        "{settle:?}"
    );
}
