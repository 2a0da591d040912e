//! Checking an inequality from its matrix alone: its extreme eigenvalues, recomputed in f64.
//! Synthesis (ctrl-proc) and every load of a certificate use this same check.

use super::design::{Decision, Design, Inequality, Sense};
use nalgebra::{DMatrix, SymmetricEigen};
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

/// Recomputes every inequality's eigenvalues in f64 from the decision matrices.
pub fn check(design: &Design, d: &Decision) -> Vec<LmiCheck> {
    check_all(&design.inequalities(d))
}

/// Recomputes the eigenvalues of the given inequalities. No tolerance: an inequality holds
/// only when its extreme eigenvalue has the sign it claims (synthesis poses every one with a
/// margin, [`super::design::to_psd`]).
pub fn check_all(inequalities: &[Inequality]) -> Vec<LmiCheck> {
    inequalities.iter().map(check_one).collect()
}

fn check_one(q: &Inequality) -> LmiCheck {
    let (hi, lo) = (max_eig(&q.m), min_eig(&q.m));
    let satisfied = match q.sense {
        Sense::NegativeDefinite => hi < 0.0,
        Sense::NegativeSemidefinite => hi <= 0.0,
        Sense::PositiveDefinite => lo > 0.0,
        Sense::PositiveSemidefinite => lo >= 0.0,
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

/// Largest eigenvalue of the symmetric part of `m`.
pub fn max_eig(m: &DMatrix<f64>) -> f64 {
    let sym = (m + m.transpose()) * 0.5;
    SymmetricEigen::new(sym).eigenvalues.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// Smallest eigenvalue of the symmetric part of `m`.
pub fn min_eig(m: &DMatrix<f64>) -> f64 {
    -max_eig(&(-m))
}
