//! The trapezoid rescaler through its component: property tests over random triangles and
//! requests (distance, slopes, bounds, refusals, and the T² stacking condition from both sides),
//! and `pilco-host profile` end to end.

use pilco_gauss::rng::Rng;
use pilco_host::bindings::profile::{Breakpoint, ProfileLimits, VelocityProfile};
use pilco_host::bindings::types::{PluginError, Setting, SettingValue};
use pilco_host::plugin::{Cause, ProfilePlugin, Sandbox};
use pilco_tests::{plugin, run_host, runtime, scratch_dir};

fn rescaler() -> ProfilePlugin {
    let rt = runtime();
    ProfilePlugin::new(
        &rt,
        &rt.load(&plugin("trapezoid_rescaler")).unwrap(),
        Sandbox::default(),
    )
    .unwrap()
}

fn triangle(l: f64, a: f64) -> (VelocityProfile, f64, f64) {
    let t = 2.0 * (l / a).sqrt();
    let h = a * t / 2.0;
    (
        VelocityProfile {
            points: vec![
                Breakpoint { t: 0.0, v: 0.0 },
                Breakpoint { t: t / 2.0, v: h },
                Breakpoint { t, v: 0.0 },
            ],
            label: "triangle".into(),
        },
        t,
        h,
    )
}

fn num(k: &str, v: f64) -> Setting {
    Setting {
        key: k.into(),
        value: SettingValue::Number(v),
    }
}

fn text(k: &str, v: &str) -> Setting {
    Setting {
        key: k.into(),
        value: SettingValue::Text(v.into()),
    }
}

fn area(p: &VelocityProfile) -> f64 {
    p.points
        .windows(2)
        .map(|w| (w[1].t - w[0].t) * (w[0].v + w[1].v) / 2.0)
        .sum()
}

/// Distance preserved to 1e-9, rest to rest, side slopes within the bound (and equal to it for
/// the ramps), peak within v_max.
fn check_invariants(p: &VelocityProfile, l: f64, a: f64, v_max: Option<f64>) {
    assert!(
        (area(p) - l).abs() <= 1e-9 * l,
        "{}: distance {} vs {l}",
        p.label,
        area(p)
    );
    assert_eq!(p.points.first().unwrap().v, 0.0);
    assert!(p.points.last().unwrap().v.abs() < 1e-12 * l.max(1.0));
    for w in p.points.windows(2) {
        let s = ((w[1].v - w[0].v) / (w[1].t - w[0].t)).abs();
        assert!(
            s < 1e-9 * a || (s - a).abs() <= 1e-9 * a,
            "{}: slope {s} is neither 0 nor a = {a}",
            p.label
        );
    }
    let peak = p.points.iter().fold(0.0f64, |m, b| m.max(b.v));
    if let Some(v) = v_max {
        assert!(
            peak <= v * (1.0 + 1e-12),
            "{}: peak {peak} above v-max {v}",
            p.label
        );
    }
}

fn refused_limit(r: Result<VelocityProfile, pilco_host::plugin::CallError>) -> String {
    match r {
        Err(e) => match e.cause {
            Cause::Guest(PluginError::Infeasible(i)) => i.limit,
            other => panic!("expected an infeasible refusal, got {other:?}"),
        },
        Ok(p) => panic!("expected a refusal, got {}", p.label),
    }
}

#[test]
fn t_profiles_over_random_triangles_and_requests() {
    let mut p = rescaler();
    let mut rng = Rng::new(77);
    let (mut ok, mut refused) = (0, 0);
    for _ in 0..300 {
        let (l, a) = (rng.range(0.5, 20.0), rng.range(0.5, 20.0));
        let (tri, t, h) = triangle(l, a);
        let lim = ProfileLimits {
            a_max: a,
            v_max: None,
        };
        // by height ratio
        let rh = rng.range(0.02, 1.3);
        let r = p.transform(&tri, lim, &[text("mode", "t"), num("r-h", rh)]);
        if rh <= 1.0 {
            let out = r.unwrap();
            check_invariants(&out, l, a, None);
            let peak = out.points.iter().fold(0.0f64, |m, b| m.max(b.v));
            let dur = out.points.last().unwrap().t;
            assert!(
                (peak - rh * h).abs() <= 1e-9 * h
                    && (dur - (1.0 / rh + rh) / 2.0 * t).abs() <= 1e-9 * t
            );
            ok += 1;
        } else {
            assert_eq!(refused_limit(r), "r-h <= sqrt(r-a)");
            refused += 1;
        }
        // by execution time
        let lambda = rng.range(0.5, 3.0);
        let r = p.transform(&tri, lim, &[text("mode", "t"), num("t-ex-ratio", lambda)]);
        if lambda >= 1.0 {
            let out = r.unwrap();
            check_invariants(&out, l, a, None);
            assert!(
                (out.points.last().unwrap().t - lambda * t).abs() <= 1e-9 * t,
                "duration"
            );
            let out2 = p.transform(&tri, lim, &[num("t-ex", lambda * t)]).unwrap();
            assert!((out2.points.last().unwrap().t - lambda * t).abs() <= 1e-9 * t);
        } else {
            assert_eq!(refused_limit(r), "t-ex >= T (triangle time)");
        }
        // by a velocity limit: the default request cruises at v-max when the triangle exceeds it
        let vmax = rng.range(0.05, 1.5) * h;
        let limv = ProfileLimits {
            a_max: a,
            v_max: Some(vmax),
        };
        let out = p.transform(&tri, limv, &[]).unwrap();
        check_invariants(&out, l, a, Some(vmax));
        let peak = out.points.iter().fold(0.0f64, |m, b| m.max(b.v));
        assert!((peak - vmax.min(h)).abs() <= 1e-9 * h);
        // an explicit cruise speed above the limit is refused, naming v-max
        if vmax < 0.95 * h {
            assert_eq!(
                refused_limit(p.transform(&tri, limv, &[num("v-cruise", (vmax * 1.05).min(h))])),
                "v-max"
            );
        }
    }
    assert!(ok > 100 && refused > 20, "{ok} accepted, {refused} refused");
}

#[test]
fn t2_profiles_follow_the_stacking_condition_from_both_sides() {
    let mut p = rescaler();
    let mut rng = Rng::new(5);
    let (mut feasible, mut infeasible) = (0, 0);
    for _ in 0..400 {
        let (l, a) = (rng.range(1.0, 10.0), rng.range(1.0, 10.0));
        let (tri, t, h) = triangle(l, a);
        let lim = ProfileLimits {
            a_max: a,
            v_max: None,
        };
        let ra1 = rng.range(0.05, 0.95);
        let (rh1, rh2) = (rng.range(0.01, 1.0), rng.range(0.01, 1.0));
        let ra2 = 1.0 - ra1;
        // The lower (base) trapezoid's upper base must hold the upper trapezoid's lower base.
        let expect = rh1 <= ra1.sqrt() && rh2 <= ra2.sqrt() && ra2 / rh2 + rh2 <= ra1 / rh1 - rh1;
        let r = p.transform(
            &tri,
            lim,
            &[
                text("mode", "t2"),
                num("r-a1", ra1),
                num("r-h1", rh1),
                num("r-h2", rh2),
            ],
        );
        match (expect, r) {
            (true, Ok(out)) => {
                check_invariants(&out, l, a, None);
                let levels: Vec<f64> = out
                    .points
                    .windows(2)
                    .filter(|w| (w[1].v - w[0].v).abs() < 1e-12)
                    .map(|w| w[0].v)
                    .collect();
                assert!(
                    levels.iter().any(|v| (v - rh1 * h).abs() < 1e-9 * h),
                    "no cruise at r-h1 h"
                );
                assert!(
                    levels
                        .iter()
                        .any(|v| (v - (rh1 + rh2) * h).abs() < 1e-9 * h),
                    "no cruise at (r-h1 + r-h2) h"
                );
                let lower_base = (ra1 / rh1 + rh1) / 2.0 * t;
                assert!((out.points.last().unwrap().t - lower_base).abs() <= 1e-9 * t);
                feasible += 1;
            }
            (false, Err(e)) => {
                assert!(
                    matches!(e.cause, Cause::Guest(PluginError::Infeasible(_))),
                    "{e}"
                );
                infeasible += 1;
            }
            (want, got) => panic!(
                "r-a1 {ra1} r-h1 {rh1} r-h2 {rh2}: expected feasible = {want}, got {:?}",
                got.map(|p| p.label)
            ),
        }
    }
    assert!(
        feasible > 20 && infeasible > 20,
        "{feasible} feasible, {infeasible} infeasible"
    );
    // Right at the boundary: the upper trapezoid exactly as wide as the ledge it stands on.
    let (tri, _, _) = triangle(5.0, 8.0);
    let lim = ProfileLimits {
        a_max: 8.0,
        v_max: None,
    };
    let (ra1, rh1): (f64, f64) = (0.6, 0.3);
    let ledge = ra1 / rh1 - rh1; // the lower trapezoid's upper base (in T/2 units)
    let ra2 = 1.0 - ra1;
    // r-h2 solving ra2/rh2 + rh2 = ledge (the smaller root)
    let rh2 = (ledge - (ledge * ledge - 4.0 * ra2).sqrt()) / 2.0;
    for (eps, fits) in [(-1e-6, false), (1e-6, true)] {
        // a larger r-h2 (below the larger root) narrows the upper trapezoid's base
        let r = p.transform(
            &tri,
            lim,
            &[
                text("mode", "t2"),
                num("r-a1", ra1),
                num("r-h1", rh1),
                num("r-h2", rh2 + eps),
            ],
        );
        assert_eq!(r.is_ok(), fits, "eps {eps}");
        if let Err(e) = r {
            let Cause::Guest(PluginError::Infeasible(i)) = e.cause else {
                panic!("{e}")
            };
            assert_eq!(i.limit, "r-a2/r-h2 + r-h2 <= r-a1/r-h1 - r-h1");
            assert!(i.value > i.bound);
        }
    }
    // The same from the lower trapezoid's side: a higher base trapezoid leaves a narrower ledge.
    let r = p.transform(
        &tri,
        lim,
        &[
            text("mode", "t2"),
            num("r-a1", ra1),
            num("r-h1", rh1 + 0.01),
            num("r-h2", rh2 + 1e-6),
        ],
    );
    assert!(r.is_err(), "a narrower ledge must refuse");
    // A velocity limit below the upper cruise speed is refused.
    let (_, _, h) = triangle(5.0, 8.0);
    let r = p.transform(
        &tri,
        ProfileLimits {
            a_max: 8.0,
            v_max: Some(0.5 * h),
        },
        &[
            text("mode", "t2"),
            num("r-a1", 0.6),
            num("r-h1", 0.3),
            num("r-h2", 0.3),
        ],
    );
    assert_eq!(refused_limit(r), "v-max");
}

#[test]
fn bad_requests_are_refused_with_the_key_named() {
    let mut p = rescaler();
    let (tri, _, _) = triangle(5.0, 8.0);
    let lim = ProfileLimits {
        a_max: 8.0,
        v_max: None,
    };
    let key = |r: Result<VelocityProfile, pilco_host::plugin::CallError>| match r.unwrap_err().cause
    {
        Cause::Guest(PluginError::InvalidSetting(s)) => s.key,
        other => panic!("{other:?}"),
    };
    assert_eq!(key(p.transform(&tri, lim, &[text("mode", "t3")])), "mode");
    assert_eq!(
        key(p.transform(&tri, lim, &[num("r-h", 0.5), num("t-ex", 2.0)])),
        "t-ex"
    );
    assert_eq!(
        key(p.transform(&tri, lim, &[text("mode", "t"), num("r-a1", 0.5)])),
        "r-a1"
    );
    assert_eq!(key(p.transform(&tri, lim, &[num("r-h", -0.5)])), "r-h");
    let moving = VelocityProfile {
        points: vec![Breakpoint { t: 0.0, v: 1.0 }, Breakpoint { t: 1.0, v: 0.0 }],
        label: "x".into(),
    };
    assert!(p.transform(&moving, lim, &[]).is_err());
}

#[test]
fn profile_command_from_the_optimum_and_from_a_run() {
    let dir = scratch_dir("profile-cmd");
    let out = dir.join("opt");
    let (code, o, e) = run_host(&[
        "profile",
        "--optimum",
        "--v-max",
        "4",
        "--request",
        "",
        "--request",
        "mode=t,t-ex-ratio=1.5",
        "--request",
        "mode=t2,r-a1=0.6,r-h1=0.3,r-h2=0.3",
        "--request",
        "mode=t,r-h=1.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{o}{e}");
    assert!(
        o.contains("refused") && o.contains("r-h <= sqrt(r-a)"),
        "{o}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("profiles.json")).unwrap()).unwrap();
    let rows = v["profiles"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    assert!((v["friction_optimum"]["duration_s"].as_f64().unwrap() - 1.7508).abs() < 1e-3);
    for r in rows.iter().filter(|r| r.get("refused").is_none()) {
        assert!((r["distance"].as_f64().unwrap() - 5.0).abs() < 1e-9);
        assert!(r["peak_speed"].as_f64().unwrap() <= 4.0 + 1e-9);
        // friction makes the full-acceleration ramps need more than u_max
        assert_eq!(r["followable_within_u_max"], false);
        let csv = std::fs::read_to_string(out.join(r["setpoints_csv"].as_str().unwrap())).unwrap();
        let last: Vec<f64> = csv
            .lines()
            .last()
            .unwrap()
            .split(',')
            .map(|x| x.parse().unwrap())
            .collect();
        assert!(
            (last[1] - 5.0).abs() < 1e-6 && last[2].abs() < 1e-9,
            "setpoints end at rest at L: {last:?}"
        );
        assert!(
            csv.lines()
                .skip(1)
                .all(|l| l.split(',').nth(2).unwrap().parse::<f64>().unwrap() <= 4.0 + 1e-9)
        );
    }
    for f in ["profiles.svg", "profiles.png"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 1000);
    }
    // From a learned run: fit the triangle of its best episode.
    let cfg = dir.join("small.toml");
    std::fs::write(
        &cfg,
        "seed = 2\nlearning-episodes = 2\n[policy]\nbasis = 30\n[learning]\nmax-evals = 40\n",
    )
    .unwrap();
    let run = dir.join("run");
    let (code, o, e) = run_host(&[
        "run",
        "--plant",
        plugin("double_integrator").to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{o}{e}");
    let (code, o, e) = run_host(&[
        "profile",
        "--run",
        run.to_str().unwrap(),
        "--v-max",
        "3",
        "--json",
    ]);
    assert_eq!(code, 0, "{o}{e}");
    let v: serde_json::Value = serde_json::from_str(&o).unwrap();
    let fit = &v["fit"];
    assert!(
        (fit["area"].as_f64().unwrap() - 5.0).abs() < 1e-9,
        "the fitted triangle covers L"
    );
    assert!(
        fit["r2"].as_f64().unwrap() > 0.5 && fit["t_travel"].as_f64().unwrap() > 1.0,
        "{fit}"
    );
    assert!((v["profiles"][0]["peak_speed"].as_f64().unwrap() - 3.0).abs() < 1e-9);
    assert!(run.join("profiles/profiles.json").exists());
    let (code, _, e) = run_host(&["profile"]);
    assert_eq!(code, 1);
    assert!(e.contains("give --run DIR"), "{e}");
}
