//! Every shipped plugin (and the SDK's third-party example) passes its interface's
//! conformance suite. Set `PILCO_CONFORM=path1.wasm:path2.wasm` to run the suites on other
//! components too (third-party plugins).

use pilco_host::conform::{Cases, run};
use pilco_host::plugin::Sandbox;
use pilco_tests::{SHIPPED, plugin, runtime};

fn conforms(path: &std::path::Path) {
    let reports = run(
        &runtime(),
        path,
        None,
        &Cases::default(),
        &Sandbox::default(),
        None,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(!reports.is_empty());
    for r in &reports {
        assert!(r.passed(), "{}", r.render());
        assert!(
            r.checks.len() >= 10,
            "{}: only {} checks ran",
            r.plugin,
            r.checks.len()
        );
    }
}

#[test]
fn double_integrator() {
    conforms(&plugin("double_integrator"));
}

#[test]
fn pendulum() {
    conforms(&plugin("pendulum"));
}

#[test]
fn cart_pole() {
    conforms(&plugin("cart_pole"));
}

#[test]
fn mass_spring_damper() {
    conforms(&plugin("mass_spring_damper"));
}

#[test]
fn double_pendulum() {
    conforms(&plugin("double_pendulum"));
}

#[test]
fn cart_double_pendulum() {
    conforms(&plugin("cart_double_pendulum"));
}

#[test]
fn rbf_policy() {
    conforms(&plugin("rbf_policy"));
}

#[test]
fn saturating_cost() {
    conforms(&plugin("saturating_cost"));
}

#[test]
fn trapezoid_rescaler() {
    conforms(&plugin("trapezoid_rescaler"));
}

#[test]
fn sdk_example_third_party_plant() {
    conforms(&plugin("first_order_lag"));
}

#[test]
fn policy_bound_to_a_plant_description() {
    let rt = runtime();
    let reports = run(
        &rt,
        &plugin("rbf_policy"),
        None,
        &Cases::default(),
        &Sandbox::default(),
        Some(&plugin("double_integrator")),
    )
    .unwrap();
    assert!(reports[0].passed(), "{}", reports[0].render());
}

#[test]
fn policy_and_cost_bound_to_a_plant_with_an_angle() {
    // the cart-pole's augmented state: the policy reads (x, x', θ', sin θ, cos θ), the cost all
    // six entries
    // six entries — and the pendulum's: every moment, Monte Carlo and Jacobian check runs on
    // cases in the plant's range, none is skipped
    let rt = runtime();
    for plant in ["cart_pole", "pendulum"] {
        for (p, mc) in [
            ("rbf_policy", "moments.monte-carlo"),
            ("saturating_cost", "expected.monte-carlo"),
        ] {
            let reports = run(
                &rt,
                &plugin(p),
                None,
                &Cases::default(),
                &Sandbox::default(),
                Some(&plugin(plant)),
            )
            .unwrap();
            let r = &reports[0];
            assert!(r.passed(), "{p} on {plant}: {}", r.render());
            assert_eq!(r.not_run().count(), 0, "{}", r.render());
            let n = r.checks.iter().filter(|c| c.name.starts_with(mc)).count();
            assert!(
                n >= 2,
                "{p} on {plant}: {n} Monte Carlo checks ran: {}",
                r.render()
            );
        }
    }
}

#[test]
fn a_check_that_cannot_run_is_reported_and_the_plugin_not_said_to_conform() {
    // case data of another dimension than the cost's, and no plant: the moment checks cannot run
    let mut cases = Cases::default();
    cases.cost.context.state_dim = 3;
    cases.cost.context.initial_mean = vec![0.0; 3];
    cases.cost.context.initial_cov = vec![0.0; 9];
    cases.cost.context.target = Some(vec![5.0, 0.0, 0.0]);
    let reports = run(
        &runtime(),
        &plugin("saturating_cost"),
        None,
        &cases,
        &Sandbox::default(),
        None,
    )
    .unwrap();
    let r = &reports[0];
    assert!(!r.passed(), "{}", r.render());
    assert_eq!(r.failures().count(), 0, "{}", r.render());
    let text = r.render();
    assert!(
        text.contains("SKIP") && text.contains("not run") && !text.contains(": conforms"),
        "{text}"
    );
}

#[test]
fn the_suites_can_fail() {
    // A broken plugin must not conform: the suites are not vacuous.
    let rt = runtime();
    let sb = Sandbox {
        timeout: std::time::Duration::from_millis(300),
        ..Sandbox::default()
    };
    for name in ["broken_panic", "broken_nan", "broken_dims", "broken_spin"] {
        let reports = run(&rt, &plugin(name), None, &Cases::default(), &sb, None).unwrap();
        assert!(reports.iter().any(|r| !r.passed()), "{name} conformed");
    }
}

#[test]
fn third_party_plugins_from_the_environment() {
    let Some(list) = std::env::var_os("PILCO_CONFORM") else {
        return;
    };
    for p in std::env::split_paths(&list) {
        conforms(&p);
    }
    let _ = SHIPPED;
}

/// The behavioural checks find faults that only show away from the default inputs: a plant
/// that fails at its control bound, a policy that fails far from the origin, a cost that leaves
/// its range far from the target, a plant whose declared default is not the value it uses. The
/// hostile fixture in mode `ok` passes the same checks.
#[test]
fn the_grids_find_faults_off_the_default_inputs() {
    use pilco_host::plugin::Role;
    let rt = runtime();
    let sb = Sandbox::default();
    let cases_with = |role: &str, mode: &str| {
        let mut c = Cases::default();
        let mut t = toml::Table::new();
        t.insert("mode".into(), toml::Value::String(mode.into()));
        match role {
            "plant" => c.plant.settings = t,
            "policy" => c.policy.settings = t,
            _ => c.cost.settings = t,
        }
        c
    };
    let cases = [
        (
            Role::Plant,
            "plant",
            "nan-at-bound",
            "step.outputs",
            vec!["constant at control-max", "step 0, control [1.0]", "NaN"],
        ),
        (
            Role::Plant,
            "plant",
            "lying-default",
            "configure.defaults-are-the-defaults",
            vec!["a declared default is not the value used", "step 0"],
        ),
        (
            Role::Plant,
            "plant",
            "unapplied-setting",
            "configure.settings-observable",
            vec![
                "setting `gain` is accepted as 1.1",
                "validated but never applied",
            ],
        ),
        (
            Role::Plant,
            "plant",
            "ignores-seed",
            "reset.seed",
            vec![
                "give the same trajectory although the plant declares an initial spread",
                "ignores the seed",
            ],
        ),
        (
            Role::Plant,
            "plant",
            "reset-panics-later",
            "reset.episodes",
            vec!["episode 1", "deliberate panic in reset of episode 1"],
        ),
        (
            Role::Policy,
            "policy",
            "nan-far",
            "act.grid",
            vec!["at the state", "NaN"],
        ),
        (
            Role::Policy,
            "policy",
            "wobbly-moments",
            "moments.same-without-jacobians[0]",
            vec!["is 0e0 without the Jacobians but 1e-9 with them"],
        ),
        (
            Role::Policy,
            "policy",
            "host-dependent",
            "moments.same-without-host-kernels[0]",
            vec!["is 1e-9 with the host's kernels but 0e0 without them"],
        ),
        (
            Role::Cost,
            "cost",
            "above-range-far",
            "eval.grid",
            vec!["outside the declared range [0, 1]"],
        ),
    ];
    for (role, name, mode, check, needles) in cases {
        for m in ["ok", mode] {
            let reports = run(
                &rt,
                &plugin("hostile"),
                Some(role),
                &cases_with(name, m),
                &sb,
                None,
            )
            .unwrap_or_else(|e| panic!("{e}"));
            let c = reports[0]
                .checks
                .iter()
                .find(|c| c.name == check)
                .unwrap_or_else(|| panic!("{mode}: no check {check}: {}", reports[0].render()));
            if m == "ok" {
                assert!(c.passed, "hostile ok: {}", reports[0].render());
            } else {
                assert!(!c.passed, "{mode}: {check} passed: {}", reports[0].render());
                for n in &needles {
                    assert!(
                        c.detail.contains(n),
                        "{mode}: {check}: `{n}` not in: {}",
                        c.detail
                    );
                }
            }
        }
    }
}
