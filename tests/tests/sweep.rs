//! `pilco-host sweep`: runs over seeds and configuration variants in parallel processes, one
//! table and figure of the results, resumable, and as independent commands for a scheduler.

use pilco_tests::{plugin, run_host, scratch_dir};

fn sweep(out: &std::path::Path, extra: &[&str]) -> (i32, String, String) {
    let plant = plugin("double_integrator");
    let mut args = vec![
        "sweep",
        "--plant",
        plant.to_str().unwrap(),
        "--seeds",
        "1..2",
        "--set",
        "plant.mass=0.48,0.52",
        "--episodes",
        "1",
        "--jobs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
    let refs: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    run_host(&refs)
}

#[test]
fn a_sweep_runs_tabulates_resumes_and_prints_commands() {
    let out = scratch_dir("sweep").join("s");
    let _ = std::fs::remove_dir_all(&out);
    let (code, o, err) = sweep(&out, &["--settle-within", "25", "--by-episode", "1"]);
    assert_eq!(code, 0, "{o}{err}");
    assert!(o.contains("4 runs, 2 at a time"), "{o}");
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 4 * 2, "{csv}");
    assert!(
        lines[0].starts_with("label,seed,plant.mass,status,episode"),
        "{}",
        lines[0]
    );
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("plant.mass=0.52-seed-02,2,0.52,done,1,policy,1,"))
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(json["runs"].as_array().unwrap().len(), 4);
    assert_eq!(json["judged"], 4);
    // each run is a run folder of its own, with the variation in its configuration
    let cfg =
        std::fs::read_to_string(out.join("runs/plant.mass=0.52-seed-01/config.toml")).unwrap();
    let cfg: toml::Table = toml::from_str(&cfg).unwrap();
    assert_eq!(cfg["plant"]["mass"].as_float(), Some(0.52));
    assert_eq!(cfg["seed"].as_integer(), Some(1));
    assert!(out.join("settle.svg").is_file() && out.join("settle.png").is_file());
    for r in json["runs"].as_array().unwrap() {
        assert_eq!(r["meets_by"], r["stays"]);
        let settle = r["episodes"][1]["settle_step"].as_u64();
        assert_eq!(
            r["meets_by"] == true,
            settle.is_some_and(|s| s <= 25),
            "{r}"
        );
    }

    // the sweep's report: one page, a row per run with its settle step per learning episode
    let (code, o, err) = pilco_tests::run_host(&["report", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{o}{err}");
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    let table = &page[page
        .find("<table id=\"settle\">")
        .expect("the settle table")..];
    let table = &table[..table.find("</table>").unwrap()];
    assert_eq!(table.matches("<tr>").count(), 1 + 4, "{table}");
    for r in json["runs"].as_array().unwrap() {
        let label = r["label"].as_str().unwrap();
        let settle = r["episodes"][1]["settle_step"]
            .as_u64()
            .map_or("–".to_string(), |s| s.to_string());
        assert!(
            table.contains(&format!(
                "<tr><td>{label}</td><td>{}</td><td>done</td><td>{settle}</td>",
                r["seed"]
            )),
            "{label}: {table}"
        );
    }
    assert!(
        page.contains("data:image/svg+xml;base64,"),
        "the settle figure"
    );
    // a folder that is neither a run nor a sweep is named
    let (code, _, err) = pilco_tests::run_host(&["report", out.join("runs").to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("is not a run folder"), "{err}");

    // again: nothing runs; a run cut short is resumed
    let victim = out.join("runs/plant.mass=0.48-seed-02");
    std::fs::remove_file(victim.join("summary.json")).unwrap();
    std::fs::remove_file(victim.join("episodes/ep-001.json")).unwrap();
    let (code, o, err) = sweep(&out, &[]);
    assert_eq!(code, 0, "{o}{err}");
    assert_eq!(o.matches("already finished").count(), 3, "{o}");
    assert!(o.contains("plant.mass=0.48-seed-02: done"), "{o}");
    assert!(victim.join("episodes/ep-001.json").is_file());

    // independent commands for a scheduler
    let (code, o, _) = sweep(&scratch_dir("sweep").join("printed"), &["--print-commands"]);
    assert_eq!(code, 0);
    let cmds: Vec<&str> = o.lines().collect();
    assert_eq!(cmds.len(), 4, "{o}");
    assert!(
        cmds.iter()
            .all(|c| c.contains(" run --plant ") && c.contains("--config ")),
        "{o}"
    );
}

#[test]
fn bad_sweeps_are_refused_and_failed_runs_reported() {
    let base = scratch_dir("sweep-bad");
    let plant = plugin("double_integrator");
    let p = plant.to_str().unwrap();
    for (args, want) in [
        (vec!["--seeds", "5..1"], "is empty"),
        (
            vec!["--set", "plant mass=1"],
            "not a dotted configuration key",
        ),
        (vec!["--set", "learning.gamma=2.0"], "learning.gamma"),
        (
            vec!["--set", "plant.mass=1", "--set", "plant.mass=2"],
            "given twice",
        ),
        (vec!["--jobs", "0"], "--jobs must be 1 to 256"),
    ] {
        let mut a = vec!["sweep", "--plant", p, "--out"];
        let out = base.join("x");
        let out = out.to_str().unwrap().to_string();
        a.push(&out);
        a.extend(args.iter().copied());
        let (code, _o, err) = run_host(&a);
        assert_eq!(code, 1, "{args:?}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    // a plant refusing a run's setting stops the sweep before any run starts
    let out = base.join("refused");
    let (code, o, err) = run_host(&[
        "sweep",
        "--plant",
        p,
        "--seeds",
        "1",
        "--set",
        "plant.mass=0.5,-1",
        "--episodes",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{o}{err}");
    assert!(
        err.contains("the configuration of run plant.mass=-1-seed-01") && err.contains("mass"),
        "{err}"
    );
    assert!(!out.join("runs").exists(), "nothing ran");
    // a run that fails while it runs (its plant's clock runs backwards) is reported; the
    // others run and the table says so
    let hostile = plugin("hostile");
    let out = base.join("failing");
    let (code, o, _err) = run_host(&[
        "sweep",
        "--plant",
        hostile.to_str().unwrap(),
        "--seeds",
        "1",
        "--set",
        "plant.mode=time-backwards,ok",
        "--episodes",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{o}");
    assert!(
        o.contains("plant.mode=time-backwards-") && o.contains(": FAILED"),
        "{o}"
    );
    assert!(o.contains("plant.mode=ok-") && o.contains(": done"), "{o}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert!(
        json["runs"][0]["status"]
            .as_str()
            .unwrap()
            .starts_with("failed (exit 1)"),
        "{json}"
    );
}
