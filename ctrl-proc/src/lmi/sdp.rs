//! A small semidefinite-programming front end over clarabel's PSD cone.
//!
//! Each LMI is written as ordinary matrix code: a function from the decision vector to a
//! symmetric matrix that must be positive semidefinite, affine in the decision vector. Its
//! coefficients are recovered by evaluating it at the origin and at every unit vector, so the
//! very same function, evaluated at the solution, gives the matrix whose eigenvalues are
//! recomputed for the certificate: one piece of code poses and checks each inequality.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::DMatrix;

/// Minimise c'v subject to every matrix returned by `blocks(v)` being positive semidefinite.
/// `blocks` must be affine in v and return the same number and sizes of square matrices for
/// every v.
pub struct Sdp<'a> {
    pub n_vars: usize,
    pub c: Vec<f64>,
    blocks: BlockFn<'a>,
}

/// The PSD blocks as a function of the decision vector.
type BlockFn<'a> = Box<dyn Fn(&[f64]) -> Vec<DMatrix<f64>> + 'a>;

/// What clarabel returned, in plain types.
#[derive(Debug, Clone)]
pub struct SdpResult {
    pub status: SolverStatus,
    pub v: Vec<f64>,
    pub objective: f64,
    pub iterations: u32,
    pub solve_time: f64,
}

impl SdpResult {
    /// Solved to full or reduced accuracy (the certificate's eigenvalue check decides the rest).
    pub fn solved(&self) -> bool {
        matches!(self.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
    }
}

/// Upper triangle, column by column, off-diagonal entries times sqrt(2): clarabel's svec.
fn svec(m: &DMatrix<f64>, out: &mut Vec<f64>) {
    let s2 = std::f64::consts::SQRT_2;
    for col in 0..m.ncols() {
        for row in 0..=col {
            let v = 0.5 * (m[(row, col)] + m[(col, row)]);
            out.push(if row == col { v } else { s2 * v });
        }
    }
}

fn svec_all(ms: &[DMatrix<f64>]) -> Vec<f64> {
    let mut out = Vec::new();
    for m in ms {
        svec(m, &mut out);
    }
    out
}

impl<'a> Sdp<'a> {
    pub fn new(n_vars: usize, blocks: impl Fn(&[f64]) -> Vec<DMatrix<f64>> + 'a) -> Self {
        Self { n_vars, c: vec![0.0; n_vars], blocks: Box::new(blocks) }
    }

    /// The PSD blocks at `v`.
    pub fn blocks(&self, v: &[f64]) -> Vec<DMatrix<f64>> {
        (self.blocks)(v)
    }

    /// Solves with clarabel; `max_iter` bounds the interior-point iterations.
    pub fn solve(&self, max_iter: u32) -> SdpResult {
        let n = self.n_vars;
        let mut unit = vec![0.0; n];
        let base_blocks = self.blocks(&unit);
        let base = svec_all(&base_blocks);
        let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..n {
            unit[k] = 1.0;
            let column = svec_all(&self.blocks(&unit));
            unit[k] = 0.0;
            for (r, (&a, &a0)) in column.iter().zip(&base).enumerate() {
                let coef = a - a0;
                if coef != 0.0 {
                    // s = b - A v must lie in the cone, so A holds minus the coefficient.
                    rows.push(r);
                    cols.push(k);
                    vals.push(-coef);
                }
            }
        }
        let cones: Vec<SupportedConeT<f64>> =
            base_blocks.iter().map(|m| SupportedConeT::PSDTriangleConeT(m.nrows())).collect();
        let a = CscMatrix::new_from_triplets(base.len(), n, rows, cols, vals);
        let p = CscMatrix::zeros((n, n));
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(max_iter)
            .build()
            .expect("valid clarabel settings");
        let failed = |status| SdpResult {
            status,
            v: vec![0.0; n],
            objective: f64::NAN,
            iterations: 0,
            solve_time: 0.0,
        };
        let mut solver = match DefaultSolver::new(&p, &self.c, &a, &base, &cones, settings) {
            Ok(s) => s,
            Err(_) => return failed(SolverStatus::NumericalError),
        };
        solver.solve();
        let s = &solver.solution;
        SdpResult {
            status: s.status,
            v: s.x.clone(),
            objective: s.obj_val,
            iterations: s.iterations,
            solve_time: s.solve_time,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use eps_design::lmi::check::min_eig;

    /// min t s.t. [[t, 1], [1, x]] ⪰ 0 and x <= 4 (as [[4 - x]] ⪰ 0): t = 1/4 at x = 4.
    #[test]
    fn solves_a_small_sdp() {
        let mut sdp = Sdp::new(2, |v| {
            vec![
                DMatrix::from_row_slice(2, 2, &[v[0], 1.0, 1.0, v[1]]),
                DMatrix::from_element(1, 1, 4.0 - v[1]),
            ]
        });
        sdp.c = vec![1.0, 0.0];
        let r = sdp.solve(100);
        assert!(r.solved(), "{:?}", r.status);
        assert!((r.v[0] - 0.25).abs() < 1e-6 && (r.v[1] - 4.0).abs() < 1e-5, "{:?}", r.v);
        assert!(sdp.blocks(&r.v).iter().all(|m| min_eig(m) > -1e-7));
    }

    #[test]
    fn reports_infeasibility() {
        let sdp = Sdp::new(1, |v| {
            vec![DMatrix::from_element(1, 1, v[0] - 1.0), DMatrix::from_element(1, 1, -v[0])]
        });
        let r = sdp.solve(100);
        assert!(!r.solved(), "{:?}", r.status);
    }
}
