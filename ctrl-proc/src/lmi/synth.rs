//! Theorem 2 synthesis: solve the design SDP with clarabel and check the result.

use super::design::{Decision, Design, Inequality, Sense, N_VARS};
use super::sdp::{max_eig, min_eig, Sdp, SdpResult};
use serde::{Deserialize, Serialize};

/// The recomputed extreme eigenvalue of one inequality.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LmiCheck {
    pub name: String,
    pub sense: Sense,
    pub size: usize,
    /// Largest eigenvalue (the figure that matters for "< 0" and "<= 0").
    pub max_eig: f64,
    /// Smallest eigenvalue (the figure that matters for "> 0" and ">= 0").
    pub min_eig: f64,
    pub satisfied: bool,
}

/// Tolerance on semidefinite inequalities, relative to the matrix's largest |eigenvalue|.
const SEMIDEFINITE_TOL: f64 = 1e-7;

/// Recomputes every inequality's eigenvalues in f64 from the decision matrices.
pub fn check(design: &Design, d: &Decision) -> Vec<LmiCheck> {
    check_all(&design.inequalities(d))
}

/// Recomputes the eigenvalues of the given inequalities.
pub fn check_all(inequalities: &[Inequality]) -> Vec<LmiCheck> {
    inequalities.iter().map(check_one).collect()
}

fn check_one(q: &Inequality) -> LmiCheck {
    let (hi, lo) = (max_eig(&q.m), min_eig(&q.m));
    let tol = SEMIDEFINITE_TOL * hi.abs().max(lo.abs()).max(1.0);
    let satisfied = match q.sense {
        Sense::NegativeDefinite => hi < 0.0,
        Sense::NegativeSemidefinite => hi <= tol,
        Sense::PositiveDefinite => lo > 0.0,
        Sense::PositiveSemidefinite => lo >= -tol,
    };
    LmiCheck {
        name: q.name.clone(),
        sense: q.sense,
        size: q.m.nrows(),
        max_eig: hi,
        min_eig: lo,
        satisfied,
    }
}

/// The SDP's answer with the decision matrices and their check.
pub struct Synthesis {
    pub result: SdpResult,
    pub decision: Decision,
    pub checks: Vec<LmiCheck>,
}

impl Synthesis {
    /// Solved and every inequality holds when recomputed.
    pub fn success(&self) -> bool {
        self.result.solved() && self.checks.iter().all(|c| c.satisfied)
    }
}

/// Minimises the worst-case deviation from the reference assist over the envelope subject to
/// Theorem 2 (corrected), the envelope, and the current limit.
pub fn synthesize(design: &Design) -> Synthesis {
    let mut sdp = Sdp::new(N_VARS, |v| design.psd_blocks(&Decision::from_vec(v)));
    sdp.c[N_VARS - 1] = 1.0;
    let result = sdp.solve(200);
    let decision = Decision::from_vec(&result.v);
    let checks = check(design, &decision);
    Synthesis { result, decision, checks }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lmi::analysis::analyze;
    use crate::lmi::design::Placement;
    use plant_proc::{Params, Preset};

    #[test]
    fn io_design_is_feasible_and_passes_theorem_1() {
        let p = Params::preset(Preset::Realistic);
        let d = Design::new(&p, Placement::Io, Some(80.0), 3.0);
        let s = synthesize(&d);
        for c in &s.checks {
            eprintln!(
                "{:40} max {:+.3e} min {:+.3e} {}",
                c.name, c.max_eig, c.min_eig, c.satisfied
            );
        }
        eprintln!(
            "{:?} iters {} time {:.3}s obj {}",
            s.result.status, s.result.iterations, s.result.solve_time, s.result.objective
        );
        assert!(s.success());
        let f = d.physical_gains(&s.decision).unwrap();
        eprintln!("F1 {:?}\nF2 {:?}", f[0].as_slice(), f[1].as_slice());
        let a = analyze(&d, &f);
        eprintln!("analysis {:?}", a);
        assert!(a.feasible);
    }

    #[test]
    fn paper_design_is_infeasible_at_80_a() {
        let p = Params::preset(Preset::Realistic);
        let d = Design::new(&p, Placement::Paper, Some(80.0), 3.0);
        let s = synthesize(&d);
        eprintln!("{:?}", s.result.status);
        assert!(!s.success());
    }
}
