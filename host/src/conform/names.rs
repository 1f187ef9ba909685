//! Names of Jacobian entries for conformance messages: `dS[1,0]/ds[0,1]` instead of a row and
//! a column number of the stacked matrix the finite-difference check compares.

use crate::bindings::types::Block;

/// With respect to what a Jacobian's columns are.
#[derive(Clone, Copy)]
pub enum Wrt<'a> {
    /// The input mean, D entries.
    Mean,
    /// The input covariance, D x D column-major.
    Cov,
    /// The parameters, laid out in these blocks (may be empty).
    Params(&'a [Block]),
}

/// Row `r` of a stacked [M (E); vec S (E x E); vec C (D x E)].
pub fn moment_row(r: usize, e: usize, d: usize) -> String {
    if r < e {
        format!("M[{r}]")
    } else if r < e + e * e {
        let q = r - e;
        format!("S[{},{}]", q % e, q / e)
    } else {
        let q = r - e - e * e;
        format!("C[{},{}]", q % d.max(1), q / d.max(1))
    }
}

/// Row `r` of a cost's stacked [E[c]; Var[c]].
pub fn cost_row(r: usize) -> String {
    if r == 0 { "E".into() } else { "Var".into() }
}

/// Column `c` with respect to `wrt`, for an input of dimension `d`.
pub fn column(c: usize, wrt: Wrt, d: usize) -> String {
    match wrt {
        Wrt::Mean => format!("m[{c}]"),
        Wrt::Cov => format!("s[{},{}]", c % d.max(1), c / d.max(1)),
        Wrt::Params(blocks) => match blocks
            .iter()
            .find(|b| (b.offset as usize..(b.offset + b.rows * b.cols) as usize).contains(&c))
        {
            Some(b) => {
                let q = c - b.offset as usize;
                format!(
                    "p[{c}] ({}[{},{}])",
                    b.name,
                    q % b.rows.max(1) as usize,
                    q / b.rows.max(1) as usize
                )
            }
            None => format!("p[{c}]"),
        },
    }
}

/// `d<row>/d<column>`.
pub fn entry(row: &str, col: &str) -> String {
    format!("d{row}/d{col}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_are_named() {
        // E = 1, D = 2: rows M[0], S[0,0], C[0,0], C[1,0]
        assert_eq!(moment_row(0, 1, 2), "M[0]");
        assert_eq!(moment_row(1, 1, 2), "S[0,0]");
        assert_eq!(moment_row(3, 1, 2), "C[1,0]");
        // E = 2: S is rows 2..6, (1,0) at row 3
        assert_eq!(moment_row(3, 2, 2), "S[1,0]");
        assert_eq!(column(2, Wrt::Cov, 2), "s[0,1]");
        let blocks = [
            Block {
                name: "b".into(),
                offset: 0,
                rows: 1,
                cols: 1,
                doc: String::new(),
            },
            Block {
                name: "W".into(),
                offset: 1,
                rows: 1,
                cols: 2,
                doc: String::new(),
            },
        ];
        assert_eq!(column(2, Wrt::Params(&blocks), 2), "p[2] (W[0,1])");
        assert_eq!(
            entry(&moment_row(1, 1, 2), &column(0, Wrt::Mean, 2)),
            "dS[0,0]/dm[0]"
        );
    }
}
