//! Cost of crossing the component boundary: `step`, `act` and `moments` through the sandbox
//! against the same code called natively, ~1000 f64 each way, and instantiation with and
//! without the compiled-component cache. Run with `cargo bench -p pilco-tests --bench plugin_calls`
//! (after `cargo plugins`).

use criterion::{Criterion, criterion_group, criterion_main};
use pilco_gauss::rbf::RbfController;
use pilco_gauss::rng::Rng;
use pilco_gauss::{DMatrix, DVector};
use pilco_host::bindings::types::{Setting, SettingValue};
use pilco_host::plugin::{CostPlugin, PlantPlugin, PolicyPlugin, Runtime, Sandbox};
use pilco_tests::plugin;
use std::hint::black_box;
use std::sync::Arc;

/// The double integrator's exact step, written out natively for comparison.
fn zoh(x: [f64; 2], u: f64) -> [f64; 2] {
    let (m, c, dt) = (0.5, 0.1, 0.1);
    let a: f64 = c / m;
    let phi1 = -(-a * dt).exp_m1() / a;
    let phi2 = (dt - phi1) / a;
    [
        x[0] + x[1] * phi1 + u / m * phi2,
        x[1] * (-a * dt).exp() + u / m * phi1,
    ]
}

fn benches(c: &mut Criterion) {
    let rt = Arc::new(Runtime::new(None).unwrap());
    let sb = Sandbox::default();

    let mut g = c.benchmark_group("step");
    let file = rt.load(&plugin("double_integrator")).unwrap();
    let mut plant = PlantPlugin::new(&rt, &file, sb.clone()).unwrap();
    plant.reset(1, 0).unwrap();
    g.bench_function("plugin", |b| {
        b.iter(|| black_box(plant.step(black_box(&[1.0])).unwrap()))
    });
    let mut x = [0.0, 0.0];
    g.bench_function("native", |b| {
        b.iter(|| {
            x = zoh(black_box(x), 1.0);
            black_box(x)
        })
    });
    g.finish();

    let file = rt.load(&plugin("rbf_policy")).unwrap();
    let mut pol = PolicyPlugin::new(&rt, &file, sb.clone()).unwrap();
    pol.configure(&pilco_tests::policy_context(), &[]).unwrap();
    let p = pol.init_params(3).unwrap();
    let native = RbfController::weights(2, 1, 100, vec![4.0]);
    let prepared = native.prepare(&p).unwrap();
    let (m, s) = (vec![2.0, 1.0], vec![0.05, 0.01, 0.01, 0.08]);
    let (mv, sm) = (
        DVector::from_column_slice(&m),
        DMatrix::from_column_slice(2, 2, &s),
    );
    let mut g = c.benchmark_group("act_rbf100");
    g.bench_function("plugin", |b| {
        b.iter(|| black_box(pol.act(black_box(&p), &[1.0, 2.0]).unwrap()))
    });
    g.bench_function("native", |b| {
        b.iter(|| black_box(prepared.act(black_box(&[1.0, 2.0])).unwrap()))
    });
    g.finish();
    let mut g = c.benchmark_group("moments_rbf100_jacobians");
    g.bench_function("plugin", |b| {
        b.iter(|| black_box(pol.moments(black_box(&p), &m, &s, true).unwrap()))
    });
    g.bench_function("native", |b| {
        b.iter(|| black_box(prepared.moments(&mv, &sm, true).unwrap()))
    });
    g.finish();
    let mut g = c.benchmark_group("moments_rbf100_values");
    g.bench_function("plugin", |b| {
        b.iter(|| black_box(pol.moments(black_box(&p), &m, &s, false).unwrap()))
    });
    g.bench_function("native", |b| {
        b.iter(|| black_box(prepared.moments(&mv, &sm, false).unwrap()))
    });
    g.finish();

    // Pure boundary cost with ~1000 f64 each way.
    let file = rt.load(&plugin("bench_echo")).unwrap();
    let mut echo = PolicyPlugin::new(&rt, &file, sb.clone()).unwrap();
    echo.configure(
        &pilco_tests::policy_context(),
        &[Setting {
            key: "params".into(),
            value: SettingValue::Integer(1000),
        }],
    )
    .unwrap();
    let mut rng = Rng::new(1);
    let p1000: Vec<f64> = (0..1000).map(|_| rng.normal()).collect();
    let mut g = c.benchmark_group("echo_1000_f64");
    g.bench_function("act (1000 in, 1 out)", |b| {
        b.iter(|| black_box(echo.act(black_box(&p1000), &[0.0, 0.0]).unwrap()))
    });
    g.bench_function("moments (1000 in, 1000+ out)", |b| {
        b.iter(|| black_box(echo.moments(black_box(&p1000), &m, &s, true).unwrap()))
    });
    g.bench_function("native copy (1000 in, 1000 out)", |b| {
        b.iter(|| black_box(black_box(&p1000).clone()))
    });
    g.finish();

    // Python plugins (componentize-py; built by `cargo xtask plugins` where it is found)
    let py = |name: &str| {
        let p = std::path::Path::new(pilco_tests::PLUGIN_DIR).join(format!("{name}.wasm"));
        p.is_file().then_some(p)
    };
    if let Some(path) = py("pendulum_py") {
        let mut g = c.benchmark_group("step_pendulum");
        for (tag, path) in [("rust", plugin("pendulum")), ("python", path)] {
            let file = rt.load(&path).unwrap();
            let mut plant = PlantPlugin::new(&rt, &file, sb.clone()).unwrap();
            plant.configure(&[]).unwrap();
            plant.reset(1, 0).unwrap();
            g.bench_function(tag, |b| {
                b.iter(|| black_box(plant.step(black_box(&[0.5])).unwrap()))
            });
        }
        g.finish();
    }
    if let Some(path) = py("saturating_cost_py") {
        // the double integrator's task: D = 2
        let task = pilco_host::plugin::task::Task::plain(vec![5.0, 0.0], vec![0.1, 0.3], 1);
        let ctx = task.cost_context(1.0);
        let (m, s) = (vec![4.0, 0.5], vec![0.04, 0.01, 0.01, 0.09]);
        let mut g = c.benchmark_group("cost_expected_jacobians_d2");
        for (tag, path) in [("rust", plugin("saturating_cost")), ("python", path)] {
            let file = rt.load(&path).unwrap();
            let mut cost = CostPlugin::new(&rt, &file, sb.clone()).unwrap();
            cost.configure(&ctx, &[]).unwrap();
            g.bench_function(tag, |b| {
                b.iter(|| black_box(cost.expected(black_box(&m), &s, true).unwrap()))
            });
        }
        g.finish();
    }

    let mut g = c.benchmark_group("instantiate_rbf_policy");
    g.sample_size(20);
    let path = plugin("rbf_policy");
    g.bench_function("from cached InstancePre", |b| {
        b.iter(|| black_box(PolicyPlugin::new(&rt, &file, sb.clone()).unwrap()))
    });
    g.bench_function("load + compile (no cache)", |b| {
        b.iter(|| {
            let fresh = Runtime::new(None).unwrap();
            black_box(fresh.load(&path).unwrap())
        })
    });
    let dir = pilco_tests::scratch_dir("bench-cache");
    let warm = Runtime::new(Some(dir.clone())).unwrap();
    warm.load(&path).unwrap();
    g.bench_function("load from the disk cache", |b| {
        b.iter(|| {
            let fresh = Runtime::new(Some(dir.clone())).unwrap();
            black_box(fresh.load(&path).unwrap())
        })
    });
    g.finish();
}

criterion_group!(plugin_calls, benches);
criterion_main!(plugin_calls);
