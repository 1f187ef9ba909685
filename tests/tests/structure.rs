//! The codebase's structure: no import circles between the modules of any crate, nor between
//! the host's top-level parts (`tools/module_cycles.py` over the `use` lines and paths; a
//! module naming its parent or its own children is not a circle). Skipped, saying so, where
//! there is no `python3`.

use std::path::Path;
use std::process::Command;

fn cycles(args: &[&str]) -> Option<(bool, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = match Command::new("python3")
        .arg(root.join("tools/module_cycles.py"))
        .args(args)
        .current_dir(&root)
        .output()
    {
        Ok(o) => o,
        Err(e) => {
            eprintln!("structure: skipped, python3 cannot run here ({e})");
            return None;
        }
    };
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    Some((out.status.success(), text))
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
