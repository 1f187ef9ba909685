//! `pilco-host new plant|policy|cost|profile NAME`: a plugin crate that builds for
//! wasm32-wasip2, passes `conform` as generated, and has native tests (the policy and the cost:
//! the SDK's finite-difference and Monte Carlo checks).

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
    #[arg(long)]
    pub sdk: Option<PathBuf>,
}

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
    let sdk = match &a.sdk {
        Some(p) => p.clone(),
        None => PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../sdk")),
    };
    let sdk = std::fs::canonicalize(&sdk).with_context(|| {
        format!(
            "the SDK at {} cannot be found (give --sdk PATH to a pilco-sdk crate)",
            sdk.display()
        )
    })?;
    if !sdk.join("Cargo.toml").is_file() {
        bail!(
            "{} holds no Cargo.toml: not a pilco-sdk crate",
            sdk.display()
        );
    }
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
