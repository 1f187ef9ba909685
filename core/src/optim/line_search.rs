//! Moré–Thuente line search (MINPACK-2 `dcsrch`/`dcstep`), finding a step that satisfies the
//! strong Wolfe conditions `f(a) <= f(0) + ftol a f'(0)` and `|f'(a)| <= gtol |f'(0)|`.
//! A trial step with a non-finite value or slope is treated as too long: the search backs off
//! towards the best step so far and caps further trials below it.

/// Line-search tolerances and limits.
#[derive(Clone, Copy, Debug)]
pub struct LineSearchParams {
    pub ftol: f64,
    pub gtol: f64,
    pub xtol: f64,
    pub stpmin: f64,
    pub stpmax: f64,
    /// Largest number of function evaluations in one search.
    pub max_evals: usize,
    /// A decrease of f at or below this is no progress to the caller (L-BFGS: its `ftol`
    /// times max(|f|, 1)). Once the bracket lies within steps whose first-order decrease,
    /// `-f'(0) a`, is at most this, the search stops with its best step: at a noisy minimum
    /// the bracket's other end is a step that raised f, and the trials between would only
    /// sample the noise. 0: never.
    pub negligible: f64,
}

impl Default for LineSearchParams {
    fn default() -> Self {
        LineSearchParams {
            ftol: 1e-4,
            gtol: 0.9,
            xtol: 1e-12,
            stpmin: 1e-20,
            stpmax: 1e20,
            max_evals: 20,
            negligible: 0.0,
        }
    }
}

/// Result of a line search: the accepted step, its value and slope, evaluations used, and
/// whether the Wolfe conditions hold (false: the best step found is returned anyway).
#[derive(Clone, Copy, Debug)]
pub struct LineSearchResult {
    pub step: f64,
    pub f: f64,
    pub g: f64,
    pub evals: usize,
    pub converged: bool,
}

#[allow(clippy::too_many_arguments)]
fn dcstep(
    stx: &mut f64,
    fx: &mut f64,
    dx: &mut f64,
    sty: &mut f64,
    fy: &mut f64,
    dy: &mut f64,
    stp: &mut f64,
    fp: f64,
    dp: f64,
    brackt: &mut bool,
    stpmin: f64,
    stpmax: f64,
) {
    let sgnd = dp * (*dx / dx.abs());
    let stpf;
    if fp > *fx {
        let theta = 3.0 * (*fx - fp) / (*stp - *stx) + *dx + dp;
        let s = theta.abs().max(dx.abs()).max(dp.abs());
        let mut gamma = s * ((theta / s).powi(2) - (*dx / s) * (dp / s)).max(0.0).sqrt();
        if *stp < *stx {
            gamma = -gamma;
        }
        let p = (gamma - *dx) + theta;
        let q = ((gamma - *dx) + gamma) + dp;
        let r = p / q;
        let stpc = *stx + r * (*stp - *stx);
        let stpq = *stx + ((*dx / ((*fx - fp) / (*stp - *stx) + *dx)) / 2.0) * (*stp - *stx);
        stpf = if (stpc - *stx).abs() < (stpq - *stx).abs() {
            stpc
        } else {
            stpc + (stpq - stpc) / 2.0
        };
        *brackt = true;
    } else if sgnd < 0.0 {
        let theta = 3.0 * (*fx - fp) / (*stp - *stx) + *dx + dp;
        let s = theta.abs().max(dx.abs()).max(dp.abs());
        let mut gamma = s * ((theta / s).powi(2) - (*dx / s) * (dp / s)).max(0.0).sqrt();
        if *stp > *stx {
            gamma = -gamma;
        }
        let p = (gamma - dp) + theta;
        let q = ((gamma - dp) + gamma) + *dx;
        let r = p / q;
        let stpc = *stp + r * (*stx - *stp);
        let stpq = *stp + (dp / (dp - *dx)) * (*stx - *stp);
        stpf = if (stpc - *stp).abs() > (stpq - *stp).abs() {
            stpc
        } else {
            stpq
        };
        *brackt = true;
    } else if dp.abs() < dx.abs() {
        let theta = 3.0 * (*fx - fp) / (*stp - *stx) + *dx + dp;
        let s = theta.abs().max(dx.abs()).max(dp.abs());
        let mut gamma = s * ((theta / s).powi(2) - (*dx / s) * (dp / s)).max(0.0).sqrt();
        if *stp > *stx {
            gamma = -gamma;
        }
        let p = (gamma - dp) + theta;
        let q = (gamma + (*dx - dp)) + gamma;
        let r = p / q;
        let stpc = if r < 0.0 && gamma != 0.0 {
            *stp + r * (*stx - *stp)
        } else if *stp > *stx {
            stpmax
        } else {
            stpmin
        };
        let stpq = *stp + (dp / (dp - *dx)) * (*stx - *stp);
        if *brackt {
            let mut f = if (stpc - *stp).abs() < (stpq - *stp).abs() {
                stpc
            } else {
                stpq
            };
            f = if *stp > *stx {
                f.min(*stp + 0.66 * (*sty - *stp))
            } else {
                f.max(*stp + 0.66 * (*sty - *stp))
            };
            stpf = f;
        } else {
            let f = if (stpc - *stp).abs() > (stpq - *stp).abs() {
                stpc
            } else {
                stpq
            };
            stpf = f.min(stpmax).max(stpmin);
        }
    } else if *brackt {
        let theta = 3.0 * (fp - *fy) / (*sty - *stp) + *dy + dp;
        let s = theta.abs().max(dy.abs()).max(dp.abs());
        let mut gamma = s * ((theta / s).powi(2) - (*dy / s) * (dp / s)).max(0.0).sqrt();
        if *stp > *sty {
            gamma = -gamma;
        }
        let p = (gamma - dp) + theta;
        let q = ((gamma - dp) + gamma) + *dy;
        let r = p / q;
        stpf = *stp + r * (*sty - *stp);
    } else if *stp > *stx {
        stpf = stpmax;
    } else {
        stpf = stpmin;
    }
    if fp > *fx {
        *sty = *stp;
        *fy = fp;
        *dy = dp;
    } else {
        if sgnd < 0.0 {
            *sty = *stx;
            *fy = *fx;
            *dy = *dx;
        }
        *stx = *stp;
        *fx = fp;
        *dx = dp;
    }
    *stp = stpf;
}

/// Search along a descent direction. `phi(a)` returns (f, f') at step a; `f0`, `g0` are the
/// values at a = 0 (`g0 < 0`); `stp` is the first trial step.
pub fn more_thuente(
    mut phi: impl FnMut(f64) -> (f64, f64),
    f0: f64,
    g0: f64,
    stp: f64,
    prm: &LineSearchParams,
) -> LineSearchResult {
    let (xtrapl, xtrapu) = (1.1, 4.0);
    let mut stp = stp.clamp(prm.stpmin, prm.stpmax);
    let mut stpmax = prm.stpmax;
    let mut brackt = false;
    let mut stage1 = true;
    let gtest = prm.ftol * g0;
    let mut width = prm.stpmax - prm.stpmin;
    let mut width1 = 2.0 * width;
    let (mut stx, mut fx, mut gx) = (0.0, f0, g0);
    let (mut sty, mut fy, mut gy): (f64, f64, f64) = (0.0, f0, g0);
    let (mut stmin, mut stmax) = (0.0, stp + xtrapu * stp);
    let mut best = LineSearchResult {
        step: 0.0,
        f: f0,
        g: g0,
        evals: 0,
        converged: false,
    };
    for evals in 1..=prm.max_evals {
        let (f, g) = phi(stp);
        best.evals = evals;
        if !f.is_finite() || !g.is_finite() {
            // Too far: back off towards the best point and never try this far again.
            stpmax = 0.9 * stp;
            stp = stx + 0.25 * (stp - stx);
            if brackt {
                sty = sty.min(stpmax);
            }
            continue;
        }
        if f < best.f {
            best = LineSearchResult {
                step: stp,
                f,
                g,
                evals,
                converged: false,
            };
        }
        let ftest = f0 + stp * gtest;
        if stage1 && f <= ftest && g >= 0.0 {
            stage1 = false;
        }
        if f <= ftest && g.abs() <= prm.gtol * (-g0) {
            return LineSearchResult {
                step: stp,
                f,
                g,
                evals,
                converged: true,
            };
        }
        if (brackt && (stp <= stmin || stp >= stmax))
            || (brackt && stmax - stmin <= prm.xtol * stmax)
        {
            break;
        }
        if stp >= stpmax && f <= ftest && g <= gtest {
            break;
        }
        if stp <= prm.stpmin && (f > ftest || g >= gtest) {
            break;
        }
        if stage1 && f <= fx && f > ftest {
            let (mut fxm, mut fym) = (fx - stx * gtest, fy - sty * gtest);
            let (mut gxm, mut gym) = (gx - gtest, gy - gtest);
            let fm = f - stp * gtest;
            dcstep(
                &mut stx,
                &mut fxm,
                &mut gxm,
                &mut sty,
                &mut fym,
                &mut gym,
                &mut stp,
                fm,
                g - gtest,
                &mut brackt,
                stmin,
                stmax,
            );
            fx = fxm + stx * gtest;
            fy = fym + sty * gtest;
            gx = gxm + gtest;
            gy = gym + gtest;
        } else {
            dcstep(
                &mut stx,
                &mut fx,
                &mut gx,
                &mut sty,
                &mut fy,
                &mut gy,
                &mut stp,
                f,
                g,
                &mut brackt,
                stmin,
                stmax,
            );
        }
        if brackt && -g0 * stx.max(sty) <= prm.negligible {
            break;
        }
        if brackt {
            if (sty - stx).abs() >= 0.66 * width1 {
                stp = stx + 0.5 * (sty - stx);
            }
            width1 = width;
            width = (sty - stx).abs();
            stmin = stx.min(sty);
            stmax = stx.max(sty);
        } else {
            stmin = stp + xtrapl * (stp - stx);
            stmax = stp + xtrapu * (stp - stx);
        }
        stp = stp.clamp(prm.stpmin, stpmax);
        if (brackt && (stp <= stmin || stp >= stmax))
            || (brackt && stmax - stmin <= prm.xtol * stmax)
        {
            stp = stx;
        }
    }
    best
}
