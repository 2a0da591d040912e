//! Theorem 1, (24), as an analysis test for given gains.
//!
//! (24) asks for P > 0, S > 0 with A'P + PA + P A_d S^-1 A_d' P + S/(1-eps) < 0 at every
//! closed-loop vertex. With X = P^-1 and Q = X S X this is congruent to (25) and (26) with
//! Y_j = F_j X, which is linear in (X, Q) once the gains are fixed; that form is far better
//! conditioned here (P would have entries of 1e8 where X has 1e-8), so the test poses it.

use super::sdp::Sdp;
use eps_design::lmi::check::{check_all, LmiCheck};
use eps_design::lmi::design::{to_psd, Decision, Design, Inequality, Sense, N_VARS};
use nalgebra::DMatrix;

/// Outcome of the analysis test.
#[derive(Debug, Clone)]
pub struct Analysis {
    pub feasible: bool,
    pub status: String,
    pub checks: Vec<LmiCheck>,
}

fn inequalities(design: &Design, f_s: &[DMatrix<f64>; 2], d: &Decision) -> Vec<Inequality> {
    let fixed = Decision { y: [&f_s[0] * &d.x, &f_s[1] * &d.x], ..d.clone() };
    let mut out = design.stability_inequalities(&fixed);
    out.push(Inequality { name: "X > 0".into(), sense: Sense::PositiveDefinite, m: d.x.clone() });
    out
}

/// Runs the test on the closed loop with physical gains `f` (one 1×8 row per rule).
pub fn analyze(design: &Design, f: &[DMatrix<f64>; 2]) -> Analysis {
    let f_s = design.scaled_gains(f);
    let sdp = Sdp::new(N_VARS, |v| to_psd(inequalities(design, &f_s, &Decision::from_vec(v))));
    let r = sdp.solve(200);
    let checks = check_all(&inequalities(design, &f_s, &Decision::from_vec(&r.v)));
    let feasible = r.solved() && checks.iter().all(|c| c.satisfied);
    Analysis { feasible, status: format!("{:?}", r.status), checks }
}
