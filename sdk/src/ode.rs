//! Integrating a plant's ODE over one sampling interval under a zero-order hold: the classic
//! fourth-order Runge–Kutta scheme with a fixed number of substeps, as the shipped plants
//! integrate pilco-matlab's `dynamics_*.m` (which pilco itself hands to `ode45`).

/// `x` advanced by `dt` under `dz = f(z)` (the control held inside `f`), with `substeps` RK4
/// steps of `dt / substeps` each: per substep `x += h/6 (k1 + 2 k2 + 2 k3 + k4)`.
pub fn rk4<const N: usize>(
    mut x: [f64; N],
    dt: f64,
    substeps: usize,
    f: impl Fn([f64; N]) -> [f64; N],
) -> [f64; N] {
    let h = dt / substeps as f64;
    let add = |a: [f64; N], b: [f64; N], s: f64| std::array::from_fn(|i| a[i] + s * b[i]);
    for _ in 0..substeps {
        let k1 = f(x);
        let k2 = f(add(x, k1, h / 2.0));
        let k3 = f(add(x, k2, h / 2.0));
        let k4 = f(add(x, k3, h));
        for i in 0..N {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    x
}

/// The solution of the 2 × 2 system `a y = b` (`a` row by row) by Cramer's rule; the shipped
/// plants' mass matrices are positive definite, so the determinant is not 0.
pub fn solve2(a: [[f64; 2]; 2], b: [f64; 2]) -> [f64; 2] {
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    [
        (b[0] * a[1][1] - a[0][1] * b[1]) / det,
        (a[0][0] * b[1] - b[0] * a[1][0]) / det,
    ]
}

/// The solution of the 3 × 3 system `a y = b` (`a` row by row) by Cramer's rule.
pub fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> [f64; 3] {
    let det3 = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let det = det3(a);
    std::array::from_fn(|j| {
        let mut m = a;
        for (row, bi) in m.iter_mut().zip(b) {
            row[j] = bi;
        }
        det3(m) / det
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_integrates_an_oscillator_to_its_order() {
        // x'' = −x from (1, 0): (cos t, −sin t)
        let x = rk4([1.0, 0.0], 1.0, 100, |z| [z[1], -z[0]]);
        assert!((x[0] - 1f64.cos()).abs() < 1e-9 && (x[1] + 1f64.sin()).abs() < 1e-9);
    }

    #[test]
    fn small_systems_are_solved() {
        let y = solve2([[2.0, 1.0], [1.0, 3.0]], [3.0, 5.0]);
        assert!((y[0] - 0.8).abs() < 1e-12 && (y[1] - 1.4).abs() < 1e-12);
        let a = [[4.0, 1.0, 0.5], [1.0, 3.0, -1.0], [0.5, -1.0, 2.0]];
        let y = solve3(a, [1.0, 2.0, 3.0]);
        for (row, b) in a.iter().zip([1.0, 2.0, 3.0]) {
            let r: f64 = row.iter().zip(y).map(|(a, y)| a * y).sum();
            assert!((r - b).abs() < 1e-12);
        }
    }
}
