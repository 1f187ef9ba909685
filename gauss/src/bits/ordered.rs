//! `Wᵀ C` with every entry one sum over the rows in order — the bits of summing each entry on
//! its own, `init + w_0j c_0l + w_1j c_1l + …` — but eight of the sums run side by side (a tile
//! of 2 columns of W by 4 of C), so their additions overlap instead of waiting on each other.
//! For the moment-matching reductions `νᵀ diag(w) ν` and the third moments of dV/ds, whose
//! D² and D³ sums over the n training inputs were chains of dependent additions.

/// `S = Wᵀ C` for W (n x m) and C (n x d), both column-major slices; S is m x d, column-major
/// (entry (j, l) at `l·m + j`), each entry `init + Σ_i w_ij c_il` summed over i = 0..n in order.
/// Column k (n entries) of a column-major slice.
fn col(a: &[f64], n: usize, k: usize) -> &[f64] {
    &a[k * n..][..n]
}

pub(crate) fn tr_mul_ordered(
    w: &[f64],
    c: &[f64],
    n: usize,
    m: usize,
    d: usize,
    init: f64,
) -> Vec<f64> {
    assert!(
        w.len() == n * m && c.len() == n * d,
        "tr_mul_ordered: W is not {n} x {m} or C not {n} x {d}"
    );
    let mut out = vec![init; m * d];
    if n == 0 {
        return out;
    }
    let mut j = 0;
    while j + 2 <= m {
        let (w0, w1) = (col(w, n, j), col(w, n, j + 1));
        let mut l = 0;
        while l + 4 <= d {
            let (c0, c1, c2, c3) = (
                col(c, n, l),
                col(c, n, l + 1),
                col(c, n, l + 2),
                col(c, n, l + 3),
            );
            let mut a = [init; 8];
            for i in 0..n {
                let (x, y) = (w0[i], w1[i]);
                a[0] += x * c0[i];
                a[1] += x * c1[i];
                a[2] += x * c2[i];
                a[3] += x * c3[i];
                a[4] += y * c0[i];
                a[5] += y * c1[i];
                a[6] += y * c2[i];
                a[7] += y * c3[i];
            }
            for q in 0..4 {
                out[(l + q) * m + j] = a[q];
                out[(l + q) * m + j + 1] = a[4 + q];
            }
            l += 4;
        }
        for l in l..d {
            let cl = col(c, n, l);
            let (mut a0, mut a1) = (init, init);
            for i in 0..n {
                a0 += w0[i] * cl[i];
                a1 += w1[i] * cl[i];
            }
            out[l * m + j] = a0;
            out[l * m + j + 1] = a1;
        }
        j += 2;
    }
    for j in j..m {
        let wj = col(w, n, j);
        for l in 0..d {
            let cl = col(c, n, l);
            let mut a = init;
            for i in 0..n {
                a += wj[i] * cl[i];
            }
            out[l * m + j] = a;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Every entry has the bits of its own sum in order, for every shape of the tiles'
    /// remainders, from +0 and from −0 (a column of −0 terms keeps the sign of `init`).
    #[test]
    fn every_entry_is_its_own_sum_in_order() {
        let mut rng = Rng::new(5);
        for (n, m, d) in [
            (0, 3, 2),
            (1, 1, 1),
            (7, 2, 4),
            (40, 5, 6),
            (33, 9, 7),
            (12, 36, 6),
        ] {
            let mut w: Vec<f64> = (0..n * m).map(|_| rng.normal()).collect();
            let mut c: Vec<f64> = (0..n * d).map(|_| rng.normal() * 1e3).collect();
            if m > 0 && d > 0 {
                // W's first column −0 and C's first positive: every term of entry (0, 0) is
                // −0, so its sum is −0 only from −0 (a start other than `init` shows)
                w[..n].iter_mut().for_each(|v| *v = -0.0);
                c[..n].iter_mut().for_each(|v| *v = v.abs() + 1.0);
            }
            for init in [0.0, -0.0] {
                let s = tr_mul_ordered(&w, &c, n, m, d, init);
                assert_eq!(s.len(), m * d);
                if m > 0 && d > 0 {
                    assert_eq!(s[0].to_bits(), init.to_bits(), "n={n} m={m} d={d}: Σ of −0");
                }
                for j in 0..m {
                    for l in 0..d {
                        let mut want = init;
                        for i in 0..n {
                            want += w[j * n + i] * c[l * n + i];
                        }
                        let got = s[l * m + j];
                        assert_eq!(got.to_bits(), want.to_bits(), "n={n} m={m} d={d} ({j},{l})");
                    }
                }
            }
        }
    }
}
