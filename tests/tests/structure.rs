//! The codebase's structure: no import circles between the modules of any crate, nor between
//! the host's top-level parts (`tools/module_cycles.py` over the `use` lines and paths; a
//! module naming its parent or its own children is not a circle). Skipped, saying so, where
//! there is no `python3`.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longest the checker may take (it reads a few hundred files in well under a second).
const LIMIT: Duration = Duration::from_secs(120);

fn cycles(args: &[&str]) -> Option<(bool, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut child = match Command::new("python3")
        .arg(root.join("tools/module_cycles.py"))
        .args(args)
        .current_dir(&root)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
    {
        Ok(c) => c,
        Err(e) => {
            eprintln!("structure: skipped, python3 cannot run here ({e})");
            return None;
        }
    };
    // read both pipes beside the wait, so that a full pipe cannot stall the checker
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = r.read_to_string(&mut s);
            s
        })
    };
    let out = drain(Box::new(child.stdout.take().expect("piped")));
    let err = drain(Box::new(child.stderr.take().expect("piped")));
    let t0 = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().expect("waiting for python3") {
            break st;
        }
        if t0.elapsed() > LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "tools/module_cycles.py took more than {} s",
                LIMIT.as_secs()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let text = out.join().unwrap_or_default() + &err.join().unwrap_or_default();
    Some((status.success(), text))
}

#[test]
fn no_module_imports_another_that_imports_it() {
    let crates = [
        "gauss/src",
        "core/src",
        "host/src",
        "sdk/src",
        "files/src",
        "alphabot/daemon/src",
        "alphabot/protocol/src",
        "xtask/src",
        "tests/src",
    ];
    if let Some((ok, text)) = cycles(&crates) {
        assert!(ok, "import circles:\n{text}");
        assert!(text.contains("host/src: "), "{text}");
    }
    if let Some((ok, text)) = cycles(&["host/src", "--level", "folder"]) {
        assert!(ok, "circles between the host's parts:\n{text}");
    }
}

/// The checker finds a circle when there is one (so that the test above can fail).
#[test]
fn the_checker_sees_a_circle() {
    let dir = std::env::temp_dir().join(format!("pilco-structure-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("lib.rs"), "mod a;\nmod b;\n").unwrap();
    std::fs::write(dir.join("a.rs"), "use crate::b::B;\npub struct A;\n").unwrap();
    std::fs::write(dir.join("b.rs"), "pub struct B(crate::a::A);\n").unwrap();
    let r = cycles(&[dir.to_str().unwrap()]);
    std::fs::remove_dir_all(&dir).ok();
    if let Some((ok, text)) = r {
        assert!(
            !ok && text.contains("a -> b") && text.contains("b -> a"),
            "{text}"
        );
    }
}
