//! The points one line search has evaluated, so that a trial at a point already known (bit
//! for bit) is answered without calling the objective. At a noisy minimum (the GP likelihood
//! at n = 640, the policy objective at the end of a search) the Moré–Thuente search keeps
//! trying steps next to its best one, so small that x + a d rounds to a point it has already
//! evaluated: the line search's own base point x, or an earlier trial (in practice its best). The objective is
//! taken to be a function of x alone, so the value, slope and gradient stored are the ones a
//! new call would return.

/// Up to a line search's trials: each a point, its value, its slope along the search
/// direction and its gradient (the points and gradients flattened, `n` per entry).
pub(super) struct Known {
    n: usize,
    xs: Vec<f64>,
    gs: Vec<f64>,
    values: Vec<(f64, f64)>,
}

impl Known {
    pub(super) fn new(n: usize) -> Self {
        Known {
            n,
            xs: Vec::new(),
            gs: Vec::new(),
            values: Vec::new(),
        }
    }

    /// Forget every point (a new line search); the buffers are kept.
    pub(super) fn clear(&mut self) {
        self.xs.clear();
        self.gs.clear();
        self.values.clear();
    }

    /// Record the point `x` with value `f`, slope `slope` and gradient `g`.
    pub(super) fn push(&mut self, x: &[f64], f: f64, slope: f64, g: &[f64]) {
        debug_assert!(x.len() == self.n && g.len() == self.n);
        self.xs.extend_from_slice(x);
        self.gs.extend_from_slice(g);
        self.values.push((f, slope));
    }

    /// The value and slope recorded for `x` (bit for bit the same point), with its gradient
    /// copied into `g`; None if `x` is new.
    pub(super) fn find(&self, x: &[f64], g: &mut [f64]) -> Option<(f64, f64)> {
        let n = self.n;
        let k = (0..self.values.len()).find(|&k| {
            let p = &self.xs[k * n..(k + 1) * n];
            p.iter().zip(x).all(|(a, b)| a.to_bits() == b.to_bits())
        })?;
        g.copy_from_slice(&self.gs[k * n..(k + 1) * n]);
        Some(self.values[k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_point_only_bit_for_bit() {
        let mut k = Known::new(2);
        k.push(&[1.0, 2.0], 3.0, -1.0, &[0.5, 0.25]);
        k.push(&[0.0, 2.0], 4.0, -2.0, &[1.5, 1.25]);
        let mut g = [0.0; 2];
        assert_eq!(k.find(&[1.0, 2.0], &mut g), Some((3.0, -1.0)));
        assert_eq!(g, [0.5, 0.25]);
        assert_eq!(k.find(&[0.0, 2.0], &mut g), Some((4.0, -2.0)));
        assert_eq!(g, [1.5, 1.25]);
        // -0.0 == 0.0 as numbers, but a function may tell them apart
        assert_eq!(k.find(&[-0.0, 2.0], &mut g), None);
        assert_eq!(
            k.find(&[1.0, f64::from_bits(2.0f64.to_bits() + 1)], &mut g),
            None
        );
        k.clear();
        assert_eq!(k.find(&[1.0, 2.0], &mut g), None);
    }
}
