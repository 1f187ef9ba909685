//! Run-configuration values (TOML) as plugin settings, and back. A text setting may be given as
//! `{ file = "PATH" }`: the host reads the file (at most [`MAX_SECRET`] bytes, surrounding
//! whitespace trimmed) and passes its content, so a secret such as a car daemon's token stays
//! out of the configuration and the run folder, which record only the path.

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
        toml::Value::Table(t) if t.len() == 1 && t.contains_key("file") => {
            let path = t["file"]
                .as_str()
                .ok_or_else(|| format!("`{key}`: `file` must be a path (a string)"))?;
            SettingValue::Text(read_secret(key, std::path::Path::new(path))?)
        }
        other => {
            return Err(format!(
                "`{key}` must be a number, integer, boolean, string, list of numbers or {{ file = \"PATH\" }}, got a {}",
                other.type_str()
            ));
        }
    })
}

/// Largest file a `{ file = ... }` setting may name (bytes).
pub const MAX_SECRET: u64 = 64 * 1024;

fn read_secret(key: &str, path: &std::path::Path) -> Result<String, String> {
    let text =
        pilco_files::read_regular_text(path, MAX_SECRET).map_err(|e| format!("`{key}`: {e}"))?;
    let text = text.trim().to_string();
    remember_secret(&text, path);
    Ok(text)
}

/// The contents of every `{ file = ... }` setting read by this process, with their paths:
/// never printed or saved ([`redact`]).
static SECRETS: std::sync::Mutex<Vec<(String, String)>> = std::sync::Mutex::new(Vec::new());

fn remember_secret(text: &str, path: &std::path::Path) {
    // a one- or two-character file would redact half of every message; such a setting is
    // no secret worth the name
    if text.chars().count() >= 4 {
        let mut s = SECRETS.lock().unwrap_or_else(|e| e.into_inner());
        if !s.iter().any(|(t, _)| t == text) {
            s.push((text.to_string(), path.display().to_string()));
        }
    }
}

/// `text` with the contents of every `{ file = ... }` setting replaced by `<contents of
/// PATH>`: error messages (a plugin may echo a value it refuses), aborted episodes' errors and
/// conformance reports go through this before they are printed or saved.
pub fn redact(text: &str) -> String {
    let s = SECRETS.lock().unwrap_or_else(|e| e.into_inner());
    let mut out = text.to_string();
    for (secret, path) in s.iter() {
        if out.contains(secret.as_str()) {
            out = out.replace(secret.as_str(), &format!("<contents of {path}>"));
        }
    }
    out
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_text_setting_can_come_from_a_file() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let f = dir.join("token");
        std::fs::write(&f, "  s3cret-token-0123456789\n").unwrap();
        let t: toml::Table = toml::from_str(&format!(
            "token = {{ file = {:?} }}",
            f.display().to_string()
        ))
        .unwrap();
        let s = from_table(&t).unwrap();
        assert_eq!(
            s[0].value,
            SettingValue::Text("s3cret-token-0123456789".into())
        );
        let t: toml::Table = toml::from_str("token = { file = \"/no/such/file\" }").unwrap();
        let e = from_table(&t).unwrap_err();
        assert!(e.contains("`token`") && e.contains("/no/such/file"), "{e}");
        let t: toml::Table = toml::from_str("token = { path = \"x\" }").unwrap();
        assert!(from_table(&t).unwrap_err().contains("file = "));
        // what was read is never printed: a message echoing it names the file instead
        let msg = redact("invalid setting `token`: token = \"s3cret-token-0123456789\": too short");
        assert!(!msg.contains("s3cret"), "{msg}");
        assert!(
            msg.contains(&format!("<contents of {}>", f.display())),
            "{msg}"
        );
        // a FIFO is refused at once
        let fifo = dir.join("fifo");
        let _ = std::fs::remove_file(&fifo);
        assert!(
            std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .unwrap()
                .success()
        );
        let t: toml::Table = toml::from_str(&format!(
            "token = {{ file = {:?} }}",
            fifo.display().to_string()
        ))
        .unwrap();
        let e = from_table(&t).unwrap_err();
        assert!(e.contains("FIFO"), "{e}");
    }
}
