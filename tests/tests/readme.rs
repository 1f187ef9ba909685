//! The README's examples are real: its configuration parses and names only existing settings,
//! and its two set-up commands are what CI runs.

use pilco_host::study::StudyConfig;
use std::path::Path;

fn readme() -> String {
    std::fs::read_to_string(Path::new(pilco_tests::ROOT).join("README.md")).unwrap()
}

fn block_after(text: &str, heading: &str, lang: &str) -> String {
    let at = text
        .find(heading)
        .unwrap_or_else(|| panic!("README has no {heading}"));
    let rest = &text[at..];
    let start = rest.find(&format!("```{lang}\n")).unwrap() + lang.len() + 4;
    let end = rest[start..].find("```").unwrap();
    rest[start..start + end].to_string()
}

#[test]
fn the_configuration_example_parses_and_uses_real_settings() {
    let text = block_after(&readme(), "### Configuration", "toml");
    let cfg = StudyConfig::from_toml(&text, "README.md").unwrap_or_else(|e| panic!("{e}"));
    let mut host_part = cfg.clone();
    host_part.plant.clear();
    host_part.policy.clear();
    assert_eq!(
        host_part,
        StudyConfig::default(),
        "the README example should show the defaults"
    );
    // The plugin tables name settings the shipped plugins declare.
    let rt = pilco_tests::runtime();
    let sb = pilco_host::plugin::Sandbox::default();
    let plant = pilco_host::plugin::PlantPlugin::new(
        &rt,
        &rt.load(&pilco_tests::plugin("double_integrator")).unwrap(),
        sb.clone(),
    )
    .unwrap();
    let policy = pilco_host::plugin::PolicyPlugin::new(
        &rt,
        &rt.load(&pilco_tests::plugin("rbf_policy")).unwrap(),
        sb.clone(),
    )
    .unwrap();
    let cost = pilco_host::plugin::CostPlugin::new(
        &rt,
        &rt.load(&pilco_tests::plugin("saturating_cost")).unwrap(),
        sb,
    )
    .unwrap();
    let check =
        |table: &toml::Table, specs: &[pilco_host::bindings::types::SettingSpec], who: &str| {
            for (k, v) in table {
                let spec = specs.iter().find(|s| &s.key == k).unwrap_or_else(|| {
                    panic!("README [{who}] uses `{k}`, which the plugin does not declare")
                });
                if who != "cost" {
                    let shown = pilco_host::settings::value_from_toml(k, v).unwrap();
                    let same = match (&shown, &spec.default) {
                        (
                            pilco_host::bindings::types::SettingValue::Integer(a),
                            pilco_host::bindings::types::SettingValue::Integer(b),
                        ) => a == b,
                        (a, b) => pilco_host::settings::show(a) == pilco_host::settings::show(b),
                    };
                    assert!(
                        same,
                        "README [{who}] {k} = {} but the plugin's default is {}",
                        pilco_host::settings::show(&shown),
                        pilco_host::settings::show(&spec.default)
                    );
                }
            }
        };
    let raw: toml::Table = toml::from_str(&text).unwrap();
    check(
        raw["plant"].as_table().unwrap(),
        &plant.info().settings,
        "plant",
    );
    check(
        raw["policy"].as_table().unwrap(),
        &policy.info().settings,
        "policy",
    );
    check(
        raw["cost"].as_table().unwrap(),
        &cost.info().settings,
        "cost",
    );
}

#[test]
fn ci_runs_the_readme_test_command() {
    let text = readme();
    let setup = block_after(&text, "## Set up on a fresh machine", "sh");
    let commands: Vec<&str> = setup
        .lines()
        .map(|l| l.split('#').next().unwrap().trim())
        .filter(|l| !l.is_empty())
        .collect();
    assert_eq!(
        commands,
        vec!["cargo xtask study", "cargo xtask test"],
        "exactly two set-up commands"
    );
    let ci = std::fs::read_to_string(Path::new(pilco_tests::ROOT).join(".ci/run")).unwrap();
    assert!(
        ci.lines().any(|l| l.trim() == "cargo xtask test"),
        ".ci/run must call the README's test command"
    );
}
