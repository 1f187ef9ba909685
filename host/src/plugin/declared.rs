//! What a plant declares in its task beyond the target (WIT 0.4.0): the limits the learner must
//! keep (`task.limits`) and, for a linear plant, its model (`task.linear`), checked and in the
//! host's terms — the references (time optimum, discrete-time minimum) are computed from the
//! model, never from the plant's name.

use crate::bindings::plant::PlantInfo;
use pilco_gauss::DMatrix;

/// One limit on a state entry, as declared (or as the run configuration sets it).
#[derive(Clone, Debug, PartialEq)]
pub struct DeclaredLimit {
    pub entry: usize,
    pub lower: Option<f64>,
    pub upper: Option<f64>,
    /// A safety limit (leaving it halts the plant, or worse).
    pub hard: bool,
}

impl DeclaredLimit {
    /// Whether `x` (the entry's value) is outside the limit.
    pub fn outside(&self, x: f64) -> bool {
        self.lower.is_some_and(|lo| x < lo) || self.upper.is_some_and(|hi| x > hi)
    }

    /// `lower <= name <= upper` for people.
    pub fn text(&self, name: &str, unit: &str) -> String {
        let u = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        let kind = if self.hard { " (hard)" } else { "" };
        match (self.lower, self.upper) {
            (Some(lo), Some(hi)) if lo == -hi => format!("|{name}| <= {hi}{u}{kind}"),
            (Some(lo), Some(hi)) => format!("{lo} <= {name} <= {hi}{u}{kind}"),
            (Some(lo), None) => format!("{name} >= {lo}{u}{kind}"),
            (None, Some(hi)) => format!("{name} <= {hi}{u}{kind}"),
            (None, None) => format!("{name} unlimited"),
        }
    }
}

/// A limit's bounds: finite, at least one, lower < upper; the error names `what`.
pub fn check_bounds(what: &str, lower: Option<f64>, upper: Option<f64>) -> Result<(), String> {
    for (side, b) in [("lower", lower), ("upper", upper)] {
        if let Some(x) = b
            && !x.is_finite()
        {
            return Err(format!("{what}.{side} must be finite, got {x}"));
        }
    }
    match (lower, upper) {
        (None, None) => Err(format!("{what}: give a lower or an upper bound (or both)")),
        (Some(lo), Some(hi)) if lo >= hi => Err(format!(
            "{what}: the bounds are not ordered (lower {lo} >= upper {hi})"
        )),
        _ => Ok(()),
    }
}

/// A linear model x' = A x + B u (continuous) or x_{t+1} = A x_t + B u_t.
#[derive(Clone, Debug, PartialEq)]
pub struct Linear {
    pub continuous: bool,
    /// D x D.
    pub a: DMatrix<f64>,
    /// D x U.
    pub b: DMatrix<f64>,
}

impl Linear {
    /// The exact zero-order-hold discretisation over `dt` (unchanged when already discrete):
    /// [Ad Bd; 0 I] = exp([A B; 0 0] dt).
    pub fn discrete(&self, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        if !self.continuous {
            return (self.a.clone(), self.b.clone());
        }
        let (d, u) = (self.a.nrows(), self.b.ncols());
        let mut m = DMatrix::zeros(d + u, d + u);
        m.view_mut((0, 0), (d, d)).copy_from(&(&self.a * dt));
        m.view_mut((0, d), (d, u)).copy_from(&(&self.b * dt));
        let e = expm(&m);
        (
            e.view((0, 0), (d, d)).into_owned(),
            e.view((0, d), (d, u)).into_owned(),
        )
    }
}

/// The matrix exponential by scaling and squaring of a Taylor series (the augmented matrices
/// here are small and their norm modest; 20 terms after scaling to norm <= 0.5 are exact to
/// rounding).
pub fn expm(m: &DMatrix<f64>) -> DMatrix<f64> {
    let n = m.nrows();
    let norm = m.iter().fold(0.0f64, |a, x| a.max(x.abs())) * n as f64;
    let mut k = 0;
    while norm / 2f64.powi(k) > 0.5 && k < 60 {
        k += 1;
    }
    let a = m / 2f64.powi(k);
    let mut term = DMatrix::identity(n, n);
    let mut sum = DMatrix::identity(n, n);
    for i in 1..=20 {
        term = &term * &a / i as f64;
        sum += &term;
    }
    for _ in 0..k {
        sum = &sum * &sum;
    }
    sum
}

/// The limits and the linear model a plant declares, checked; the error names the field.
pub fn from_info(info: &PlantInfo) -> Result<(Vec<DeclaredLimit>, Option<Linear>), String> {
    let (d, u) = (info.state.len(), info.control.len());
    let t = &info.task;
    if t.limits.len() > 64 {
        return Err(format!(
            "describe().task.limits has {} entries (at most 64)",
            t.limits.len()
        ));
    }
    let mut limits = Vec::with_capacity(t.limits.len());
    for (i, l) in t.limits.iter().enumerate() {
        let what = format!("describe().task.limits[{i}]");
        let entry = l.entry as usize;
        if entry >= d {
            return Err(format!(
                "{what}.entry is {entry}, the state has {d} entries"
            ));
        }
        if info.state[entry].angle {
            return Err(format!(
                "{what}: `{}` is an angle; limits are on entries that are not",
                info.state[entry].name
            ));
        }
        check_bounds(&what, l.lower, l.upper)?;
        if limits.iter().any(|x: &DeclaredLimit| x.entry == entry) {
            return Err(format!(
                "{what}: a second limit on `{}`",
                info.state[entry].name
            ));
        }
        limits.push(DeclaredLimit {
            entry,
            lower: l.lower,
            upper: l.upper,
            hard: l.hard,
        });
    }
    let linear = match &t.linear {
        None => None,
        Some(m) => {
            crate::plugin::validate::vector("describe().task.linear.a", &m.a, d * d)?;
            crate::plugin::validate::vector("describe().task.linear.b", &m.b, d * u)?;
            crate::plugin::validate::magnitude("describe().task.linear.a", &m.a)?;
            crate::plugin::validate::magnitude("describe().task.linear.b", &m.b)?;
            Some(Linear {
                continuous: m.continuous,
                a: DMatrix::from_column_slice(d, d, &m.a),
                b: DMatrix::from_column_slice(d, u, &m.b),
            })
        }
    };
    Ok((limits, linear))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_zero_order_hold_of_a_double_integrator_with_friction_is_exact() {
        // m = 0.5, c = 0.1: the closed form of core's synthetic `zoh`
        let (m, c, dt) = (0.5f64, 0.1f64, 0.1f64);
        let lin = Linear {
            continuous: true,
            a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, -c / m]),
            b: DMatrix::from_row_slice(2, 1, &[0.0, 1.0 / m]),
        };
        let (ad, bd) = lin.discrete(dt);
        for (x, u) in [([0.3, -1.2], 2.0), ([5.0, 0.0], -4.0)] {
            let want = pilco_core::predict::synthetic::zoh(x, u);
            let got = &ad * DMatrix::from_column_slice(2, 1, &x) + &bd * u;
            for k in 0..2 {
                assert!((got[k] - want[k]).abs() < 1e-13, "{got} vs {want:?}");
            }
        }
        assert_eq!(lin.clone().discrete(dt).0, ad);
    }

    #[test]
    fn bounds_are_checked_by_name() {
        assert!(
            check_bounds("limit[0]", None, None)
                .unwrap_err()
                .contains("lower or an upper")
        );
        assert!(
            check_bounds("limit[0]", Some(2.0), Some(1.0))
                .unwrap_err()
                .contains("not ordered")
        );
        assert!(
            check_bounds("limit[0]", Some(f64::NAN), None)
                .unwrap_err()
                .contains("finite")
        );
        check_bounds("limit[0]", None, Some(4.0)).unwrap();
        let l = DeclaredLimit {
            entry: 1,
            lower: Some(-4.0),
            upper: Some(4.0),
            hard: false,
        };
        assert_eq!(l.text("velocity", "m/s"), "|velocity| <= 4 m/s");
        assert!(l.outside(4.01) && !l.outside(-3.9));
    }
}
