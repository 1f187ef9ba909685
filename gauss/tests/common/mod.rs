//! Loading pilco-matlab golden vectors (see golden/README.md for the conventions).
#![allow(dead_code)]

use nalgebra::{DMatrix, DVector};
use serde_json::Value;

pub fn load(name: &str) -> Value {
    let path = format!("{}/tests/golden/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// A golden array: a number is 1x1, a list of rows is rows x cols, [] is 0x0.
pub fn mat(v: &Value) -> DMatrix<f64> {
    match v {
        Value::Number(x) => DMatrix::from_element(1, 1, x.as_f64().unwrap()),
        Value::Array(rows) if rows.is_empty() => DMatrix::zeros(0, 0),
        Value::Array(rows) => {
            let r = rows.len();
            let c = rows[0].as_array().unwrap().len();
            DMatrix::from_fn(r, c, |i, j| rows[i][j].as_f64().unwrap())
        }
        other => panic!("not a numeric array: {other}"),
    }
}

pub fn vector(v: &Value) -> DVector<f64> {
    let m = mat(v);
    DVector::from_column_slice(m.as_slice())
}

pub fn num(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

/// |a − b| <= tol · max(1, max|b|), with a readable failure.
pub fn assert_close(what: &str, a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64) {
    assert_eq!(
        a.shape(),
        b.shape(),
        "{what}: shape {:?} vs golden {:?}",
        a.shape(),
        b.shape()
    );
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let mut worst = (0.0, 0usize);
    for (k, (x, y)) in a.iter().zip(b.iter()).enumerate() {
        let e = (x - y).abs();
        if e > worst.0 {
            worst = (e, k);
        }
    }
    assert!(
        worst.0 <= tol * scale,
        "{what}: max |diff| = {:.3e} at vec index {} (ours {}, golden {}), tolerance {:.1e}",
        worst.0,
        worst.1,
        a.as_slice()[worst.1],
        b.as_slice()[worst.1],
        tol * scale
    );
}
