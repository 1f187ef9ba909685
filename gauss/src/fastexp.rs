//! A branch-free `exp` that the compiler can vectorise, for the n² kernel evaluations of
//! moment matching. Accurate to about 2 ulp on the range used here; arguments below -708 give
//! 0 and above 709 saturate (neither occurs for sane hyper-parameters). The fused kernel's
//! vector version ([`crate::lanes::F64x8::exp`]) performs the same operations lane by lane.

pub(crate) const LOG2E: f64 = std::f64::consts::LOG2_E;
pub(crate) const LN2_HI: f64 = 6.931_471_803_691_238_2e-1;
pub(crate) const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
/// 1.5 * 2^52: adding it rounds to the nearest integer and leaves that integer in the low bits.
pub(crate) const ROUND: f64 = 6_755_399_441_055_744.0;
/// 1/k!, k = 0..13.
pub(crate) const TAYLOR: [f64; 14] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5_040.0,
    1.0 / 40_320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
];

/// exp(x) without branches (Taylor series of degree 13 after reduction to |r| <= ln2/2).
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    let x = x.clamp(-708.0, 709.0);
    let t = x * LOG2E + ROUND;
    let n = t - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    // sum_{k=0..13} r^k / k! by Estrin's scheme: a dependency chain of ~8 operations instead of
    // Horner's 26, so the vectorised loops are not latency-bound.
    const C: [f64; 14] = TAYLOR;
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let p01 = C[0] + C[1] * r;
    let p23 = C[2] + C[3] * r;
    let p45 = C[4] + C[5] * r;
    let p67 = C[6] + C[7] * r;
    let p89 = C[8] + C[9] * r;
    let pab = C[10] + C[11] * r;
    let pcd = C[12] + C[13] * r;
    let q0 = p01 + p23 * r2;
    let q1 = p45 + p67 * r2;
    let q2 = p89 + pab * r2;
    let s0 = q0 + q1 * r4;
    let s1 = q2 + pcd * r4;
    let p = s0 + s1 * r8;
    let ni = (t.to_bits() as i64).wrapping_sub(ROUND.to_bits() as i64);
    let scale = f64::from_bits(((ni + 1023) as u64) << 52);
    p * scale
}

/// exp of every entry, in place.
pub fn exp_in_place(xs: &mut [f64]) {
    for x in xs.iter_mut() {
        *x = exp(*x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_std_exp_to_a_few_ulp() {
        let mut worst = 0.0f64;
        let mut x = -700.0;
        while x < 700.0 {
            let (a, b) = (exp(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
            x += 0.0137;
        }
        assert!(worst < 1e-15, "worst relative error {worst}");
        assert_eq!(exp(0.0), 1.0);
        assert!((exp(-1000.0) / (-708.0f64).exp() - 1.0).abs() < 1e-14);
    }
}
