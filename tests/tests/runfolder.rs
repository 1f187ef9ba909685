//! No lost or unreadable data: a cost plugin failing after the rollout (an error, a value out
//! of its range, a sum that overflows) leaves the trajectory in `aborted/`; non-finite plugin
//! outputs are errors and the folder stays resumable; one process at a time works on a run
//! folder; `resume` refuses a changed configuration (naming the field) and recreates a deleted
//! summary. (Links planted in a run folder, and tampered episodes: `runfolder_tampered.rs`.)

use pilco_tests::{plugin, run_host, scratch_dir};
use std::path::{Path, PathBuf};

const TINY: &str = r#"
seed = 3
learning-episodes = 1
[policy]
basis = 10
[learning]
max-evals = 10
max-iters = 10
"#;

/// The hostile cost knows no `width`: no warm-up stage with it.
const NO_WARMUP: &str = "[learning]\nwarmup-cost = {}\n";

fn config(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("run.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn run(out: &Path, cfg: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec![
        "run",
        "--plant",
        plugin("double_integrator")
            .to_str()
            .unwrap()
            .to_string()
            .leak(),
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    run_host(&args)
}

#[test]
fn a_cost_that_fails_after_the_rollout_loses_no_trajectory() {
    let dir = scratch_dir("cost-fails");
    let cfg = config(
        &dir,
        &format!(
            "{}\n[cost]\nmode = \"fail-eval\"\nfail-after = 30\n",
            TINY.replace("[learning]", NO_WARMUP)
        ),
    );
    let out = dir.join("run");
    let hostile = plugin("hostile");
    let (code, _o, err) = run(&out, &cfg, &["--cost", hostile.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("evaluating the cost of the state at step 30"),
        "{err}"
    );
    assert!(err.contains("deliberate failure in eval 30"), "{err}");
    let saved = out.join("aborted/ep-000-try-1.json");
    let ep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&saved).unwrap()).unwrap();
    assert_eq!(
        ep["states"].as_array().unwrap().len(),
        41,
        "the whole trajectory"
    );
    assert_eq!(ep["costs"].as_array().unwrap().len(), 30);
}

#[test]
fn a_non_finite_cost_is_an_error_and_the_folder_stays_resumable() {
    let dir = scratch_dir("cost-inf");
    let cfg = config(
        &dir,
        &format!(
            "{}\n[cost]\nmode = \"neg-inf-eval\"\n",
            TINY.replace("[learning]", NO_WARMUP)
        ),
    );
    let out = dir.join("run");
    let hostile = plugin("hostile");
    let (code, _o, err) = run(&out, &cfg, &["--cost", hostile.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("eval() returned -inf"), "{err}");
    // resume reads every file back and meets the same plugin error, not a damaged file
    let (code, _o, err) = run_host(&["resume", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 1);
    assert!(!err.contains("damaged"), "{err}");
    assert!(err.contains("eval() returned -inf"), "{err}");
}

#[test]
fn one_process_at_a_time_and_resume_keeps_the_configuration() {
    let dir = scratch_dir("lock");
    let cfg = config(&dir, TINY);
    let out = dir.join("run");
    let (code, _o, err) = run(&out, &cfg, &[]);
    assert_eq!(code, 0, "{err}");
    // while another process holds the folder's lock, resume is refused and names the holder
    {
        let mut f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(out.join("run.lock"))
            .unwrap();
        f.try_lock().unwrap();
        f.set_len(0).unwrap();
        std::io::Write::write_all(&mut f, b"pid 424242 since unix time 0: a test").unwrap();
        let (code, _o, err) = run_host(&["resume", out.to_str().unwrap(), "--quiet"]);
        assert_eq!(code, 1, "{err}");
        assert!(
            err.contains("is in use by another process (pid 424242"),
            "{err}"
        );
    }
    // a changed configuration is refused, naming the field
    let cfg_file = out.join("config.toml");
    let text = std::fs::read_to_string(&cfg_file).unwrap();
    std::fs::write(&cfg_file, text.replacen("seed = 3", "seed = 5", 1)).unwrap();
    let (code, _o, err) = run_host(&["resume", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("`seed` is 5 now but the run started with 3"),
        "{err}"
    );
    std::fs::write(&cfg_file, text).unwrap();
    // a finished run whose summary was deleted gets it back
    std::fs::remove_file(out.join("summary.json")).unwrap();
    let (code, _o, err) = run_host(&["resume", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.join("summary.json").exists());
}

#[test]
fn a_cost_out_of_its_range_or_overflowing_loses_no_trajectory_and_is_named() {
    for (mode, needles) in [
        (
            "eval-5",
            vec![
                "plugin `hostile` (cost) failed in `eval`",
                "returned 5, outside the declared range [0, 1]",
            ],
        ),
        (
            "huge-eval",
            vec!["cost plugin `hostile`", "overflows at step 2", "[0, 1e308]"],
        ),
    ] {
        let dir = scratch_dir(&format!("cost-{mode}"));
        let cfg = config(
            &dir,
            &format!(
                "{}\n[cost]\nmode = \"{mode}\"\n",
                TINY.replace("[learning]", NO_WARMUP)
            ),
        );
        let out = dir.join("run");
        let hostile = plugin("hostile");
        let (code, _o, err) = run(&out, &cfg, &["--cost", hostile.to_str().unwrap()]);
        assert_eq!(code, 1, "{mode}: {err}");
        for n in &needles {
            assert!(err.contains(n), "{mode}: `{n}` not in {err}");
        }
        let saved = out.join("aborted/ep-000-try-1.json");
        let ep: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(&saved).unwrap_or_else(|e| panic!("{mode}: {e}: {err}")),
        )
        .unwrap();
        assert_eq!(ep["states"].as_array().unwrap().len(), 41, "{mode}");
        assert_eq!(ep["controls"].as_array().unwrap().len(), 40, "{mode}");
        assert!(ep["cost"].as_f64().unwrap().is_finite(), "{mode}");
    }
}

#[test]
fn a_plant_whose_clock_runs_backwards_is_stopped_and_its_steps_kept() {
    let dir = scratch_dir("time-backwards");
    let cfg = config(
        &dir,
        "learning-episodes = 0\n[plant]\nmode = \"time-backwards\"\n",
    );
    let out = dir.join("run");
    let hostile = plugin("hostile");
    let (code, _o, err) = run_host(&[
        "run",
        "--plant",
        hostile.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains(
            "step 0: plant `hostile` reports time -0.1 s, before the previous observation's"
        ),
        "{err}"
    );
    assert!(out.join("aborted/ep-000-try-1.json").exists(), "{err}");
}

#[test]
fn a_search_that_never_lowers_j_names_conform() {
    // the hostile cost's Jacobians are zero: no search can lower J, as with a wrong-sign one
    let dir = scratch_dir("stalled-search");
    let cfg = config(
        &dir,
        &TINY
            .replace("learning-episodes = 1", "learning-episodes = 2")
            .replace("[learning]", NO_WARMUP),
    );
    let out = dir.join("run");
    let hostile = plugin("hostile");
    let (code, _o, err) = run(&out, &cfg, &["--cost", hostile.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("the policy search did not lower J in two episodes running")
            && err.contains("pilco-host conform")
            && err.contains("hostile.wasm --plant"),
        "{err}"
    );
    assert_eq!(
        err.matches("did not lower J").count(),
        1,
        "noted once: {err}"
    );
}
