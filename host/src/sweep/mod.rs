//! `pilco-host sweep`: the same study over seeds and configuration variants, each run its own
//! run folder, then one table of per-episode results and the fractions of runs that meet a
//! stated bar. A sweep folder holds `configs/<label>.toml` (each run's configuration),
//! `runs/<label>/` (its run folder), `logs/<label>.log`, `results.csv`, `results.json` and
//! `settle.svg`/`.png`. Running the same sweep again skips finished runs and resumes
//! interrupted ones, so it also collects runs executed elsewhere (`--print-commands`).

pub mod exec;
pub mod figure;
pub mod table;

use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

/// Largest number of runs one sweep may plan.
pub const MAX_RUNS: usize = 10_000;

/// One `--set KEY=V1,V2,...`: a dotted key of the run configuration and the values to try.
#[derive(Clone, Debug, PartialEq)]
pub struct Variation {
    pub key: String,
    pub values: Vec<toml::Value>,
}

/// One run of the sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    /// Folder-safe name, e.g. `plant.mass=0.48-seed-03`.
    pub label: String,
    pub seed: u64,
    /// The values of the variations for this run, in `--set` order.
    pub set: Vec<(String, toml::Value)>,
}

/// Parse `--seeds`: `1..20` (inclusive), `1,3,5`, or a mix (`1..5,9`).
pub fn parse_seeds(spec: &str) -> Result<Vec<u64>> {
    let mut out = Vec::new();
    for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let num = |s: &str| -> Result<u64> {
            s.trim().parse().map_err(|_| {
                anyhow::anyhow!("--seeds `{spec}`: `{s}` is not a seed (a whole number >= 0)")
            })
        };
        match part.split_once("..") {
            Some((a, b)) => {
                let (a, b) = (num(a)?, num(b.trim_start_matches('='))?);
                if b < a {
                    bail!("--seeds `{spec}`: the range {a}..{b} is empty");
                }
                if b - a >= (MAX_RUNS - out.len()) as u64 {
                    bail!("--seeds `{spec}`: more than {MAX_RUNS} seeds");
                }
                out.extend(a..=b);
            }
            None => out.push(num(part)?),
        }
        if out.len() > MAX_RUNS {
            bail!("--seeds `{spec}`: more than {MAX_RUNS} seeds");
        }
    }
    if out.is_empty() {
        bail!("--seeds `{spec}` names no seed");
    }
    let mut seen = std::collections::BTreeSet::new();
    if let Some(d) = out.iter().find(|s| !seen.insert(**s)) {
        bail!("--seeds `{spec}` names seed {d} twice");
    }
    Ok(out)
}

/// A value as TOML: a number, boolean, array or quoted string as written, else a bare word as
/// a string (`--set policy.parametrization=pseudo-targets`).
fn parse_value(text: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {text}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(text.into())),
        Err(_) => toml::Value::String(text.into()),
    }
}

/// Split on commas outside brackets and quotes (`[1, 2],[3, 4]` is two values).
fn split_values(text: &str) -> Vec<String> {
    let (mut out, mut cur, mut depth, mut quote) = (Vec::new(), String::new(), 0i32, false);
    for ch in text.chars() {
        match ch {
            '"' => quote = !quote,
            '[' | '{' if !quote => depth += 1,
            ']' | '}' if !quote => depth -= 1,
            ',' if !quote && depth == 0 => {
                out.push(std::mem::take(&mut cur));
                continue;
            }
            _ => {}
        }
        cur.push(ch);
    }
    out.push(cur);
    out.into_iter().map(|s| s.trim().to_string()).collect()
}

/// Parse `--set KEY=V1,V2,...`.
pub fn parse_set(arg: &str) -> Result<Variation> {
    let Some((key, values)) = arg.split_once('=') else {
        bail!("--set `{arg}`: expected KEY=VALUE[,VALUE...], e.g. plant.mass=0.48,0.52");
    };
    let key = key.trim();
    if key.is_empty()
        || key.split('.').any(|p| {
            p.is_empty()
                || !p
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        })
    {
        bail!("--set `{arg}`: `{key}` is not a dotted configuration key like plant.mass");
    }
    let values: Vec<toml::Value> = split_values(values)
        .iter()
        .filter(|v| !v.is_empty())
        .map(|v| parse_value(v))
        .collect();
    if values.is_empty() {
        bail!("--set `{arg}`: no value given");
    }
    Ok(Variation {
        key: key.into(),
        values,
    })
}

/// A value as it appears in a label: numbers and words as written, anything else compacted.
fn label_value(v: &toml::Value) -> String {
    let s = match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_' | '+') {
                c
            } else {
                '_'
            }
        })
        .take(40)
        .collect()
}

/// Every combination of the variations, for every seed (variations outer, seeds inner).
pub fn plan(seeds: &[u64], sets: &[Variation]) -> Result<Vec<Run>> {
    let mut combos: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
    for v in sets {
        let mut next = Vec::new();
        for c in &combos {
            for x in &v.values {
                let mut c = c.clone();
                c.push((v.key.clone(), x.clone()));
                next.push(c);
            }
        }
        combos = next;
        if combos.len().saturating_mul(seeds.len()) > MAX_RUNS {
            bail!("the sweep would have more than {MAX_RUNS} runs");
        }
    }
    if combos.len().saturating_mul(seeds.len()) > MAX_RUNS {
        bail!("the sweep would have more than {MAX_RUNS} runs");
    }
    let width = seeds
        .iter()
        .max()
        .map(|m| m.to_string().len())
        .unwrap_or(1)
        .max(2);
    let mut runs = Vec::new();
    for c in combos {
        for &seed in seeds {
            let mut label: Vec<String> = c
                .iter()
                .map(|(k, v)| format!("{k}={}", label_value(v)))
                .collect();
            label.push(format!("seed-{seed:0width$}"));
            runs.push(Run {
                label: label.join("-"),
                seed,
                set: c.clone(),
            });
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    if let Some(r) = runs.iter().find(|r| !seen.insert(r.label.clone())) {
        bail!(
            "two runs would share the folder name `{}`; give distinct values",
            r.label
        );
    }
    Ok(runs)
}

/// `base` with `key` (dotted) set to `value`; the key's tables are created as needed.
pub fn apply(base: &mut toml::Table, key: &str, value: &toml::Value) -> Result<()> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = base;
    for (i, p) in parts[..parts.len() - 1].iter().enumerate() {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(t) => t,
            _ => bail!(
                "--set {key}: `{}` is a value in the configuration, not a table",
                parts[..=i].join(".")
            ),
        };
    }
    t.insert(parts[parts.len() - 1].to_string(), value.clone());
    Ok(())
}

/// The run's configuration file text: `base` with the run's variations, checked by the study's
/// own parser (the error names the run and the key).
pub fn config_for(base: &toml::Table, run: &Run, episodes: Option<u32>) -> Result<String> {
    let mut t = base.clone();
    for (k, v) in &run.set {
        apply(&mut t, k, v)?;
    }
    t.insert("seed".into(), toml::Value::Integer(run.seed as i64));
    if let Some(e) = episodes {
        t.insert("learning-episodes".into(), toml::Value::Integer(e as i64));
    }
    let text = toml::to_string(&t)?;
    crate::study::StudyConfig::from_toml(&text, &format!("the configuration of run {}", run.label))
        .map_err(anyhow::Error::msg)?;
    Ok(text)
}

/// Folders of a sweep.
pub struct Layout {
    pub dir: PathBuf,
}

impl Layout {
    pub fn config(&self, r: &Run) -> PathBuf {
        self.dir.join("configs").join(format!("{}.toml", r.label))
    }
    pub fn run_dir(&self, r: &Run) -> PathBuf {
        self.dir.join("runs").join(&r.label)
    }
    pub fn log(&self, r: &Run) -> PathBuf {
        self.dir.join("logs").join(format!("{}.log", r.label))
    }
    pub fn create(dir: &Path) -> Result<Layout> {
        for sub in ["configs", "runs", "logs"] {
            std::fs::create_dir_all(dir.join(sub)).map_err(|e| {
                anyhow::anyhow!("creating the sweep folder {}: {e}", dir.join(sub).display())
            })?;
        }
        Ok(Layout {
            dir: dir.to_path_buf(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_sets_and_labels() {
        assert_eq!(parse_seeds("1..3,7").unwrap(), vec![1, 2, 3, 7]);
        assert_eq!(parse_seeds("5").unwrap(), vec![5]);
        for bad in ["", "3..1", "a", "1,1", "1..x"] {
            assert!(parse_seeds(bad).is_err(), "{bad}");
        }
        // the cap holds over several ranges and single seeds too
        let many = (0..20)
            .map(|k| format!("{}..{}", k * 1000, k * 1000 + 999))
            .collect::<Vec<_>>()
            .join(",");
        let e = parse_seeds(&many).unwrap_err().to_string();
        assert!(e.contains("more than 10000 seeds"), "{e}");
        assert_eq!(parse_seeds("0..9998,20000").unwrap().len(), MAX_RUNS);
        assert!(parse_seeds("0..9998,20000,20001").is_err());
        assert!(plan(&(0..10_001).collect::<Vec<_>>(), &[]).is_err());
        let v = parse_set("plant.mass=0.48,0.52").unwrap();
        assert_eq!(
            v.values,
            vec![toml::Value::Float(0.48), toml::Value::Float(0.52)]
        );
        let v = parse_set("plant.obs-std=[0.1, 0.2],[0.3, 0.4]").unwrap();
        assert_eq!(v.values.len(), 2);
        let v = parse_set("policy.parametrization=pseudo-targets").unwrap();
        assert_eq!(v.values, vec![toml::Value::String("pseudo-targets".into())]);
        for bad in [
            "plant.mass",
            "=1",
            "plant..mass=1",
            "plant mass=1",
            "plant.mass=",
        ] {
            assert!(parse_set(bad).is_err(), "{bad}");
        }
        let runs = plan(&[1, 2], &[parse_set("plant.mass=0.48,0.52").unwrap()]).unwrap();
        let labels: Vec<&str> = runs.iter().map(|r| r.label.as_str()).collect();
        assert_eq!(
            labels,
            [
                "plant.mass=0.48-seed-01",
                "plant.mass=0.48-seed-02",
                "plant.mass=0.52-seed-01",
                "plant.mass=0.52-seed-02"
            ]
        );
    }

    #[test]
    fn configs_apply_the_variation_and_are_checked() {
        let base: toml::Table = toml::from_str("[plant]\nfriction = 0.2\n").unwrap();
        let run = &plan(&[3], &[parse_set("plant.mass=0.5").unwrap()]).unwrap()[0];
        let text = config_for(&base, run, Some(2)).unwrap();
        let t: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(t["seed"].as_integer(), Some(3));
        assert_eq!(t["learning-episodes"].as_integer(), Some(2));
        assert_eq!(t["plant"]["mass"].as_float(), Some(0.5));
        assert_eq!(t["plant"]["friction"].as_float(), Some(0.2));
        let run = &plan(&[1], &[parse_set("learning.gamma=2.0").unwrap()]).unwrap()[0];
        let e = config_for(&base, run, None).unwrap_err().to_string();
        assert!(
            e.contains("learning.gamma") && e.contains("learning.gamma=2.0-seed-01"),
            "{e}"
        );
        let run = &plan(&[1], &[parse_set("seed.x=1").unwrap()]).unwrap()[0];
        let mut b: toml::Table = toml::from_str("seed = 4").unwrap();
        assert!(apply(&mut b, "seed.x", &toml::Value::Integer(1)).is_err());
        let _ = run;
    }
}
