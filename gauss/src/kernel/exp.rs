//! A branch-free `exp` that the compiler can vectorise, for the n² kernel evaluations of
//! moment matching. Accurate to about 2 ulp on the range used here; arguments below -708 give
//! 0 and above 709 saturate (neither occurs for sane hyper-parameters). The fused kernel's
//! vector version ([`crate::kernel::lanes::Lanes::exp`]) performs the same operations lane by lane,
//! with no FMA, so every version (AVX-512, AVX2, plain arrays, this scalar one, wasm) gives
//! the same bits.
//!
//! The method (as fdlibm's and musl's `exp`, with their 16-entry table): write x as
//! (16k + j)·ln2/16 plus r, with the integer n = 16k + j nearest to 16x/ln2, so |r| ≤ ln2/32
//! ≈ 0.0217; then exp(x) = 2^k · 2^(j/16) · exp(r), exp(r) by its Taylor polynomial of degree 7
//! (the first term left out is r⁸/8! ≤ 1.2e-18, relative), and 2^k · 2^(j/16) formed exactly
//! by adding k to the exponent bits of the table entry 2^(j/16).

/// 16/ln2.
pub(crate) const INV_STEP: f64 = 23.083_120_654_223_414;
/// ln2/16 in two parts: the high part has 32 significant bits, so n·STEP_HI is exact for
/// |n| < 2^21 (here |n| ≤ 16 366).
pub(crate) const STEP_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000) / 16.0;
pub(crate) const STEP_LO: f64 = 1.908_214_929_270_587_7e-10 / 16.0;
/// 1.5 * 2^52: adding it rounds to the nearest integer and leaves that integer in the low bits.
pub(crate) const ROUND: f64 = 6_755_399_441_055_744.0;
/// The bits of [`ROUND`] less 1023·16: t's bits minus this are n + 1023·16, which is ≥ 0 on the
/// clamped range, so its low 4 bits are j and the rest is k + 1023 (the biased exponent of 2^k).
pub(crate) const ROUND_BIAS: i64 = ROUND.to_bits() as i64 - 1023 * 16;
/// The mantissa bits of 2^(j/16), j = 0, …, 15 (each correctly rounded; the exponent field, 1023
/// for all of them, is left out so that adding (k + 1023) << 52 gives 2^k · 2^(j/16)).
pub(crate) const MANTISSA: [u64; 16] = [
    0x0000_0000_0000_0000,
    0x0000_b558_6cf9_890f,
    0x0001_72b8_3c7d_517b,
    0x0002_387a_6e75_6238,
    0x0003_06fe_0a31_b715,
    0x0003_dea6_4c12_3422,
    0x0004_bfda_d536_2a27,
    0x0005_ab07_dd48_5429,
    0x0006_a09e_667f_3bcd,
    0x0007_a114_73eb_0187,
    0x0008_ace5_422a_a0db,
    0x0009_c491_82a3_f090,
    0x000a_e89f_995a_d3ad,
    0x000c_199b_dd85_529c,
    0x000d_5818_dcfb_a487,
    0x000e_a4af_a2a4_90da,
];
/// 1/k!, k = 0, …, 7.
pub(crate) const TAYLOR: [f64; 8] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5_040.0,
];

/// 2^k · 2^(j/16) from t = 16x/ln2 + [`ROUND`] (n = 16k + j in its low bits).
#[inline(always)]
pub(crate) fn scale_of_rounded(t: f64) -> f64 {
    let b = (t.to_bits() as i64).wrapping_sub(ROUND_BIAS) as u64;
    f64::from_bits(MANTISSA[(b & 15) as usize] + ((b >> 4) << 52))
}

/// exp(x) without branches (a table of 16 and a Taylor polynomial of degree 7).
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    let x = x.clamp(-708.0, 709.0);
    let t = x * INV_STEP + ROUND;
    let n = t - ROUND;
    let r = (x - n * STEP_HI) - n * STEP_LO;
    // exp(r) − 1 = r + r²(1/2 + r/6) + r⁴((1/24 + r/120) + r²(1/720 + r/5040)), by Estrin's
    // scheme (a short dependency chain); the 1 is added last, to the small sum.
    const C: [f64; 8] = TAYLOR;
    let r2 = r * r;
    let r4 = r2 * r2;
    let q = (r + r2 * (C[2] + C[3] * r)) + r4 * ((C[4] + C[5] * r) + r2 * (C[6] + C[7] * r));
    (1.0 + q) * scale_of_rounded(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_std_exp_to_a_few_ulp() {
        let mut worst = 0.0f64;
        let mut x = -708.0;
        while x < 709.0 {
            let (a, b) = (exp(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
            x += 0.001_37;
        }
        eprintln!("worst relative error against libm: {worst:e}");
        // About 2 ulp (an ulp of 1 is 2.2e-16).
        assert!(worst < 5e-16, "worst relative error {worst}");
        assert_eq!(exp(0.0), 1.0);
        assert!((exp(-1000.0) / (-708.0f64).exp() - 1.0).abs() < 1e-15);
        assert!((exp(1000.0) / 709.0f64.exp() - 1.0).abs() < 1e-15);
        assert!(exp(f64::NAN).is_nan());
    }

    /// The table's entries are 2^(j/16) to within an ulp of the library's exp2, and k is
    /// added to their exponents: exp(x) is libm's to about 2 ulp at x = k·ln2 (j = 0) and just
    /// below it (j = 15, the next lower k) for k from −1021 to 1022, and normal near −708.
    #[test]
    fn the_table_is_two_to_the_sixteenths() {
        for (j, m) in MANTISSA.iter().enumerate() {
            let t = f64::from_bits(m + (1023 << 52));
            let e = (j as f64 / 16.0).exp2();
            assert!((t - e).abs() <= f64::EPSILON, "entry {j}: {t} vs {e}");
        }
        for k in [-1021, -500, -1, 1, 500, 1022] {
            let x = k as f64 * std::f64::consts::LN_2;
            for x in [x, x - std::f64::consts::LN_2 / 17.0] {
                assert!((exp(x) / x.exp() - 1.0).abs() < 5e-16, "x = {x}");
            }
        }
        assert!(exp(-707.99) > 0.0 && exp(-707.99).is_normal());
    }
}
