//! State limits and the probability that the prediction leaves them (chance constraints on the
//! moment-matched predictions, Kamthe & Deisenroth 2018), with the augmented-Lagrangian term a
//! constrained policy search adds to J.
//!
//! For each predicted step t = 1..H the state's marginal x_k ~ N(m_k, s_kk) gives, per limit ℓ
//! on entry k, the exact probability p_tℓ of lying outside [lower, upper] (erfc). The
//! constraint of limit ℓ at step t is p_tℓ <= δ_ℓ (the limit's `risk`). The search minimises
//! `J + Σ_ℓ Σ_t ψ(p_tℓ − δ_ℓ; λ_ℓt, ρ)` with Rockafellar's augmented Lagrangian for
//! inequalities, `ψ(g; λ, ρ) = λ g + ρ g² / 2` where `λ + ρ g >= 0`, else `−λ² / (2ρ)`, whose
//! derivative is `max(0, λ + ρ g)`; the multipliers are updated between searches,
//! `λ_ℓt <- max(0, λ_ℓt + ρ (p_tℓ − δ_ℓ))`. The terms are not discounted: a limit holds at
//! every step.

use pilco_gauss::DMatrix;

/// One limit on state entry `entry` (0-based): a lower and/or an upper bound, and the
/// probability of leaving it the learner may accept at each predicted step.
#[derive(Clone, Debug, PartialEq)]
pub struct StateLimit {
    pub entry: usize,
    pub lower: Option<f64>,
    pub upper: Option<f64>,
    /// δ, in (0, 0.5].
    pub risk: f64,
}

/// The standard normal's density.
fn phi(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// Φ(z), accurate in both tails.
fn cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

/// P(x ∉ [lower, upper]) for x ~ N(m, v), and its derivatives with respect to m and v. A
/// variance <= 0 is a point mass: 1 outside, 0 inside, derivatives 0.
pub fn outside(m: f64, v: f64, lower: Option<f64>, upper: Option<f64>) -> (f64, f64, f64) {
    if v <= 0.0 {
        let out = lower.is_some_and(|lo| m < lo) || upper.is_some_and(|hi| m > hi);
        return (if out { 1.0 } else { 0.0 }, 0.0, 0.0);
    }
    let sd = v.sqrt();
    let (mut p, mut dm, mut dv) = (0.0, 0.0, 0.0);
    if let Some(lo) = lower {
        // P(x < lo) = Φ(z), z = (lo − m)/σ: dz/dm = −1/σ, dz/dv = −z/(2v)
        let z = (lo - m) / sd;
        let f = phi(z);
        p += cdf(z);
        dm -= f / sd;
        dv -= f * z / (2.0 * v);
    }
    if let Some(hi) = upper {
        // P(x > hi) = Φ(z), z = (m − hi)/σ: dz/dm = 1/σ, dz/dv = −z/(2v)
        let z = (m - hi) / sd;
        let f = phi(z);
        p += cdf(z);
        dm += f / sd;
        dv -= f * z / (2.0 * v);
    }
    (p, dm, dv)
}

/// Per limit, the probability that x ~ N(m, s) leaves it — its entry's variance widened by the
/// limit's `extra` variance — and its derivatives with respect to m_k and s_kk of the limit's
/// entry k: (p, dp/dm_k, dp/ds_kk).
pub fn violations(
    limits: &[StateLimit],
    extra: &[f64],
    m: &[f64],
    s: &DMatrix<f64>,
) -> Vec<(f64, f64, f64)> {
    limits
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let e = extra.get(i).copied().unwrap_or(0.0);
            outside(m[l.entry], s[(l.entry, l.entry)] + e, l.lower, l.upper)
        })
        .collect()
}

/// The constraint term of a constrained search: the limits and the augmented Lagrangian's
/// multipliers (per limit, one per step t = 1..H at index t − 1) and penalty weight ρ.
#[derive(Clone, Debug, PartialEq)]
pub struct Penalty {
    pub limits: Vec<StateLimit>,
    pub lambda: Vec<Vec<f64>>,
    pub rho: f64,
    /// Per limit, a variance added to the predicted one of its entry: what the model's
    /// predictions have missed of the plant so far (0: trust the prediction).
    pub extra_var: Vec<f64>,
}

impl Penalty {
    /// A penalty with every multiplier 0 over `horizon` steps.
    pub fn new(limits: Vec<StateLimit>, horizon: usize, rho: f64) -> Self {
        let lambda = vec![vec![0.0; horizon]; limits.len()];
        let extra_var = vec![0.0; limits.len()];
        Penalty {
            limits,
            lambda,
            rho,
            extra_var,
        }
    }

    /// ψ(p − δ_ℓ; λ_ℓt, ρ) and its derivative with respect to p, for limit `l` at step t >= 1.
    pub fn term(&self, l: usize, t: usize, p: f64) -> (f64, f64) {
        let lambda = self.lambda[l].get(t - 1).copied().unwrap_or(0.0);
        let g = p - self.limits[l].risk;
        let rho = self.rho;
        if lambda + rho * g >= 0.0 {
            (lambda * g + 0.5 * rho * g * g, lambda + rho * g)
        } else {
            (-lambda * lambda / (2.0 * rho), 0.0)
        }
    }

    /// The multipliers after a search whose prediction left limit ℓ with probability
    /// `p[t − 1][ℓ]` at step t.
    pub fn update(&mut self, p: &[Vec<f64>]) {
        for (l, lam) in self.lambda.iter_mut().enumerate() {
            lam.resize(p.len(), 0.0);
            for (x, pt) in lam.iter_mut().zip(p) {
                *x = (*x + self.rho * (pt[l] - self.limits[l].risk)).max(0.0);
            }
        }
    }

    /// The largest excess of a step's probability over its limit's δ, relative to δ (<= 0:
    /// every constraint holds; 0.1: some step leaves a limit with 1.1 δ).
    pub fn worst_excess(&self, p: &[Vec<f64>]) -> f64 {
        p.iter()
            .flat_map(|pt| {
                pt.iter()
                    .zip(&self.limits)
                    .map(|(x, l)| (x - l.risk) / l.risk)
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pilco_gauss::rng::Rng;

    #[test]
    fn the_probability_matches_monte_carlo_and_its_derivatives_finite_differences() {
        let mut rng = Rng::new(7);
        for (m, v, lo, hi) in [
            (3.8, 0.04, None, Some(4.0)),
            (-0.2, 0.25, Some(-0.5), Some(0.5)),
            (1.0, 1e-4, Some(1.01), None),
            (0.0, 4.0, Some(-1.0), Some(1.5)),
        ] {
            let (p, dm, dv) = outside(m, v, lo, hi);
            let n = 200_000;
            let sd: f64 = v.sqrt();
            let hits = (0..n)
                .filter(|_| {
                    let x = m + sd * rng.normal();
                    lo.is_some_and(|l| x < l) || hi.is_some_and(|h| x > h)
                })
                .count() as f64
                / n as f64;
            let se = (p * (1.0 - p) / n as f64).sqrt();
            assert!(
                (hits - p).abs() <= 5.0 * se + 1e-6,
                "{m} {v}: MC {hits} vs {p}"
            );
            let h = 1e-6;
            let fm = (outside(m + h, v, lo, hi).0 - outside(m - h, v, lo, hi).0) / (2.0 * h);
            let hv = 1e-6 * v;
            let fv = (outside(m, v + hv, lo, hi).0 - outside(m, v - hv, lo, hi).0) / (2.0 * hv);
            assert!(
                (fm - dm).abs() <= 1e-6 * dm.abs().max(1.0),
                "dm {fm} vs {dm}"
            );
            assert!(
                (fv - dv).abs() <= 1e-5 * dv.abs().max(1.0),
                "dv {fv} vs {dv}"
            );
        }
        // a point mass
        assert_eq!(outside(5.0, 0.0, None, Some(4.0)), (1.0, 0.0, 0.0));
        assert_eq!(outside(3.0, 0.0, None, Some(4.0)), (0.0, 0.0, 0.0));
    }

    #[test]
    fn the_lagrangian_term_is_continuous_and_its_derivative_right() {
        let lim = |risk| StateLimit {
            entry: 0,
            lower: None,
            upper: Some(1.0),
            risk,
        };
        let mut pen = Penalty::new(vec![lim(0.05), lim(0.1)], 2, 10.0);
        pen.lambda[0][1] = 2.0;
        for (l, t) in [(0, 1), (0, 2), (1, 1)] {
            for p in [0.0, 0.01, 0.05, 0.2, 0.9] {
                let (v, d) = pen.term(l, t, p);
                let h = 1e-7;
                let fd = (pen.term(l, t, p + h).0 - pen.term(l, t, p - h).0) / (2.0 * h);
                assert!((fd - d).abs() < 1e-5, "ℓ {l} t {t} p {p}: {fd} vs {d}");
                assert!(v.is_finite());
            }
        }
        // inactive with λ = 0 below δ
        assert_eq!(pen.term(0, 1, 0.01), (0.0, 0.0));
        let mut q = pen.clone();
        q.update(&[vec![0.2, 0.0], vec![0.0, 0.3]]);
        assert!((q.lambda[0][0] - 1.5).abs() < 1e-12 && (q.lambda[0][1] - 1.5).abs() < 1e-12);
        assert_eq!(q.lambda[1][0], 0.0);
        assert!((q.lambda[1][1] - 2.0).abs() < 1e-12);
        // relative to δ: 0.2 against 0.05 is 3 δ over, 0.3 against 0.1 is 2 δ over
        assert!((q.worst_excess(&[vec![0.2, 0.0], vec![0.0, 0.3]]) - 3.0).abs() < 1e-12);
    }
}
