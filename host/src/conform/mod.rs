//! Conformance suites, one per WIT interface: run any component against the contract and
//! report each check by name, pass or fail, with the numbers behind it.

pub mod cases;
mod cost;
mod mc;
mod names;
mod plant;
mod plant_cases;
mod policy;
mod profile;
pub mod record;
mod same_bits;

use crate::bindings::types::{PluginError as WitError, Setting, SettingSpec, SettingValue};
use crate::plugin::{CallError, Cause, LoadError, PluginFile, Role, Runtime, Sandbox};
pub use cases::Cases;
use serde::Serialize;
use std::path::Path;
use std::sync::Arc;

/// One named check.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    pub name: String,
    pub passed: bool,
    /// What was measured (numbers), or why it failed — or why it could not run.
    pub detail: String,
    /// The check could not run (no case data fits the plugin): the role is not shown to
    /// conform, `passed` is false.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub not_run: bool,
}

/// The result of one suite on one component.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub plugin: String,
    pub path: String,
    pub hash: String,
    pub role: Role,
    pub checks: Vec<Check>,
}

impl Report {
    pub fn passed(&self) -> bool {
        !self.checks.is_empty() && self.checks.iter().all(|c| c.passed)
    }
    /// Checks that ran and failed.
    pub fn failures(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| !c.passed && !c.not_run)
    }
    /// Checks that could not run.
    pub fn not_run(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| c.not_run)
    }
    /// Human-readable table.
    pub fn render(&self) -> String {
        let mut s = format!("{} ({} plugin, {})\n", self.plugin, self.role, self.path);
        let w = self.checks.iter().map(|c| c.name.len()).max().unwrap_or(0);
        for c in &self.checks {
            s += &format!(
                "  {}  {:w$}  {}\n",
                if c.not_run {
                    "SKIP"
                } else if c.passed {
                    "PASS"
                } else {
                    "FAIL"
                },
                c.name,
                c.detail
            );
        }
        let failed = self.failures().count();
        let skipped = self.not_run().count();
        s += &format!(
            "  {} checks, {} failed{}: {}\n",
            self.checks.len(),
            failed,
            if skipped > 0 {
                format!(", {skipped} not run")
            } else {
                String::new()
            },
            if failed > 0 {
                "DOES NOT CONFORM"
            } else if skipped > 0 {
                "NOT SHOWN TO CONFORM (give case data that fits, see SKIP above)"
            } else {
                "conforms"
            }
        );
        s
    }
}

/// Collects checks; a check is a closure returning Ok(numbers) or Err(reason).
pub(crate) struct Suite {
    pub checks: Vec<Check>,
}

impl Suite {
    pub fn new() -> Self {
        Suite { checks: Vec::new() }
    }
    pub fn check(&mut self, name: &str, f: impl FnOnce() -> Result<String, String>) -> bool {
        let (passed, detail) = match f() {
            Ok(d) => (true, d),
            Err(d) => (false, d),
        };
        self.checks.push(Check {
            name: name.to_string(),
            passed,
            detail: crate::settings::redact(&detail),
            not_run: false,
        });
        passed
    }

    /// Record a check that could not run, and why.
    pub fn not_run(&mut self, name: &str, why: String) {
        self.checks.push(Check {
            name: name.to_string(),
            passed: false,
            detail: crate::settings::redact(&why),
            not_run: true,
        });
    }
}

/// Run the suite of every role `path` exports (or only `role`). A plant plugin `plant` (if
/// given) supplies the context policies and costs are bound to.
pub fn run(
    rt: &Arc<Runtime>,
    path: &Path,
    role: Option<Role>,
    cases: &Cases,
    sandbox: &Sandbox,
    plant: Option<&Path>,
) -> Result<Vec<Report>, LoadError> {
    let file = rt.load(path)?;
    let roles: Vec<Role> = match role {
        Some(r) => {
            file.expect_role(r)?;
            vec![r]
        }
        None => file.roles.clone(),
    };
    let context = match plant {
        Some(p) => Some(plant::context_from_plant(rt, &rt.load(p)?, sandbox)?),
        None => None,
    };
    let mut reports = Vec::new();
    for r in roles {
        let checks = match r {
            Role::Plant => plant::suite(rt, &file, cases, sandbox),
            Role::Policy => policy::suite(rt, &file, cases, sandbox, context.as_ref()),
            Role::Cost => cost::suite(rt, &file, cases, sandbox, context.as_ref()),
            Role::Profile => profile::suite(rt, &file, cases, sandbox),
        };
        let checks = match checks {
            Ok(c) => c,
            // a description the host refuses (or a `describe` that fails) is the role's first
            // failed check, not an error of the command
            Err(e @ (LoadError::Describe { .. } | LoadError::BadDescription { .. })) => {
                let mut s = Suite::new();
                s.check("describe.valid", || Err(e.to_string()));
                s.checks
            }
            Err(e) => return Err(e),
        };
        reports.push(report(&file, r, checks));
    }
    Ok(reports)
}

fn report(file: &PluginFile, role: Role, checks: Vec<Check>) -> Report {
    Report {
        plugin: file.name.clone(),
        path: file.path.display().to_string(),
        hash: file.hash.clone(),
        role,
        checks,
    }
}

/// The states tried for invalid outputs: the corners of the box around `a` and `b` widened by
/// max(1, |b − a|) per entry (for up to 8 entries), its centre, then `random` uniform draws in it.
/// Returns the states and a description of the grid for the report.
pub(crate) fn state_grid(
    a: &[f64],
    b: &[f64],
    random: usize,
    seed: u64,
) -> (Vec<Vec<f64>>, String) {
    let d = a.len();
    let (lo, hi): (Vec<f64>, Vec<f64>) = (0..d)
        .map(|k| {
            let w = (b[k] - a[k]).abs().max(1.0);
            (a[k].min(b[k]) - w, a[k].max(b[k]) + w)
        })
        .unzip();
    let mut out = Vec::new();
    if d <= 8 {
        for mask in 0..(1usize << d) {
            out.push(
                (0..d)
                    .map(|k| if mask >> k & 1 == 1 { hi[k] } else { lo[k] })
                    .collect(),
            );
        }
    }
    out.push((0..d).map(|k| 0.5 * (lo[k] + hi[k])).collect());
    let mut rng = pilco_gauss::rng::Rng::new(seed);
    for _ in 0..random {
        out.push((0..d).map(|k| rng.range(lo[k], hi[k])).collect());
    }
    let desc = format!(
        "{} states: {}the centre and {random} random draws of the box [{}]",
        out.len(),
        if d <= 8 { "the corners, " } else { "" },
        (0..d)
            .map(|k| format!("{:.3}..{:.3}", lo[k], hi[k]))
            .collect::<Vec<_>>()
            .join(", ")
    );
    (out, desc)
}

/// A value of the wrong kind for a setting with this default (to provoke `invalid-setting`).
pub(crate) fn wrong_kind(spec: &SettingSpec) -> SettingValue {
    match spec.default {
        SettingValue::Text(_) => SettingValue::Numbers(vec![1.0, 2.0]),
        _ => SettingValue::Text("definitely-not-valid".into()),
    }
}

/// Checks shared by every role's `configure`: unknown keys and wrongly typed values are
/// refused with a `plugin-error` naming the key, and every declared default is accepted.
pub(crate) fn settings_checks(
    suite: &mut Suite,
    specs: &[SettingSpec],
    mut configure: impl FnMut(&[Setting]) -> Result<(), CallError>,
) {
    suite.check("configure.defaults-accepted", || {
        let all: Vec<Setting> = specs
            .iter()
            .map(|s| Setting {
                key: s.key.clone(),
                value: s.default.clone(),
            })
            .collect();
        configure(&all)
            .map(|_| format!("{} declared settings set to their defaults", all.len()))
            .map_err(|e| e.to_string())
    });
    suite.check("configure.unknown-key", || {
        let key = "no-such-setting-for-conformance";
        match configure(&[Setting {
            key: key.into(),
            value: SettingValue::Number(1.0),
        }]) {
            Err(CallError {
                cause: Cause::Guest(WitError::UnknownSetting(k)),
                ..
            }) if k.contains(key) => Ok(format!("refused: unknown-setting({k})")),
            Err(e) => Err(format!("expected unknown-setting naming `{key}`, got: {e}")),
            Ok(()) => Err(format!("accepted the unknown key `{key}`")),
        }
    });
    suite.check("configure.bad-value", || {
        let mut n = 0;
        for spec in specs {
            let bad = wrong_kind(spec);
            match configure(&[Setting {
                key: spec.key.clone(),
                value: bad.clone(),
            }]) {
                Err(CallError {
                    cause: Cause::Guest(WitError::InvalidSetting(p)),
                    ..
                }) if p.key == spec.key => n += 1,
                Err(e) => {
                    return Err(format!(
                        "`{}` = {bad:?}: expected invalid-setting naming the key, got: {e}",
                        spec.key
                    ));
                }
                Ok(()) => {
                    return Err(format!(
                        "`{}` accepted a value of the wrong kind ({bad:?})",
                        spec.key
                    ));
                }
            }
        }
        Ok(format!(
            "{n} settings each refused a wrongly typed value with invalid-setting"
        ))
    });
    // Leave the plugin configured with its defaults.
    let _ = configure(&[]);
}

/// The case data's settings for a role's behavioural checks; a check `configure.case-settings`
/// records them (or why they cannot be used).
pub(crate) fn case_settings(suite: &mut Suite, table: &toml::Table) -> Option<Vec<Setting>> {
    if table.is_empty() {
        return Some(Vec::new());
    }
    match crate::settings::from_table(table) {
        Ok(v) => {
            let keys: Vec<&str> = v.iter().map(|s| s.key.as_str()).collect();
            suite.check("configure.case-settings", || {
                Ok(format!(
                    "behavioural checks run with the case data's settings {keys:?}"
                ))
            });
            Some(v)
        }
        Err(e) => {
            suite.check("configure.case-settings", || {
                Err(format!("the case data's settings: {e}"))
            });
            None
        }
    }
}

/// "got a guest error (not a trap)" checks: Ok(description) when `r` is a plugin-error.
pub(crate) fn expect_guest_error<T>(r: Result<T, CallError>, want: &str) -> Result<String, String> {
    match r {
        Err(CallError {
            cause: Cause::Guest(e),
            ..
        }) => Ok(format!(
            "refused with {}",
            crate::plugin::error::describe_guest_error(&e)
        )),
        Err(e) => Err(format!("expected a plugin-error for {want}, got: {e}")),
        Ok(_) => Err(format!("accepted {want}")),
    }
}
