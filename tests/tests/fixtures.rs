//! Each broken fixture yields its own clear error (tests/fixtures/*.toml), and the host goes
//! on working after each: the same plugin answers again and other plugins are unaffected.

use pilco_host::bindings::cost::CostContext;
use pilco_host::bindings::policy::PolicyContext;
use pilco_host::bindings::types::Gaussian;
use pilco_host::plugin::{CallError, Cause, CostPlugin, PlantPlugin, PolicyPlugin, Role, Sandbox};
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
}

fn sandbox() -> Sandbox {
    Sandbox {
        timeout: Duration::from_millis(300),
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
    }
}

fn ctx2() -> (PolicyContext, CostContext) {
    let g = Gaussian {
        mean: vec![0.0, 0.0],
        cov: vec![1e-4, 0.0, 0.0, 1e-4],
    };
    (
        PolicyContext {
            state_dim: 2,
            control_min: vec![-4.0],
            control_max: vec![4.0],
            initial_state: g,
            target: Some(vec![5.0, 0.0]),
        },
        CostContext {
            state_dim: 2,
            target: Some(vec![5.0, 0.0]),
        },
    )
}

/// Make the failing call; returns its error, then checks the plugin answers again.
fn provoke(case: &Case) -> Result<CallError, String> {
    let rt = runtime();
    let file = rt.load(&plugin(&case.plugin)).map_err(|e| e.to_string())?;
    let (pctx, cctx) = ctx2();
    let err = match case.role {
        Role::Plant => {
            let mut p = PlantPlugin::new(&rt, &file, sandbox()).map_err(|e| e.to_string())?;
            let u = vec![0.0; p.info().control.len()];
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
            p.configure(&[])
                .map_err(|e| format!("the plant did not answer after the error: {e}"))?;
            e
        }
        Role::Policy => {
            let mut p = PolicyPlugin::new(&rt, &file, sandbox()).map_err(|e| e.to_string())?;
            p.configure(&pctx, &[]).map_err(|e| e.to_string())?;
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
            let mut c = CostPlugin::new(&rt, &file, sandbox()).map_err(|e| e.to_string())?;
            c.configure(&cctx, &[]).map_err(|e| e.to_string())?;
            let e = match case.call.as_str() {
                "expected" => c
                    .expected(&[0.0, 0.0], &[0.1, 0.0, 0.0, 0.1], true)
                    .expect_err("expected must fail"),
                other => return Err(format!("unknown cost call {other}")),
            };
            c.eval(&[1.0, 0.0])
                .map_err(|e| format!("the cost did not answer after the error: {e}"))?;
            e
        }
        Role::Profile => return Err("no profile fixtures".into()),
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
                Ok(file) => match PlantPlugin::new(&rt, &file, sandbox()) {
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
