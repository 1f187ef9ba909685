//! A run folder is learned from only as it was written: links planted in it are never
//! followed (a write replaces the link, a read refuses it), and `resume` refuses an episode
//! that does not fit the run's plant, seed and horizon — naming the file and the field —
//! before it learns anything, reads episode files with a size bound and refuses FIFOs.

use pilco_tests::{plugin, run_host, scratch_dir};
use std::os::unix::fs::symlink;
use std::path::{Path, PathBuf};

const TINY: &str = r#"
seed = 3
learning-episodes = 1
[policy]
basis = 10
[learning]
max-evals = 10
max-iters = 10
"#;

/// A finished two-episode run of the double integrator.
fn finished_run(name: &str) -> (PathBuf, PathBuf) {
    let dir = scratch_dir(name);
    let cfg = dir.join("run.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let out = dir.join("run");
    let (code, _o, err) = run_host(&[
        "run",
        "--plant",
        plugin("double_integrator").to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    (dir, out)
}

fn resume(out: &Path) -> (i32, String) {
    let (code, _o, err) = run_host(&["resume", out.to_str().unwrap(), "--quiet"]);
    (code, err)
}

#[test]
fn links_planted_in_a_run_folder_are_never_followed() {
    let (dir, out) = finished_run("planted-links");
    let precious = dir.join("precious.txt");
    std::fs::write(&precious, "precious").unwrap();
    // temporaries of the old naming scheme and the summary itself, pointing outside
    symlink(&precious, out.join(".summary.json.tmp")).unwrap();
    std::fs::remove_file(out.join("summary.json")).unwrap();
    symlink(&precious, out.join("summary.json")).unwrap();
    let (code, err) = resume(&out);
    assert_eq!(code, 0, "{err}");
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "precious");
    assert!(!out.join("summary.json").is_symlink(), "replaced by a file");
    // the lock file: refused, not truncated through the link
    std::fs::remove_file(out.join("run.lock")).unwrap();
    symlink(&precious, out.join("run.lock")).unwrap();
    let (code, err) = resume(&out);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("run.lock is a symbolic link"), "{err}");
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "precious");
    std::fs::remove_file(out.join("run.lock")).unwrap();
    // an episode linked in from another run
    let (_d2, other) = finished_run("planted-links-other");
    let ep = out.join("episodes/ep-001.json");
    std::fs::remove_file(&ep).unwrap();
    symlink(other.join("episodes/ep-001.json"), &ep).unwrap();
    let (code, err) = resume(&out);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("ep-001.json is a symbolic link"), "{err}");
}

/// Rewrite one field of episode 1 with `f`, expect `resume` to refuse naming `needle`, then
/// put the file back.
fn refused_after(out: &Path, what: &str, f: impl FnOnce(&mut serde_json::Value), needle: &str) {
    let p = out.join("episodes/ep-001.json");
    let original = std::fs::read_to_string(&p).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&original).unwrap();
    f(&mut v);
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    let (code, err) = resume(out);
    assert_eq!(code, 1, "{what}: {err}");
    assert!(
        err.contains("ep-001.json") && err.contains(needle),
        "{what}: `{needle}` not in {err}"
    );
    assert!(err.contains("not learning from it"), "{what}: {err}");
    std::fs::write(&p, original).unwrap();
}

#[test]
fn resume_refuses_tampered_episodes_naming_the_file_and_the_field() {
    let (_dir, out) = finished_run("tampered");
    refused_after(
        &out,
        "a short state row",
        |v| v["states"][5] = serde_json::json!([1.0]),
        "`states[5]` has 1 entries, expected 2",
    );
    refused_after(
        &out,
        "truncated controls",
        |v| {
            v["controls"].as_array_mut().unwrap().truncate(20);
        },
        "`states` has 41 rows, expected 21",
    );
    refused_after(
        &out,
        "a control far past the bound",
        |v| v["controls"][3] = serde_json::json!([1e6]),
        "`controls[3][0]` is 1000000, outside the plant's bounds [-4, 4]",
    );
    refused_after(
        &out,
        "300 000 extra rows",
        |v| {
            let s = v["states"].as_array_mut().unwrap();
            s.extend(std::iter::repeat_n(serde_json::json!([0, 0]), 300_000));
            let c = v["controls"].as_array_mut().unwrap();
            c.extend(std::iter::repeat_n(serde_json::json!([0]), 300_000));
        },
        "1 to 40 (the horizon)",
    );
    refused_after(
        &out,
        "another run's seed",
        |v| v["seed"] = serde_json::json!(4),
        "`seed` is 4, the run's is 3",
    );
    refused_after(
        &out,
        "times running backwards",
        |v| v["times"][7] = serde_json::json!(-1.0),
        "`times` runs backwards at 7",
    );
    // the untouched folder still resumes
    let (code, err) = resume(&out);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn resume_refuses_gaps_huge_files_and_fifos() {
    let (_dir, out) = finished_run("gaps");
    let eps = out.join("episodes");
    // a gap: episode 1 renamed to 2
    std::fs::rename(eps.join("ep-001.json"), eps.join("ep-002.json")).unwrap();
    let (code, err) = resume(&out);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("without a gap")
            && err.contains("episode 1 is missing")
            && err.contains("ep-002.json"),
        "{err}"
    );
    std::fs::rename(eps.join("ep-002.json"), eps.join("ep-001.json")).unwrap();
    // a 2 GB file (sparse) is refused by its size, not read
    let big = eps.join("ep-002.json");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(2 << 30)
        .unwrap();
    let t0 = std::time::Instant::now();
    let (code, err) = resume(&out);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("ep-002.json is larger than"), "{err}");
    assert!(t0.elapsed() < std::time::Duration::from_secs(30));
    std::fs::remove_file(&big).unwrap();
    // a FIFO is refused at once, never waited on
    let s = std::process::Command::new("mkfifo")
        .arg(&big)
        .status()
        .unwrap();
    assert!(s.success());
    let (code, err) = resume(&out);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("ep-002.json is a FIFO"), "{err}");
    std::fs::remove_file(&big).unwrap();
    let (code, err) = resume(&out);
    assert_eq!(code, 0, "{err}");
}
