//! Plugins in Python (`sdk-python/`, built with componentize-py): the shipped Python pendulum
//! and saturating cost conform and learn like their Rust originals, and a Python author's path
//! — `pilco-host new plant|cost NAME --lang python`, `./build.sh`, `conform`, `run` — works as
//! generated.
//!
//! These need componentize-py (`cargo xtask plugins` builds the Python plugins only where it is
//! found): without it each test says so and passes, unless `PILCO_REQUIRE_PYTHON=1` (CI, which
//! installs it), where its absence fails the test.

use pilco_tests::{PLUGIN_DIR, run_host, scratch_dir};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn required() -> bool {
    std::env::var("PILCO_REQUIRE_PYTHON").is_ok_and(|v| v == "1")
}

/// A built Python plugin, or None (with a message) where there is none and none is required.
fn python_plugin(name: &str) -> Option<PathBuf> {
    let p = Path::new(PLUGIN_DIR).join(format!("{name}.wasm"));
    if p.is_file() {
        return Some(p);
    }
    assert!(
        !required(),
        "{} is not built (PILCO_REQUIRE_PYTHON=1): `cargo xtask plugins` builds it with componentize-py",
        p.display()
    );
    eprintln!(
        "skipped: {} is not built (componentize-py was not found by `cargo xtask plugins`)",
        p.display()
    );
    None
}

/// componentize-py, or None (with a message) where there is none and none is required.
fn componentize_py() -> Option<PathBuf> {
    let exe = std::env::var_os("COMPONENTIZE_PY")
        .map(PathBuf::from)
        .unwrap_or_else(|| "componentize-py".into());
    let ok = Command::new(&exe)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some(exe);
    }
    assert!(
        !required(),
        "componentize-py not found (COMPONENTIZE_PY or the PATH) and PILCO_REQUIRE_PYTHON=1"
    );
    eprintln!("skipped: componentize-py not found (set COMPONENTIZE_PY or put it on the PATH)");
    None
}

fn conforms(wasm: &Path) -> String {
    let (code, out, err) = run_host(&["conform", wasm.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("0 failed: conforms"), "{out}");
    out
}

fn json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn run(args: &[&str]) {
    let (code, out, err) = run_host(args);
    assert_eq!(code, 0, "pilco-host {args:?}: {out}{err}");
}

#[test]
fn the_python_plugins_conform() {
    for name in ["pendulum_py", "saturating_cost_py"] {
        if let Some(p) = python_plugin(name) {
            conforms(&p);
        }
    }
}

/// The Python pendulum draws the Rust SDK's random numbers and integrates the same way, so the
/// two plants give the same episodes: the random one and the first learned one, to rounding
/// (wasi-libc's `log`, `sin` and `cos` in CPython against the Rust SDK's libm).
#[test]
fn the_python_pendulum_gives_the_rust_pendulums_episodes() {
    let Some(py) = python_plugin("pendulum_py") else {
        return;
    };
    let base = scratch_dir("python-pendulum");
    let mut eps = Vec::new();
    for (tag, plant) in [("rust", pilco_tests::plugin("pendulum")), ("python", py)] {
        let out = base.join(tag);
        run(&[
            "run",
            "--plant",
            plant.to_str().unwrap(),
            "--seed",
            "21",
            "--episodes",
            "1",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]);
        eps.push([
            json(&out.join("episodes/ep-000.json")),
            json(&out.join("episodes/ep-001.json")),
        ]);
    }
    for (k, (a, b)) in eps[0].iter().zip(eps[1].iter()).enumerate() {
        for field in ["states", "truth", "controls"] {
            let (xa, xb) = (a[field].as_array().unwrap(), b[field].as_array().unwrap());
            assert_eq!(xa.len(), xb.len(), "episode {k} {field}");
            for (i, (ra, rb)) in xa.iter().zip(xb).enumerate() {
                for (va, vb) in ra.as_array().unwrap().iter().zip(rb.as_array().unwrap()) {
                    let (va, vb) = (va.as_f64().unwrap(), vb.as_f64().unwrap());
                    assert!(
                        (va - vb).abs() <= 1e-9 * (1.0 + va.abs()),
                        "episode {k} {field}[{i}]: Rust {va} vs Python {vb}"
                    );
                }
            }
        }
    }
}

/// A Python author's path, as the guide gives it: scaffold a plant and a cost, build them with
/// the generated `build.sh`, conform, and learn with both.
#[test]
fn a_python_plant_and_cost_scaffold_build_conform_and_learn() {
    let Some(exe) = componentize_py() else {
        return;
    };
    let base = scratch_dir("python-scaffold");
    let mut built = Vec::new();
    for role in ["plant", "cost"] {
        let name = format!("my-{role}");
        let dir = base.join(&name);
        let (code, out, err) = run_host(&[
            "new",
            role,
            &name,
            "--lang",
            "python",
            "--dir",
            dir.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{out}{err}");
        assert!(out.contains("./build.sh"), "{out}");
        for f in [
            "app.py",
            "build.sh",
            "README.md",
            "wit/plant.wit",
            "wit/worlds.wit",
        ] {
            assert!(dir.join(f).is_file(), "{f} missing");
        }
        // componentize-py takes about a minute here; 15 minutes means it hangs
        let o = pilco_tests::output_within(
            Command::new(dir.join("build.sh")).env("COMPONENTIZE_PY", &exe),
            std::time::Duration::from_secs(900),
        );
        assert!(
            o.status.success(),
            "build.sh of the {role}: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        let wasm = dir.join(format!("my_{role}.wasm"));
        let report = conforms(&wasm);
        assert!(report.contains(&format!("my-{role}")), "{report}");
        built.push(wasm);
    }
    let out = base.join("learn");
    run(&[
        "run",
        "--plant",
        built[0].to_str().unwrap(),
        "--cost",
        built[1].to_str().unwrap(),
        "--policy",
        pilco_tests::plugin("rbf_policy").to_str().unwrap(),
        "--episodes",
        "2",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let summary = json(&out.join("summary.json"));
    assert!(
        pilco_tests::a_learned_episode_reached(&summary),
        "no learned episode reached the Python plant's target: {summary}"
    );
    // the roles the Python SDK does not cover are refused by name
    let (code, _, err) = run_host(&[
        "new",
        "policy",
        "p",
        "--lang",
        "python",
        "--dir",
        base.join("p").to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains("the Python SDK covers plants and costs"),
        "{err}"
    );
}
