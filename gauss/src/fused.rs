//! A fused multiply-add along a row, `y[a] = fma(m[a], x, y[a])` (one rounding per term), with
//! the CPU's FMA instruction where it has one: for code that must reproduce the bits of a
//! product that matrixmultiply fused (`pilco_core::predict::kron`). Without the instruction
//! (x86-64 before FMA, wasm) the same values come from the software `mul_add`, slowly.

/// `y[a] = fma(m[a], x, y[a])` for every a < min(len y, len m).
pub fn fma_axpy(y: &mut [f64], m: &[f64], x: f64) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has FMA.
        return unsafe { fma_axpy_x86(y, m, x) };
    }
    fma_axpy_plain(y, m, x)
}

#[inline(always)]
fn fma_axpy_plain(y: &mut [f64], m: &[f64], x: f64) {
    for (ya, ma) in y.iter_mut().zip(m) {
        *ya = ma.mul_add(x, *ya);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
fn fma_axpy_x86(y: &mut [f64], m: &[f64], x: f64) {
    fma_axpy_plain(y, m, x)
}

#[cfg(test)]
mod tests {
    #[test]
    fn one_rounding_per_term() {
        // (1+2⁻³⁰)(1−2⁻³⁰) − 1 = −2⁻⁶⁰ exactly; a rounded product would give 0.
        let e = 2f64.powi(-30);
        let mut y = vec![-1.0, 2.0];
        super::fma_axpy(&mut y, &[1.0 + e, 0.5], 1.0 - e);
        assert_eq!(y[0], -(2f64.powi(-60)));
        assert_eq!(y[1], 2.0 + 0.5 * (1.0 - e));
    }
}
