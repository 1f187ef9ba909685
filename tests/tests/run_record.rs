//! What a run folder records and how it may change: `config.toml` lists every plugin setting
//! with the value used, `pilco-host config` prints a configuration `run` accepts with every
//! declared setting, and `resume --accept-changed ROLE` takes a fixed build of the same plugin
//! (recording both hashes) while refusing a different plugin.

use pilco_tests::{plugin, run_host, scratch_dir};
use std::path::Path;

fn table<'a>(cfg: &'a toml::Table, key: &str) -> &'a toml::Table {
    cfg.get(key)
        .and_then(|v| v.as_table())
        .unwrap_or_else(|| panic!("no [{key}]"))
}

/// Keys the plugin declares, from `inspect --json`.
fn declared(wasm: &Path) -> Vec<String> {
    let (code, out, err) = run_host(&["inspect", wasm.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    v["exports"][0]["settings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["key"].as_str().unwrap().to_string())
        .collect()
}

/// A rebuilt component: the same code with a custom section appended (a valid component whose
/// sha256 differs).
fn rebuilt(src: &Path, dst: &Path) {
    let mut bytes = std::fs::read(src).unwrap();
    let name = b"pilco-test-rebuild";
    let payload = b"build 2";
    bytes.push(0); // custom section
    bytes.push((1 + name.len() + payload.len()) as u8);
    bytes.push(name.len() as u8);
    bytes.extend_from_slice(name);
    bytes.extend_from_slice(payload);
    std::fs::write(dst, bytes).unwrap();
}

#[test]
fn config_toml_records_every_plugin_setting_and_config_prints_them() {
    let dir = scratch_dir("record");
    let plant = plugin("double_integrator");
    let cfg = dir.join("run.toml");
    std::fs::write(&cfg, "learning-episodes = 0\n[plant]\nmass = 0.52\n").unwrap();
    let out = dir.join("run");
    let (code, _o, err) = run_host(&[
        "run",
        "--plant",
        plant.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let written: toml::Table =
        toml::from_str(&std::fs::read_to_string(out.join("config.toml")).unwrap()).unwrap();
    for (role, wasm) in [
        ("plant", plant.clone()),
        ("policy", plugin("rbf_policy")),
        ("cost", plugin("saturating_cost")),
    ] {
        let t = table(&written, role);
        for k in declared(&wasm) {
            assert!(
                t.contains_key(&k),
                "config.toml [{role}] lacks `{k}`: {t:?}"
            );
        }
    }
    assert_eq!(table(&written, "plant")["mass"].as_float(), Some(0.52));
    assert_eq!(table(&written, "plant")["friction"].as_float(), Some(0.1));
    // the filled-in configuration resumes as it is
    let (code, _o, err) = run_host(&["resume", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{err}");

    // `config` prints every declared setting, and `run` accepts what it prints
    let (code, text, err) = run_host(&["config", "--plant", plant.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let printed: toml::Table = toml::from_str(&text).unwrap();
    for k in declared(&plant) {
        assert!(
            table(&printed, "plant").contains_key(&k),
            "`config` lacks plant `{k}`"
        );
    }
    for k in declared(&plugin("rbf_policy")) {
        assert!(
            table(&printed, "policy").contains_key(&k),
            "`config` lacks policy `{k}`"
        );
    }
    assert!(text.contains("# [kg] nominal mass"), "{text}");
    let reference = dir.join("reference.toml");
    let edited = text.replace("learning-episodes = 15", "learning-episodes = 0");
    std::fs::write(&reference, edited).unwrap();
    let (code, _o, err) = run_host(&[
        "run",
        "--plant",
        plant.to_str().unwrap(),
        "--config",
        reference.to_str().unwrap(),
        "--out",
        dir.join("run2").to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    // --out refuses to overwrite
    let (code, _o, err) = run_host(&["config", "--out", reference.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("must not exist"), "{err}");
}

#[test]
fn resume_takes_a_fixed_build_only_when_told_and_records_it() {
    let dir = scratch_dir("accept-changed");
    let plant = dir.join("double_integrator.wasm");
    std::fs::copy(plugin("double_integrator"), &plant).unwrap();
    let out = dir.join("run");
    let (code, _o, err) = run_host(&[
        "run",
        "--plant",
        plant.to_str().unwrap(),
        "--episodes",
        "0",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let before: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    let old_sha = before["plant"]["sha256"].as_str().unwrap().to_string();

    rebuilt(&plugin("double_integrator"), &plant);
    let (code, _o, err) = run_host(&["resume", out.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("changed since the run started"), "{err}");
    assert!(err.contains("--accept-changed plant"), "{err}");

    let (code, o, err) = run_host(&["resume", out.to_str().unwrap(), "--accept-changed", "plant"]);
    assert_eq!(code, 0, "{err}");
    assert!(o.contains("note: the plant plugin changed"), "{o}");
    let after: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    let change = &after["changes"][0];
    assert_eq!(change["role"], "plant");
    assert_eq!(change["from_sha256"], old_sha.as_str());
    assert_eq!(change["to_sha256"], after["plant"]["sha256"]);
    assert_ne!(change["to_sha256"], old_sha.as_str());
    assert_eq!(change["from_episode"], 1);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["plugin_changes"][0], *change);
    // the new build is now the run's: a plain resume takes it
    let (code, _o, err) = run_host(&["resume", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{err}");

    // another plugin under the same path is refused even with the flag
    std::fs::copy(plugin("mass_spring_damper"), &plant).unwrap();
    let (code, _o, err) = run_host(&["resume", out.to_str().unwrap(), "--accept-changed", "plant"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("is now the plant `mass-spring-damper`"),
        "{err}"
    );
    assert!(err.contains("`double-integrator`"), "{err}");
    let kept: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(
        kept, after,
        "a refused change must leave run.json as it was"
    );
}

/// A plant's suggested settings (`task.suggested`: the pendulum suggests pilco's 20
/// pseudo-target basis functions) are used where the configuration is silent, are recorded,
/// and lose to the configuration.
#[test]
fn plant_suggestions_fill_in_below_the_configuration() {
    let dir = scratch_dir("suggested");
    let plant = plugin("pendulum");
    let policy_of = |out: &Path| -> toml::Table {
        let t: toml::Table =
            toml::from_str(&std::fs::read_to_string(out.join("config.toml")).unwrap()).unwrap();
        table(&t, "policy").clone()
    };
    let out = dir.join("silent");
    let (code, _o, err) = run_host(&[
        "run",
        "--plant",
        plant.to_str().unwrap(),
        "--episodes",
        "0",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let p = policy_of(&out);
    assert_eq!(p["basis"].as_integer(), Some(20));
    assert_eq!(p["parametrization"].as_str(), Some("pseudo-targets"));

    let cfg = dir.join("basis.toml");
    std::fs::write(&cfg, "learning-episodes = 0\n[policy]\nbasis = 30\n").unwrap();
    let out = dir.join("given");
    let (code, _o, err) = run_host(&[
        "run",
        "--plant",
        plant.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let p = policy_of(&out);
    assert_eq!(p["basis"].as_integer(), Some(30), "the configuration wins");
    assert_eq!(p["parametrization"].as_str(), Some("pseudo-targets"));

    let (_, text, _) = run_host(&["inspect", plant.to_str().unwrap()]);
    assert!(text.contains("policy.basis = 20"), "{text}");
    let (_, text, _) = run_host(&["config", "--plant", plant.to_str().unwrap()]);
    assert!(
        text.contains("basis = 20") && text.contains("the plant's suggestion"),
        "{text}"
    );
}
