//! Bounded work for every input: out-of-range numbers, sizes that would wrap or exhaust memory,
//! keys that would be silently ignored, and files that are not plugins each get an error that
//! names the key or flag, the value and the rule — promptly (the bound below only catches a
//! hang: every case answers in well under a second) and without a panic.

use pilco_tests::{plugin, run_host, scratch_dir};
use std::time::{Duration, Instant};

/// A hang guard, not a speed figure.
const PROMPT: Duration = Duration::from_secs(60);

fn refused(args: &[&str], want: &[&str]) {
    let t0 = Instant::now();
    let (code, _out, err) = run_host(args);
    assert!(t0.elapsed() < PROMPT, "{args:?} took {:?}", t0.elapsed());
    assert_eq!(code, 1, "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for w in want {
        assert!(err.contains(w), "{args:?}: expected {w:?} in {err}");
    }
}

#[test]
fn run_configurations_out_of_range_are_refused_naming_the_key() {
    let dir = scratch_dir("bad-config");
    let plant = plugin("double_integrator");
    let cases: &[(&str, &[&str])] = &[
        (
            "[learning]\nhorizon = 1000000000\n",
            &["learning.horizon must be in 0..=10000, got 1000000000"],
        ),
        (
            "random-episodes = 4294967295\n",
            &["random-episodes must be in 1..=1000, got 4294967295"],
        ),
        (
            "learning-episodes = 100000\n",
            &["learning-episodes must be in 0..=10000"],
        ),
        (
            "[sandbox.plant]\nmemory-mib = 17592186044416\n",
            &["sandbox.plant.memory-mib must be in 16..=4096, got 17592186044416"],
        ),
        (
            "[sandbox.cost]\ntimeout-ms = 0\n",
            &["sandbox.cost.timeout-ms must be in 1..=3600000 (ms), got 0"],
        ),
        (
            "[sandbox.policy]\nreset-timeout-ms = 5000\n",
            &["sandbox.policy.reset-timeout-ms: only a plant has a `reset`"],
        ),
        (
            "[learning]\nrisk = 20\n",
            &["learning.risk must be in [-1, 10], got 20"],
        ),
        (
            "[learning]\nstart-split = 1\n",
            &["learning.start-split must be in (0, 0.95], got 1"],
        ),
        (
            "[learning]\nstart-split-above = -0.1\n",
            &["learning.start-split-above must be in [0, 1], got -0.1"],
        ),
        (
            "[learning]\nstart-widen = 0.5\n",
            &["learning.start-widen must be in [1, 100], got 0.5"],
        ),
        (
            "[learning]\nwarmup-stages = 0\n",
            &["learning.warmup-stages must be in 1..=10, got 0"],
        ),
        (
            "[learning]\nstuck-after = 21\n",
            &["learning.stuck-after must be in 0..=20, got 21"],
        ),
        (
            "[gp]\ninducing-evals = 20000\n",
            &["gp.inducing-evals must be in 0..=10000, got 20000"],
        ),
        (
            "[gp]\nls-short = 0.5\n",
            &["gp.ls-short must be in (1, 1e12], got 0.5"],
        ),
        (
            "[gp]\nsnr = nan\n",
            &["gp.snr must be in (1, 1e12], got NaN"],
        ),
        (
            "[gp]\ninducing = 1000000\n",
            &["gp.inducing must be in 10..=5000"],
        ),
        (
            "[learning]\nwarmup-cost = { widht = 1.5 }\n",
            &[
                "warmup-cost",
                "unknown setting `widht`",
                "this plugin's settings: width",
            ],
        ),
        (
            "[stabilizer]\nenabled = true\nradius = [0.1]\n",
            &["stabilizer.radius has 1 entries but the plant's state has 2 (position, velocity)"],
        ),
        (
            "[stabilizer]\nenabled = true\nq = [1.0, -2.0]\n",
            &["stabilizer.q[1] must be a finite number > 0, got -2"],
        ),
        (
            "[target-region]\ntolerance = [0.1, inf]\n",
            &["target-region.tolerance[1] must be a finite number > 0, got inf"],
        ),
        (
            "[plant]\nu-max = 1e308\n",
            &["control bounds [-1e308, 1e308] of control 0 exceed"],
        ),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let cfg = dir.join(format!("c{i}.toml"));
        std::fs::write(&cfg, text).unwrap();
        let out = dir.join(format!("out{i}"));
        refused(
            &[
                "run",
                "--plant",
                plant.to_str().unwrap(),
                "--config",
                cfg.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            want,
        );
    }
}

#[test]
fn optimum_and_profile_flags_out_of_range_are_refused() {
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["optimum", "--region", "nan", "nan"],
            &["--region", "finite and >= 0"],
        ),
        (
            &["optimum", "--c", "1e7"],
            &["--c must be in [0, 1e6], got 10000000"],
        ),
        (
            &["optimum", "--c", "1e6"],
            &["steps of dt = 0.1 s", "at most 10000 steps"],
        ),
        (
            &["optimum", "--dt", "1e-7"],
            &["--dt must be in [0.000001, 1000], got 0.0000001"],
        ),
        (
            &["optimum", "--dt", "1e-5"],
            &["at most 10000 steps (use a larger dt)"],
        ),
        (
            &["optimum", "--umax=-4"],
            &["--umax must be in (0, 1e9], got -4"],
        ),
        (
            &["profile", "--optimum", "--v-max", "0"],
            &["--v-max must be in (0, 1e6] m/s, got 0"],
        ),
        (
            &["profile", "--optimum", "--dt", "1e-9"],
            &["--dt must be in [1e-4, 10] s, got 0.000000001"],
        ),
        (
            &["profile", "--optimum", "--length", "1e10"],
            &["--length must be in (0, 1e9], got 10000000000"],
        ),
    ];
    for (args, want) in cases {
        refused(args, want);
    }
}

#[test]
fn profiles_that_would_need_too_many_setpoints_are_refused_per_request() {
    let out = scratch_dir("profile-caps");
    for (args, refusals) in [
        (vec!["--v-max", "1e-5"], 1),
        (
            vec![
                "--request",
                "mode=t,r-h=1e-5",
                "--request",
                "mode=t,r-h=1e-6",
            ],
            2,
        ),
    ] {
        let t0 = Instant::now();
        let mut all = vec!["profile", "--optimum", "--out", out.to_str().unwrap()];
        all.extend(args.iter().copied());
        let (code, stdout, err) = run_host(&all);
        assert!(t0.elapsed() < PROMPT);
        // every request refused: nothing made, not a success
        assert_eq!(code, 1, "{err}");
        assert!(
            err.contains("requests was refused") && err.contains("no profile was made"),
            "{err}"
        );
        assert_eq!(
            stdout.matches("at most 100000 are written").count(),
            refusals,
            "{args:?}: {stdout}"
        );
    }
    // a ratio past the breakpoints' precision is the transform's own refusal
    let (code, stdout, _) = run_host(&[
        "profile",
        "--optimum",
        "--out",
        out.to_str().unwrap(),
        "--request",
        "mode=t,r-h=1e-300",
    ]);
    assert_eq!(code, 1);
    assert!(
        stdout.contains("refused") && stdout.contains("r-h >= 1e-6"),
        "{stdout}"
    );
    let total: u64 = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().metadata().unwrap().len())
        .sum();
    assert!(total < 10 << 20, "the folder holds {total} bytes");
}

#[test]
fn a_profile_plugin_that_fails_does_not_stop_the_other_requests() {
    let out = scratch_dir("profile-hostile");
    let (code, stdout, err) = run_host(&[
        "profile",
        "--optimum",
        "--rescaler",
        plugin("hostile").to_str().unwrap(),
        "--request",
        "mode=panic",
        "--request",
        "mode=ok",
        "--request",
        "mode=far",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stdout}{err}");
    assert!(
        stdout.contains("FAILED") && stdout.contains("deliberate panic in transform"),
        "{stdout}"
    );
    assert!(
        stdout.contains("a transform must keep the distance"),
        "{stdout}"
    );
    assert!(
        stdout.contains("hostile ok"),
        "the good request ran: {stdout}"
    );
    assert!(err.contains("failed on 2 of 3 requests"), "{err}");
}

#[test]
fn a_fifo_or_a_folder_given_as_a_plugin_is_refused_at_once() {
    let dir = scratch_dir("fifo");
    let fifo = dir.join("plant.wasm");
    let status = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(status.success());
    refused(
        &["inspect", fifo.to_str().unwrap()],
        &["is not a regular file (a FIFO)"],
    );
    refused(
        &[
            "run",
            "--plant",
            fifo.to_str().unwrap(),
            "--out",
            dir.join("o").to_str().unwrap(),
        ],
        &["is not a regular file (a FIFO)"],
    );
    refused(
        &["inspect", dir.to_str().unwrap()],
        &["is not a regular file (a folder)"],
    );
}

#[test]
fn plugins_load_and_learn_under_a_4_gb_address_space_limit() {
    // wasmtime's default reservation is 4 GiB + guard per linear memory; under `ulimit -v`
    // the host sizes it to the memory caps instead
    let out = scratch_dir("ulimit").join("run");
    let cfg = scratch_dir("ulimit").join("tiny.toml");
    std::fs::write(
        &cfg,
        "learning-episodes = 1\n[policy]\nbasis = 10\n[learning]\nmax-evals = 10\n",
    )
    .unwrap();
    let script = format!(
        "ulimit -v 4000000 && exec {} run --plant {} --config {} --out {} --quiet",
        pilco_tests::host_bin().display(),
        plugin("double_integrator").display(),
        cfg.display(),
        out.display()
    );
    let o = std::process::Command::new("sh")
        .args(["-c", &script])
        .env("PILCO_CACHE_DIR", scratch_dir("cache"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(out.join("episodes/ep-001.json").exists());
}

#[test]
fn a_secret_read_from_a_file_is_never_printed() {
    // the bridge refuses a token with a space and its SDK echoes the value it refuses: the
    // host prints the file's path instead of its contents
    let dir = scratch_dir("secret-echo");
    let token = dir.join("car.token");
    std::fs::write(&token, "hunter2 is-my-car-token\n").unwrap();
    let cfg = dir.join("run.toml");
    std::fs::write(
        &cfg,
        format!(
            "[plant]\naddress = \"127.0.0.1:9\"\ntoken = {{ file = {:?} }}\n",
            token.display().to_string()
        ),
    )
    .unwrap();
    let plant = plugin("alphabot_bridge");
    let out = dir.join("run");
    let (code, o, err) = run_host(&[
        "run",
        "--plant",
        plant.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(!err.contains("hunter2") && !o.contains("hunter2"), "{err}");
    assert!(
        err.contains("<contents of") && err.contains("car.token>"),
        "{err}"
    );
}

#[test]
fn an_address_space_too_small_for_the_run_is_refused_not_aborted() {
    // under `ulimit -v 400000` the matrix kernels' buffers (twice the L3 cache per thread) do
    // not fit: the run refuses with the numbers instead of aborting in an allocation
    let dir = scratch_dir("ulimit");
    let out = dir.join("run");
    let o = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 400000 && exec {} run --plant {} --episodes 1 --quiet --out {}",
            pilco_tests::host_bin().display(),
            plugin("double_integrator").display(),
            out.display()
        ))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the address-space limit (ulimit -v 400000 KiB)"),
        "{err}"
    );
    assert!(!err.contains("memory allocation of"), "{err}");
}

#[test]
fn a_fifo_given_as_a_configuration_is_refused_at_once() {
    let dir = scratch_dir("fifo-config");
    let fifo = dir.join("run.toml");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let plant = plugin("double_integrator");
    for args in [
        vec![
            "run",
            "--plant",
            plant.to_str().unwrap(),
            "--config",
            fifo.to_str().unwrap(),
        ],
        vec![
            "sweep",
            "--plant",
            plant.to_str().unwrap(),
            "--config",
            fifo.to_str().unwrap(),
        ],
        vec![
            "conform",
            plant.to_str().unwrap(),
            "--cases",
            fifo.to_str().unwrap(),
        ],
    ] {
        refused(&args, &["FIFO"]);
    }
}
