//! A property test over the run configuration: random values in and out of range for every
//! numeric key — huge, negative, zero, NaN and infinite, integers past 2^32 — never panic, are
//! checked promptly, and every refusal names the key it is about.

use pilco_host::study::StudyConfig;
use proptest::prelude::*;

/// (TOML table, key) of every numeric setting of the host's own configuration.
const KEYS: &[(&str, &str)] = &[
    ("", "seed"),
    ("", "random-episodes"),
    ("", "learning-episodes"),
    ("learning", "horizon"),
    ("learning", "gamma"),
    ("learning", "max-iters"),
    ("learning", "max-evals"),
    ("gp", "max-evals"),
    ("gp", "warm-max-evals"),
    ("gp", "restarts"),
    ("gp", "snr"),
    ("gp", "ls"),
    ("gp", "sparse-above"),
    ("gp", "inducing"),
    ("target-region", "tolerance"),
    ("stabilizer", "radius"),
    ("stabilizer", "q"),
    ("stabilizer", "r"),
    ("sandbox.plant", "timeout-ms"),
    ("sandbox.plant", "reset-timeout-ms"),
    ("sandbox.plant", "memory-mib"),
    ("sandbox.policy", "timeout-ms"),
    ("sandbox.cost", "memory-mib"),
];

fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<i64>().prop_map(|i| i.to_string()),
        (0u64..5000).prop_map(|i| i.to_string()),
        Just("4294967295".to_string()),
        Just("17592186044416".to_string()),
        any::<f64>().prop_map(|x| format!("{x:?}")),
        prop::sample::select(vec!["nan", "inf", "-inf", "0.0", "-0.5", "1e308", "1e-308"])
            .prop_map(String::from),
        prop::collection::vec(-10.0f64..10.0, 0..4).prop_map(|v| format!("{v:?}")),
        Just("\"text\"".to_string()),
    ]
}

fn config() -> impl Strategy<Value = (String, Vec<&'static str>)> {
    prop::collection::vec((prop::sample::select(KEYS.to_vec()), value()), 1..6).prop_map(|kv| {
        let mut tables: std::collections::BTreeMap<&str, Vec<String>> = Default::default();
        let mut keys = Vec::new();
        for ((table, key), v) in kv {
            let lines = tables.entry(table).or_default();
            if lines.iter().any(|l| l.starts_with(&format!("{key} ="))) {
                continue;
            }
            lines.push(format!("{key} = {v}"));
            keys.push(key);
        }
        let mut text = String::new();
        for (table, lines) in tables {
            if !table.is_empty() {
                text += &format!("[{table}]\n");
            }
            for l in lines {
                text += &l;
                text.push('\n');
            }
        }
        (text, keys)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    #[test]
    fn configurations_are_checked_without_panics(case in config()) {
        let (text, keys) = case;
        let t0 = std::time::Instant::now();
        let result = std::panic::catch_unwind(|| StudyConfig::from_toml(&text, "run.toml"));
        prop_assert!(t0.elapsed() < std::time::Duration::from_secs(1), "slow on {text}");
        let result = result.map_err(|_| TestCaseError::fail(format!("panicked on {text}")))?;
        match result {
            Err(e) => prop_assert!(
                keys.iter().any(|k| e.contains(k)),
                "the error does not name one of {keys:?}: {e}\n{text}"
            ),
            Ok(cfg) => {
                // a configuration that passes is within the ranges that bound the work
                prop_assert!(cfg.random_episodes as u64 + cfg.learning_episodes as u64 <= 11_000);
                prop_assert!(cfg.learning.horizon <= 10_000);
                prop_assert!(cfg.sandbox.plant.memory_mib <= 4096);
            }
        }
    }
}
