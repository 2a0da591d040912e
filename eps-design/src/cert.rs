//! The certificate written by `ctrl-proc synth`: every matrix of the design, the solver's
//! report and the recomputed eigenvalue of every inequality. Loading a certificate rebuilds
//! the design from its parameters and re-checks the inequalities, so a tampered or stale file
//! is refused rather than run.

use crate::fuzzy::Membership;
use crate::lmi::check::{check, LmiCheck};
use crate::lmi::design::{Decision, Design, DesignPlacement, ENVELOPE};
use nalgebra::DMatrix;
use plant_proc::model::linear::rows;
use plant_proc::Params;
use rig_vocab::RigError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

pub const SCHEMA: &str = "eps-hil/certificate/1";

type Rows = Vec<Vec<f64>>;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SolverReport {
    pub name: String,
    pub status: String,
    pub iterations: u32,
    pub solve_time_s: f64,
}

#[allow(non_snake_case)]
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Certificate {
    pub schema: String,
    /// Solved, and every inequality holds when recomputed.
    pub success: bool,
    pub preset: String,
    /// Every effective parameter (the PDC law rebuilds its memberships from them).
    pub params: BTreeMap<String, f64>,
    pub placement: DesignPlacement,
    pub eps: f64,
    /// Motor-current limit (A) over the envelope; null when the design had none.
    pub imax: Option<f64>,
    /// Reference assist gain (A per N·m of T_sen) of the objective.
    pub kb: f64,
    pub membership: Membership,
    /// Objective: worst-case |(F_j - F_ref) x| over the design ellipsoid (A).
    pub objective_a: f64,
    /// Envelope half-axes in deformation coordinates (docs/controller.md).
    pub envelope: Vec<f64>,
    /// Diagonal of the state scaling T (x = T z) and the input scale (u = s_u v).
    pub scaling: Vec<f64>,
    pub input_scale: f64,
    /// Non-delayed and delayed state matrices per rule, physical units.
    pub A1: Vec<Rows>,
    pub A2: Vec<Rows>,
    pub B1: Rows,
    pub C: Rows,
    pub A1_scaled: Vec<Rows>,
    pub A2_scaled: Vec<Rows>,
    pub B1_scaled: Rows,
    /// Decision matrices, scaled.
    pub X: Rows,
    pub Q: Rows,
    pub Y: Vec<Rows>,
    /// Gains per rule, physical units (A per unit of each state); u = -sum h_i F_i x.
    pub F: Vec<Vec<f64>>,
    pub solver: SolverReport,
    pub lmis: Vec<LmiCheck>,
}

fn drows(m: &DMatrix<f64>) -> Rows {
    (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect()).collect()
}

fn from_rows(
    r: &Rows,
    what: &str,
    n_rows: usize,
    n_cols: usize,
    origin: &str,
) -> Result<DMatrix<f64>, RigError> {
    if r.len() != n_rows || r.iter().any(|row| row.len() != n_cols) {
        return Err(RigError::usage(format!(
            "{origin}: field '{what}' must be a {n_rows}x{n_cols} matrix"
        )));
    }
    if r.iter().flatten().any(|v| !v.is_finite()) {
        return Err(RigError::usage(format!("{origin}: field '{what}' has a non-finite entry")));
    }
    Ok(DMatrix::from_fn(n_rows, n_cols, |i, j| r[i][j]))
}

impl Certificate {
    /// The certificate of `design` solved to `decision`, whose inequalities recomputed give
    /// `checks`; `success` when the solver solved it and every check holds.
    pub fn new(
        preset: &str,
        p: &Params,
        design: &Design,
        decision: &Decision,
        checks: &[LmiCheck],
        success: bool,
        solver: SolverReport,
    ) -> Self {
        let f = design
            .physical_gains(decision)
            .unwrap_or_else(|| [DMatrix::zeros(1, 8), DMatrix::zeros(1, 8)]);
        let obj = decision.t.max(0.0).sqrt() * design.s_u;
        Self {
            schema: SCHEMA.into(),
            success,
            preset: preset.into(),
            params: p.table().into_iter().map(|r| (r.name.to_string(), r.value)).collect(),
            placement: design.placement,
            eps: design.eps,
            imax: design.imax,
            kb: design.kb,
            membership: Membership::Sector,
            objective_a: obj,
            envelope: ENVELOPE.to_vec(),
            scaling: design.scale.iter().copied().collect(),
            input_scale: design.s_u,
            A1: design.a.iter().map(rows).collect(),
            A2: vec![rows(&design.a_d), rows(&design.a_d)],
            B1: drows(&DMatrix::from_column_slice(8, 1, design.b1.as_slice())),
            C: drows(&design.c),
            A1_scaled: design.a_s.iter().map(drows).collect(),
            A2_scaled: vec![drows(&design.a_d_s), drows(&design.a_d_s)],
            B1_scaled: drows(&design.b_s),
            X: drows(&decision.x),
            Q: drows(&decision.q),
            Y: decision.y.iter().map(drows).collect(),
            F: f.iter().map(|r| r.iter().copied().collect()).collect(),
            solver,
            lmis: checks.to_vec(),
        }
    }

    /// The effective parameters recorded in the certificate.
    pub fn parameters(&self, origin: &str) -> Result<Params, RigError> {
        let mut p = Params::preset(
            plant_proc::Preset::from_name(&self.preset)
                .map_err(|e| RigError::usage(format!("{origin}: field 'preset': {}", e.msg)))?,
        );
        for (k, v) in &self.params {
            p.set(k, *v, &format!("{origin}: field 'params'"))?;
        }
        p.validate().map_err(|e| RigError::usage(format!("{origin}: {}", e.msg)))?;
        Ok(p)
    }

    /// Reads a certificate and re-checks it: the design is rebuilt from its parameters, the
    /// recorded X, Q, Y are checked against every inequality, and F must equal Y X^-1.
    pub fn load(path: &Path) -> Result<Self, RigError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| RigError::usage(format!("{origin}: cannot read: {e}")))?;
        let c: Self = serde_json::from_str(&text)
            .map_err(|e| RigError::usage(format!("{origin}: not a certificate: {e}")))?;
        if c.schema != SCHEMA {
            return Err(RigError::usage(format!(
                "{origin}: field 'schema' is '{}', expected '{SCHEMA}'",
                c.schema
            )));
        }
        if !c.success {
            return Err(RigError::usage(format!(
                "{origin}: the certificate records a failed design"
            )));
        }
        let p = c.parameters(&origin)?;
        let design = Design::new(&p, c.placement, c.imax, c.kb);
        let d = Decision {
            x: from_rows(&c.X, "X", 8, 8, &origin)?,
            q: from_rows(&c.Q, "Q", 8, 8, &origin)?,
            y: [
                from_rows(c.Y.first().unwrap_or(&vec![]), "Y[0]", 1, 8, &origin)?,
                from_rows(c.Y.get(1).unwrap_or(&vec![]), "Y[1]", 1, 8, &origin)?,
            ],
            t: c.objective_a.powi(2) / design.s_u.powi(2) * (1.0 + 1e-9),
        };
        if let Some(bad) = check(&design, &d).iter().find(|l| !l.satisfied) {
            return Err(RigError::usage(format!(
                "{origin}: inequality '{}' does not hold for the recorded X, Q, Y (eigenvalues {:.3e}..{:.3e})",
                bad.name, bad.min_eig, bad.max_eig
            )));
        }
        let f = design
            .physical_gains(&d)
            .ok_or_else(|| RigError::usage(format!("{origin}: field 'X' is singular")))?;
        if c.F.len() != 2 || c.F.iter().any(|r| r.len() != 8) {
            return Err(RigError::usage(format!(
                "{origin}: field 'F' must hold two rows of 8 gains"
            )));
        }
        for (j, fj) in f.iter().enumerate() {
            for k in 0..8 {
                let (a, b) = (fj[k], c.F[j][k]);
                if (a - b).abs() > 1e-6 * a.abs().max(b.abs()).max(1e-3) {
                    return Err(RigError::usage(format!(
                        "{origin}: field 'F[{j}][{k}]' = {b} does not equal (Y X^-1)[{k}] = {a}"
                    )));
                }
            }
        }
        Ok(c)
    }

    /// The gains as fixed-size rows.
    pub fn gains(&self) -> [nalgebra::SMatrix<f64, 1, 8>; 2] {
        [0, 1].map(|j| nalgebra::SMatrix::<f64, 1, 8>::from_row_slice(&self.F[j]))
    }
}
