//! End-to-end tests of the `pilco-host` binary's plugin commands.

use pilco_tests::{SHIPPED, plugin, run_host};

#[test]
fn inspect_every_shipped_plugin() {
    for name in SHIPPED {
        let p = plugin(name);
        let (code, out, err) = run_host(&["inspect", p.to_str().unwrap()]);
        assert_eq!(code, 0, "{name}: {err}");
        assert!(
            out.contains("role:") && out.contains("sha256"),
            "{name}: {out}"
        );
        let (code, out, _) = run_host(&["inspect", "--json", p.to_str().unwrap()]);
        assert_eq!(code, 0);
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["exports"].as_array().unwrap().len(), 1);
    }
    let (_, out, _) = run_host(&["inspect", plugin("double_integrator").to_str().unwrap()]);
    for key in ["mass", "friction", "u-max", "position [m]", "dt"] {
        assert!(out.contains(key), "inspect output lacks {key}: {out}");
    }
    assert!(!out.contains("pilco:plugin/kernels"), "{out}");
    // the target region in force, in `inspect` and in `config`
    assert!(
        out.contains("target_region") && out.contains("position 5 ± 0.1 m, velocity 0 ± 0.3 m/s"),
        "{out}"
    );
    let (code, out, err) = run_host(&[
        "config",
        "--plant",
        plugin("double_integrator").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("# the plant's target region: position 5 ± 0.1 m, velocity 0 ± 0.3 m/s"),
        "{out}"
    );
    // the policy hands its n² kernels to the host, and inspect says so
    let p = plugin("rbf_policy");
    let (_, out, _) = run_host(&["inspect", p.to_str().unwrap()]);
    assert!(
        out.contains("pilco:plugin/kernels@0.4.0 (the host's native n² kernels)"),
        "{out}"
    );
    let (_, out, _) = run_host(&["inspect", "--json", p.to_str().unwrap()]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let imports: Vec<&str> = v["imports"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|i| i.as_str())
        .collect();
    assert!(
        imports.contains(&"pilco:plugin/kernels@0.4.0"),
        "{imports:?}"
    );
}

#[test]
fn conform_passes_on_shipped_plugins_and_reports_json() {
    for name in SHIPPED {
        let (code, out, err) = run_host(&["conform", plugin(name).to_str().unwrap()]);
        assert_eq!(code, 0, "{name}: {out}{err}");
        assert!(out.contains("conforms"));
    }
    let (code, out, _) = run_host(&[
        "conform",
        "--json",
        plugin("saturating_cost").to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["passed"], true);
    assert!(
        v["reports"][0]["checks"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c["passed"] == true && c["name"].is_string())
    );
}

#[test]
fn conform_fails_with_distinct_messages_on_fixtures() {
    let cases = [
        ("broken_panic", 2, "deliberate panic in moments"),
        ("broken_spin", 2, "timed out after"),
        ("broken_membomb", 2, "exceeded the memory cap"),
        ("broken_nan", 2, "act()[0] is NaN"),
        (
            "broken_dims",
            2,
            "observation.state has 3 entries, expected 2",
        ),
        ("broken_world", 1, "exports no pilco plugin interface"),
        // a description the host refuses is a failed check, not an error of the command
        ("broken_describe", 2, "FAIL  describe.valid"),
    ];
    for (name, want, text) in cases {
        let (code, out, err) = run_host(&[
            "conform",
            "--timeout-ms",
            "300",
            "--memory-mib",
            "64",
            plugin(name).to_str().unwrap(),
        ]);
        assert_eq!(code, want, "{name}: {out}{err}");
        assert!(
            out.contains(text) || err.contains(text),
            "{name}: expected {text:?} in {out}{err}"
        );
    }
}

#[test]
fn bad_arguments_give_clear_errors() {
    let (code, _, err) = run_host(&["inspect", "/no/such/plugin.wasm"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("cannot read plugin /no/such/plugin.wasm"),
        "{err}"
    );
    let (code, _, err) = run_host(&[
        "conform",
        "--role",
        "plant",
        plugin("saturating_cost").to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains("is a cost plugin") && err.contains("given as the plant"),
        "{err}"
    );
    let (code, _, err) = run_host(&[
        "conform",
        "--role",
        "robot",
        plugin("saturating_cost").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "clap usage errors exit 2");
    assert!(err.contains("unknown role `robot`"), "{err}");
    let junk = pilco_tests::scratch_dir("junk").join("junk.wasm");
    std::fs::write(&junk, b"not wasm at all").unwrap();
    let (code, _, err) = run_host(&["inspect", junk.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("is not a WebAssembly component"), "{err}");
}

/// A reader that goes away (`pilco-host config | head -1`) ends the process quietly, not with
/// a panic.
#[test]
fn a_closed_stdout_is_not_a_panic() {
    use std::io::Read;
    use std::process::{Command, Stdio};
    let mut child = Command::new(pilco_tests::host_bin())
        .args([
            "config",
            "--plant",
            plugin("double_integrator").to_str().unwrap(),
        ])
        .env("PILCO_CACHE_DIR", pilco_tests::scratch_dir("cache"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // close the read end before the child writes
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(status.code(), Some(101), "{err}");
}
