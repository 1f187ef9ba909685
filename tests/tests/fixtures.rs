//! Each broken fixture yields its own clear error (tests/fixtures/*.toml), and the host goes
//! on working after each: the same plugin answers again and other plugins are unaffected.

use pilco_host::bindings::cost::CostContext;
use pilco_host::bindings::policy::PolicyContext;
use pilco_host::bindings::profile::{Breakpoint, ProfileLimits, VelocityProfile};
use pilco_host::bindings::types::Gaussian;
use pilco_host::plugin::task::Task;
use pilco_host::plugin::{
    CallError, Cause, CostPlugin, PlantPlugin, PolicyPlugin, ProfilePlugin, Role, Sandbox,
};
use pilco_tests::{plugin, runtime};
use serde::Deserialize;
use std::time::Duration;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    plugin: String,
    role: Role,
    call: String,
    cause: String,
    message: Vec<String>,
    /// Settings for `configure` (the profile role: the request).
    #[serde(default)]
    settings: toml::Table,
    /// Strings the message must not contain.
    #[serde(default)]
    absent: Vec<String>,
    /// Longest the message may be (bytes).
    #[serde(default)]
    max_len: Option<usize>,
    /// The per-call time limit, if not the default 300 ms: a case that another limit must
    /// stop (the memory cap) gets one the clock cannot reach first on a loaded machine.
    #[serde(default)]
    timeout_ms: Option<u64>,
}

fn sandbox(case: &Case) -> Sandbox {
    Sandbox {
        timeout: Duration::from_millis(case.timeout_ms.unwrap_or(300)),
        memory_bytes: 64 << 20,
        ..Sandbox::default()
    }
}

fn kind(c: &Cause) -> &'static str {
    match c {
        Cause::Guest(_) => "guest",
        Cause::Timeout { .. } => "timeout",
        Cause::MemoryCap { .. } => "memory-cap",
        Cause::Panic { .. } => "panic",
        Cause::Trap { .. } => "trap",
        Cause::InvalidOutput { .. } => "invalid-output",
        Cause::Instantiate { .. } => "instantiate",
        Cause::StackOverflow { .. } => "stack-overflow",
        Cause::Resource { .. } => "resource",
    }
}

fn ctx2() -> (PolicyContext, CostContext) {
    let task = Task::plain(vec![5.0, 0.0], vec![0.1, 0.3], 1);
    let g = Gaussian {
        mean: vec![0.0, 0.0],
        cov: vec![1e-4, 0.0, 0.0, 1e-4],
    };
    (
        task.plain_policy_context(vec![-4.0], vec![4.0], g),
        task.cost_context(1.0),
    )
}

/// Make the failing call; returns its error, then checks the plugin answers again.
fn provoke(case: &Case) -> Result<CallError, String> {
    let rt = runtime();
    let file = rt.load(&plugin(&case.plugin)).map_err(|e| e.to_string())?;
    let (pctx, cctx) = ctx2();
    let settings =
        pilco_host::settings::from_table(&case.settings).map_err(|e| format!("settings: {e}"))?;
    let err = match case.role {
        Role::Plant => {
            let mut p = PlantPlugin::new(&rt, &file, sandbox(case)).map_err(|e| e.to_string())?;
            let u = vec![0.0; p.info().control.len()];
            if case.call == "configure" {
                let e = p.configure(&settings).expect_err("configure must fail");
                p.describe()
                    .map_err(|e| format!("the plant did not answer after the error: {e}"))?;
                return Ok(e);
            }
            p.configure(&settings).map_err(|e| e.to_string())?;
            let e = match case.call.as_str() {
                "step-before-reset" => p.step(&u).expect_err("step before reset must fail"),
                "reset" => p.reset(1, 0).expect_err("reset must fail"),
                "step" => {
                    p.reset(1, 0).map_err(|e| e.to_string())?;
                    p.step(&u).expect_err("step must fail")
                }
                other => return Err(format!("unknown plant call {other}")),
            };
            p.describe()
                .map_err(|e| format!("the plant did not answer after the error: {e}"))?;
            p.configure(&settings)
                .map_err(|e| format!("the plant did not answer after the error: {e}"))?;
            e
        }
        Role::Policy => {
            let mut p = PolicyPlugin::new(&rt, &file, sandbox(case)).map_err(|e| e.to_string())?;
            p.configure(&pctx, &settings).map_err(|e| e.to_string())?;
            let params = p.init_params(1).map_err(|e| e.to_string())?;
            let e = match case.call.as_str() {
                "act" => p.act(&params, &[0.0, 0.0]).expect_err("act must fail"),
                "moments" => p
                    .moments(&params, &[0.0, 0.0], &[0.1, 0.0, 0.0, 0.1], true)
                    .expect_err("moments must fail"),
                other => return Err(format!("unknown policy call {other}")),
            };
            let again = p
                .init_params(1)
                .map_err(|e| format!("the policy did not answer after the error: {e}"))?;
            assert_eq!(
                again, params,
                "a re-instantiated policy must be configured as before"
            );
            e
        }
        Role::Cost => {
            let mut c = CostPlugin::new(&rt, &file, sandbox(case)).map_err(|e| e.to_string())?;
            c.configure(&cctx, &settings).map_err(|e| e.to_string())?;
            let e = match case.call.as_str() {
                "eval" => c.eval(&[1.0, 0.0]).expect_err("eval must fail"),
                "expected" => c
                    .expected(&[0.0, 0.0], &[0.1, 0.0, 0.0, 0.1], true)
                    .expect_err("expected must fail"),
                other => return Err(format!("unknown cost call {other}")),
            };
            c.describe()
                .map_err(|e| format!("the cost did not answer after the error: {e}"))?;
            e
        }
        Role::Profile => {
            let mut p = ProfilePlugin::new(&rt, &file, sandbox(case)).map_err(|e| e.to_string())?;
            let tri = VelocityProfile {
                points: vec![
                    Breakpoint { t: 0.0, v: 0.0 },
                    Breakpoint { t: 0.8, v: 6.4 },
                    Breakpoint { t: 1.6, v: 0.0 },
                ],
                label: "triangle".into(),
            };
            let limits = ProfileLimits {
                a_max: 8.0,
                v_max: Some(10.0),
            };
            let e = p
                .transform(&tri, limits, &settings)
                .expect_err("transform must fail");
            let ok = [pilco_host::bindings::types::Setting {
                key: "mode".into(),
                value: pilco_host::bindings::types::SettingValue::Text("ok".into()),
            }];
            p.transform(&tri, limits, &ok).map_err(|e| {
                format!("the profile transform did not answer after the error: {e}")
            })?;
            e
        }
    };
    Ok(err)
}

fn good_plugin_still_works() {
    let rt = runtime();
    let file = rt.load(&plugin("double_integrator")).unwrap();
    let mut p = PlantPlugin::new(&rt, &file, Sandbox::default()).unwrap();
    p.reset(3, 0).unwrap();
    assert_eq!(p.step(&[1.0]).unwrap().state.len(), 2);
}

#[test]
fn every_fixture_gives_its_expected_error_and_the_host_recovers() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 8,
        "expected-error files missing in {}",
        dir.display()
    );
    let mut messages = std::collections::HashSet::new();
    for f in &files {
        let case: Case = toml::from_str(&std::fs::read_to_string(f).unwrap())
            .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let (got_kind, text) = if case.call == "load" {
            let rt = runtime();
            let err = match rt.load(&plugin(&case.plugin)) {
                Err(e) => e.to_string(),
                Ok(file) => match PlantPlugin::new(&rt, &file, sandbox(&case)) {
                    Err(e) if case.role == Role::Plant => e.to_string(),
                    other => panic!(
                        "{}: expected a load error, got {:?}",
                        f.display(),
                        other.err().map(|e| e.to_string())
                    ),
                },
            };
            ("load", err)
        } else {
            let e = provoke(&case).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            (kind(&e.cause), e.to_string())
        };
        assert_eq!(
            got_kind,
            case.cause,
            "{}: wrong kind of error: {text}",
            f.display()
        );
        for m in &case.absent {
            assert!(
                !text.contains(m.as_str()),
                "{}: message contains {m:?}",
                f.display()
            );
        }
        if let Some(n) = case.max_len {
            assert!(
                text.len() <= n,
                "{}: message of {} bytes, more than {n}",
                f.display(),
                text.len()
            );
        }
        for m in &case.message {
            assert!(
                text.contains(m.as_str()),
                "{}: message {text:?} lacks {m:?}",
                f.display()
            );
        }
        assert!(
            messages.insert(text.clone()),
            "{}: message not distinct: {text}",
            f.display()
        );
        good_plugin_still_works();
    }
}
