//! End-to-end tests of `pilco-host run`, `resume` and `optimum` on a short study: the run folder
//! and summary are complete and consistent, a run killed with SIGKILL mid-episode resumes with
//! no episode lost or repeated and ends identical to an uninterrupted run, and bad input gives
//! clear errors.

use pilco_tests::{episodes_without_timing, host_bin, plugin, run_host, run_host_env, scratch_dir};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A short study: 2 learning episodes, a small policy, few evaluations.
const SMALL: &str = r#"
seed = 4
learning-episodes = 2
[policy]
basis = 20
[learning]
max-evals = 30
max-iters = 30
"#;

fn write_config(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn read(p: &Path) -> Value {
    serde_json::from_str(
        &std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    )
    .unwrap()
}

fn run_small(out: &Path, cfg: &Path) -> (i32, String, String) {
    run_host(&[
        "run",
        "--plant",
        plugin("double_integrator").to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ])
}

/// Episodes without their timings (which differ between runs).

#[test]
fn a_short_study_leaves_a_complete_consistent_run_folder() {
    let dir = scratch_dir("study-complete");
    let cfg = write_config(&dir, "small.toml", SMALL);
    let out = dir.join("run");
    let (code, stdout, stderr) = run_small(&out, &cfg);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(
        stdout.contains("best episode") && stdout.contains("run folder"),
        "{stdout}"
    );
    // configuration and manifest
    let used = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(
        used.contains("learning-episodes = 2") && used.contains("basis = 20"),
        "{used}"
    );
    let man = read(&out.join("run.json"));
    for role in ["plant", "policy", "cost"] {
        let path = PathBuf::from(man[role]["path"].as_str().unwrap());
        let hash = pilco_host::plugin::runtime::sha256_hex(&std::fs::read(&path).unwrap());
        assert_eq!(man[role]["sha256"].as_str().unwrap(), hash, "{role} hash");
    }
    // episodes and summary agree
    let eps = episodes_without_timing(&out);
    assert_eq!(eps.len(), 3);
    let s = read(&out.join("summary.json"));
    assert_eq!(s["complete"], true);
    let se = s["episodes"].as_array().unwrap();
    assert_eq!(se.len(), 3);
    for (e, sum) in eps.iter().zip(se) {
        assert_eq!(e["index"], sum["index"]);
        assert_eq!(e["cost"], sum["cost"]);
        assert_eq!(e["steps_to_target"], sum["steps_to_target"]);
        assert_eq!(e["settle_step"], sum["settle_step"]);
        assert!(sum["wall_s"].as_f64().unwrap() >= 0.0);
        let states = e["truth"].as_array().or(e["states"].as_array()).unwrap();
        assert_eq!(states.len(), e["controls"].as_array().unwrap().len() + 1);
        // the summary's steps_to_target is the first state inside the region
        let first = states.iter().position(|x| {
            (x[0].as_f64().unwrap() - 5.0).abs() <= 0.1 && x[1].as_f64().unwrap().abs() <= 0.3
        });
        assert_eq!(sum["steps_to_target"].as_u64().map(|v| v as usize), first);
    }
    assert!(se[0]["predicted_cost"].is_null() && se[1]["predicted_cost"].is_number());
    assert!(eps[1]["learned"]["policy_params"].as_array().unwrap().len() > 10);
    assert!(eps[1]["learned"]["gp_hyp"].as_array().unwrap().len() == 10);
    let opt = &s["optimum"];
    assert!((opt["t_switch"].as_f64().unwrap() - 0.854717).abs() < 1e-6);
    assert!((opt["t_star"].as_f64().unwrap() - 1.58443).abs() < 1e-5);
    assert_eq!(opt["discrete_min_steps"], 16);
    assert!(s["best_episode"].as_u64().unwrap() >= 1);
    assert!(s["total_wall_s"].as_f64().unwrap() > 0.0);
    assert_eq!(
        s["target_region"]["tolerance"],
        serde_json::json!([0.1, 0.3])
    );
    for f in ["cost", "position", "phase", "best"] {
        for ext in ["svg", "png"] {
            let p = out.join(format!("figures/{f}.{ext}"));
            assert!(
                std::fs::metadata(&p)
                    .map(|m| m.len() > 1000)
                    .unwrap_or(false),
                "{} missing or empty",
                p.display()
            );
        }
    }
    // The same folder cannot be reused for a new run.
    let (code, _, err) = run_small(&out, &cfg);
    assert_eq!(code, 1);
    assert!(
        err.contains("already holds a run") && err.contains("pilco-host resume"),
        "{err}"
    );
    // Resuming a finished run changes nothing.
    let before = episodes_without_timing(&out);
    let (code, stdout, err) = run_host(&["resume", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{stdout}{err}");
    assert_eq!(episodes_without_timing(&out), before);
}

#[test]
fn a_run_killed_mid_episode_resumes_without_losing_or_repeating_episodes() {
    let dir = scratch_dir("study-kill");
    let cfg = write_config(&dir, "small.toml", SMALL);
    // Reference: uninterrupted.
    let reference = dir.join("reference");
    let (code, o, e) = run_small(&reference, &cfg);
    assert_eq!(code, 0, "{o}{e}");
    // Killed: SIGKILL once the first learning episode is on disk, i.e. during the second.
    let killed = dir.join("killed");
    let mut child = Command::new(host_bin())
        .args([
            "run",
            "--plant",
            plugin("double_integrator").to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            killed.to_str().unwrap(),
            "--quiet",
        ])
        .env("PILCO_CACHE_DIR", scratch_dir("cache"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !killed.join("episodes/ep-001.json").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the run never wrote episode 1"
        );
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended before it could be killed: {status}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL on Unix, while episode 2 is being learned
    child.wait().unwrap();
    let partial = episodes_without_timing(&killed);
    assert!(
        partial.len() >= 2 && partial.len() < 3,
        "killed too late: {} episodes",
        partial.len()
    );
    assert_eq!(
        partial[..],
        episodes_without_timing(&reference)[..partial.len()]
    );
    let (code, o, e) = run_host(&["resume", killed.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{o}{e}");
    let resumed = episodes_without_timing(&killed);
    let full = episodes_without_timing(&reference);
    assert_eq!(resumed.len(), full.len(), "an episode was lost or repeated");
    for (i, (a, b)) in resumed.iter().zip(&full).enumerate() {
        assert_eq!(
            a, b,
            "episode {i} differs between the resumed and the uninterrupted run"
        );
    }
    let s = read(&killed.join("summary.json"));
    assert_eq!(s["complete"], true);
    assert!(
        !std::fs::read_dir(killed.join("episodes"))
            .unwrap()
            .any(|e| e.unwrap().file_name().to_string_lossy().ends_with(".tmp"))
    );
}

#[test]
fn bad_configuration_and_plugins_give_clear_errors() {
    let dir = scratch_dir("study-bad");
    let plant = plugin("double_integrator");
    let p = plant.to_str().unwrap();
    let cases: Vec<(&str, Vec<&str>)> = vec![
        ("seeed = 3\n", vec!["unknown field `seeed`"]),
        (
            "[learning]\ngamma = 2.0\n",
            vec!["learning.gamma must be in (0, 1], got 2"],
        ),
        (
            "[learning]\nmax-evals = \"many\"\n",
            vec!["max-evals", "invalid type"],
        ),
        (
            "[plant]\nmass = -1.0\n",
            vec!["mass", "must be > 0, got -1", "configuring the plant"],
        ),
        (
            "[plant]\nmasss = 1.0\n",
            vec!["unknown setting `masss`", "this plugin's settings: mass"],
        ),
        (
            "[policy]\nbasis = \"ten\"\n",
            vec!["basis", "expected a whole number"],
        ),
        (
            "[target-region]\ntolerance = [0.1]\n",
            vec![
                "target-region.tolerance has 1 entries",
                "position, velocity",
            ],
        ),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let cfg = write_config(&dir, &format!("bad{i}.toml"), text);
        let out = dir.join(format!("out{i}"));
        let (code, _, err) = run_host(&[
            "run",
            "--plant",
            p,
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 1, "{text}: {err}");
        for w in want {
            assert!(err.contains(w), "{text:?}: expected {w:?} in {err}");
        }
    }
    let (code, _, err) = run_host(&["run", "--plant", "/no/such/plant.wasm"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("cannot read plugin /no/such/plant.wasm"),
        "{err}"
    );
    let (code, _, err) = run_host(&[
        "run",
        "--plant",
        plugin("saturating_cost").to_str().unwrap(),
        "--out",
        dir.join("x").to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains("is a cost plugin") && err.contains("given as the plant"),
        "{err}"
    );
    let (code, _, err) = run_host(&[
        "run",
        "--plant",
        p,
        "--policy",
        plugin("double_integrator").to_str().unwrap(),
        "--out",
        dir.join("y").to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains("is a plant plugin") && err.contains("given as the policy"),
        "{err}"
    );
    let (code, _, err) = run_host(&["resume", dir.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("is not a run folder"), "{err}");
    let e = pilco_host::cli::run::find_plugin("no_such_policy.wasm", &plant)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("cannot find the default plugin no_such_policy.wasm; looked in:")
            && e.contains("cargo plugins"),
        "{e}"
    );
}

#[test]
fn optimum_command_reports_the_study_values() {
    let (code, out, err) = run_host(&["optimum", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert!((v["t_switch"].as_f64().unwrap() - 0.854717).abs() < 1e-6);
    assert!((v["t_star"].as_f64().unwrap() - 1.58443).abs() < 1e-5);
    assert_eq!(v["discrete_min_steps"], 16);
    assert_eq!(v["deviations"].as_array().unwrap().len(), 9);
    let (code, out, _) = run_host(&["optimum", "--c", "0"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("t_sw = 0.790569") && out.contains("T* = 1.581139"),
        "{out}"
    );
    let (code, _, err) = run_host(&["optimum", "--m=-1"]);
    assert_eq!(code, 1);
    assert!(err.contains("--m must be in (0, 1e6], got -1"), "{err}");
}

#[test]
fn the_linear_stabiliser_takes_over_near_the_target() {
    let dir = scratch_dir("study-stab");
    let cfg = write_config(
        &dir,
        "stab.toml",
        // a third learning episode: the stabiliser needs transitions near the target to check
        // its linear model against (the first two episodes do not get there)
        &format!(
            "{}\n[stabilizer]\nenabled = true\nradius = [0.5, 1.0]\n",
            SMALL.replace("learning-episodes = 2", "learning-episodes = 3")
        ),
    );
    let out = dir.join("run");
    let (code, o, e) = run_small(&out, &cfg);
    assert_eq!(code, 0, "{o}{e}");
    let eps = episodes_without_timing(&out);
    let last = eps.last().unwrap();
    let stabilized: Vec<bool> = last["stabilized"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_bool().unwrap())
        .collect();
    // Whenever the (observed) state was within the radius, the stabiliser chose the control.
    let states = last["states"].as_array().unwrap();
    for (t, s) in stabilized.iter().enumerate() {
        let x = &states[t];
        let near =
            (x[0].as_f64().unwrap() - 5.0).abs() <= 0.5 && x[1].as_f64().unwrap().abs() <= 1.0;
        assert_eq!(*s, near, "step {t}: stabilised {s} but near = {near}");
    }
    let fit: Vec<f64> = serde_json::from_value(last["stabilizer_fit"].clone()).unwrap();
    assert!(
        fit.iter().all(|e| *e <= 0.1),
        "the linear model's error near the target, relative to the region: {fit:?}"
    );
    assert!(
        stabilized.iter().filter(|s| **s).count() >= 5,
        "the stabiliser never took over: {stabilized:?}"
    );
    assert!(
        last["settle_step"].is_number(),
        "the stabilised episode did not settle"
    );
    assert!(
        eps[0]["stabilized"]
            .as_array()
            .unwrap()
            .iter()
            .all(|b| b == false),
        "the random episode is never stabilised"
    );
}

/// Runs `base` twice — as it is (the defaults) and with `[learning] key = off` (e.g. `0`,
/// `false`, or a value that switches something on) — and returns the two run folders.
fn with_and_without_value(name: &str, base: &str, key: &str, off: &str) -> (PathBuf, PathBuf) {
    let dir = scratch_dir(name);
    let mut outs = Vec::new();
    let switched = match base.split_once("[learning]\n") {
        Some((head, tail)) => format!("{head}[learning]\n{key} = {off}\n{tail}"),
        None => format!("{base}[learning]\n{key} = {off}\n"),
    };
    for (label, text) in [("default", base.to_string()), ("off", switched)] {
        let cfg = write_config(&dir, &format!("{label}.toml"), &text);
        let out = dir.join(label);
        let (code, _, err) = run_small(&out, &cfg);
        assert_eq!(code, 0, "{label}: {err}");
        outs.push(out);
    }
    let off = outs.pop().unwrap();
    (outs.pop().unwrap(), off)
}

/// [`with_and_without_value`] with `key = 0`.
fn with_and_without(name: &str, base: &str, key: &str) -> (PathBuf, PathBuf) {
    with_and_without_value(name, base, key, "0")
}

/// A flat warm-up is widened: with a narrow cost (width 0.3, so the warm-up's σ is 0.45 m) seed
/// 6's first policy pushes away from the target, where J = 40 of 40 is flat and the search would
/// stop at once; the warm-up triples the scales again and the car reaches the region in the
/// first learning episode. With `warmup-widen = 0` it does not move.
#[test]
fn a_flat_warm_up_search_is_widened_until_it_learns() {
    let text = "seed = 6\nlearning-episodes = 1\n[cost]\nwidth = 0.3\n";
    let (widened, off) = with_and_without("warmup-widen", text, "warmup-widen");
    let ep = read(&widened.join("episodes/ep-001.json"));
    let l = &ep["learned"];
    assert!(l["warmup_factor"].as_f64().unwrap() > 3.0, "{l}");
    assert!(ep["steps_to_target"].as_u64().is_some(), "{}", ep["cost"]);
    let ep = read(&off.join("episodes/ep-001.json"));
    let l = &ep["learned"];
    assert_eq!(l["warmup_factor"].as_f64(), Some(3.0));
    assert_eq!(l["opt_iters"].as_u64(), Some(0), "flat: {}", l["opt_stop"]);
    assert!(ep["steps_to_target"].is_null());
}

/// The warm-up's cost is left in stages (`learning.warmup-stages`): with 3, seed 1's first
/// learning episode (under the warm-up: nothing reached yet) records two stages, at the task's
/// scales × f^(2/3) and × f^(1/3) (f the warm-up's factor), each with its J; the policy searched
/// from them is another than with one stage, and the car still arrives. With the default (1)
/// nothing is recorded.
#[test]
fn the_warm_up_is_left_in_stages() {
    let text = "seed = 1\nlearning-episodes = 1\n";
    let (plain, staged) = with_and_without_value("warmup-stages", text, "warmup-stages", "3");
    let ep = read(&staged.join("episodes/ep-001.json"));
    let l = &ep["learned"];
    let stages: Vec<[f64; 2]> = serde_json::from_value(l["warmup_stages"].clone()).unwrap();
    assert_eq!(stages.len(), 2, "{l}");
    let f = l["warmup_factor"].as_f64().unwrap();
    for (k, s) in stages.iter().enumerate() {
        let want = f.powf((2 - k) as f64 / 3.0); // (f = 3: 3^(2/3), 3^(1/3))
        assert!(
            (s[0] - want).abs() < 1e-12,
            "stage {k}: factor {} not {want}",
            s[0]
        );
        assert!(s[1].is_finite() && s[1] > 0.0, "stage {k}: J {}", s[1]);
    }
    assert!(ep["steps_to_target"].as_u64().is_some(), "{}", ep["cost"]);
    let plain = read(&plain.join("episodes/ep-001.json"));
    assert!(plain["learned"]["warmup_stages"].is_null());
    assert_ne!(plain["learned"]["policy_params"], l["policy_params"]);
}

/// A stuck first arrival (`learning.stuck-after = 2`; off by default) leaves the warm-up in 2 stages: with
/// a target region too small to settle in, seed 1's learning episodes cost 15.8, 14.8, 15.3, 14.7
/// — episodes 3 and 4 are not 5 % below the 14.8 before them, so episode 5 is stuck: it records
/// `stuck` and one stage at the task's scales × f^(1/2). Episodes 1–4 are not stuck (episode 4
/// follows the 14.8 of episode 2), and with the default (0) none is, and nothing is staged.
#[test]
fn a_stuck_first_arrival_leaves_the_warm_up_in_stages() {
    let text = "seed = 1\nlearning-episodes = 5\n[target-region]\ntolerance = [1e-6, 1e-6]\n";
    let (off, stuck) = with_and_without_value("stuck-after", text, "stuck-after", "2");
    for i in 1..=4 {
        let ep = read(&stuck.join(format!("episodes/ep-{i:03}.json")));
        assert!(ep["settle_step"].is_null(), "episode {i} settled");
        assert!(
            ep["learned"]["stuck"].is_null(),
            "episode {i}: {}",
            ep["cost"]
        );
    }
    let ep = read(&stuck.join("episodes/ep-005.json"));
    let l = &ep["learned"];
    assert_eq!(l["stuck"].as_bool(), Some(true), "{l}");
    let stages: Vec<[f64; 2]> = serde_json::from_value(l["warmup_stages"].clone()).unwrap();
    let f = l["warmup_factor"].as_f64().unwrap();
    assert_eq!(stages.len(), 1, "{l}");
    assert!((stages[0][0] - f.sqrt()).abs() < 1e-12, "{stages:?}");
    for i in 1..=5 {
        let ep = read(&off.join(format!("episodes/ep-{i:03}.json")));
        assert!(ep["learned"]["stuck"].is_null(), "episode {i}");
        assert!(ep["learned"]["warmup_stages"].is_null(), "episode {i}");
    }
    let plain = read(&off.join("episodes/ep-005.json"));
    assert_ne!(plain["learned"]["policy_params"], l["policy_params"]);
    let before = read(&off.join("episodes/ep-004.json"));
    let same = read(&stuck.join("episodes/ep-004.json"));
    assert_eq!(
        before["learned"]["policy_params"],
        same["learned"]["policy_params"]
    );
}

/// A stalled warm-up search is restarted from random policies: with restarts only on a stall
/// (`restart-always = false`), seed 104's first learned policy does not reach the region (it
/// ends at rest 0.39 m past the target, cost 28.9) and the warm-up search of learning episode 2
/// from it stalls; a restart from a random policy wins by predicted J and the car reaches the
/// region in episode 2. With `restarts = 0` it does not (cost 28.7). (Until the kernel's exp
/// changed its last bits, seed 35 was this case; the seed is found with `pilco-host sweep
/// --seeds 1..160 --set learning.restart-always=false --episodes 2` and the episode files'
/// `warmup_restarts`.)
#[test]
fn a_stalled_warm_up_search_restarts_from_random_policies() {
    let base = "seed = 104\nlearning-episodes = 2\n[learning]\nrestart-always = false\n";
    let (restarted, off) = with_and_without("restarts", base, "restarts");
    for out in [&restarted, &off] {
        let first = read(&out.join("episodes/ep-001.json"));
        assert!(first["steps_to_target"].is_null(), "episode 1 creeps");
    }
    let ep = read(&restarted.join("episodes/ep-002.json"));
    let l = &ep["learned"];
    assert!(l["warmup_restarts"].as_u64().unwrap_or(0) >= 1, "{l}");
    assert!(ep["steps_to_target"].as_u64().is_some(), "{}", ep["cost"]);
    let ep = read(&off.join("episodes/ep-002.json"));
    let l = &ep["learned"];
    assert!(l["warmup_restarts"].is_null(), "{l}");
    assert!(ep["steps_to_target"].is_null(), "{}", ep["cost"]);
}

/// A warm-up search that converged to a slow local optimum is beaten by a restart: seed 63's
/// first warm-up search (no stall) ends at a policy that creeps in, arriving at step 28; the
/// random restarts tried since `restart-always` (the default) find one with a lower J under the
/// warm-up cost, and the car settles within 17 steps in the first learning episode.
#[test]
fn warm_up_restarts_also_beat_a_slow_optimum() {
    let text = "seed = 63\nlearning-episodes = 1\n";
    let (always, off) = with_and_without_value("restart-always", text, "restart-always", "false");
    let ep = read(&always.join("episodes/ep-001.json"));
    assert!(
        ep["learned"]["warmup_restarts"].as_u64().unwrap_or(0) >= 1,
        "{}",
        ep["learned"]
    );
    let steps = ep["steps_to_target"].as_u64().expect("reaches the region");
    assert!(steps <= 17, "{steps}");
    let ep = read(&off.join("episodes/ep-001.json"));
    assert!(
        ep["learned"]["warmup_restarts"].is_null(),
        "{}",
        ep["learned"]
    );
    assert!(
        ep["steps_to_target"].as_u64().is_none_or(|s| s > 20),
        "{}",
        ep["steps_to_target"]
    );
    // the first episode's searches ran two at a time (on sibling plugin instances); one
    // thread runs them one after another: the same episodes, bit for bit
    let serial = always.with_file_name("serial");
    let cfg = always.with_file_name("default.toml");
    let (code, _, err) = run_host_env(
        &[
            "run",
            "--plant",
            plugin("double_integrator").to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            serial.to_str().unwrap(),
            "--quiet",
        ],
        &[("RAYON_NUM_THREADS", "1")],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        episodes_without_timing(&always),
        episodes_without_timing(&serial)
    );
}

/// A policy whose moments change with want-jacobians (the hostile fixture's `wobbly-moments`:
/// a control mean of 1e-9 with its Jacobians, 0 without) cannot have its Jacobians computed
/// beside its moments on a second instance: the host notes it once and computes both in one
/// call, and the run has the bits of a run on one thread (which never splits the call).
#[test]
fn a_policy_whose_moments_depend_on_the_jacobians_runs_as_on_one_thread() {
    let dir = scratch_dir("wobbly");
    let cfg = write_config(
        &dir,
        "wobbly.toml",
        "seed = 2\nlearning-episodes = 1\n[policy]\nmode = \"wobbly-moments\"\n[learning]\nmax-evals = 8\n",
    );
    let run = |label: &str, env: &[(&str, &str)]| {
        let out = dir.join(label);
        let (code, _, err) = run_host_env(
            &[
                "run",
                "--plant",
                plugin("double_integrator").to_str().unwrap(),
                "--policy",
                plugin("hostile").to_str().unwrap(),
                "--config",
                cfg.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            env,
        );
        assert_eq!(code, 0, "{label}: {err}");
        (out, err)
    };
    let (two, err) = run("two", &[("RAYON_NUM_THREADS", "2")]);
    let note = "note: policy plugin `hostile`: the policy's mean M entry 0 is 0e0 without its \
                Jacobians but 1e-9 with them";
    assert_eq!(err.matches(note).count(), 1, "{err}");
    let (one, err) = run("one", &[("RAYON_NUM_THREADS", "1")]);
    assert!(!err.contains("note: policy plugin"), "{err}");
    assert_eq!(episodes_without_timing(&two), episodes_without_timing(&one));
}

/// Runs seed 1 for two learning episodes with and without `key = value`: its first learning
/// episode (nothing reached before it) arrives and is the same bit for bit; returns the second
/// episode's `learned` record of each (without, with).
fn second_episode_once_reached(name: &str, key: &str, value: &str) -> [Value; 2] {
    let text = "seed = 1\nlearning-episodes = 2\n";
    let (plain, switched) = with_and_without_value(name, text, key, value);
    let first: Vec<Value> = [&plain, &switched]
        .iter()
        .map(|d| episodes_without_timing(d).swap_remove(1))
        .collect();
    assert!(
        first[0]["steps_to_target"].as_u64().is_some(),
        "episode 1 arrives"
    );
    assert_eq!(first[0], first[1], "learning episode 1 differs");
    [&plain, &switched].map(|d| read(&d.join("episodes/ep-002.json"))["learned"].clone())
}

/// The variance term (`learning.risk`) enters J only once the target has been reached: with
/// `risk = 1` seed 1's first learning episode (nothing reached before it) is the default's, bit
/// for bit; its second (the first episode arrived) is searched under the larger J.
#[test]
fn the_variance_term_applies_once_the_target_was_reached() {
    let second = second_episode_once_reached("risk", "risk", "1.0");
    let (j_plain, j_averse) = (
        second[0]["j_final"].as_f64().unwrap(),
        second[1]["j_final"].as_f64().unwrap(),
    );
    assert!(
        j_averse > j_plain,
        "J with the variance term {j_averse} vs {j_plain}"
    );
}

/// The widened start (`learning.start-widen`, 4 by default) is planned from only once the
/// target was reached: seed 1's first learning episode is the same bit for bit with
/// `start-widen = 1` (pilco's declared start); in its second the default search's J is of
/// N(m0, 4 s0) — the recorded J is not the sum of the recorded prediction's costs, which keep
/// the declared start — while with `start-widen = 1` it is, and the policies differ.
#[test]
fn a_widened_start_is_planned_from_once_the_target_was_reached() {
    let [widened, declared] = second_episode_once_reached("start-widen", "start-widen", "1.0");
    let gap = |l: &Value| {
        // (per step t = 0..H; J sums t = 1..H)
        let sum: f64 = l["predicted_cost"].as_array().unwrap()[1..]
            .iter()
            .map(|c| c.as_f64().unwrap())
            .sum();
        let j = l["j_final"].as_f64().unwrap();
        (j - sum).abs() / j
    };
    assert!(
        gap(&declared) < 1e-9,
        "from the declared start J is the prediction's: {}",
        gap(&declared)
    );
    assert!(
        gap(&widened) > 1e-6, // (the double integrator's narrow start: ~1e-4 at k = 4)
        "the widened search's J is the prediction's: {}",
        gap(&widened)
    );
    assert_ne!(widened["policy_params"], declared["policy_params"]);
}

/// The start split (`learning.start-split`, off by default): on, the double integrator's
/// start is so narrow that splitting it changes J by far less than the threshold, so its study
/// is not split and keeps its bits; forced (`start-split-above = 0`), the search minimises the
/// mixture's J instead — other bits, and the car still arrives.
#[test]
fn the_seed_studys_narrow_start_is_not_split_unless_forced() {
    let text = "seed = 1\nlearning-episodes = 2\n";
    let (off, on) = with_and_without_value("start-split", text, "start-split", "0.5");
    let strip = |d: &Path| {
        let mut eps = episodes_without_timing(d);
        for e in eps.iter_mut() {
            if let Some(l) = e.get_mut("learned").and_then(|l| l.as_object_mut()) {
                l.remove("start_split_change");
            }
        }
        eps
    };
    assert_eq!(strip(&on), strip(&off), "a narrow start changed the study");
    for i in 1..=2 {
        let l = &read(&on.join(format!("episodes/ep-{i:03}.json")))["learned"];
        let change: Vec<f64> = l["start_split_change"]
            .as_array()
            .expect("looked at")
            .iter()
            .map(|c| c.as_f64().unwrap())
            .collect();
        assert!(
            change.len() == 2 && change.iter().all(|c| c.abs() < 1e-4),
            "{change:?}"
        );
        assert!(l.get("start_split").is_none(), "episode {i}");
        let l = &read(&off.join(format!("episodes/ep-{i:03}.json")))["learned"];
        assert!(l.get("start_split_change").is_none(), "off: not looked at");
    }
    let forced = format!("{text}[learning]\nstart-split = 0.5\n");
    let (_, forced) =
        with_and_without_value("start-split-forced", &forced, "start-split-above", "0");
    let l = &read(&forced.join("episodes/ep-002.json"))["learned"];
    assert_eq!(l["start_split"], serde_json::json!([0, 1]));
    assert_ne!(strip(&forced)[2], strip(&off)[2]);
    assert!(
        read(&forced.join("episodes/ep-002.json"))["steps_to_target"]
            .as_u64()
            .is_some()
    );
}

/// The model check: when the new model predicts the last episode's policy a J above
/// `model-check` times that episode's actual cost, the episode runs the best policy so far
/// again without a search. At the bar 1 (the least allowed) it triggers on the double
/// integrator too, whose predictions are within a few % of the costs either way.
#[test]
fn the_model_check_reruns_the_best_policy_when_the_model_disagrees() {
    let dir = scratch_dir("model-check");
    let cfg = write_config(
        &dir,
        "mc.toml",
        "seed = 1\nlearning-episodes = 5\n[learning]\nmodel-check = 1.0\n",
    );
    let out = dir.join("run");
    let (code, _, err) = run_small(&out, &cfg);
    assert_eq!(code, 0, "{err}");
    let eps: Vec<Value> = (0..=5)
        .map(|i| read(&out.join(format!("episodes/ep-{i:03}.json"))))
        .collect();
    let mut checked = 0;
    for i in 2..=5 {
        let l = &eps[i]["learned"];
        let Some(ratio) = l["model_check"].as_f64() else {
            assert_ne!(l["opt_stop"], "ModelCheck");
            continue;
        };
        checked += 1;
        assert!(ratio > 1.0, "{ratio}");
        assert_eq!(l["opt_stop"], "ModelCheck");
        assert_eq!(l["opt_evals"].as_u64(), Some(0));
        // the best policy so far by actual cost
        let best = (1..i)
            .min_by(|&a, &b| {
                let c = |k: usize| eps[k]["cost"].as_f64().unwrap();
                c(a).total_cmp(&c(b))
            })
            .unwrap();
        assert_eq!(
            l["policy_params"], eps[best]["learned"]["policy_params"],
            "episode {i}"
        );
        // and the ratio is the model's J of the last policy over its cost
        let last_cost = eps[i - 1]["cost"].as_f64().unwrap();
        let j = l["j_start"].as_f64().unwrap();
        assert!(
            (j / last_cost - ratio).abs() < 1e-12,
            "{j} / {last_cost} vs {ratio}"
        );
    }
    assert!(checked >= 1, "the check never triggered at the bar 1");
}

/// `gp.inducing-evals`: the sparse model's inducing inputs are trained on the FITC likelihood
/// from their farthest-point start (pilco's `train.m`); the episode file records the summed
/// likelihood before and after, which training never raises. Without it nothing is recorded.
#[test]
fn the_sparse_models_inducing_inputs_are_trained_when_asked() {
    let dir = scratch_dir("inducing");
    let base = "seed = 2\nlearning-episodes = 3\n[learning]\nmax-evals = 40\n[gp]\nsparse-above = 50\ninducing = 20\n";
    let mut outs = Vec::new();
    for (label, extra) in [("fps", ""), ("trained", "inducing-evals = 30\n")] {
        let cfg = write_config(&dir, &format!("{label}.toml"), &format!("{base}{extra}"));
        let out = dir.join(label);
        let (code, _, err) = run_small(&out, &cfg);
        assert_eq!(code, 0, "{label}: {err}");
        outs.push(out);
    }
    // (episode 1 learns from the random episode's 40 transitions alone: a full GP)
    for i in 2..=3 {
        let fps = &read(&outs[0].join(format!("episodes/ep-{i:03}.json")))["learned"];
        let trained = &read(&outs[1].join(format!("episodes/ep-{i:03}.json")))["learned"];
        assert_eq!(
            fps["gp_sparse"], true,
            "episode {i}: sparse above 50 transitions"
        );
        assert!(fps.get("gp_inducing").is_none(), "episode {i}");
        let rep = &trained["gp_inducing"];
        let (start, end) = (
            rep["nlml_start"].as_f64().unwrap(),
            rep["nlml_end"].as_f64().unwrap(),
        );
        assert!(rep["evals"].as_u64().unwrap() > 0, "episode {i}: {rep}");
        assert!(end < start, "episode {i}: {start} -> {end}");
    }
}
