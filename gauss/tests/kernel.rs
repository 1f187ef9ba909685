//! The optimised n² kernel (chunked, symmetric, parallel row blocks) against a plain double loop.

use nalgebra::{DMatrix, DVector};
use pilco_gauss::kernel::{KernelInput, pair_kernel};
use pilco_gauss::rng::Rng;

fn naive(
    inp: &KernelInput<'_>,
) -> (
    f64,
    Vec<f64>,
    Vec<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    Vec<f64>,
    Vec<f64>,
) {
    let n = inp.alpha.len();
    let d = inp.u.ncols();
    let (mut r, mut c, mut qb, mut qtb) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut gnu, mut gtnu) = (DMatrix::zeros(n, d), DMatrix::zeros(n, d));
    let mut sum = 0.0;
    for i in 0..n {
        for j in 0..n {
            let e = inp.alpha[i]
                + inp.gamma[j]
                + (0..d).map(|k| inp.u[(i, k)] * inp.xi[(j, k)]).sum::<f64>();
            let q = e.exp();
            let g = (inp.wa[i] * inp.wb[j] - inp.ik.map_or(0.0, |m| m[(i, j)])) * q;
            sum += g;
            r[i] += g;
            c[j] += g;
            qb[i] += q * inp.wb[j];
            qtb[j] += q * inp.wa[i];
            for k in 0..d {
                gnu[(i, k)] += g * inp.nu[(j, k)];
                gtnu[(j, k)] += g * inp.nu[(i, k)];
            }
        }
    }
    (sum, r, c, gnu, gtnu, qb, qtb)
}

fn close(what: &str, a: &[f64], b: &[f64]) {
    let scale = b.iter().fold(1e-300f64, |m, x| m.max(x.abs()));
    let err = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(
        err <= 1e-11 * scale,
        "{what}: max diff {err:.2e} (scale {scale:.2e})"
    );
}

#[test]
fn optimised_kernel_matches_a_plain_loop() {
    let mut rng = Rng::new(12);
    for (n, d, symmetric, with_ik) in [
        (37, 2, false, false),
        (300, 3, true, true),
        (301, 3, false, false),
        (250, 2, true, false),
        (9, 4, true, true),
        (45, 1, false, false),
        (70, 10, true, true),
        (33, 9, false, false),
        (260, 5, true, true),
    ] {
        let nu = DMatrix::from_fn(n, d, |_, _| rng.normal());
        let ia: Vec<f64> = (0..d).map(|_| rng.range(0.3, 1.0)).collect();
        let ib: Vec<f64> = if symmetric {
            ia.clone()
        } else {
            (0..d).map(|_| rng.range(0.3, 1.0)).collect()
        };
        let zeta = DMatrix::from_fn(n, d, |i, k| nu[(i, k)] * ia[k]);
        let xi = DMatrix::from_fn(n, d, |i, k| nu[(i, k)] * ib[k]);
        let omega = DMatrix::from_fn(d, d, |i, j| if i == j { 0.3 } else { 0.05 });
        let u = &zeta * &omega;
        let alpha: Vec<f64> = (0..n)
            .map(|i| -0.5 * (0..d).map(|k| nu[(i, k)].powi(2) * ia[k]).sum::<f64>())
            .collect();
        let gamma: Vec<f64> = if symmetric {
            alpha.clone()
        } else {
            (0..n)
                .map(|i| -0.5 * (0..d).map(|k| nu[(i, k)].powi(2) * ib[k]).sum::<f64>())
                .collect()
        };
        let wa: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let wb: Vec<f64> = if symmetric {
            wa.clone()
        } else {
            (0..n).map(|_| rng.normal()).collect()
        };
        let a = DMatrix::from_fn(n, n, |_, _| 0.1 * rng.normal());
        let ikm = &a * a.transpose();
        let inp = KernelInput {
            alpha: &alpha,
            gamma: &gamma,
            u: &u,
            xi: &xi,
            nu: &nu,
            wa: &wa,
            wb: &wb,
            ik: with_ik.then_some(&ikm),
            symmetric,
            reductions: true,
            qb: true,
        };
        let out = pair_kernel(&inp);
        let (sum, r, c, gnu, gtnu, qb, qtb) = naive(&inp);
        let tag = format!("n={n} d={d} sym={symmetric}");
        close(&format!("{tag} sum"), &[out.sum], &[sum]);
        let ikq: f64 = match inp.ik {
            Some(m) => (0..n)
                .map(|i| {
                    (0..n)
                        .map(|j| {
                            m[(i, j)]
                                * (inp.alpha[i]
                                    + inp.gamma[j]
                                    + (0..d).map(|k| inp.u[(i, k)] * inp.xi[(j, k)]).sum::<f64>())
                                .exp()
                        })
                        .sum::<f64>()
                })
                .sum(),
            None => 0.0,
        };
        close(&format!("{tag} iK.Q"), &[out.ikq], &[ikq]);
        close(&format!("{tag} r"), out.r.as_slice(), &r);
        close(&format!("{tag} c"), out.cc.as_slice(), &c);
        close(&format!("{tag} G nu"), out.gnu.as_slice(), gnu.as_slice());
        close(
            &format!("{tag} G' nu"),
            out.gtnu.as_slice(),
            gtnu.as_slice(),
        );
        let (q1, q2) = out.qb.unwrap();
        close(&format!("{tag} Q wb"), q1.as_slice(), &qb);
        close(&format!("{tag} Q' wa"), q2.as_slice(), &qtb);
        let plain = pair_kernel(&KernelInput {
            reductions: false,
            qb: false,
            ..inp
        });
        close(
            &format!("{tag} sum without reductions"),
            &[plain.sum],
            &[sum],
        );
        // Without the reductions: the same row sums, and zeros of the right shapes for the
        // reductions it did not form (a non-symmetric pair's column sums, G ν, Gᵀ ν).
        assert_eq!(plain.r, out.r, "{tag}: row sums without reductions");
        assert_eq!(plain.gnu.shape(), (n, d), "{tag}");
        assert_eq!(plain.gtnu.shape(), (n, d), "{tag}");
        assert_eq!(plain.cc.len(), n, "{tag}");
        assert!(plain.gnu.iter().chain(plain.gtnu.iter()).all(|x| *x == 0.0));
        if !symmetric {
            assert!(plain.cc.iter().all(|x| *x == 0.0), "{tag}: column sums");
        }
        assert!(plain.qb.is_none(), "{tag}");
        let _ = DVector::<f64>::zeros(0);
    }
}
