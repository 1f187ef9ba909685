//! The shield: keeps the plant inside its hard limits while an episode runs, whoever chooses
//! the controls (the random episode, a learned or transferred policy, the stabiliser).
//!
//! A linear model `x' = A x + B u + c` is fitted by least squares to every learnable
//! transition of the run so far — the earlier episodes' and this episode's, one more each step
//! (running normal equations: rows z = [x, u, 1], `ZᵀZ` p×p and `ZᵀY` p×D with p = D + U + 1).
//! A control u is kept if, after it, one of the backup controls (the corners of the control
//! box) held constant brings every hard-limited entry to a turn before it leaves its bounds —
//! narrowed by `Z_ERR` times the model's one-step RMS error per entry, growing as √j over the
//! j steps looked ahead, and by the step's own travel (a plant's own monitor, e.g. a car's
//! emergency stop, acts between the steps on where the motion is heading). Otherwise the
//! backup with the most room is applied instead.
//!
//! Until the model can be fitted (2p transitions), a random episode pairs each random control
//! with its reflection about the box's centre (u, lo + hi − u): the net push of each pair is
//! nothing, so the plant stays near its start while the first transitions are gathered.

use super::run::Study;
use pilco_gauss::{DMatrix, DVector};

/// Standard deviations of the model's one-step error kept between a prediction and a bound.
const Z_ERR: f64 = 2.0;

/// One hard-limited state entry: index and bounds (±∞ where the limit has none).
#[derive(Clone, Debug, PartialEq)]
pub struct HardLimit {
    pub entry: usize,
    pub lower: f64,
    pub upper: f64,
}

/// What the shield says of a control.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// No model yet (fewer than 2p transitions, or they do not identify one).
    Unknown,
    Keep,
    /// Apply this backup instead.
    Replace(Vec<f64>),
}

/// `x' = A x + B u + c` and its one-step RMS error per state entry.
struct Model {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DVector<f64>,
    rms: Vec<f64>,
}

impl Model {
    fn step(&self, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        &self.a * x + &self.b * u + &self.c
    }
}

pub struct Shield {
    d: usize,
    nu: usize,
    ztz: DMatrix<f64>,
    zty: DMatrix<f64>,
    /// Σ y_k² per state entry (for the residuals).
    yty: Vec<f64>,
    n: usize,
    hard: Vec<HardLimit>,
    backups: Vec<DVector<f64>>,
    lookahead: usize,
    model: Option<Option<Model>>,
}

impl Shield {
    /// A shield for a plant with `d` state entries and controls in [lo, hi]; it looks ahead at
    /// most `lookahead` steps. None when no limit is given.
    pub fn new(
        d: usize,
        lo: &[f64],
        hi: &[f64],
        hard: Vec<HardLimit>,
        lookahead: usize,
    ) -> Option<Shield> {
        if hard.is_empty() {
            return None;
        }
        let nu = lo.len();
        let p = d + nu + 1;
        // the corners of the control box (the extremes of each entry alone above 3 controls)
        let backups: Vec<DVector<f64>> = if nu <= 3 {
            (0..1usize << nu)
                .map(|m| DVector::from_fn(nu, |i, _| if m >> i & 1 == 1 { hi[i] } else { lo[i] }))
                .collect()
        } else {
            (0..2 * nu)
                .map(|k| {
                    DVector::from_fn(nu, |i, _| match (i == k / 2, k % 2) {
                        (true, 0) => lo[i],
                        (true, _) => hi[i],
                        _ => 0.5 * (lo[i] + hi[i]),
                    })
                })
                .collect()
        };
        Some(Shield {
            d,
            nu,
            ztz: DMatrix::zeros(p, p),
            zty: DMatrix::zeros(p, d),
            yty: vec![0.0; d],
            n: 0,
            hard,
            backups,
            lookahead: lookahead.max(1),
            model: None,
        })
    }

    /// Add a transition (x, u) → next.
    pub fn add(&mut self, x: &[f64], u: &[f64], next: &[f64]) {
        let z: Vec<f64> = x.iter().chain(u).copied().chain([1.0]).collect();
        for (i, zi) in z.iter().enumerate() {
            for (j, zj) in z.iter().enumerate() {
                self.ztz[(i, j)] += zi * zj;
            }
            for (k, y) in next.iter().enumerate() {
                self.zty[(i, k)] += zi * y;
            }
        }
        for (k, y) in next.iter().enumerate() {
            self.yty[k] += y * y;
        }
        self.n += 1;
        self.model = None;
    }

    /// Whether a model can be fitted from the transitions so far.
    pub fn ready(&mut self) -> bool {
        self.model().is_some()
    }

    /// The model of the transitions so far (fitted again only after `add`).
    fn model(&mut self) -> Option<&Model> {
        self.refit_if_stale();
        self.model.as_ref().and_then(|m| m.as_ref())
    }

    fn refit_if_stale(&mut self) {
        if self.model.is_none() {
            self.model = Some(self.fit());
        }
    }

    fn fit(&self) -> Option<Model> {
        let (d, nu) = (self.d, self.nu);
        let p = d + nu + 1;
        if self.n < 2 * p {
            return None;
        }
        let ridge = DMatrix::identity(p, p) * (1e-9 * (1.0 + self.ztz.diagonal().amax()));
        let theta = (&self.ztz + ridge).cholesky()?.solve(&self.zty); // p x d
        if theta.iter().any(|v| !v.is_finite()) {
            return None;
        }
        // Σ r² = Σ y² − 2 θᵀZᵀY + θᵀZᵀZθ per output
        let fitted = &self.ztz * &theta;
        let rms = (0..d)
            .map(|k| {
                let sse = self.yty[k] - 2.0 * theta.column(k).dot(&self.zty.column(k))
                    + theta.column(k).dot(&fitted.column(k));
                (sse.max(0.0) / self.n as f64).sqrt()
            })
            .collect();
        Some(Model {
            a: theta.rows(0, d).transpose(),
            b: theta.rows(d, nu).transpose(),
            c: theta.row(d + nu).transpose(),
            rms,
        })
    }

    /// The control to send instead of `u` in state `x`, if the shield replaces it.
    pub fn replacement(&mut self, x: &[f64], u: &[f64]) -> Option<Vec<f64>> {
        match self.check(x, u) {
            Verdict::Replace(b) => Some(b),
            Verdict::Keep | Verdict::Unknown => None,
        }
    }

    /// Keep `u` in state `x`, replace it by a backup, or no verdict (no model yet).
    pub fn check(&mut self, x: &[f64], u: &[f64]) -> Verdict {
        self.refit_if_stale();
        let (hard, backups, lookahead) = (&self.hard, &self.backups, self.lookahead);
        let Some(Some(m)) = &self.model else {
            return Verdict::Unknown;
        };
        let x = DVector::from_column_slice(x);
        let uv = DVector::from_column_slice(u);
        let after_u = m.step(&x, &uv);
        // the way u moves each limited entry: what a backup has to stop
        let dir: Vec<f64> = hard
            .iter()
            .map(|l| sign(after_u[l.entry] - x[l.entry]))
            .collect();
        let room_u = backups
            .iter()
            .map(|b| room(m, hard, lookahead, &dir, &x, &after_u, b))
            .fold(f64::NEG_INFINITY, f64::max);
        if room_u >= 0.0 {
            return Verdict::Keep;
        }
        let mut best: Option<(f64, &DVector<f64>)> = None;
        for b in backups {
            let r = room(m, hard, lookahead, &dir, &x, &m.step(&x, b), b);
            if best.is_none_or(|(rb, _)| r > rb) {
                best = Some((r, b));
            }
        }
        match best {
            Some((r, b)) if r > room_u => Verdict::Replace(b.iter().copied().collect()),
            _ => Verdict::Keep,
        }
    }
}

impl Study {
    /// The shield for the next episode, with every learnable transition so far (None: no hard
    /// limit in force, or `constraints.shield = false`).
    pub(super) fn shield(&self) -> Option<Shield> {
        if !self.cfg.constraints.shield {
            return None;
        }
        let hard = self
            .limits
            .iter()
            .filter(|l| l.limit.hard)
            .map(|l| HardLimit {
                entry: l.limit.entry,
                lower: l.limit.lower.unwrap_or(f64::NEG_INFINITY),
                upper: l.limit.upper.unwrap_or(f64::INFINITY),
            })
            .collect();
        let (lo, hi) = (&self.info.control_min, &self.info.control_max);
        let mut sh = Shield::new(self.task.target.len(), lo, hi, hard, self.horizon)?;
        for e in &self.episodes {
            for t in 0..e.learnable() {
                let (x, next) = self.transition(&e.states[t], &e.states[t + 1]);
                sh.add(&x, &e.controls[t], &next);
            }
        }
        Some(sh)
    }
}

fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The least room (distance inside the narrowed bounds; negative: outside) of the hard-limited
/// entries over y_1 (the state one step after x) and on while the backup `b` holds: entry i is
/// checked while it keeps moving the way `dir[i]` says (the way the control under test moves
/// it; 0: the way it first moves), at most `lookahead` steps.
fn room(
    m: &Model,
    hard: &[HardLimit],
    lookahead: usize,
    dir: &[f64],
    x: &DVector<f64>,
    y1: &DVector<f64>,
    b: &DVector<f64>,
) -> f64 {
    let inside = |l: &HardLimit, v: f64, j: usize| {
        let s = Z_ERR * m.rms[l.entry] * (j as f64).sqrt();
        (v - (l.lower + s)).min((l.upper - s) - v)
    };
    // y_1 itself must be inside, whichever way it went; every state checked keeps room for
    // one more step of its own travel (the plant's own monitor acts between the steps, on
    // where the motion is heading)
    let mut worst = hard
        .iter()
        .map(|l| inside(l, y1[l.entry], 1) - (y1[l.entry] - x[l.entry]).abs())
        .fold(f64::INFINITY, f64::min);
    let mut dir = dir.to_vec();
    let mut active = vec![true; hard.len()];
    let (mut y, mut next) = (x.clone(), y1.clone());
    for j in 1..=lookahead + 1 {
        for (i, l) in hard.iter().enumerate() {
            if !active[i] {
                continue;
            }
            let inc = next[l.entry] - y[l.entry];
            if dir[i] == 0.0 {
                dir[i] = sign(inc);
            } else if inc * dir[i] <= 0.0 {
                active[i] = false;
                continue;
            }
            worst = worst.min(inside(l, next[l.entry], j) - inc.abs());
        }
        if !active.iter().any(|a| *a) {
            break;
        }
        y = next;
        next = m.step(&y, b);
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use pilco_core::predict::synthetic::zoh;

    fn di_shield() -> Shield {
        let hard = vec![HardLimit {
            entry: 0,
            lower: -1.0,
            upper: 6.0,
        }];
        let mut s = Shield::new(2, &[-4.0], &[4.0], hard, 40).expect("a limit");
        let mut rng = pilco_gauss::rng::Rng::new(5);
        for _ in 0..30 {
            let x = [rng.range(0.0, 5.0), rng.range(-3.0, 3.0)];
            let u = rng.range(-4.0, 4.0);
            s.add(&x, &[u], &zoh(x, u));
        }
        s
    }

    #[test]
    fn no_limit_no_shield_and_no_model_before_enough_data() {
        assert!(Shield::new(2, &[-4.0], &[4.0], vec![], 40).is_none());
        let hard = vec![HardLimit {
            entry: 0,
            lower: -1.0,
            upper: f64::INFINITY,
        }];
        let mut s = Shield::new(2, &[-4.0], &[4.0], hard, 40).unwrap();
        for i in 0..7 {
            let x = [i as f64 * 0.1, 0.5];
            s.add(&x, &[1.0 - 0.3 * i as f64], &zoh(x, 1.0 - 0.3 * i as f64));
            assert_eq!(
                s.check(&x, &[0.0]),
                Verdict::Unknown,
                "{} transitions",
                i + 1
            );
        }
    }

    #[test]
    fn keeps_controls_with_room_and_brakes_before_the_wall() {
        let mut s = di_shield();
        assert!(s.ready());
        // far from the bounds, at rest: anything goes
        assert_eq!(s.check(&[2.5, 0.0], &[4.0]), Verdict::Keep);
        // 3 m/s towards the wall at 6 m from 5 m: pushing on (to 5.34 m, 3.8 m/s) leaves
        // 3.8²/16 = 0.9 m of full braking, too much, so full braking is applied (it stops at
        // 5.26 m + 2.2²/16 = 5.6 m)
        assert_eq!(s.check(&[5.0, 3.0], &[4.0]), Verdict::Replace(vec![-4.0]));
        // braking already is kept, and pushing from 4.2 m still leaves room
        assert_eq!(s.check(&[5.0, 3.0], &[-4.0]), Verdict::Keep);
        assert_eq!(s.check(&[4.2, 3.0], &[4.0]), Verdict::Keep);
        // backwards towards −1 m at 2.5 m/s: −1 from −0.5 m leaves −0.76 m at 2.7 m/s, from
        // which full braking ends at −1.19 m; full forward push instead (stops at −0.88 m)
        assert_eq!(s.check(&[-0.5, -2.5], &[-1.0]), Verdict::Replace(vec![4.0]));
        // from −0.3 m braking would end at −0.99 m: inside, but not by one more step's travel
        assert_eq!(s.check(&[-0.3, -2.5], &[-1.0]), Verdict::Replace(vec![4.0]));
        // from −0.2 m the same control leaves room (braking ends at −0.89 m)
        assert_eq!(s.check(&[-0.2, -2.5], &[-1.0]), Verdict::Keep);
        // just inside, still moving out: whatever is asked, the push that turns it soonest
        assert_eq!(
            s.check(&[-0.976, -0.5], &[0.11]),
            Verdict::Replace(vec![4.0])
        );
    }

    #[test]
    fn a_shielded_random_walk_stays_inside() {
        // uniform random controls on the double integrator leave [−1, 6] from 0 within a few
        // seconds; shielded, the noise-free position never does
        let mut s = di_shield();
        let mut rng = pilco_gauss::rng::Rng::new(9);
        let (mut x, mut replaced, mut unshielded) = ([0.0, 0.0], 0, [0.0f64, 0.0]);
        let mut left = false;
        for _ in 0..400 {
            let u = rng.range(-4.0, 4.0);
            unshielded = zoh(unshielded, u);
            left |= !(-1.0..=6.0).contains(&unshielded[0]);
            let a = match s.check(&x, &[u]) {
                Verdict::Replace(b) => {
                    replaced += 1;
                    b[0]
                }
                _ => u,
            };
            let next = zoh(x, a);
            s.add(&x, &[a], &next);
            x = next;
            assert!((-1.0..=6.0).contains(&x[0]), "left the limits at {x:?}");
        }
        assert!(left, "the unshielded walk should leave the limits");
        assert!(
            replaced > 0 && replaced < 200,
            "{replaced} controls replaced"
        );
    }
}
