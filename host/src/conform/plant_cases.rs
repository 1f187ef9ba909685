//! Case data that follows a plant (`conform POLICY|COST --plant P`): states and Gaussians in
//! the plant's own range — its initial state, its target, between them and a few scales
//! beyond — carried into what the policy and the cost read: the augmented state (angles as
//! their sine and cosine, exact trigonometric moments for the Gaussians) and, for the policy,
//! its inputs. The built-in cases are a double integrator's; a plant with angles has an
//! augmented state of another dimension, which they never fit.

use super::cases::{GaussianCase, Generated};
use crate::plugin::task::Task;
use pilco_gauss::{DMatrix, DVector};

/// Points in the plant's state space: the initial mean, the target, their midpoint, and the
/// target and the initial mean moved by half a scale per entry (alternating signs).
fn points(task: &Task, x0: &[f64]) -> Vec<Vec<f64>> {
    let d = task.layout.d;
    let moved = |x: &[f64], f: f64| -> Vec<f64> {
        (0..d)
            .map(|k| x[k] + f * if k % 2 == 0 { 1.0 } else { -1.0 } * task.scales[k])
            .collect()
    };
    let mid: Vec<f64> = (0..d).map(|k| 0.5 * (x0[k] + task.target[k])).collect();
    vec![
        x0.to_vec(),
        task.target.clone(),
        mid.clone(),
        moved(&task.target, 0.5),
        moved(x0, -0.5),
    ]
}

/// A Gaussian in the plant's space around `m`: std `f` scales per entry, a small correlation
/// between neighbours.
fn around(task: &Task, m: &[f64], f: f64) -> (DVector<f64>, DMatrix<f64>) {
    let d = task.layout.d;
    let sd: Vec<f64> = task.scales.iter().map(|s| f * s).collect();
    let mut s = DMatrix::from_fn(d, d, |i, j| if i == j { sd[i] * sd[i] } else { 0.0 });
    for i in 1..d {
        let c = 0.2 * sd[i] * sd[i - 1];
        s[(i, i - 1)] = c;
        s[(i - 1, i)] = c;
    }
    (DVector::from_column_slice(m), s)
}

fn select(g: &(Vec<f64>, DMatrix<f64>), idx: &[usize]) -> GaussianCase {
    GaussianCase {
        mean: idx.iter().map(|&i| g.0[i]).collect(),
        cov: idx
            .iter()
            .flat_map(|&c| idx.iter().map(move |&r| (r, c)))
            .map(|(r, c)| 0.5 * (g.1[(r, c)] + g.1[(c, r)]))
            .collect(),
    }
}

/// The cases for a plant's task, `x0` its initial mean.
pub fn generated(task: &Task, x0: &[f64]) -> Generated {
    let layout = &task.layout;
    let all: Vec<usize> = (0..layout.d1()).collect();
    let pts = points(task, x0);
    let aug = |m: &DVector<f64>, s: &DMatrix<f64>| {
        let a = layout.augment_gaussian(m, s, false);
        (a.m.as_slice().to_vec(), a.s)
    };
    // the cost sees wide inputs (its moments are exact); a squashed RBF policy's are exact
    // only for narrow ones (pilco's conCat), hence a tenth of a scale there
    let wide: Vec<_> = [&pts[2], &pts[3]]
        .iter()
        .map(|m| {
            let (m, s) = around(task, m, 0.4);
            aug(&m, &s)
        })
        .collect();
    let narrow: Vec<_> = [&pts[2], &pts[3]]
        .iter()
        .map(|m| {
            let (m, s) = around(task, m, 0.1);
            aug(&m, &s)
        })
        .collect();
    Generated {
        cost_states: pts.iter().map(|x| layout.augment(x)).collect(),
        cost_inputs: wide.iter().map(|g| select(g, &all)).collect(),
        policy_states: pts.iter().map(|x| layout.policy_input(x)).collect(),
        policy_inputs: narrow
            .iter()
            .map(|g| select(g, &layout.policy_inputs))
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pendulums_cases_are_on_its_augmented_state() {
        // state (θ', θ), θ an angle: the cost reads (θ', θ, sin θ, cos θ), the policy (θ', sin θ, cos θ)
        let mut task = Task::plain(vec![0.0, std::f64::consts::PI], vec![0.1, 0.1], 1);
        task.layout = pilco_core::predict::Layout::with_angles(2, 1, vec![1]);
        task.scales = vec![1.0, 0.5];
        let g = generated(&task, &[0.0, 0.0]);
        assert!(g.cost_states.iter().all(|x| x.len() == 4));
        assert!(g.policy_states.iter().all(|x| x.len() == 3));
        for x in &g.cost_states {
            assert!((x[2] * x[2] + x[3] * x[3] - 1.0).abs() < 1e-12, "{x:?}");
        }
        for c in g.cost_inputs.iter().chain(&g.policy_inputs) {
            let n = c.mean.len();
            assert_eq!(c.cov.len(), n * n);
            let m = DMatrix::from_column_slice(n, n, &c.cov);
            assert!((&m - m.transpose()).abs().max() < 1e-15);
            let e = m.symmetric_eigenvalues();
            assert!(e.iter().all(|v| *v > -1e-12), "{e:?}");
        }
        // the target's cos θ is −1
        assert!((g.cost_states[1][3] + 1.0).abs() < 1e-12);
    }
}
