//! The study's suggested cure for residual oscillation at the target: near it, hand over to a
//! linear stabilising controller. The linear model `x' = A x + B u + c` is identified by least
//! squares from all transitions so far, the equilibrium control u* holds the target, and the
//! gain is the discrete-time LQR gain (Riccati iteration) for weights Q, R:
//! `u = clip(u* − K (x − x*))`. The fit reports its one-step RMS error per state entry over
//! the transitions that start within the hand-over radius (`fit_rms`, None if fewer than twice
//! the model's parameters per output start there), so that the study hands over only where a
//! linear model is known to describe the plant near the target.

use pilco_gauss::{DMatrix, DVector};

#[derive(Clone, Debug)]
pub struct Lqr {
    pub target: DVector<f64>,
    pub u_eq: DVector<f64>,
    pub k: DMatrix<f64>,
    pub radius: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    /// RMS of the linear model's one-step error per state entry, near the target (None: too
    /// few transitions there to tell).
    pub fit_rms: Option<Vec<f64>>,
}

impl Lqr {
    /// Fit from transitions (x_t, u_t, x_{t+1}); None if the data cannot identify a model or
    /// the Riccati iteration does not converge.
    #[allow(clippy::too_many_arguments)]
    pub fn fit(
        xs: &[Vec<f64>],
        us: &[Vec<f64>],
        next: &[Vec<f64>],
        target: &[f64],
        q: &[f64],
        r: f64,
        radius: &[f64],
        lo: &[f64],
        hi: &[f64],
    ) -> Option<Lqr> {
        let (d, nu, n) = (target.len(), lo.len(), xs.len());
        if n < 2 * (d + nu + 1) {
            return None;
        }
        // Regress x' on [x, u, 1].
        let p = d + nu + 1;
        let z = DMatrix::from_fn(n, p, |i, j| {
            if j < d {
                xs[i][j]
            } else if j < d + nu {
                us[i][j - d]
            } else {
                1.0
            }
        });
        let y = DMatrix::from_fn(n, d, |i, j| next[i][j]);
        let ztz = z.transpose() * &z + DMatrix::identity(p, p) * 1e-9;
        let theta = ztz.cholesky()?.solve(&(z.transpose() * &y)); // p x d
        let a = theta.rows(0, d).transpose();
        let b = theta.rows(d, nu).transpose();
        let c = theta.row(d + nu).transpose();
        let resid = &y - &z * &theta; // n x d
        let near: Vec<usize> = (0..n)
            .filter(|&i| (0..d).all(|k| (xs[i][k] - target[k]).abs() <= radius[k]))
            .collect();
        // (None also when the fit is not finite: no verdict, and nothing non-finite recorded)
        let fit_rms = (near.len() >= 2 * p).then(|| {
            (0..d)
                .map(|k| {
                    (near.iter().map(|&i| resid[(i, k)].powi(2)).sum::<f64>() / near.len() as f64)
                        .sqrt()
                })
                .collect::<Vec<f64>>()
        });
        let fit_rms = fit_rms.filter(|r| r.iter().all(|e| e.is_finite()));
        let xs_t = DVector::from_column_slice(target);
        // B u* = (I − A) x* − c, least squares.
        let rhs = (DMatrix::identity(d, d) - &a) * &xs_t - c;
        let btb = b.transpose() * &b + DMatrix::identity(nu, nu) * 1e-12;
        let u_eq = btb.cholesky()?.solve(&(b.transpose() * rhs));
        let qm = DMatrix::from_fn(d, d, |i, j| if i == j { q[i] } else { 0.0 });
        let rm = DMatrix::from_fn(nu, nu, |i, j| {
            if i == j {
                r / ((hi[i] - lo[i]) / 2.0).powi(2)
            } else {
                0.0
            }
        });
        let mut pm = qm.clone();
        for _ in 0..10_000 {
            let s = &rm + b.transpose() * &pm * &b;
            let k = s.clone().cholesky()?.solve(&(b.transpose() * &pm * &a));
            let next_p = &qm + a.transpose() * &pm * (&a - &b * &k);
            let delta = (&next_p - &pm).amax();
            pm = (&next_p + next_p.transpose()) * 0.5;
            if delta <= 1e-12 * pm.amax().max(1.0) {
                return Some(Lqr {
                    target: xs_t,
                    u_eq,
                    k,
                    radius: radius.to_vec(),
                    lo: lo.to_vec(),
                    hi: hi.to_vec(),
                    fit_rms,
                });
            }
        }
        None
    }

    /// The control if x is within the hand-over radius of the target.
    pub fn control(&self, x: &[f64]) -> Option<Vec<f64>> {
        let near = x
            .iter()
            .zip(self.target.iter())
            .zip(&self.radius)
            .all(|((x, t), r)| (x - t).abs() <= *r);
        if !near {
            return None;
        }
        let dx = DVector::from_column_slice(x) - &self.target;
        let u = &self.u_eq - &self.k * dx;
        Some(
            u.iter()
                .enumerate()
                .map(|(i, v)| v.clamp(self.lo[i], self.hi[i]))
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pilco_core::predict::synthetic::zoh;

    #[test]
    fn stabilises_the_double_integrator_at_the_target() {
        let mut rng = pilco_gauss::rng::Rng::new(2);
        let (mut xs, mut us, mut nx) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..200 {
            let x = [rng.range(0.0, 6.0), rng.range(-3.0, 3.0)];
            let u = rng.range(-4.0, 4.0);
            let y = zoh(x, u);
            xs.push(x.to_vec());
            us.push(vec![u]);
            nx.push(y.to_vec());
        }
        let lqr = Lqr::fit(
            &xs,
            &us,
            &nx,
            &[5.0, 0.0],
            &[100.0, 11.1],
            1.0,
            &[1.0, 2.0],
            &[-4.0],
            &[4.0],
        )
        .unwrap();
        let mut x = [4.5, 1.5];
        for _ in 0..60 {
            let u = lqr.control(&x).expect("stays near the target")[0];
            x = zoh(x, u);
        }
        assert!(
            (x[0] - 5.0).abs() < 1e-3 && x[1].abs() < 1e-3,
            "ended at {x:?}"
        );
        assert!(lqr.control(&[0.0, 0.0]).is_none());
        assert!(
            lqr.fit_rms.as_ref().unwrap().iter().all(|e| *e < 1e-9),
            "{:?}",
            lqr.fit_rms
        );
    }

    #[test]
    fn reports_how_badly_a_linear_model_fits_a_pendulum() {
        // θ'' = −(g/l) sin θ, state (θ, θ'): swinging data far from linear near the top
        let step = |x: [f64; 2], u: f64| {
            let (mut th, mut w) = (x[0], x[1]);
            for _ in 0..10 {
                w += 0.01 * (-9.81 * th.sin() + u);
                th += 0.01 * w;
            }
            [th, w]
        };
        let mut rng = pilco_gauss::rng::Rng::new(3);
        let (mut xs, mut us, mut nx) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..300 {
            let x = [rng.range(-3.5, 3.5), rng.range(-6.0, 6.0)];
            let u = rng.range(-2.0, 2.0);
            xs.push(x.to_vec());
            us.push(vec![u]);
            nx.push(step(x, u).to_vec());
        }
        let fit = |xs: &[Vec<f64>], us: &[Vec<f64>], nx: &[Vec<f64>]| {
            let (target, q, radius) = ([std::f64::consts::PI, 0.0], [1.0, 1.0], [0.6, 3.0]);
            Lqr::fit(xs, us, nx, &target, &q, 1.0, &radius, &[-2.0], &[2.0]).unwrap()
        };
        let lqr = fit(&xs, &us, &nx);
        assert!(lqr.fit_rms.as_ref().unwrap()[1] > 0.1, "{:?}", lqr.fit_rms);
        // no data near the target: no verdict
        let far: Vec<usize> = (0..xs.len()).filter(|&i| xs[i][0].abs() < 2.0).collect();
        let pick = |v: &Vec<Vec<f64>>| far.iter().map(|&i| v[i].clone()).collect::<Vec<_>>();
        let lqr = fit(&pick(&xs), &pick(&us), &pick(&nx));
        assert!(lqr.fit_rms.is_none());
    }
}
