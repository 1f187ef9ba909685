//! pilco's curbs on GP hyper-parameters (`hypCurb.m`), added to the negative log marginal
//! likelihood. Per output, `lh = [log l_1..log l_D; log sf; log sn]`. Power 30:
//! `((log l_d − log std_d)/log ls)^30` keeps length-scales within a factor `ls` of the data's
//! spread (`ls_short` in place of `ls` below the spread; pilco: the same),
//! `((log sf − log sn)/log snr)^30` bounds the signal-to-noise ratio, and an optional quadratic
//! barrier keeps sn above a noise floor.

/// The curbs against degenerate hyper-parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Curb {
    /// Largest signal-to-noise ratio (pilco: 1000).
    pub snr: f64,
    /// Length-scales stay within this factor of the inputs' std (pilco: 100).
    pub ls: f64,
    /// ... and below the std within this factor (pilco: `ls`).
    pub ls_short: f64,
    /// Sample std (n−1) of each input dimension.
    pub std: Vec<f64>,
    /// Smallest noise std (0 = none).
    pub noise_floor: f64,
}

const POWER: i32 = 30;

pub(super) fn curb_terms(lh: &[f64], d: usize, cb: &Curb, mut g: Option<&mut [f64]>, f: &mut f64) {
    let (lls_long, lls_short) = (cb.ls.ln(), cb.ls_short.ln());
    for k in 0..d {
        let u = lh[k] - cb.std[k].ln();
        let lls = if u < 0.0 { lls_short } else { lls_long };
        *f += (u / lls).powi(POWER);
        if let Some(g) = g.as_deref_mut() {
            g[k] += POWER as f64 * u.powi(POWER - 1) / lls.powi(POWER);
        }
    }
    let lsnr = cb.snr.ln();
    let u = lh[d] - lh[d + 1];
    *f += (u / lsnr).powi(POWER);
    if let Some(g) = g.as_deref_mut() {
        let t = POWER as f64 * u.powi(POWER - 1) / lsnr.powi(POWER);
        g[d] += t;
        g[d + 1] -= t;
    }
    if cb.noise_floor > 0.0 {
        let gap = cb.noise_floor.ln() - lh[d + 1];
        if gap > 0.0 {
            *f += 100.0 * gap * gap;
            if let Some(g) = g.as_deref_mut() {
                g[d + 1] -= 200.0 * gap;
            }
        }
    }
}
