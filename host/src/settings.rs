//! Run-configuration values (TOML) as plugin settings, and back.

use crate::bindings::types::{Setting, SettingValue};

/// A TOML value as a setting value; `key` names it in errors.
pub fn value_from_toml(key: &str, v: &toml::Value) -> Result<SettingValue, String> {
    Ok(match v {
        toml::Value::Float(x) => SettingValue::Number(*x),
        toml::Value::Integer(i) => SettingValue::Integer(*i),
        toml::Value::Boolean(b) => SettingValue::Flag(*b),
        toml::Value::String(s) => SettingValue::Text(s.clone()),
        toml::Value::Array(xs) => SettingValue::Numbers(
            xs.iter()
                .enumerate()
                .map(|(i, x)| match x {
                    toml::Value::Float(f) => Ok(*f),
                    toml::Value::Integer(n) => Ok(*n as f64),
                    other => Err(format!(
                        "`{key}`[{i}] must be a number, got {}",
                        other.type_str()
                    )),
                })
                .collect::<Result<_, _>>()?,
        ),
        other => {
            return Err(format!(
                "`{key}` must be a number, integer, boolean, string or list of numbers, got a {}",
                other.type_str()
            ));
        }
    })
}

/// A TOML table as a list of settings (in key order).
pub fn from_table(table: &toml::Table) -> Result<Vec<Setting>, String> {
    table
        .iter()
        .map(|(k, v)| {
            Ok(Setting {
                key: k.clone(),
                value: value_from_toml(k, v)?,
            })
        })
        .collect()
}

/// A setting value as TOML (for writing the configuration a run used).
pub fn value_to_toml(v: &SettingValue) -> toml::Value {
    match v {
        SettingValue::Number(x) => toml::Value::Float(*x),
        SettingValue::Integer(i) => toml::Value::Integer(*i),
        SettingValue::Flag(b) => toml::Value::Boolean(*b),
        SettingValue::Text(s) => toml::Value::String(s.clone()),
        SettingValue::Numbers(xs) => {
            toml::Value::Array(xs.iter().map(|x| toml::Value::Float(*x)).collect())
        }
    }
}

/// Readable rendering of a setting value.
pub fn show(v: &SettingValue) -> String {
    match v {
        SettingValue::Number(x) => format!("{x}"),
        SettingValue::Integer(i) => format!("{i}"),
        SettingValue::Flag(b) => format!("{b}"),
        SettingValue::Text(s) => format!("{s:?}"),
        SettingValue::Numbers(xs) => format!("{xs:?}"),
    }
}
