//! The host's side of `pilco:plugin/kernels` (`wit/kernels.wit`): a plugin's n² kernels, run
//! natively on copies of its arguments, with the bits the plugin would get itself
//! ([`pilco_gauss::kernel::offload::pair_kernels_serial`]: one block of rows per pair).
//!
//! Every argument is checked before the kernel runs (the kernel's SIMD loops index by n and
//! d), and one call is bounded ([`MAX_ENTRIES`]), since the plugin's time limit cannot cut a
//! host function off. A refusal is an `Err` the plugin sees (the SDK then computes the kernel
//! itself); nothing here traps or panics on what a plugin sends.

use crate::bindings::kernels::{Host, PairInput, PairOutput, RbfNetwork, RbfOutput};
use crate::plugin::runtime::HostState;
use pilco_gauss::DMatrix;
use pilco_gauss::kernel::KernelInput;

pub mod rbf;

/// Largest sum of n² over the pairs of one call (2^22, e.g. one pair of 2048 points: about 10 ms of native work on a fast core).
pub const MAX_ENTRIES: u64 = 1 << 22;
/// Largest input dimension d.
pub const MAX_D: u32 = 64;
/// Most pairs in one call (the output pairs of 64 GP outputs): bounds the work per call also
/// for many tiny pairs.
pub const MAX_PAIRS: usize = 64 * 65 / 2;
/// Largest Σ n² d over the pairs of one call (the kernel's work grows with d too: 2080 pairs of
/// n = 44 at d = 64 are within the entry limit but take seconds); 2^27 is one pair of 2048
/// points at d = 32.
pub const MAX_WORK: u64 = 1 << 27;

/// One pair's matrices, checked and shaped.
struct Shaped {
    u: DMatrix<f64>,
    xi: DMatrix<f64>,
    nu: DMatrix<f64>,
    ik: Option<DMatrix<f64>>,
}

/// `what` has `len` entries.
fn length(pair: usize, what: &str, got: usize, len: usize) -> Result<(), String> {
    if got == len {
        Ok(())
    } else {
        Err(format!(
            "pairs[{pair}].{what} has {got} entries, expected {len}"
        ))
    }
}

/// Check one pair's lengths against n = `alpha`'s and d, and shape its matrices.
fn shape(k: usize, p: &mut PairInput) -> Result<Shaped, String> {
    let n = p.alpha.len();
    if n == 0 {
        return Err(format!("pairs[{k}].alpha is empty (n must be at least 1)"));
    }
    if !(1..=MAX_D).contains(&p.d) {
        return Err(format!("pairs[{k}].d is {}, expected 1..={MAX_D}", p.d));
    }
    let d = p.d as usize;
    length(k, "gamma", p.gamma.len(), n)?;
    length(k, "wa", p.wa.len(), n)?;
    length(k, "wb", p.wb.len(), n)?;
    for (what, m) in [("u", &p.u), ("xi", &p.xi), ("nu", &p.nu)] {
        length(k, what, m.len(), n * d)?;
    }
    for (what, v) in [
        ("alpha", &p.alpha),
        ("gamma", &p.gamma),
        ("wa", &p.wa),
        ("wb", &p.wb),
        ("u", &p.u),
        ("xi", &p.xi),
        ("nu", &p.nu),
    ] {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(format!(
                "pairs[{k}].{what}[{i}] is {}, not a finite number",
                v[i]
            ));
        }
    }
    if let Some(i) =
        p.ik.as_ref()
            .and_then(|v| v.iter().position(|x| !x.is_finite()))
    {
        return Err(format!("pairs[{k}].ik[{i}] is not a finite number"));
    }
    if let Some(ik) = &p.ik {
        if !p.symmetric {
            return Err(format!(
                "pairs[{k}].ik is given for a pair that is not symmetric"
            ));
        }
        length(k, "ik", ik.len(), n * n)?;
    }
    let take = |v: &mut Vec<f64>| DMatrix::from_vec(n, d, std::mem::take(v));
    Ok(Shaped {
        u: take(&mut p.u),
        xi: take(&mut p.xi),
        nu: take(&mut p.nu),
        ik: p.ik.take().map(|v| DMatrix::from_vec(n, n, v)),
    })
}

/// The kernels of `pairs`, or why not.
pub fn pair_kernels(mut pairs: Vec<PairInput>) -> Result<Vec<PairOutput>, String> {
    if pairs.len() > MAX_PAIRS {
        return Err(format!(
            "{} pairs in one call is above the host's limit of {MAX_PAIRS}",
            pairs.len()
        ));
    }
    let entries: u64 = pairs.iter().map(|p| (p.alpha.len() as u64).pow(2)).sum();
    if entries > MAX_ENTRIES {
        return Err(format!(
            "{entries} n² entries in {} pairs is above the host's limit of {MAX_ENTRIES} per call",
            pairs.len()
        ));
    }
    let work: u64 = pairs
        .iter()
        .map(|p| (p.alpha.len() as u64).pow(2) * p.d.clamp(1, MAX_D) as u64)
        .sum();
    if work > MAX_WORK {
        return Err(format!(
            "{work} n² d in {} pairs is above the host's limit of {MAX_WORK} per call",
            pairs.len()
        ));
    }
    let shaped = pairs
        .iter_mut()
        .enumerate()
        .map(|(k, p)| shape(k, p))
        .collect::<Result<Vec<_>, _>>()?;
    let inputs: Vec<KernelInput<'_>> = pairs
        .iter()
        .zip(&shaped)
        .map(|(p, s)| KernelInput {
            alpha: &p.alpha,
            gamma: &p.gamma,
            u: &s.u,
            xi: &s.xi,
            nu: &s.nu,
            wa: &p.wa,
            wb: &p.wb,
            ik: s.ik.as_ref(),
            symmetric: p.symmetric,
            reductions: p.reductions,
            qb: p.qb,
        })
        .collect();
    Ok(pilco_gauss::kernel::offload::pair_kernels_serial(&inputs)
        .into_iter()
        .map(|o| {
            let (qb, qtb) =
                o.qb.map(|(a, b)| (a.data.into(), b.data.into()))
                    .unwrap_or_default();
            PairOutput {
                sum: o.sum,
                r: o.r.data.into(),
                cc: o.cc.data.into(),
                gnu: o.gnu.data.into(),
                gtnu: o.gtnu.data.into(),
                qb,
                qtb,
                ikq: o.ikq,
            }
        })
        .collect())
}

impl Host for HostState {
    fn pair_kernels(&mut self, pairs: Vec<PairInput>) -> Result<Vec<PairOutput>, String> {
        if !self.host_kernels {
            return Err("the host's kernels are off for this plugin (host-kernels = false)".into());
        }
        self.kernel_calls += 1;
        pair_kernels(pairs)
    }

    fn rbf_moments(
        &mut self,
        net: RbfNetwork,
        m: Vec<f64>,
        s: Vec<f64>,
        want_jacobians: bool,
    ) -> Result<RbfOutput, String> {
        if !self.host_kernels {
            return Err("the host's kernels are off for this plugin (host-kernels = false)".into());
        }
        self.rbf_calls += 1;
        rbf::rbf_moments(net, m, s, want_jacobians)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pilco_gauss::kernel::offload::pair_kernels_serial;
    use pilco_gauss::rng::Rng;

    fn input(rng: &mut Rng, n: usize, d: usize, symmetric: bool, ik: bool) -> PairInput {
        let mut v = |len: usize, sd: f64| (0..len).map(|_| sd * rng.normal()).collect::<Vec<_>>();
        let (alpha, u, wa) = (v(n, 0.3), v(n * d, 0.5), v(n, 1.0));
        let (gamma, xi, wb) = if symmetric {
            (alpha.clone(), u.clone(), wa.clone())
        } else {
            (v(n, 0.3), v(n * d, 0.5), v(n, 1.0))
        };
        let ik = ik.then(|| {
            let a = DMatrix::from_vec(n, n, v(n * n, 0.1));
            (&a + a.transpose()).data.into()
        });
        PairInput {
            d: d as u32,
            alpha,
            gamma,
            u,
            xi,
            nu: v(n * d, 1.0),
            wa,
            wb,
            ik,
            symmetric,
            reductions: true,
            qb: true,
        }
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn answers_with_the_bits_of_the_kernel_a_plugin_runs() {
        let mut rng = Rng::new(5);
        // n = 300 is above the row count where the host's own (parallel) kernel splits rows
        let pairs = vec![
            input(&mut rng, 300, 3, true, true),
            input(&mut rng, 300, 3, false, false),
            input(&mut rng, 17, 9, true, false),
        ];
        let mats: Vec<[DMatrix<f64>; 3]> = pairs
            .iter()
            .map(|p| {
                let (n, d) = (p.alpha.len(), p.d as usize);
                [&p.u, &p.xi, &p.nu].map(|m| DMatrix::from_column_slice(n, d, m))
            })
            .collect();
        let iks: Vec<Option<DMatrix<f64>>> = pairs
            .iter()
            .map(|p| {
                p.ik.as_ref()
                    .map(|v| DMatrix::from_column_slice(p.alpha.len(), p.alpha.len(), v))
            })
            .collect();
        let want = pair_kernels_serial(
            &pairs
                .iter()
                .zip(&mats)
                .zip(&iks)
                .map(|((p, m), ik)| KernelInput {
                    alpha: &p.alpha,
                    gamma: &p.gamma,
                    u: &m[0],
                    xi: &m[1],
                    nu: &m[2],
                    wa: &p.wa,
                    wb: &p.wb,
                    ik: ik.as_ref(),
                    symmetric: p.symmetric,
                    reductions: p.reductions,
                    qb: p.qb,
                })
                .collect::<Vec<_>>(),
        );
        let got = pair_kernels(pairs).unwrap();
        assert_eq!(got.len(), 3);
        for (g, w) in got.iter().zip(&want) {
            assert_eq!(g.sum.to_bits(), w.sum.to_bits());
            assert_eq!(g.ikq.to_bits(), w.ikq.to_bits());
            assert_eq!(bits(&g.r), bits(w.r.as_slice()));
            assert_eq!(bits(&g.cc), bits(w.cc.as_slice()));
            assert_eq!(bits(&g.gnu), bits(w.gnu.as_slice()));
            assert_eq!(bits(&g.gtnu), bits(w.gtnu.as_slice()));
            let (qb, qtb) = w.qb.as_ref().unwrap();
            assert_eq!(bits(&g.qb), bits(qb.as_slice()));
            assert_eq!(bits(&g.qtb), bits(qtb.as_slice()));
        }
        assert!(got[0].ikq != 0.0 && got[1].ikq == 0.0);
    }

    #[test]
    fn refuses_what_it_cannot_run_and_names_the_pair_and_field() {
        let mut rng = Rng::new(6);
        let refused = |edit: &dyn Fn(&mut PairInput)| {
            let mut rng = Rng::new(7);
            let mut pairs = vec![
                input(&mut rng, 4, 2, true, false),
                input(&mut rng, 4, 2, false, false),
            ];
            edit(&mut pairs[1]);
            pair_kernels(pairs).unwrap_err()
        };
        assert_eq!(
            refused(&|p| p.gamma.truncate(3)),
            "pairs[1].gamma has 3 entries, expected 4"
        );
        assert_eq!(
            refused(&|p| p.nu.push(1.0)),
            "pairs[1].nu has 9 entries, expected 8"
        );
        assert_eq!(refused(&|p| p.d = 0), "pairs[1].d is 0, expected 1..=64");
        assert_eq!(
            refused(&|p| p.xi[3] = f64::NAN),
            "pairs[1].xi[3] is NaN, not a finite number"
        );
        assert_eq!(
            refused(&|p| p.wb[0] = f64::INFINITY),
            "pairs[1].wb[0] is inf, not a finite number"
        );
        assert_eq!(refused(&|p| p.d = 65), "pairs[1].d is 65, expected 1..=64");
        assert_eq!(
            refused(&|p| p.alpha.clear()),
            "pairs[1].alpha is empty (n must be at least 1)"
        );
        assert_eq!(
            refused(&|p| p.ik = Some(vec![0.0; 16])),
            "pairs[1].ik is given for a pair that is not symmetric"
        );
        assert!(
            refused(&|p| {
                p.symmetric = true;
                p.ik = Some(vec![0.0; 15]);
            })
            .contains("pairs[1].ik has 15 entries, expected 16")
        );
        // the work grows with d: a pair within the entry limit at a large d is refused
        let wide = input(&mut rng, 2048, 64, true, false);
        let e = pair_kernels(vec![wide]).unwrap_err();
        assert!(
            e.contains("n² d in 1 pairs is above the host's limit"),
            "{e}"
        );
        // the limits are checked before anything is shaped
        let many: Vec<PairInput> = (0..=MAX_PAIRS)
            .map(|_| input(&mut rng, 1, 1, true, false))
            .collect();
        assert_eq!(
            pair_kernels(many).unwrap_err(),
            "2081 pairs in one call is above the host's limit of 2080"
        );
        let mut big = input(&mut rng, 1, 1, false, false);
        big.alpha = vec![0.0; 2049];
        let e = pair_kernels(vec![big]).unwrap_err();
        assert!(
            e.contains("4198401 n² entries in 1 pairs is above the host's limit of 4194304"),
            "{e}"
        );
    }
}
