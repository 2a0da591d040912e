//! Theorem 2 synthesis: solve the design SDP with clarabel and check the result.

use super::sdp::{Sdp, SdpResult};
use eps_design::cert::{Certificate, SolverReport};
use eps_design::lmi::check::{check, LmiCheck};
use eps_design::lmi::design::{Decision, Design, N_VARS};
use plant_proc::Params;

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

    /// What the solver said, as the certificate records it.
    pub fn report(&self) -> SolverReport {
        SolverReport {
            name: "clarabel 0.11".into(),
            status: format!("{:?}", self.result.status),
            iterations: self.result.iterations,
            solve_time_s: self.result.solve_time,
        }
    }

    /// The certificate of this synthesis of `design` for parameters `p` of `preset`.
    pub fn certificate(&self, preset: &str, p: &Params, design: &Design) -> Certificate {
        Certificate::new(
            preset,
            p,
            design,
            &self.decision,
            &self.checks,
            self.success(),
            self.report(),
        )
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
    use eps_design::lmi::design::DesignPlacement;
    use plant_proc::Preset;

    #[test]
    fn io_design_is_feasible_and_passes_theorem_1() {
        let p = Params::preset(Preset::Realistic);
        let d = Design::new(&p, DesignPlacement::Io, Some(80.0), 3.0);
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
        let d = Design::new(&p, DesignPlacement::Paper, Some(80.0), 3.0);
        let s = synthesize(&d);
        eprintln!("{:?}", s.result.status);
        assert!(!s.success());
    }
}
