//! Whether a learned one-input control is bang-bang with one switch: the shape of the time
//! optimum of a declared model of the double-integrator form.

/// Is the control bang-bang with one switch: within `tol` (a fraction of the control range) of
/// a bound, starting at the upper one and changing bound once, up to the step the target is
/// reached, with at most 3 steps in between bounds? (A zero-order-hold time optimum itself has
/// an intermediate value in the step that contains the switch and in the last braking step.)
/// Returns (number of bound changes, verdict).
pub fn bang_bang_switches(
    controls: &[f64],
    lo: f64,
    hi: f64,
    until: usize,
    tol: f64,
) -> (usize, bool) {
    let side = |u: f64| {
        if u >= hi - tol * (hi - lo) {
            1
        } else if u <= lo + tol * (hi - lo) {
            -1
        } else {
            0
        }
    };
    let sides: Vec<i32> = controls.iter().take(until).map(|u| side(*u)).collect();
    let saturated: Vec<i32> = sides.iter().copied().filter(|s| *s != 0).collect();
    let switches = saturated.windows(2).filter(|w| w[0] != w[1]).count();
    let unsaturated = sides.iter().filter(|s| **s == 0).count();
    (
        switches,
        switches == 1 && unsaturated <= 2 && saturated.first() == Some(&1),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bang_bang() {
        let u = [4.0, 4.0, 4.0, 2.0, -4.0, -4.0, -3.99, 0.5, 0.0];
        assert_eq!(bang_bang_switches(&u, -4.0, 4.0, 7, 0.01), (1, true));
        let u = [4.0, 4.0, 3.7, -1.0, -4.0, -3.9, -1.9, 0.2];
        assert_eq!(bang_bang_switches(&u, -4.0, 4.0, 7, 0.1), (1, true));
        let u = [4.0, -4.0, 4.0, -4.0];
        assert_eq!(bang_bang_switches(&u, -4.0, 4.0, 4, 0.01), (3, false));
    }
}
