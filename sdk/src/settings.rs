//! Typed settings: declaring them ([`spec`]), reading values ([`ValueExt`]), and the shared
//! validation every role's `configure` runs before a plugin sees a key ([`apply`]).

use crate::types::{PluginError, Setting, SettingProblem, SettingSpec, SettingValue};

/// Declare a setting that takes a real number.
pub fn number(key: &str, default: f64, unit: &str, doc: &str) -> SettingSpec {
    spec(key, SettingValue::Number(default), unit, doc)
}

/// Declare a setting that takes a whole number.
pub fn integer(key: &str, default: i64, doc: &str) -> SettingSpec {
    spec(key, SettingValue::Integer(default), "", doc)
}

/// Declare a boolean setting.
pub fn flag(key: &str, default: bool, doc: &str) -> SettingSpec {
    spec(key, SettingValue::Flag(default), "", doc)
}

/// Declare a text setting.
pub fn text(key: &str, default: &str, doc: &str) -> SettingSpec {
    spec(key, SettingValue::Text(default.to_string()), "", doc)
}

/// Declare a setting that takes a list of numbers.
pub fn numbers(key: &str, default: &[f64], unit: &str, doc: &str) -> SettingSpec {
    spec(key, SettingValue::Numbers(default.to_vec()), unit, doc)
}

/// Declare a setting with any default (observable: a change of it shows in the description or
/// the trajectories, which `conform` checks; see [`unobserved`]).
pub fn spec(key: &str, default: SettingValue, unit: &str, doc: &str) -> SettingSpec {
    SettingSpec {
        key: key.to_string(),
        default,
        unit: unit.to_string(),
        doc: doc.to_string(),
        observable: true,
    }
}

/// The same setting declared as one no description or trajectory shows (an address, a
/// timeout, a token): `conform` does not expect a change of it to change anything.
pub fn unobserved(mut spec: SettingSpec) -> SettingSpec {
    spec.observable = false;
    spec
}

/// Short name of a value's kind, for messages.
pub fn kind(v: &SettingValue) -> &'static str {
    match v {
        SettingValue::Number(_) => "a number",
        SettingValue::Integer(_) => "an integer",
        SettingValue::Flag(_) => "a boolean",
        SettingValue::Text(_) => "text",
        SettingValue::Numbers(_) => "a list of numbers",
    }
}

/// Readable rendering of a value, for messages.
pub fn show(v: &SettingValue) -> String {
    match v {
        SettingValue::Number(x) => format!("{x}"),
        SettingValue::Integer(x) => format!("{x}"),
        SettingValue::Flag(x) => format!("{x}"),
        SettingValue::Text(x) => format!("{x:?}"),
        SettingValue::Numbers(x) => format!("{x:?}"),
    }
}

/// Typed access to a setting value; errors say what was expected and what was given.
pub trait ValueExt {
    /// A real number (an integer is accepted too).
    fn number(&self) -> Result<f64, String>;
    /// A real number > 0.
    fn positive(&self) -> Result<f64, String>;
    /// A real number >= 0.
    fn non_negative(&self) -> Result<f64, String>;
    /// A whole number >= 0 that fits in u32.
    fn count(&self) -> Result<u32, String>;
    /// A whole number (any sign).
    fn integer(&self) -> Result<i64, String>;
    /// A boolean.
    fn flag(&self) -> Result<bool, String>;
    /// Text.
    fn text(&self) -> Result<String, String>;
    /// A list of finite numbers (a single number is a list of one).
    fn numbers(&self) -> Result<Vec<f64>, String>;
    /// A plant's sampling interval in seconds: a real number in (0, 1].
    fn sample_interval(&self) -> Result<f64, String> {
        let dt = self.positive()?;
        if dt > 1.0 {
            return Err(format!("must be in (0, 1], got {dt}"));
        }
        Ok(dt)
    }
    /// A plant's episode length in steps: a whole number in 1..=10000.
    fn horizon(&self) -> Result<u32, String> {
        let h = self.count()?;
        if !(1..=10_000).contains(&h) {
            return Err(format!("must be in 1..=10000, got {h}"));
        }
        Ok(h)
    }
}

impl ValueExt for SettingValue {
    fn number(&self) -> Result<f64, String> {
        let x = match self {
            SettingValue::Number(x) => *x,
            SettingValue::Integer(i) => *i as f64,
            other => {
                return Err(format!(
                    "expected a number, got {} ({})",
                    kind(other),
                    show(other)
                ));
            }
        };
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("expected a finite number, got {x}"))
        }
    }
    fn positive(&self) -> Result<f64, String> {
        let x = self.number()?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(format!("must be > 0, got {x}"))
        }
    }
    fn non_negative(&self) -> Result<f64, String> {
        let x = self.number()?;
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(format!("must be >= 0, got {x}"))
        }
    }
    fn count(&self) -> Result<u32, String> {
        let i = self.integer()?;
        u32::try_from(i)
            .map_err(|_| format!("must be a whole number from 0 to {}, got {i}", u32::MAX))
    }
    fn integer(&self) -> Result<i64, String> {
        match self {
            SettingValue::Integer(i) => Ok(*i),
            SettingValue::Number(x) if x.fract() == 0.0 && x.abs() < 9.0e15 => Ok(*x as i64),
            other => Err(format!(
                "expected a whole number, got {} ({})",
                kind(other),
                show(other)
            )),
        }
    }
    fn flag(&self) -> Result<bool, String> {
        match self {
            SettingValue::Flag(b) => Ok(*b),
            other => Err(format!(
                "expected true or false, got {} ({})",
                kind(other),
                show(other)
            )),
        }
    }
    fn text(&self) -> Result<String, String> {
        match self {
            SettingValue::Text(t) => Ok(t.clone()),
            other => Err(format!(
                "expected text, got {} ({})",
                kind(other),
                show(other)
            )),
        }
    }
    fn numbers(&self) -> Result<Vec<f64>, String> {
        let v = match self {
            SettingValue::Numbers(v) => v.clone(),
            SettingValue::Number(_) | SettingValue::Integer(_) => vec![self.number()?],
            other => {
                return Err(format!(
                    "expected a list of numbers, got {} ({})",
                    kind(other),
                    show(other)
                ));
            }
        };
        match v.iter().position(|x| !x.is_finite()) {
            Some(i) => Err(format!("entry {i} is not finite ({})", v[i])),
            None => Ok(v),
        }
    }
}

/// Check every setting against `specs` (unknown key → `unknown-setting`), then hand each to
/// `set`; a rejection becomes `invalid-setting` naming the key and the reason.
pub fn apply<F>(specs: &[SettingSpec], settings: &[Setting], mut set: F) -> Result<(), PluginError>
where
    F: FnMut(&str, &SettingValue) -> Result<(), String>,
{
    for s in settings {
        if !specs.iter().any(|sp| sp.key == s.key) {
            return Err(PluginError::UnknownSetting(s.key.clone()));
        }
    }
    for s in settings {
        set(&s.key, &s.value).map_err(|reason| {
            PluginError::InvalidSetting(SettingProblem {
                key: s.key.clone(),
                reason: format!("{} = {}: {reason}", s.key, show(&s.value)),
            })
        })?;
    }
    Ok(())
}

/// The value a request gives for `key`, or the spec's default.
pub fn get<'a>(
    specs: &'a [SettingSpec],
    settings: &'a [Setting],
    key: &str,
) -> Option<&'a SettingValue> {
    settings
        .iter()
        .find(|s| s.key == key)
        .map(|s| &s.value)
        .or_else(|| specs.iter().find(|s| s.key == key).map(|s| &s.default))
}

/// True when the request sets `key` explicitly.
pub fn given(settings: &[Setting], key: &str) -> bool {
    settings.iter().any(|s| s.key == key)
}
