//! One step of the long-term prediction (pilco `propagated.m`): x ~ N(m, s) → the augmented
//! state z = [x; sin, cos of the angles] → u = π(z_poli) → y = f(z_dyni, u) → x' with
//! x'_a = x_a + y_a for the entries learned as differences and x'_a = y_a for the others, with
//! the joint covariance filled in and the Jacobians of (m', s') with respect to (m, s) and the
//! policy parameters p. See [`Layout`] for the index sets.
//!
//! Joint vector [x (D); sin/cos (2A); u (U); y (D)]. Shapes: `dm_dm` D x D, `ds_dm` D² x D,
//! `dm_ds` D x D², `ds_ds` D² x D², `dm_dp` D x P, `ds_dp` D² x P; covariance rows and columns
//! symmetric-split.

use super::joint::{Joint, JointJac};
use super::layout::Layout;
use super::models::{DynamicsModel, PolicyModel};
use anyhow::{Result, ensure};
use pilco_gauss::layout::{sym_cols, sym_rows};
use pilco_gauss::{DMatrix, DVector, Moments, trig};

/// Local Jacobians of one step.
#[derive(Clone, Debug)]
pub struct StepJac {
    pub dm_dm: DMatrix<f64>,
    pub ds_dm: DMatrix<f64>,
    pub dm_ds: DMatrix<f64>,
    pub ds_ds: DMatrix<f64>,
    pub dm_dp: DMatrix<f64>,
    pub ds_dp: DMatrix<f64>,
}

/// The predicted next state, the control's moments on the way, and the Jacobians if asked.
pub struct Step {
    pub m: DVector<f64>,
    pub s: DMatrix<f64>,
    /// Mean and variance of the control in this step.
    pub u_mean: DVector<f64>,
    pub u_cov: DMatrix<f64>,
    pub jac: Option<StepJac>,
}

/// `s` itself if it is positive semi-definite, else with its negative eigenvalues set to 0.
/// Long predictions accumulate rounding in tiny variances; a covariance that is not PSD
/// would make the next step's moments meaningless. (The Jacobians treat the repair as the
/// identity: it only changes values at rounding level.)
pub fn repair_psd(s: &DMatrix<f64>) -> std::borrow::Cow<'_, DMatrix<f64>> {
    let d = s.nrows();
    if s.clone().cholesky().is_some() {
        return std::borrow::Cow::Borrowed(s);
    }
    let eig = s.clone().symmetric_eigen();
    if eig.eigenvalues.iter().all(|v| *v >= 0.0) {
        return std::borrow::Cow::Borrowed(s);
    }
    let lam = eig.eigenvalues.map(|v| v.max(0.0));
    let mut r = &eig.eigenvectors * DMatrix::from_diagonal(&lam) * eig.eigenvectors.transpose();
    for i in 0..d {
        for j in 0..i {
            let v = 0.5 * (r[(i, j)] + r[(j, i)]);
            r[(i, j)] = v;
            r[(j, i)] = v;
        }
    }
    std::borrow::Cow::Owned(r)
}

/// One step with its Jacobians if `want_jac` (pilco `propagated.m`).
pub fn propagate(
    m: &DVector<f64>,
    s: &DMatrix<f64>,
    layout: &Layout,
    dynamics: &dyn DynamicsModel,
    policy: &mut dyn PolicyModel,
    p: &[f64],
    want_jac: bool,
) -> Result<Step> {
    let record = if want_jac { Record::Full } else { Record::None };
    let (mut step, record) = propagate_values(m, s, layout, dynamics, policy, p, record)?;
    step.jac = record.map(|r| r.jacobians());
    Ok(step)
}

/// One fill-in of a step's joint: block `b` from entries `i` as entries `k`, and S(j, i)
/// before it.
struct Fill {
    i: Vec<usize>,
    k: Vec<usize>,
    b: Moments,
    own_params: bool,
    sji: DMatrix<f64>,
}

/// What one step's Jacobians are formed from: its blocks (with their own Jacobians) and the
/// covariances each fill-in read. [`StepRecord::jacobians`] gives the bits [`propagate`] does,
/// on whichever thread it runs.
pub struct StepRecord {
    d: usize,
    f: usize,
    d2: usize,
    n_params: usize,
    differences: Vec<usize>,
    fills: Vec<Fill>,
    /// With [`Record::PolicyLater`]: the policy's fill-in (its index in `fills`, its values
    /// without Jacobians) and the input x ~ N(m, s) it was called with.
    policy_later: Option<(usize, DVector<f64>, DMatrix<f64>)>,
}

/// What a step's values come with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Record {
    /// Nothing: values only.
    None,
    /// The record of its fill-ins, every block with its Jacobians.
    Full,
    /// The record, with the policy's moments taken without their Jacobians: they are added to
    /// the record later ([`StepRecord::complete_policy`], e.g. by a second instance of the
    /// policy on the chain rule's thread), so that the policy's Jacobians leave the moments'
    /// critical path.
    PolicyLater,
}

/// A policy's moments depended on whether their Jacobians were asked for: which output and
/// entry, and the two values. The prediction that met it used the values without Jacobians;
/// redo it with [`Record::Full`] to keep the serial prediction's bits.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "the policy's {what} is {without:e} without its Jacobians but {with:e} with them (the \
     moments must not depend on want-jacobians)"
)]
pub struct PolicyMismatch {
    pub what: String,
    pub without: f64,
    pub with: f64,
}

/// One step's values (`jac` None), and with `want_jac` the record its Jacobians are formed
/// from: the moments come first and need none of the Jacobians, so that the chain rule can
/// run beside the next step's moments.
pub fn propagate_values(
    m: &DVector<f64>,
    s: &DMatrix<f64>,
    layout: &Layout,
    dynamics: &dyn DynamicsModel,
    policy: &mut dyn PolicyModel,
    p: &[f64],
    record: Record,
) -> Result<(Step, Option<StepRecord>)> {
    let want_jac = record != Record::None;
    let s = &*repair_psd(s);
    let d = m.len();
    ensure!(
        d == layout.d,
        "the state has {d} entries, the layout {}",
        layout.d
    );
    let np = policy.n_params();
    ensure!(
        p.len() == np,
        "policy parameters have length {}, the policy expects {np}",
        p.len()
    );
    let d1 = layout.d1();
    let u = layout.u;
    let d2 = d1 + u;
    let f = d2 + d;
    ensure!(
        dynamics.n_inputs() == layout.model_inputs.len() + u,
        "the dynamics model takes {} inputs, but its inputs and the controls are {}",
        dynamics.n_inputs(),
        layout.model_inputs.len() + u
    );
    ensure!(
        dynamics.n_outputs() == d,
        "the dynamics model predicts {} outputs, the state has {d}",
        dynamics.n_outputs()
    );
    let mut joint = Joint::new(m, s, f, np, false);
    let mut fills = Vec::new();
    let mut fill = |joint: &mut Joint, i: &[usize], k: Vec<usize>, b: Moments, own: bool| {
        let sji = joint.fill_values(i, &k, &b);
        if want_jac {
            fills.push(Fill {
                i: i.to_vec(),
                k,
                b,
                own_params: own,
                sji,
            });
        }
    };
    // 1) the angles' sine and cosine
    if !layout.angles.is_empty() {
        let ones = vec![1.0; layout.angles.len()];
        let tr = trig::gtrig(m, s, &layout.angles, &ones, want_jac);
        let xi: Vec<usize> = (0..d).collect();
        fill(&mut joint, &xi, (d..d1).collect(), tr, false);
    }
    // 2) the control
    let pi = &layout.policy_inputs;
    let (mp, sp) = joint.marginal(pi);
    let later = record == Record::PolicyLater;
    let pol = policy.moments(p, &mp, &sp, want_jac && !later)?;
    ensure!(
        pol.m.len() == u,
        "the policy returned {} controls, the layout has {u}",
        pol.m.len()
    );
    let (u_mean, u_cov) = (pol.m.clone(), pol.s.clone());
    let policy_fill = usize::from(!layout.angles.is_empty()); // after the angles' fill-in
    fill(&mut joint, pi, (d1..d2).collect(), pol, true);
    // 3) the model's prediction
    let xu: Vec<usize> = layout.model_inputs.iter().copied().chain(d1..d2).collect();
    let (mxu, sxu) = joint.marginal(&xu);
    let delta = dynamics.moments(&mxu, &sxu, want_jac)?;
    fill(&mut joint, &xu, (d2..f).collect(), delta, false);
    // 4) x'_a = x_a + y_a (differences) or y_a: the joint entries that make up x'_a
    let pick = |a: usize| picks(&layout.differences, d2, a);
    let m_next = DVector::from_fn(d, |a, _| pick(a).iter().map(|&x| joint.m[x]).sum());
    let mut s_next = DMatrix::zeros(d, d);
    for a in 0..d {
        for b in 0..d {
            s_next[(a, b)] = pick(a)
                .iter()
                .flat_map(|&x| pick(b).into_iter().map(move |y| (x, y)))
                .map(|(x, y)| joint.s[(x, y)])
                .sum();
        }
    }
    let s_next = (&s_next + s_next.transpose()) * 0.5;
    let s_next = repair_psd(&s_next).into_owned();
    let record = want_jac.then(|| StepRecord {
        d,
        f,
        d2,
        n_params: np,
        differences: layout.differences.clone(),
        fills,
        policy_later: later.then_some((policy_fill, mp, sp)),
    });
    let step = Step {
        m: m_next,
        s: s_next,
        u_mean,
        u_cov,
        jac: None,
    };
    Ok((step, record))
}

/// The joint entries whose sum is x'_a: x_a and y_a for a difference, y_a alone otherwise.
fn picks(differences: &[usize], d2: usize, a: usize) -> Vec<usize> {
    if differences.contains(&a) {
        vec![a, d2 + a]
    } else {
        vec![d2 + a]
    }
}

impl StepRecord {
    /// With [`Record::PolicyLater`], add the policy's Jacobians to the record: `policy` (the
    /// same policy, possibly a second instance of it) is called with them at the step's input,
    /// and its values must be bit for bit those the step used ([`PolicyMismatch`] if not).
    pub fn complete_policy(&mut self, policy: &mut dyn PolicyModel, p: &[f64]) -> Result<()> {
        let Some((_, mp, sp)) = &self.policy_later else {
            return Ok(());
        };
        let full = policy.moments(p, mp, sp, true)?;
        self.complete_policy_with(full)
    }

    /// [`StepRecord::complete_policy`] with the policy's moments with Jacobians at the step's
    /// input already at hand (e.g. from another thread).
    pub fn complete_policy_with(&mut self, full: Moments) -> Result<()> {
        let Some((at, _, _)) = self.policy_later.take() else {
            return Ok(());
        };
        let used = &mut self.fills[at].b;
        let pairs = [
            ("mean M", used.m.as_slice(), full.m.as_slice()),
            ("covariance S", used.s.as_slice(), full.s.as_slice()),
            ("C", used.c.as_slice(), full.c.as_slice()),
        ];
        for (what, a, b) in pairs {
            ensure!(
                a.len() == b.len(),
                "the policy's {what} has {} entries without its Jacobians but {} with them",
                a.len(),
                b.len()
            );
            if let Some(k) = (0..a.len()).find(|&k| a[k].to_bits() != b[k].to_bits()) {
                return Err(PolicyMismatch {
                    what: format!("{what} entry {k}"),
                    without: a[k],
                    with: b[k],
                }
                .into());
            }
        }
        ensure!(
            full.jac.is_some(),
            "the policy returned no Jacobians although they were asked for"
        );
        *used = full;
        Ok(())
    }

    /// The step's Jacobians (the chain rule through its fill-ins).
    pub fn jacobians(&self) -> StepJac {
        let (d, f) = (self.d, self.f);
        let mut jj = JointJac::new(f, d, self.n_params);
        for x in &self.fills {
            jj.fill_in(f, &x.i, &x.k, &x.b, x.own_params, &x.sji);
        }
        let pick = |a: usize| picks(&self.differences, self.d2, a);
        let mrow = |mat: &DMatrix<f64>, a: usize| {
            let mut r = mat.row(0) * 0.0;
            for x in pick(a) {
                r += mat.row(x);
            }
            r
        };
        let srow = |mat: &DMatrix<f64>, a: usize, b: usize| {
            let mut r = mat.row(0) * 0.0;
            for x in pick(a) {
                for y in pick(b) {
                    r += mat.row(x + y * f);
                }
            }
            r
        };
        let build_m = |mat: &DMatrix<f64>| {
            let mut out = DMatrix::zeros(d, mat.ncols());
            for a in 0..d {
                out.row_mut(a).copy_from(&mrow(mat, a));
            }
            out
        };
        let build_s = |mat: &DMatrix<f64>| {
            let mut out = DMatrix::zeros(d * d, mat.ncols());
            for b in 0..d {
                for a in 0..d {
                    out.row_mut(a + b * d).copy_from(&srow(mat, a, b));
                }
            }
            sym_rows(&mut out, d);
            out
        };
        let mut sj = StepJac {
            dm_dm: build_m(&jj.mdm),
            dm_ds: build_m(&jj.mds),
            dm_dp: build_m(&jj.mdp),
            ds_dm: build_s(&jj.sdm),
            ds_ds: build_s(&jj.sds),
            ds_dp: build_s(&jj.sdp),
        };
        sym_cols(&mut sj.dm_ds, d);
        sym_cols(&mut sj.ds_ds, d);
        sj
    }
}
