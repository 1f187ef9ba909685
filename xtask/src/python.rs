//! Python plugins: `plugins/python/NAME/app.py`, built with componentize-py against `wit/` and
//! the Python SDK (`sdk-python/src`) into `<target-dir>/plugins/NAME_py.wasm`.
//!
//! componentize-py is looked up as `$COMPONENTIZE_PY`, then `componentize-py` on the PATH.
//! Without it the Python plugins are skipped with a message — unless `PILCO_REQUIRE_PYTHON=1`
//! (CI), which makes its absence an error. A build is redone only when an input changed (the
//! inputs' hash sits beside the component as `NAME_py.wasm.inputs`): componentize-py takes
//! ~10 s per plugin.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The componentize-py version the project is tested with (`.ci/run` installs it).
pub const COMPONENTIZE_PY: &str = "0.25.1";

/// The componentize-py executable, if there is one.
pub fn componentize_py() -> Result<Option<PathBuf>, String> {
    let exe = std::env::var_os("COMPONENTIZE_PY")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("componentize-py"));
    let found = Command::new(&exe)
        .arg("--version")
        .output()
        .ok()
        .filter(|o| o.status.success());
    match found {
        Some(o) => {
            let v = String::from_utf8_lossy(&o.stdout).trim().to_string();
            if !v.ends_with(COMPONENTIZE_PY) {
                eprintln!(
                    "xtask: {v} found; the project is tested with componentize-py {COMPONENTIZE_PY}"
                );
            }
            Ok(Some(exe))
        }
        None if required() => Err(format!(
            "componentize-py not found (set COMPONENTIZE_PY or put it on the PATH: pip install componentize-py=={COMPONENTIZE_PY}); PILCO_REQUIRE_PYTHON=1 makes this an error"
        )),
        None => {
            eprintln!(
                "xtask: componentize-py not found: the Python plugins are not built (pip install componentize-py=={COMPONENTIZE_PY}, or set COMPONENTIZE_PY)"
            );
            Ok(None)
        }
    }
}

/// Whether a missing Python tool chain is an error (`PILCO_REQUIRE_PYTHON=1`).
pub fn required() -> bool {
    std::env::var("PILCO_REQUIRE_PYTHON").is_ok_and(|v| v == "1")
}

/// The Python plugins' folders (those holding an `app.py`), sorted.
fn plugin_dirs(root: &Path) -> Result<Vec<PathBuf>, String> {
    let base = root.join("plugins").join("python");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&base)
        .map_err(|e| format!("listing {}: {e}", base.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("app.py").is_file())
        .collect();
    dirs.sort();
    Ok(dirs)
}

/// The world a Python plugin is built for: `cost-plugin` when its `app.py` binds `Cost`,
/// `plant-plugin` when it binds `Plant`.
fn world_of(dir: &Path) -> Result<&'static str, String> {
    let app = dir.join("app.py");
    let text =
        std::fs::read_to_string(&app).map_err(|e| format!("reading {}: {e}", app.display()))?;
    let binds = |name: &str| text.lines().any(|l| l.starts_with(&format!("{name} = ")));
    match (binds("Plant"), binds("Cost")) {
        (true, false) => Ok("plant-plugin"),
        (false, true) => Ok("cost-plugin"),
        _ => Err(format!(
            "{} must bind exactly one of `Plant = pilco_sdk.export_plant(...)` and `Cost = pilco_sdk.export_cost(...)` at the start of a line",
            app.display()
        )),
    }
}

/// The files a Python plugin is built from, sorted: its own folder's `.py` files, the SDK's,
/// and the contract.
fn inputs(root: &Path, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut files = Vec::new();
    for (folder, ext) in [
        (dir.to_path_buf(), "py"),
        (root.join("sdk-python/src/pilco_sdk"), "py"),
        (root.join("wit"), "wit"),
    ] {
        for e in
            std::fs::read_dir(&folder).map_err(|e| format!("listing {}: {e}", folder.display()))?
        {
            let p = e.map_err(|e| e.to_string())?.path();
            if p.extension().is_some_and(|x| x == ext) {
                files.push(p);
            }
        }
    }
    files.sort();
    Ok(files)
}

/// FNV-1a over the inputs' paths and bytes and the tool's version: enough to see a change.
fn fingerprint(root: &Path, files: &[PathBuf], tool: &str) -> Result<String, String> {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= *b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    eat(tool.as_bytes());
    for f in files {
        eat(f
            .strip_prefix(root)
            .unwrap_or(f)
            .to_string_lossy()
            .as_bytes());
        eat(&std::fs::read(f).map_err(|e| format!("reading {}: {e}", f.display()))?);
    }
    Ok(format!("{h:016x}"))
}

/// Build every Python plugin into `out` (skipped without componentize-py, see the module).
pub fn build(root: &Path, out: &Path) -> Result<usize, String> {
    let Some(exe) = componentize_py()? else {
        return Ok(0);
    };
    let version = Command::new(&exe)
        .arg("--version")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    let dirs = plugin_dirs(root)?;
    for dir in &dirs {
        let name = dir
            .file_name()
            .expect("a folder name")
            .to_string_lossy()
            .replace('-', "_");
        let wasm = out.join(format!("{name}_py.wasm"));
        let stamp = out.join(format!("{name}_py.wasm.inputs"));
        let print = fingerprint(root, &inputs(root, dir)?, &version)?;
        if wasm.is_file() && std::fs::read_to_string(&stamp).ok().as_deref() == Some(&print[..]) {
            continue;
        }
        let partial = out.join(format!("{name}_py.wasm.partial"));
        crate::run(
            Command::new(&exe)
                .current_dir(root)
                .args(["-d", "wit", "-w", world_of(dir)?, "componentize"])
                .arg("-p")
                .arg(root.join("sdk-python/src"))
                .arg("-p")
                .arg(dir)
                .arg("app")
                .arg("-o")
                .arg(&partial),
        )?;
        std::fs::rename(&partial, &wasm)
            .map_err(|e| format!("moving {}: {e}", partial.display()))?;
        std::fs::write(&stamp, print).map_err(|e| format!("writing {}: {e}", stamp.display()))?;
    }
    Ok(dirs.len())
}

/// The Python SDK's own unit tests, with CPython and bindings componentize-py generates into
/// `<target-dir>/python-bindings` (skipped without componentize-py, see the module).
pub fn test_sdk(root: &Path, target: &Path) -> Result<(), String> {
    let Some(exe) = componentize_py()? else {
        return Ok(());
    };
    for world in ["plant-plugin", "cost-plugin"] {
        let dir = target.join("python-bindings").join(world);
        let _ = std::fs::remove_dir_all(&dir);
        crate::run(
            Command::new(&exe)
                .current_dir(root)
                .args(["-d", "wit", "-w", world, "bindings"])
                .arg(&dir),
        )?;
    }
    // each world's bindings are a package `wit_world`: one CPython per world
    let python = std::env::var_os("PYTHON").unwrap_or_else(|| "python3".into());
    for (world, pattern) in [
        ("plant-plugin", "test_plant*.py"),
        ("cost-plugin", "test_cost*.py"),
    ] {
        crate::run(
            Command::new(&python)
                .current_dir(root.join("sdk-python"))
                .env(
                    "PILCO_PY_BINDINGS",
                    target.join("python-bindings").join(world),
                )
                .args(["-m", "unittest", "discover", "-s", "tests", "-p", pattern]),
        )?;
    }
    Ok(())
}
