//! The exact discrete-time minimum number of steps of a linear plant under its control bounds
//! (and state limits): x_{k+1} = Ad x_k + Bd u_k, u_min <= u_k <= u_max, from x_0; the
//! fewest N for which some controls bring x_N to the target (exactly, or into the box ±tol
//! around it) while every sampled state x_1..x_N stays within the limits. Each N is one linear
//! feasibility problem in the N·U controls (x_k is linear in them), solved with `microlp`
//! (a maintained pure-Rust simplex); N is searched upwards.

use crate::plugin::declared::DeclaredLimit;
use microlp::{ComparisonOp, OptimizationDirection, Problem};
use pilco_gauss::{DMatrix, DVector};

/// A rest-to-rest (or any start-to-target) problem of a discretised linear plant.
pub struct StepProblem<'a> {
    pub ad: &'a DMatrix<f64>,
    pub bd: &'a DMatrix<f64>,
    pub x0: &'a [f64],
    pub target: &'a [f64],
    pub u_min: &'a [f64],
    pub u_max: &'a [f64],
    /// Limits every state x_1..x_N must keep.
    pub limits: &'a [DeclaredLimit],
}

/// Where x_N must end.
#[derive(Clone, Copy, Debug)]
pub enum End<'a> {
    /// x_N = target.
    Exact,
    /// |x_N − target| <= tol per entry.
    Region(&'a [f64]),
}

impl StepProblem<'_> {
    /// Whether N steps suffice; Err on a solver failure (not infeasibility).
    pub fn feasible(&self, n: usize, end: End<'_>) -> Result<bool, String> {
        let (d, u) = (self.ad.nrows(), self.bd.ncols());
        let mut lp = Problem::new(OptimizationDirection::Minimize);
        let vars: Vec<Vec<microlp::Variable>> = (0..n)
            .map(|_| {
                (0..u)
                    .map(|j| lp.add_var(0.0, (self.u_min[j], self.u_max[j])))
                    .collect()
            })
            .collect();
        // x_k = Ad^k x0 + Σ_{j<k} Ad^{k−1−j} Bd u_j: the free part and, per control, the
        // coefficient matrix, built forward (G_k holds Ad^{k−1−j} Bd for j < k)
        let mut free = DVector::from_column_slice(self.x0);
        let mut gens: Vec<DMatrix<f64>> = Vec::with_capacity(n);
        for k in 1..=n {
            free = self.ad * &free;
            for g in gens.iter_mut() {
                *g = self.ad * &*g;
            }
            gens.push(self.bd.clone());
            let row = |e: usize| -> Vec<(microlp::Variable, f64)> {
                gens.iter()
                    .enumerate()
                    .flat_map(|(j, g)| (0..u).map(move |c| (j, c, g[(e, c)])))
                    .filter(|(_, _, a)| *a != 0.0)
                    .map(|(j, c, a)| (vars[j][c], a))
                    .collect()
            };
            for l in self.limits {
                let r = row(l.entry);
                if let Some(hi) = l.upper {
                    lp.add_constraint(r.clone(), ComparisonOp::Le, hi - free[l.entry]);
                }
                if let Some(lo) = l.lower {
                    lp.add_constraint(r, ComparisonOp::Ge, lo - free[l.entry]);
                }
            }
            if k == n {
                for e in 0..d {
                    let r = row(e);
                    let rhs = self.target[e] - free[e];
                    match end {
                        End::Exact => lp.add_constraint(r, ComparisonOp::Eq, rhs),
                        End::Region(tol) => {
                            lp.add_constraint(r.clone(), ComparisonOp::Le, rhs + tol[e]);
                            lp.add_constraint(r, ComparisonOp::Ge, rhs - tol[e]);
                        }
                    }
                }
            }
        }
        match lp.solve() {
            Ok(_) => Ok(true),
            Err(microlp::Error::Infeasible) => Ok(false),
            Err(e) => Err(format!("the linear program for {n} steps: {e:?}")),
        }
    }

    /// The fewest steps, searched up to `max_steps` (None: more are needed).
    pub fn min_steps(&self, end: End<'_>, max_steps: usize) -> Result<Option<usize>, String> {
        for n in 1..=max_steps {
            if self.feasible(n, end)? {
                return Ok(Some(n));
            }
        }
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linear::closed_form::{Params, discrete_min_steps, zoh_matrices};

    fn problem<'a>(
        ad: &'a DMatrix<f64>,
        bd: &'a DMatrix<f64>,
        lim: &'a [DeclaredLimit],
        u: &'a [f64; 2],
    ) -> StepProblem<'a> {
        StepProblem {
            ad,
            bd,
            x0: &[0.0, 0.0],
            target: &[5.0, 0.0],
            u_min: &u[..1],
            u_max: &u[1..],
            limits: lim,
        }
    }

    #[test]
    fn agrees_with_the_zonotope_test_without_limits() {
        for (m, c, k) in [
            (0.5, 0.1, 0.0),
            (0.5, 0.0, 0.0),
            (0.52, 0.096, 0.0),
            (1.0, 0.5, 0.3),
        ] {
            let p = Params {
                m,
                c,
                k,
                u_max: 4.0,
                length: 5.0,
                dt: 0.1,
            };
            let (a, b) = zoh_matrices(&p);
            let ad = DMatrix::from_row_slice(2, 2, &[a[0][0], a[0][1], a[1][0], a[1][1]]);
            let bd = DMatrix::from_row_slice(2, 1, &b);
            let u = [-4.0, 4.0];
            let lp = problem(&ad, &bd, &[], &u);
            for tol in [[0.0, 0.0], [0.1, 0.3]] {
                let zono = discrete_min_steps(&p, tol, 200);
                let end = if tol[0] == 0.0 {
                    End::Exact
                } else {
                    End::Region(&tol)
                };
                let got = lp.min_steps(end, 200).unwrap();
                assert_eq!(got, zono, "m {m} c {c} k {k} tol {tol:?}");
            }
        }
    }

    #[test]
    fn a_speed_limit_costs_steps_and_is_kept() {
        let p = Params {
            m: 0.5,
            c: 0.1,
            k: 0.0,
            u_max: 4.0,
            length: 5.0,
            dt: 0.1,
        };
        let (a, b) = zoh_matrices(&p);
        let ad = DMatrix::from_row_slice(2, 2, &[a[0][0], a[0][1], a[1][0], a[1][1]]);
        let bd = DMatrix::from_row_slice(2, 1, &b);
        let u = [-4.0, 4.0];
        let free = problem(&ad, &bd, &[], &u)
            .min_steps(End::Exact, 200)
            .unwrap()
            .unwrap();
        let lim = [DeclaredLimit {
            entry: 1,
            lower: Some(-4.0),
            upper: Some(4.0),
            hard: false,
        }];
        let v4 = problem(&ad, &bd, &lim, &u)
            .min_steps(End::Exact, 200)
            .unwrap()
            .unwrap();
        let lim3 = [DeclaredLimit {
            entry: 1,
            lower: Some(-3.0),
            upper: Some(3.0),
            hard: false,
        }];
        let v3 = problem(&ad, &bd, &lim3, &u)
            .min_steps(End::Exact, 200)
            .unwrap()
            .unwrap();
        assert!(free < v4 && v4 < v3, "{free} {v4} {v3}");
        // the friction-aware optimum under |v| <= 4 takes ~1.75 s: the sampled minimum is close
        assert!((17..=19).contains(&v4), "{v4}");
    }
}
