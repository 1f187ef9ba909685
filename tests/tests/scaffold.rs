//! A third-party author's path: `pilco-host new` makes a crate for each role that builds for
//! wasm32-wasip2 outside this workspace, passes `conform` as generated, and passes its native
//! tests (the policy's and the cost's run the SDK's finite-difference and Monte Carlo checks);
//! and the SDK packages on its own (`cargo package`, WIT inside) and a plugin builds against the
//! packaged crates.

use pilco_tests::{ROOT, run_host, scratch_dir};
use std::path::{Path, PathBuf};
use std::process::Command;

fn cargo() -> Command {
    Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
}

/// One target folder for every crate built here (they share their dependencies).
fn target() -> PathBuf {
    Path::new(pilco_tests::PLUGIN_DIR)
        .parent()
        .unwrap()
        .join("test-scratch")
        .join("scaffold-target")
}

fn ok(cmd: &mut Command, what: &str) {
    let out = cmd.output().unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(
        out.status.success(),
        "{what} failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Build the crate in `dir` for wasm32-wasip2 (with this workspace's lock file, so that the
/// dependency versions are the tested ones) and return its component.
fn build(dir: &Path, krate: &str) -> PathBuf {
    std::fs::copy(Path::new(ROOT).join("Cargo.lock"), dir.join("Cargo.lock")).unwrap();
    ok(
        cargo()
            .current_dir(dir)
            .env("CARGO_TARGET_DIR", target())
            .args(["build", "-q", "--release", "--target", "wasm32-wasip2"]),
        &format!("building {}", dir.display()),
    );
    target().join(format!("wasm32-wasip2/release/{krate}.wasm"))
}

fn conforms(wasm: &Path) {
    let (code, out, err) = run_host(&["conform", wasm.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("0 failed: conforms"), "{out}");
}

#[test]
fn every_role_scaffolds_builds_conforms_and_tests() {
    let base = scratch_dir("scaffold");
    let mut built = Vec::new();
    for role in ["plant", "policy", "cost", "profile"] {
        let name = format!("third-party-{role}");
        let dir = base.join(&name);
        let (code, out, err) = run_host(&["new", role, &name, "--dir", dir.to_str().unwrap()]);
        assert_eq!(code, 0, "{err}");
        assert!(
            out.contains("cargo build --release --target wasm32-wasip2"),
            "{out}"
        );
        for f in ["Cargo.toml", "README.md", "src/lib.rs"] {
            assert!(dir.join(f).is_file(), "{f}");
        }
        if role == "plant" {
            // the newcomer's edit: another default target
            let src = dir.join("src/lib.rs");
            let text = std::fs::read_to_string(&src).unwrap();
            let edited = text.replace(
                "settings::number(\"target\", 1.0,",
                "settings::number(\"target\", 0.5,",
            );
            assert_ne!(text, edited, "the plant template's target setting moved");
            let edited = edited.replace("target: 1.0", "target: 0.5");
            std::fs::write(&src, edited).unwrap();
        }
        let wasm = build(&dir, &name.replace('-', "_"));
        conforms(&wasm);
        built.push((role, wasm));
        ok(
            cargo()
                .current_dir(&dir)
                .env("CARGO_TARGET_DIR", target())
                .args(["test", "-q", "--release"]),
            &format!("the native tests of the {role} scaffold"),
        );
    }
    // ... and learns with the scaffolded plant and cost
    let wasm = |r: &str| built.iter().find(|(role, _)| *role == r).unwrap().1.clone();
    let out = base.join("learn");
    let (code, o, err) = run_host(&[
        "run",
        "--plant",
        wasm("plant").to_str().unwrap(),
        "--cost",
        wasm("cost").to_str().unwrap(),
        "--episodes",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{o}{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        summary["target_region"]["target"][0], 0.5,
        "the edit did not take"
    );
    assert!(
        pilco_tests::a_learned_episode_reached(&summary),
        "no learned episode reached the scaffold's target: {o}"
    );
    // a second time into the same folder is refused
    let (code, _, err) = run_host(&[
        "new",
        "plant",
        "x",
        "--dir",
        base.join("third-party-plant").to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("exists already"), "{err}");
    let (code, _, err) = run_host(&["new", "plant", "9lives"]);
    assert_eq!(code, 1);
    assert!(err.contains("must start with a letter"), "{err}");
}

#[test]
fn the_packaged_sdk_builds_a_plugin_outside_the_workspace() {
    let base = scratch_dir("package");
    let pkg_target = base.join("package-target");
    ok(
        cargo().current_dir(ROOT).args([
            "package",
            "-q",
            "-p",
            "pilco-gauss",
            "-p",
            "pilco-sdk",
            "--allow-dirty",
            "--no-verify",
            "--target-dir",
            pkg_target.to_str().unwrap(),
        ]),
        "cargo package -p pilco-gauss -p pilco-sdk",
    );
    let unpacked = base.join("crates");
    std::fs::create_dir_all(&unpacked).unwrap();
    for c in ["pilco-gauss", "pilco-sdk"] {
        let file = pkg_target.join(format!("package/{c}-0.1.0.crate"));
        ok(
            Command::new("tar").args([
                "xzf",
                file.to_str().unwrap(),
                "-C",
                unpacked.to_str().unwrap(),
            ]),
            &format!("unpacking {}", file.display()),
        );
    }
    let sdk = unpacked.join("pilco-sdk-0.1.0");
    // the WIT travels inside the package
    assert!(sdk.join("wit/plant.wit").is_file());
    let dir = base.join("outside");
    let (code, _, err) = run_host(&[
        "new",
        "plant",
        "outside-plant",
        "--dir",
        dir.to_str().unwrap(),
        "--sdk",
        sdk.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    // the packaged SDK depends on pilco-gauss by version: `new` points it at the unpacked
    // crate beside it, and the crate builds as written
    let text = std::fs::read_to_string(dir.join("Cargo.toml")).unwrap();
    assert!(
        text.contains("[patch.crates-io]") && text.contains("pilco-gauss-0.1.0"),
        "{text}"
    );
    conforms(&build(&dir, "outside_plant"));
    // without the unpacked pilco-gauss beside it, `new` says what to do
    let lone = base.join("lone");
    std::fs::create_dir_all(&lone).unwrap();
    let moved = lone.join("pilco-sdk-0.1.0");
    std::fs::rename(&sdk, &moved).unwrap();
    let (code, _, err) = run_host(&[
        "new",
        "plant",
        "lone-plant",
        "--dir",
        base.join("lone-plant").to_str().unwrap(),
        "--sdk",
        moved.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(
        err.contains("unpack pilco-gauss-0.1.0.crate beside it"),
        "{err}"
    );
}

#[test]
fn the_sdk_carries_the_contract_unchanged() {
    let (root, sdk) = (Path::new(ROOT).join("wit"), Path::new(ROOT).join("sdk/wit"));
    let mut files: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n.to_string_lossy().ends_with(".wit"))
        .collect();
    files.sort();
    assert!(files.len() >= 6);
    for f in files {
        assert_eq!(
            std::fs::read(root.join(&f)).unwrap(),
            std::fs::read(sdk.join(&f)).unwrap_or_default(),
            "sdk/wit/{} differs from wit/{0}: copy it (cp wit/*.wit sdk/wit/)",
            f.to_string_lossy()
        );
    }
}
