//! `pilco-host new plant|policy|cost|profile NAME`: a plugin crate that builds for
//! wasm32-wasip2, passes `conform` as generated, and has native tests (the policy and the cost:
//! the SDK's finite-difference and Monte Carlo checks). With `--lang python`, a plant or a cost
//! in Python instead: `app.py` on the Python SDK (`sdk-python/`), a copy of the contract in
//! `wit/`, and `build.sh`, which runs componentize-py.

use crate::plugin::Role;
use anyhow::{Context, Result, bail};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct NewArgs {
    /// The role: plant, policy, cost or profile.
    #[arg(value_parser = super::conform::parse_role)]
    pub role: Role,
    /// The plugin's name (letters, digits, `-` and `_`; the crate and the .wasm file take it
    /// with `-` as `_`).
    pub name: String,
    /// Where to create the crate (default: ./NAME). It must not exist yet.
    #[arg(long)]
    pub dir: Option<PathBuf>,
    /// The pilco-sdk crate to depend on, by path (default: the SDK of the checkout this
    /// pilco-host was built from; see docs/plugin-guide.md for a packaged SDK).
    /// With `--lang python`: the Python SDK's `src` folder (default: the checkout's
    /// `sdk-python/src`).
    #[arg(long)]
    pub sdk: Option<PathBuf>,
    /// The plugin's language: rust (a crate) or python (an `app.py` built with componentize-py;
    /// plants and costs).
    #[arg(long, value_enum, default_value_t = Lang::Rust)]
    pub lang: Lang,
}

/// A plugin's source language.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lang {
    Rust,
    Python,
}

/// The componentize-py version the Python scaffold is tested with (as `xtask/src/python.rs`).
pub const COMPONENTIZE_PY: &str = "0.25.1";

const CARGO: &str = include_str!("templates/Cargo.toml.in");
const README: &str = include_str!("templates/README.md.in");

fn source(role: Role) -> &'static str {
    match role {
        Role::Plant => include_str!("templates/plant.rs"),
        Role::Policy => include_str!("templates/policy.rs"),
        Role::Cost => include_str!("templates/cost.rs"),
        Role::Profile => include_str!("templates/profile.rs"),
    }
}

pub fn run(a: NewArgs) -> Result<i32> {
    let ok = !a.name.is_empty()
        && a.name.len() <= 64
        && a.name.starts_with(|c: char| c.is_ascii_alphabetic())
        && a.name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if !ok {
        bail!(
            "the plugin name `{}` must start with a letter and hold only letters, digits, `-` and `_` (at most 64)",
            crate::plugin::pipe::sanitize(&a.name, 80)
        );
    }
    let krate = a.name.replace('-', "_");
    let dir = a.dir.clone().unwrap_or_else(|| PathBuf::from(&a.name));
    if dir.exists() {
        bail!("{} exists already; choose another --dir", dir.display());
    }
    if a.lang == Lang::Python {
        return python(&a, &krate, &dir);
    }
    let sdk = find_sdk(
        a.sdk.as_deref(),
        concat!(env!("CARGO_MANIFEST_DIR"), "/../sdk"),
        "the SDK",
        "a pilco-sdk crate",
        "Cargo.toml",
    )?;
    let sdk_dep = format!("{{ path = {:?} }}", sdk.display().to_string());
    let patch = gauss_patch(&sdk)?;
    let fill = |t: &str| {
        t.replace("{{name}}", &a.name)
            .replace("{{crate}}", &krate)
            .replace("{{role}}", a.role.interface())
            .replace("{{sdk_dependency}}", &sdk_dep)
            .replace(
                "{{tests_note}}",
                match a.role {
                    Role::Policy | Role::Cost => {
                        ": its Jacobians against finite differences, its moments against Monte Carlo"
                    }
                    Role::Plant => ": an episode repeats for its seed",
                    Role::Profile => ": the distance is kept",
                },
            )
            .replace(
                "{{run_line}}",
                &match a.role {
                    Role::Plant => format!(
                        "pilco-host run --plant target/wasm32-wasip2/release/{krate}.wasm   # learn on it"
                    ),
                    Role::Policy => format!(
                        "pilco-host run --plant PLANT.wasm --policy target/wasm32-wasip2/release/{krate}.wasm"
                    ),
                    Role::Cost => format!(
                        "pilco-host run --plant PLANT.wasm --cost target/wasm32-wasip2/release/{krate}.wasm"
                    ),
                    Role::Profile => format!(
                        "pilco-host profile --optimum --rescaler target/wasm32-wasip2/release/{krate}.wasm --request stretch=2"
                    ),
                },
            )
    };
    std::fs::create_dir_all(dir.join("src"))
        .with_context(|| format!("creating {}", dir.display()))?;
    for (file, text) in [
        ("Cargo.toml", fill(CARGO) + &patch),
        ("README.md", fill(README)),
        ("src/lib.rs", fill(source(a.role))),
    ] {
        std::fs::write(dir.join(file), text)
            .with_context(|| format!("writing {}", dir.join(file).display()))?;
    }
    println!(
        "created the {} plugin `{}` in {} (SDK: {}); next:\n  cd {}\n  cargo build --release --target wasm32-wasip2\n  pilco-host conform target/wasm32-wasip2/release/{krate}.wasm",
        a.role,
        a.name,
        dir.display(),
        sdk.display(),
        dir.display()
    );
    Ok(0)
}

const PY_README: &str = include_str!("templates/python/README.md.in");
const PY_COST: &str = include_str!("../../../plugins/python/saturating_cost/app.py");
const PY_BUILD: &str = include_str!("templates/python/build.sh.in");
const WIT: [(&str, &str); 7] = [
    ("types.wit", include_str!("../../../wit/types.wit")),
    ("plant.wit", include_str!("../../../wit/plant.wit")),
    ("cost.wit", include_str!("../../../wit/cost.wit")),
    ("policy.wit", include_str!("../../../wit/policy.wit")),
    ("profile.wit", include_str!("../../../wit/profile.wit")),
    ("kernels.wit", include_str!("../../../wit/kernels.wit")),
    ("worlds.wit", include_str!("../../../wit/worlds.wit")),
];

/// `new plant|cost NAME --lang python`: app.py, build.sh, README.md and the contract in wit/.
fn python(a: &NewArgs, krate: &str, dir: &std::path::Path) -> Result<i32> {
    let (world, source) = match a.role {
        Role::Plant => ("plant-plugin", include_str!("templates/python/plant.py")),
        // the shipped Python cost, renamed
        Role::Cost => ("cost-plugin", PY_COST),
        Role::Policy | Role::Profile => bail!(
            "a {} plugin cannot be written in Python yet: the Python SDK covers plants and costs (write it in Rust: drop --lang python)",
            a.role
        ),
    };
    let sdk = find_sdk(
        a.sdk.as_deref(),
        concat!(env!("CARGO_MANIFEST_DIR"), "/../sdk-python/src"),
        "the Python SDK",
        "the Python SDK's src folder (the one that holds `pilco_sdk`)",
        "pilco_sdk/__init__.py",
    )?;
    let run_line = match a.role {
        Role::Cost => format!("pilco-host run --plant PLANT.wasm --cost {krate}.wasm"),
        _ => format!("pilco-host run --plant {krate}.wasm   # learn on it"),
    };
    let fill = |t: &str| {
        t.replace("saturating-cost-py", "{{name}}")
            .replace("saturating_cost_py", "{{crate}}")
            .replace("{{name}}", &a.name)
            .replace("{{crate}}", krate)
            .replace("{{role}}", a.role.interface())
            .replace("{{world}}", world)
            .replace("{{sdk}}", &sdk.display().to_string())
            .replace("{{componentize_py}}", COMPONENTIZE_PY)
            .replace("{{run_line}}", &run_line)
    };
    std::fs::create_dir_all(dir.join("wit"))
        .with_context(|| format!("creating {}", dir.display()))?;
    let mut files = vec![
        ("app.py".to_string(), fill(source)),
        ("README.md".to_string(), fill(PY_README)),
        ("build.sh".to_string(), fill(PY_BUILD)),
    ];
    files.extend(WIT.iter().map(|(f, t)| (format!("wit/{f}"), t.to_string())));
    for (file, text) in files {
        let path = dir.join(&file);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let build = dir.join("build.sh");
        std::fs::set_permissions(&build, std::fs::Permissions::from_mode(0o755))
            .with_context(|| format!("making {} executable", build.display()))?;
    }
    println!(
        "created the {} plugin `{}` in Python in {} (SDK: {}); next:\n  cd {}\n  ./build.sh      # needs componentize-py {COMPONENTIZE_PY} (pip install componentize-py=={COMPONENTIZE_PY})\n  pilco-host conform {krate}.wasm",
        a.role,
        a.name,
        dir.display(),
        sdk.display(),
        dir.display()
    );
    Ok(0)
}

/// A packaged SDK (`cargo package`, unpacked) depends on `pilco-gauss` by version, not by
/// path: the crate must then point that dependency at the unpacked `pilco-gauss-VERSION`
/// beside it (`[patch.crates-io]`, as the plugin guide describes). Empty for a checkout's SDK.
fn gauss_patch(sdk: &std::path::Path) -> Result<String> {
    let manifest = std::fs::read_to_string(sdk.join("Cargo.toml"))
        .with_context(|| format!("reading {}", sdk.join("Cargo.toml").display()))?;
    let parsed: toml::Table = toml::from_str(&manifest).with_context(|| {
        format!(
            "{} is not a Cargo manifest",
            sdk.join("Cargo.toml").display()
        )
    })?;
    let dep = parsed
        .get("dependencies")
        .and_then(|d| d.get("pilco-gauss"));
    let by_path = dep.is_some_and(|d| d.get("path").is_some() || d.get("workspace").is_some());
    if dep.is_none() || by_path {
        return Ok(String::new());
    }
    let version = dep
        .and_then(|d| d.get("version").and_then(|v| v.as_str()).or(d.as_str()))
        .unwrap_or("")
        .trim_start_matches(['=', '^', '~'])
        .to_string();
    let parent = sdk.parent().unwrap_or(sdk);
    let gauss = parent.join(format!("pilco-gauss-{version}"));
    if !gauss.join("Cargo.toml").is_file() {
        bail!(
            "the SDK at {} is a packaged crate that depends on pilco-gauss {version} by version; unpack pilco-gauss-{version}.crate beside it (expected {}), see docs/plugin-guide.md §1",
            sdk.display(),
            gauss.display()
        );
    }
    Ok(format!(
        "\n# The packaged SDK's own dependency, from the unpacked crate beside it.\n[patch.crates-io]\npilco-gauss = {{ path = {:?} }}\n",
        gauss.display().to_string()
    ))
}

/// The SDK folder: `given` (`--sdk`) or the one beside this host's source (`default`), which must
/// hold `marker`; the errors say which SDK (`what`) and what `--sdk` must name (`kind`).
fn find_sdk(
    given: Option<&std::path::Path>,
    default: &str,
    what: &str,
    kind: &str,
    marker: &str,
) -> Result<PathBuf> {
    let sdk = given.map_or_else(|| PathBuf::from(default), |p| p.to_path_buf());
    let sdk = std::fs::canonicalize(&sdk).with_context(|| {
        format!(
            "{what} at {} cannot be found (give --sdk PATH to {kind})",
            sdk.display()
        )
    })?;
    if !sdk.join(marker).is_file() {
        bail!("{} holds no {marker}: not {kind}", sdk.display());
    }
    Ok(sdk)
}
