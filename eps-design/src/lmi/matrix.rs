//! Small matrix helpers the LMIs are written with.

use nalgebra::{DMatrix, DVector};

/// Symmetric n×n matrix from its n(n+1)/2 free entries (upper triangle, column by column).
pub fn sym_from(v: &[f64], n: usize) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(n, n);
    let mut k = 0;
    for col in 0..n {
        for row in 0..=col {
            m[(row, col)] = v[k];
            m[(col, row)] = v[k];
            k += 1;
        }
    }
    m
}

/// Stacks blocks into one matrix; `blocks[i][j]` must have consistent sizes.
pub fn block(blocks: &[&[&DMatrix<f64>]]) -> DMatrix<f64> {
    let heights: Vec<usize> = blocks.iter().map(|r| r[0].nrows()).collect();
    let widths: Vec<usize> = blocks[0].iter().map(|m| m.ncols()).collect();
    let mut out = DMatrix::zeros(heights.iter().sum(), widths.iter().sum());
    let mut r0 = 0;
    for (i, row) in blocks.iter().enumerate() {
        let mut c0 = 0;
        for (j, m) in row.iter().enumerate() {
            out.view_mut((r0, c0), (heights[i], widths[j])).copy_from(*m);
            c0 += widths[j];
        }
        r0 += heights[i];
    }
    out
}

/// A column vector as an n×1 matrix.
pub fn col(v: &DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(v.len(), 1, v.as_slice())
}
