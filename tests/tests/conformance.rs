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
    let rt = runtime();
    for p in ["rbf_policy", "saturating_cost"] {
        let reports = run(
            &rt,
            &plugin(p),
            None,
            &Cases::default(),
            &Sandbox::default(),
            Some(&plugin("cart_pole")),
        )
        .unwrap();
        assert!(reports[0].passed(), "{}", reports[0].render());
    }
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
