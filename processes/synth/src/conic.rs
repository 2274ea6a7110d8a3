//! Dense to Clarabel CSC conversion, and the index map of Clarabel's PSD-triangle cones.

use clarabel::algebra::CscMatrix;
use nalgebra::DMatrix;

/// CSC of `m`, keeping every entry of the (upper triangle if `upper`) pattern that is non-zero.
pub fn dense_to_csc(m: &DMatrix<f64>, upper: bool) -> CscMatrix<f64> {
    let (rows, cols) = m.shape();
    let mut colptr = Vec::with_capacity(cols + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..cols {
        let last = if upper { (j + 1).min(rows) } else { rows };
        for i in 0..last {
            let v = m[(i, j)];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// Index of entry (i, j), i <= j, of an n x n matrix in Clarabel's svec (upper triangle,
/// column-major) and the factor it carries (sqrt 2 off the diagonal).
pub fn svec(i: usize, j: usize) -> (usize, f64) {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    (
        j * (j + 1) / 2 + i,
        if i == j {
            1.0
        } else {
            std::f64::consts::SQRT_2
        },
    )
}
