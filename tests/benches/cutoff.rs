//! How long after its limit a call is cut off, for a busy guest (epoch deadline), a sleeping
//! guest, a guest blocked on a silent granted socket (host-side timer) and a guest that keeps the
//! host's native kernels busy (each call bounded), and how long the
//! next call on the fresh instance takes. Prints the figures (README "Sandbox", BENCHMARKS.md).
//! Run with `cargo bench -p pilco-tests --bench cutoff` (after `cargo plugins`).

use pilco_host::bindings::types::{Setting, SettingValue};
use pilco_host::plugin::{CostPlugin, PlantPlugin, PolicyPlugin, Runtime, Sandbox};
use pilco_tests::plugin;
use std::sync::Arc;
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_millis(200);
const TRIALS: usize = 20;

fn text(key: &str, v: &str) -> Setting {
    Setting {
        key: key.into(),
        value: SettingValue::Text(v.into()),
    }
}

fn report(what: &str, over: &mut [f64], recover: &mut [f64]) {
    over.sort_by(f64::total_cmp);
    recover.sort_by(f64::total_cmp);
    let q = |v: &[f64], p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    println!(
        "{what:<28} cut off {:>6.2} ms past the limit (median; max {:>6.2} ms), next call on a fresh instance {:>6.3} ms (median)",
        q(over, 0.5),
        q(over, 1.0),
        q(recover, 0.5)
    );
}

fn plant_case(
    rt: &Arc<Runtime>,
    what: &str,
    settings: &[Setting],
    network: Vec<std::net::SocketAddr>,
) {
    let file = rt.load(&plugin("hostile")).unwrap();
    let sb = Sandbox {
        timeout: LIMIT,
        network,
        ..Sandbox::default()
    };
    let mut p = PlantPlugin::new(rt, &file, sb).unwrap();
    p.configure(settings).unwrap();
    let (mut over, mut recover) = (Vec::new(), Vec::new());
    for k in 0..TRIALS {
        p.reset(1, k as u32).unwrap();
        let t0 = Instant::now();
        p.step(&[0.0]).expect_err("cut off");
        over.push((t0.elapsed().as_secs_f64() - LIMIT.as_secs_f64()) * 1e3);
        let t1 = Instant::now();
        p.reset(1, k as u32).unwrap();
        recover.push(t1.elapsed().as_secs_f64() * 1e3);
    }
    report(what, &mut over, &mut recover);
}

fn main() {
    let rt = Arc::new(Runtime::new(None).unwrap());
    println!(
        "per-call limit {} ms, {TRIALS} trials each",
        LIMIT.as_millis()
    );
    // busy: the fixture cost that spins in `expected`
    {
        let file = rt.load(&plugin("broken_spin")).unwrap();
        let sb = Sandbox {
            timeout: LIMIT,
            ..Sandbox::default()
        };
        let mut c = CostPlugin::new(&rt, &file, sb).unwrap();
        let ctx = pilco_host::plugin::task::Task::plain(vec![0.0, 0.0], vec![0.1, 0.1], 1)
            .cost_context(1.0);
        c.configure(&ctx, &[]).unwrap();
        let (mut over, mut recover) = (Vec::new(), Vec::new());
        for _ in 0..TRIALS {
            let t0 = Instant::now();
            c.expected(&[0.0, 0.0], &[1.0, 0.0, 0.0, 1.0], false)
                .expect_err("cut off");
            over.push((t0.elapsed().as_secs_f64() - LIMIT.as_secs_f64()) * 1e3);
            let t1 = Instant::now();
            c.eval(&[0.0, 0.0]).unwrap();
            recover.push(t1.elapsed().as_secs_f64() * 1e3);
        }
        report("busy (a spinning loop)", &mut over, &mut recover);
    }
    plant_case(
        &rt,
        "sleeping (a 1e9 s sleep)",
        &[text("mode", "sleep-forever")],
        vec![],
    );
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    std::thread::spawn(move || {
        let mut held = Vec::new();
        for c in listener.incoming() {
            held.push(c); // accept and never answer
        }
    });
    plant_case(
        &rt,
        "blocked on a silent socket",
        &[text("mode", "socket"), text("address", &addr.to_string())],
        vec![addr],
    );
    // busy in the host's numerics: the hostile policy calls them without end, each call about
    // as large as the host accepts (the epoch deadline strikes when a call returns): the n²
    // kernels, then whole RBF networks (`rbf-moments`)
    let file = rt.load(&plugin("hostile")).unwrap();
    let sb = Sandbox {
        timeout: LIMIT,
        ..Sandbox::default()
    };
    let mut pol = PolicyPlugin::new(&rt, &file, sb).unwrap();
    let ctx = pilco_tests::policy_context();
    for (mode, what) in [
        ("kernel-flood", "busy in the host's kernels"),
        ("rbf-flood", "busy in the host's RBF moments"),
    ] {
        pol.configure(&ctx, &[text("mode", mode)]).unwrap();
        let (mut over, mut recover) = (Vec::new(), Vec::new());
        for _ in 0..TRIALS {
            let t0 = Instant::now();
            pol.moments(&[0.0], &[0.0, 0.0], &[0.1, 0.0, 0.0, 0.1], false)
                .expect_err("cut off");
            over.push((t0.elapsed().as_secs_f64() - LIMIT.as_secs_f64()) * 1e3);
            let t1 = Instant::now();
            pol.act(&[0.0], &[0.0, 0.0]).unwrap();
            recover.push(t1.elapsed().as_secs_f64() * 1e3);
        }
        report(what, &mut over, &mut recover);
    }
}
