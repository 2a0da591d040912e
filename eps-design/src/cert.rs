//! The certificate written by `ctrl-proc synth`: every matrix of the design, the solver's
//! report and the recomputed eigenvalue of every inequality. Loading a certificate rebuilds
//! the design from its parameters and re-checks the inequalities, so a tampered or stale file
//! is refused rather than run.

use crate::fuzzy::{Friction, Membership};
use crate::lmi::check::{check, check_all, LmiCheck};
use crate::lmi::corners::{Corners, CORNER_PARAMS};
use crate::lmi::delay_dependent::{DdDecision, DelayDependent, Disturbance, Rcc, Saturation};
use crate::lmi::design::{Decision, Design, DesignPlacement, ENVELOPE};
use crate::lmi::output::{OutputFeedback, MEASURED};
use crate::lmi::robust::{
    design_for, Direction, ParamBox, Robust, VertexReport, COEFFICIENTS, INERTIAS,
};
use crate::lmi::statics::StaticBoost;
use nalgebra::DMatrix;
use plant_model::model::linear::rows;
use plant_model::Params;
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

/// Which LMIs a certificate's matrices satisfy (docs/controller.md).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Theorem 2 of the paper, corrected: any delay whose rate stays below eps; the gains F
    /// carry all of the law (u = -sum h_j F_j x).
    #[default]
    DelayIndependent,
    /// (DD1)-(DD8): any delay in [0, h] (rate below eps, or any rate); the law is the boost
    /// k_b T_sen plus the certified correction (u = k_b T_sen - sum h_j F_j x).
    DelayDependent,
}

/// The decision matrices of the delay-dependent route besides X, Q and Y (scaled), and its
/// parameters.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DelayDependentPart {
    /// The delay bound h (s) the LMIs are posed at: they hold for every tau(t) in [0, h]. A
    /// certificate with a parameter box claims [0, h / h_margin] ([`Certificate::max_delay`]).
    pub h_s: f64,
    /// The descriptor's scalar (P_3 = lambda P_2, time unit h).
    pub lambda: f64,
    pub P: Rows,
    pub S: Rows,
    pub R: Rows,
    /// The reciprocally convex slack S_12 (16 x 16); all zero when synthesis left it out
    /// (`--rcc zero`).
    pub S12: Rows,
    /// The sector condition's multipliers when the law may saturate (absent: the current
    /// limit is excluded from the certified region).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sector: Option<SectorPart>,
    /// The driver's torque the certificate covers (absent: the hands-off loop, T_d = 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<DisturbancePart>,
    /// The box of parameter uncertainty the certificate covers (absent: the stated
    /// parameters only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust: Option<RobustPart>,
    /// The law's correction on measured signals only (absent: a full-state correction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output_feedback: Option<OutputFeedbackPart>,
    /// A functional per corner of K_m and M_r over the box (absent: one functional). The
    /// file's other decision matrices are then the corners' interpolated at the stated
    /// parameters, and `robust` is the cover of the box's other parameters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corners: Option<CornersPart>,
}

/// The box's corner parameters, each with a functional of its own at each corner
/// (docs/controller.md, "K_m and M_r: a functional per corner"): X, Y and the objective are
/// the file's; every other decision matrix is each corner's.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CornersPart {
    /// Each corner parameter with its relative half-width: with `robust.rel`, the whole box.
    pub rel: BTreeMap<String, f64>,
    /// Corner c has parameter k of `rel` (in K_m, M_r order) at (1 + rel) when bit k of c is
    /// set, else at (1 - rel).
    pub corners: Vec<CornerPart>,
}

/// One corner: its plant and its own decision matrices, as the route poses them there.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CornerPart {
    /// The corner parameters' values there.
    pub params: BTreeMap<String, f64>,
    /// The plant's scaled state matrices there, one per friction vertex, and its input's
    /// (J_m moves it; B_w and C are the file's: no corner parameter moves them).
    pub A1_scaled: Vec<Rows>,
    pub B1_scaled: Rows,
    pub P: Rows,
    pub Q: Rows,
    pub S: Rows,
    pub R: Rows,
    pub S12: Rows,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sector: Option<SectorPart>,
    /// The disturbance's weight mu there (absent: the hands-off loop).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mu: Option<f64>,
    /// The cover's multipliers there, in the order of `directions`.
    pub multipliers: Vec<f64>,
    /// The cover of the box's other parameters built at the corner's plant.
    pub directions: Vec<DirectionPart>,
    /// Every inequality of the route at the corner, recomputed.
    pub lmis: Vec<LmiCheck>,
}

impl CornerPart {
    fn of(corners: &Corners, c: usize, d: &DdDecision, checks: &[LmiCheck]) -> Self {
        let route = &corners.routes[c];
        let q = &corners.params[c];
        Self {
            params: corners
                .rel
                .iter()
                .map(|(n, _)| (n.to_string(), q.get(n).unwrap_or(0.0)))
                .collect(),
            A1_scaled: route.base.a_s.iter().map(drows).collect(),
            B1_scaled: drows(&route.base.b_s),
            P: drows(&d.p),
            Q: drows(&d.q),
            S: drows(&d.s),
            R: drows(&d.r),
            S12: drows(&d.s12),
            sector: route
                .sector()
                .then(|| SectorPart { W: d.w, Z: d.z.iter().map(drows).collect() }),
            mu: route.disturbance.map(|_| d.mu),
            multipliers: d.sproc.clone(),
            directions: route
                .robust
                .iter()
                .flat_map(|r| r.directions.iter().map(DirectionPart::of))
                .collect(),
            lmis: checks.to_vec(),
        }
    }
}

/// A law on measured signals (docs/controller.md, "A law on measured signals"):
/// u = k_b T_sen - K y, y the signals `measured` names; F = K C_y is the state's view of it.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct OutputFeedbackPart {
    /// The plant's outputs y the correction reads, in the order of `K`.
    pub measured: Vec<String>,
    /// K (A per unit of each signal).
    pub K: Vec<f64>,
}

/// A box of parameter uncertainty (docs/controller.md, "A parameter box"): every inertia,
/// stiffness and damping within ±rel, and the LMIs posed at h_margin times the claimed bound.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RobustPart {
    /// Each parameter the box moves, with its relative half-width.
    pub rel: BTreeMap<String, f64>,
    pub h_margin: f64,
    /// The S-procedure's multiplier of each direction of the cover, in the order the route
    /// builds them (each parameter of `params`, then each row it enters).
    pub multipliers: Vec<f64>,
    /// Every vertex of the box checked with (DD1) and the current bound alone, when written
    /// (absent from a failed design's file).
    pub vertices: Option<VertexReport>,
    /// The cover's directions as posed, so that a check outside the rig
    /// (eps-design/exact) can rebuild (DD1) over the cover; the loader holds them to the
    /// ones it derives from the parameters. Absent from files written before.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub directions: Vec<DirectionPart>,
}

/// One direction of a box's cover (`eps_design::lmi::robust::Direction`): the rows of the
/// loop's scaled data it moves, each rows x n (or rows x 1) matrix read off those rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DirectionPart {
    pub param: String,
    /// `inertia`, `coefficient` or `cross`.
    pub kind: String,
    pub rows: Vec<usize>,
    /// ΔA_s of each plant vertex, ΔB_s, Δ(B_s F_b) and ΔB_w,s on those rows.
    pub a: Vec<Rows>,
    pub b: Vec<f64>,
    pub bf: Rows,
    pub bw: Vec<f64>,
}

impl DirectionPart {
    fn of(d: &Direction) -> Self {
        let on_rows = |m: &DMatrix<f64>| -> Rows {
            d.rows.iter().map(|&r| m.row(r).iter().copied().collect()).collect()
        };
        let col = |m: &DMatrix<f64>| d.rows.iter().map(|&r| m[(r, 0)]).collect();
        Self {
            param: d.param.to_string(),
            kind: format!("{:?}", d.kind).to_lowercase(),
            rows: d.rows.clone(),
            a: d.a.iter().map(on_rows).collect(),
            b: col(&d.b),
            bf: on_rows(&d.bf),
            bw: col(&d.bw),
        }
    }

    /// Equal to `other` to 1e-9 of each value's size: the same direction, rounding aside.
    fn matches(&self, other: &Self) -> bool {
        let close = |a: &f64, b: &f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300);
        let rows_close = |a: &Rows, b: &Rows| {
            a.len() == b.len()
                && a.iter().flatten().zip(b.iter().flatten()).all(|(x, y)| close(x, y))
        };
        self.param == other.param
            && self.kind == other.kind
            && self.rows == other.rows
            && self.a.len() == other.a.len()
            && self.a.iter().zip(&other.a).all(|(x, y)| rows_close(x, y))
            && self.b.len() == other.b.len()
            && self.b.iter().zip(&other.b).all(|(x, y)| close(x, y))
            && rows_close(&self.bf, &other.bf)
            && self.bw.len() == other.bw.len()
            && self.bw.iter().zip(&other.bw).all(|(x, y)| close(x, y))
    }
}

/// A bounded driver's torque in the certified loop (docs/controller.md, (DD9)): for every
/// |T_d(t)| <= td_max the level set V <= 1 is invariant.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct DisturbancePart {
    /// T̄ (N·m).
    pub td_max: f64,
    /// The functional's decay rate (1/s).
    pub alpha: f64,
    /// The weight of (T_d / T̄)² in the derivative bound (time unit h).
    pub mu: f64,
}

/// The generalized sector condition of a saturating law (docs/controller.md, (DD8)).
#[allow(non_snake_case)]
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SectorPart {
    /// W = T^-1, the inverse of the S-procedure's multiplier.
    pub W: f64,
    /// Z_j = G_j X per rule (scaled), G_j the sector's auxiliary gains.
    pub Z: Vec<Rows>,
}

#[allow(non_snake_case)]
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Certificate {
    pub schema: String,
    /// Solved, and every inequality holds when recomputed.
    pub success: bool,
    #[serde(default)]
    pub method: Method,
    pub preset: String,
    /// Every effective parameter (the PDC law rebuilds its memberships from them).
    pub params: BTreeMap<String, f64>,
    /// The parameters that differ from the preset's (the design's `--set` and `--config`):
    /// every other one must be the preset's, so that the `preset` label cannot contradict
    /// `params`. Absent: none differ.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub overrides: BTreeMap<String, f64>,
    pub placement: DesignPlacement,
    /// Bound on the delay's rate tau'; null: no bound (a delay-dependent certificate for
    /// fast-varying delays and sampled data).
    pub eps: Option<f64>,
    /// Motor-current limit (A) over the envelope; null when the design had none.
    pub imax: Option<f64>,
    /// Delay-independent: the reference assist gain (A per N·m of T_sen) of the objective.
    /// Delay-dependent: the law's boost gain k_b.
    pub kb: f64,
    pub membership: Membership,
    /// The plant the design certifies: section 3.1's chain (absent from the file: older
    /// certificates, and the chain's, read as before), or each friction on its own speed, the
    /// plant as integrated.
    #[serde(default, skip_serializing_if = "Friction::is_chain")]
    pub friction: Friction,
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
    /// Decision matrices, scaled (X symmetric in Theorem 2, full in the delay-dependent route,
    /// whose Q is zero without a rate bound).
    pub X: Rows,
    pub Q: Rows,
    pub Y: Vec<Rows>,
    /// Gains per rule, physical units (A per unit of each state); u = -sum h_i F_i x.
    pub F: Vec<Vec<f64>>,
    /// The delay-dependent route's other matrices; absent for Theorem 2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_dependent: Option<DelayDependentPart>,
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

/// The recorded inequalities `recorded` (field `field`) are the ones `what` poses, each as
/// recomputed.
fn checks_match(
    recorded: &[LmiCheck],
    recomputed: &[LmiCheck],
    field: &str,
    what: &str,
    origin: &str,
) -> Result<(), RigError> {
    let names = |l: &[LmiCheck]| l.iter().map(|c| c.name.clone()).collect::<Vec<_>>();
    if names(recorded) != names(recomputed) {
        return Err(RigError::usage(format!(
            "{origin}: field '{field}' lists {:?}; {what} poses {:?}",
            names(recorded),
            names(recomputed)
        )));
    }
    for (r, c) in recorded.iter().zip(recomputed) {
        // Relative to the inequality's own scale: its largest |eigenvalue|.
        let scale = [r.max_eig, r.min_eig, c.max_eig, c.min_eig]
            .iter()
            .fold(1e-9, |m: f64, v| m.max(v.abs()));
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-6 * scale;
        if !(r.satisfied && near(r.max_eig, c.max_eig) && near(r.min_eig, c.min_eig)) {
            return Err(RigError::usage(format!(
                "{origin}: field '{field}' records '{}' as {:.6e}..{:.6e}; recomputed {:.6e}..{:.6e}",
                r.name, r.min_eig, r.max_eig, c.min_eig, c.max_eig
            )));
        }
    }
    Ok(())
}

/// A field of `delay_dependent.corners` (`field` its path below it) that is wrong.
fn corner_error(origin: &str, field: &str, why: String) -> RigError {
    RigError::usage(format!("{origin}: field 'delay_dependent.corners{field}' {why}"))
}

/// The corner parameters and half-widths a corners part states, in [`CORNER_PARAMS`]' order.
fn corner_rel(part: &CornersPart, origin: &str) -> Result<Vec<(&'static str, f64)>, RigError> {
    let mut rel = Vec::new();
    for name in CORNER_PARAMS {
        match part.rel.get(name) {
            Some(r) if r.is_finite() && *r > 0.0 && *r < 0.5 => rel.push((name, *r)),
            Some(r) => {
                let why = format!("must be in (0, 0.5), got {r}");
                return Err(corner_error(origin, &format!(".rel.{name}"), why));
            }
            None => {}
        }
    }
    if rel.len() != part.rel.len() || rel.is_empty() {
        let why = format!("must name some of {CORNER_PARAMS:?}, got {:?}", part.rel.keys());
        return Err(corner_error(origin, ".rel", why));
    }
    Ok(rel)
}

/// Corner `c`'s stated parameters, plant matrices, cover and parts are those its route has.
fn corner_fields_match(
    corners: &Corners,
    c: usize,
    cp: &CornerPart,
    origin: &str,
) -> Result<(), RigError> {
    let bad = |field: &str, why: &str| {
        Err(corner_error(origin, &format!(".corners[{c}]{field}"), why.into()))
    };
    let (route, q) = (&corners.routes[c], &corners.params[c]);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-12);
    let at_corner = cp.params.len() == corners.rel.len()
        && corners.rel.iter().all(|(n, _)| {
            cp.params.get(*n).is_some_and(|v| close(*v, q.get(n).unwrap_or(f64::NAN)))
        });
    if !at_corner {
        return bad(".params", &format!("is not the corner {}", corners.label(c)));
    }
    let same = |g: &Rows, w: &DMatrix<f64>| {
        from_rows(g, "A1_scaled", w.nrows(), w.ncols(), origin)
            .is_ok_and(|g| g.iter().zip(w.iter()).all(|(a, b)| close(*a, *b)))
    };
    let a_ok = cp.A1_scaled.len() == route.base.a_s.len()
        && cp.A1_scaled.iter().zip(&route.base.a_s).all(|(g, w)| same(g, w));
    if !(a_ok && same(&cp.B1_scaled, &route.base.b_s)) {
        return bad(
            ".A1_scaled",
            "or 'B1_scaled' is not the corner's matrix (rebuilt from params)",
        );
    }
    let derived: Vec<_> =
        route.robust.iter().flat_map(|r| r.directions.iter().map(DirectionPart::of)).collect();
    if !(cp.directions.len() == derived.len()
        && cp.directions.iter().zip(&derived).all(|(a, b)| a.matches(b)))
    {
        return bad(".directions", "is not the cover derived at the corner's plant");
    }
    if cp.sector.is_some() != route.sector() || cp.mu.is_some() != route.disturbance.is_some() {
        return bad("", "must have 'sector' and 'mu' exactly when the file does");
    }
    Ok(())
}

/// Corner `c`'s decision: its own matrices, and the file's (`top`) X, Y and objective.
fn corner_decision(
    route: &DelayDependent,
    c: usize,
    cp: &CornerPart,
    top: &DdDecision,
    origin: &str,
) -> Result<DdDecision, RigError> {
    let field = |f: &str| format!("delay_dependent.corners.corners[{c}].{f}");
    let sym =
        |r: &Rows, f: &str| symmetric(from_rows(r, &field(f), 8, 8, origin)?, &field(f), origin);
    let d = DdDecision {
        x: top.x.clone(),
        p: sym(&cp.P, "P")?,
        q: sym(&cp.Q, "Q")?,
        s: sym(&cp.S, "S")?,
        r: sym(&cp.R, "R")?,
        s12: from_rows(&cp.S12, &field("S12"), 16, 16, origin)?,
        y: top.y.clone(),
        w: cp.sector.as_ref().map_or(0.0, |s| s.W),
        z: match &cp.sector {
            Some(s) => rule_rows(&s.Z, &field("sector.Z"), origin)?,
            None => [DMatrix::zeros(1, 8), DMatrix::zeros(1, 8)],
        },
        mu: cp.mu.unwrap_or(0.0),
        sproc: cp.multipliers.clone(),
        t: top.t,
    };
    if d.sproc.len() != route.n_multipliers() || (route.eps.is_none() && d.q.amax() != 0.0) {
        let why = "has multipliers or a Q that the corner's route does not pose".into();
        return Err(corner_error(origin, &format!(".corners[{c}]"), why));
    }
    Ok(d)
}

/// Every vertex of the whole box (the cover's parameters and the corner parameters) checked
/// with (DD1) and the current bound alone, each with the decisions of its corner.
fn corners_vertex_check(
    nominal: &DelayDependent,
    corners: &Corners,
    ds: &[DdDecision],
) -> VertexReport {
    let mut names = nominal.robust.as_ref().map_or(vec![], |r| r.param_box.moved());
    let others = names.len();
    names.extend(corners.rel.iter().copied());
    nominal.vertex_check_over(&corners.p, &names, &|v| &ds[v >> others])
}

/// Recomputed inequalities, X and the Y_j of a certificate.
type Rechecked = (Vec<LmiCheck>, DMatrix<f64>, [DMatrix<f64>; 2]);

/// A field of model matrices as stated, and as the design rebuilds them.
type StatedMatrices<'a> = (&'static str, Vec<&'a Rows>, Vec<DMatrix<f64>>);

/// The correction K a certificate's `output_feedback` states, its fields checked.
fn output_feedback_of(
    o: &OutputFeedbackPart,
    with_box: bool,
    origin: &str,
) -> Result<OutputFeedback, RigError> {
    let field = "delay_dependent.output_feedback";
    if o.measured.iter().map(String::as_str).ne(MEASURED) {
        return Err(RigError::usage(format!(
            "{origin}: field '{field}.measured' must be {MEASURED:?}, got {:?}",
            o.measured
        )));
    }
    let k: [f64; 4] =
        o.K.as_slice()
            .try_into()
            .ok()
            .filter(|k: &[f64; 4]| k.iter().all(|v| v.is_finite()))
            .ok_or_else(|| {
                RigError::usage(format!("{origin}: field '{field}.K' must hold 4 finite gains"))
            })?;
    if with_box {
        return Err(RigError::usage(format!(
            "{origin}: field '{field}': a law on measured signals is not certified over a parameter box"
        )));
    }
    Ok(OutputFeedback { k })
}

/// One 1 x 8 row per rule (Y_j, Z_j).
fn rule_rows(v: &[Rows], what: &str, origin: &str) -> Result<[DMatrix<f64>; 2], RigError> {
    if v.len() != 2 {
        return Err(RigError::usage(format!(
            "{origin}: field '{what}' holds {} rules; the design has 2",
            v.len()
        )));
    }
    let row =
        |j: usize| from_rows(v.get(j).unwrap_or(&vec![]), &format!("{what}[{j}]"), 1, 8, origin);
    Ok([row(0)?, row(1)?])
}

/// A decision matrix must be symmetric: the inequalities are posed for symmetric X and Q,
/// and an eigenvalue check of a non-symmetric one tests only its symmetric part.
fn symmetric(m: DMatrix<f64>, what: &str, origin: &str) -> Result<DMatrix<f64>, RigError> {
    let scale = m.amax().max(1e-300);
    if (&m - m.transpose()).amax() > 1e-12 * scale {
        return Err(RigError::usage(format!("{origin}: field '{what}' is not symmetric")));
    }
    Ok(m)
}

/// The parameters of `p` that differ from the preset `preset`'s (none for an unknown preset,
/// which the certificate's reader refuses by name).
fn overrides_of(preset: &str, p: &Params) -> BTreeMap<String, f64> {
    let Ok(base) = plant_model::Preset::from_name(preset).map(Params::preset) else {
        return BTreeMap::new();
    };
    p.table()
        .into_iter()
        .filter(|r| base.get(r.name) != Some(r.value))
        .map(|r| (r.name.to_string(), r.value))
        .collect()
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
            method: Method::DelayIndependent,
            preset: preset.into(),
            params: p.table().into_iter().map(|r| (r.name.to_string(), r.value)).collect(),
            overrides: overrides_of(preset, p),
            placement: design.placement,
            eps: Some(design.eps),
            imax: design.imax,
            kb: design.kb,
            membership: Membership::Sector,
            friction: design.friction,
            objective_a: obj,
            envelope: ENVELOPE.to_vec(),
            scaling: design.scale.iter().copied().collect(),
            input_scale: design.s_u,
            A1: design.a.iter().map(rows).collect(),
            A2: vec![rows(&design.a_d); design.a.len()],
            B1: drows(&DMatrix::from_column_slice(8, 1, design.b1.as_slice())),
            C: drows(&design.c),
            A1_scaled: design.a_s.iter().map(drows).collect(),
            A2_scaled: vec![drows(&design.a_d_s); design.a.len()],
            B1_scaled: drows(&design.b_s),
            X: drows(&decision.x),
            Q: drows(&decision.q),
            Y: decision.y.iter().map(drows).collect(),
            F: f.iter().map(|r| r.iter().copied().collect()).collect(),
            delay_dependent: None,
            solver,
            lmis: checks.to_vec(),
        }
    }

    /// The certificate of the delay-dependent `route` solved to `d`, whose inequalities
    /// recomputed give `checks`.
    pub fn new_delay_dependent(
        preset: &str,
        p: &Params,
        route: &DelayDependent,
        d: &DdDecision,
        checks: &[LmiCheck],
        success: bool,
        solver: SolverReport,
    ) -> Self {
        let vertices = || route.vertex_check(p, d);
        Self::with_vertices(preset, p, (route, d), (checks, success), solver, &vertices)
    }

    /// [`Self::new_delay_dependent`] with the box's vertex report `vertices` gives (asked
    /// for only when the design succeeded).
    fn with_vertices(
        preset: &str,
        p: &Params,
        (route, d): (&DelayDependent, &DdDecision),
        (checks, success): (&[LmiCheck], bool),
        solver: SolverReport,
        vertices: &dyn Fn() -> Option<VertexReport>,
    ) -> Self {
        let base = &route.base;
        let as_decision = Decision { x: d.x.clone(), q: d.q.clone(), y: d.y.clone(), t: d.t };
        let mut c = Self::new(preset, p, base, &as_decision, checks, success, solver);
        c.method = Method::DelayDependent;
        c.eps = route.eps;
        c.delay_dependent = Some(DelayDependentPart {
            h_s: route.h,
            lambda: route.lambda,
            P: drows(&d.p),
            S: drows(&d.s),
            R: drows(&d.r),
            S12: drows(&d.s12),
            sector: route
                .sector()
                .then(|| SectorPart { W: d.w, Z: d.z.iter().map(drows).collect() }),
            disturbance: route.disturbance.map(|w| DisturbancePart {
                td_max: w.td_max,
                alpha: w.alpha,
                mu: d.mu,
            }),
            robust: route.robust.as_ref().map(|r| RobustPart {
                rel: r.param_box.rel.clone(),
                h_margin: r.param_box.h_margin,
                multipliers: d.sproc.clone(),
                vertices: success.then(vertices).flatten(),
                directions: r.directions.iter().map(DirectionPart::of).collect(),
            }),
            output_feedback: route.output.map(|of| OutputFeedbackPart {
                measured: MEASURED.iter().map(|s| s.to_string()).collect(),
                K: of.k.to_vec(),
            }),
            corners: None,
        });
        c
    }

    /// The certificate of a functional per corner: `nominal` (the route at the stated
    /// parameters with the cover of the box's others) at the corners' decisions `ds`
    /// interpolated there, whose inequalities recomputed give `checks`, and each corner's own
    /// part; the vertices checked are the whole box's, each with its corner's decisions.
    #[allow(clippy::too_many_arguments)]
    pub fn new_corners(
        preset: &str,
        p: &Params,
        nominal: &DelayDependent,
        corners: &Corners,
        ds: &[DdDecision],
        (checks, corner_checks): (&[LmiCheck], &[Vec<LmiCheck>]),
        success: bool,
        solver: SolverReport,
    ) -> Self {
        let w = corners.weights(p).expect("the stated parameters are inside their box");
        let d = Corners::interpolate(ds, &w);
        // The whole box's vertices, each with its corner's decisions, in place of the cover's.
        let vertices = || Some(corners_vertex_check(nominal, corners, ds));
        let mut c =
            Self::with_vertices(preset, p, (nominal, &d), (checks, success), solver, &vertices);
        let dd = c.delay_dependent.as_mut().expect("a delay-dependent certificate");
        dd.corners = Some(CornersPart {
            rel: corners.rel.iter().map(|(n, r)| (n.to_string(), *r)).collect(),
            corners: (0..ds.len())
                .map(|k| CornerPart::of(corners, k, &ds[k], &corner_checks[k]))
                .collect(),
        });
        c
    }

    /// Every inequality of the certificate's method recomputed from its recorded decision
    /// matrices for the plant `friction` describes (the same parameters, placement and law):
    /// whether what was proved for one model of the frictions holds for another.
    pub fn recheck_for(&self, friction: Friction) -> Result<Vec<LmiCheck>, RigError> {
        let origin = "the certificate";
        let p = self.parameters(origin)?;
        let design = Design::with_friction(&p, self.placement, self.imax, self.kb, friction);
        Ok(self.recheck(&design, origin)?.0)
    }

    /// The fraction of the boost's static current that the law's correction (the mean of its
    /// two rules') cancels where the bare boost rests under a steady driver's torque
    /// ([`crate::lmi::statics`]; 0: the static assist is the boost's). `None` for a Theorem 2
    /// certificate or a loop without that equilibrium.
    pub fn static_boost_cancelled(&self) -> Option<f64> {
        let (_, route, d) = self.stated_route("the certificate").ok()?;
        StaticBoost::cancelled(&route.base, &d.mean_correction()?)
    }

    /// The correction K on the measured signals ([`MEASURED`]) of a law on measured signals.
    pub fn output_feedback(&self) -> Option<[f64; 4]> {
        let o = self.delay_dependent.as_ref()?.output_feedback.as_ref()?;
        o.K.as_slice().try_into().ok()
    }

    /// The gain of the law's boost on T_sen (A per N·m): k_b for a delay-dependent
    /// certificate, zero for Theorem 2's, whose F carries the whole law.
    pub fn law_boost(&self) -> f64 {
        match self.method {
            Method::DelayIndependent => 0.0,
            Method::DelayDependent => self.kb,
        }
    }

    /// The level x'Px of the physical state `x` in the functional's quadratic term: a
    /// delay-dependent certificate's region is level <= 1 (with a driver's torque in it,
    /// invariant under every |T_d| <= td_max). `None` for Theorem 2's certificate or a
    /// singular X. In the scaled state z = T^-1 x, P = X^-T P̄ X^-1.
    pub fn level(&self, x: &[f64]) -> Option<f64> {
        let dd = self.delay_dependent.as_ref()?;
        let m = |r: &Rows| DMatrix::from_fn(8, 8, |i, j| r[i][j]);
        let x_inv = m(&self.X).try_inverse()?;
        let z = DMatrix::from_fn(8, 1, |i, _| x[i] / self.scaling[i]);
        let v = &x_inv * z;
        Some((v.transpose() * m(&dd.P) * v)[(0, 0)])
    }

    /// The driver's torque bound the certificate covers (N·m): `None` for the hands-off loop.
    pub fn td_max(&self) -> Option<f64> {
        self.delay_dependent.as_ref()?.disturbance.map(|w| w.td_max)
    }

    /// The delay bound the certificate covers (s): `None` for any bound (Theorem 2).
    pub fn max_delay(&self) -> Option<f64> {
        self.delay_dependent.as_ref().map(|d| d.h_s / d.robust.as_ref().map_or(1.0, |r| r.h_margin))
    }

    /// The effective parameters recorded in the certificate, each the preset's or one of the
    /// recorded overrides.
    pub fn parameters(&self, origin: &str) -> Result<Params, RigError> {
        let base = Params::preset(
            plant_model::Preset::from_name(&self.preset)
                .map_err(|e| RigError::usage(format!("{origin}: field 'preset': {}", e.msg)))?,
        );
        let mut p = base.clone();
        for (k, v) in &self.params {
            p.set(k, *v, &format!("{origin}: field 'params'"))?;
            let expected = self.overrides.get(k).copied().or_else(|| base.get(k));
            if expected != Some(*v) {
                return Err(RigError::usage(format!(
                    "{origin}: field 'params': {k} = {v} contradicts the preset '{}' ({k} = {}) \
                     and the certificate's overrides ({})",
                    self.preset,
                    base.get(k).map_or("none".into(), |x| x.to_string()),
                    self.overrides.get(k).map_or("none".into(), |x| x.to_string()),
                )));
            }
        }
        if let Some(k) = self.overrides.keys().find(|k| !self.params.contains_key(*k)) {
            return Err(RigError::usage(format!(
                "{origin}: field 'overrides': {k} is not among the certificate's params"
            )));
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
        if c.friction == Friction::Polytope && c.placement != DesignPlacement::Io {
            return Err(RigError::usage(format!(
                "{origin}: field 'friction': the friction polytope is posed in the io placement only"
            )));
        }
        let design = Design::with_friction(&p, c.placement, c.imax, c.kb, c.friction);
        c.stated_fields_match(&design, &origin)?;
        let (recomputed, x, y) = c.recheck(&design, &origin)?;
        if let Some(bad) = recomputed.iter().find(|l| !l.satisfied) {
            return Err(RigError::usage(format!(
                "{origin}: inequality '{}' does not hold for the recorded matrices (eigenvalues {:.3e}..{:.3e})",
                bad.name, bad.min_eig, bad.max_eig
            )));
        }
        c.recorded_checks_match(&recomputed, &origin)?;
        c.corners_hold(&origin)?;
        let f = design
            .physical_gains_of(&x, &y)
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

    /// Every inequality of the certificate's method recomputed from its recorded matrices,
    /// with X and Y for the gains' check.
    fn recheck(&self, design: &Design, origin: &str) -> Result<Rechecked, RigError> {
        let t = self.objective_a.powi(2) / design.s_u.powi(2) * (1.0 + 1e-9);
        let y = rule_rows(&self.Y, "Y", origin)?;
        let x = from_rows(&self.X, "X", 8, 8, origin)?;
        let q = symmetric(from_rows(&self.Q, "Q", 8, 8, origin)?, "Q", origin)?;
        let (recomputed, x) = match (self.method, &self.delay_dependent) {
            (Method::DelayIndependent, None) => {
                let d = Decision { x: symmetric(x, "X", origin)?, q, y: y.clone(), t };
                (check(design, &d), d.x)
            }
            (Method::DelayDependent, Some(dd)) => {
                let (route, d) = self.route_and_decision(design, dd, (x, q, &y, t), origin)?;
                (check_all(&route.inequalities(&d)), d.x)
            }
            _ => {
                return Err(RigError::usage(format!(
                    "{origin}: field 'delay_dependent' must be present exactly when 'method' is \"delay-dependent\""
                )))
            }
        };
        Ok((recomputed, x, y))
    }

    /// The delay-dependent route a certificate states and its decision matrices, checked.
    fn route_and_decision(
        &self,
        design: &Design,
        dd: &DelayDependentPart,
        (x, q, y, t): (DMatrix<f64>, DMatrix<f64>, &[DMatrix<f64>; 2], f64),
        origin: &str,
    ) -> Result<(DelayDependent, DdDecision), RigError> {
        let route = self.delay_dependent_route(design.clone(), dd, origin)?;
        let sym = |r: &Rows, what: &str| symmetric(from_rows(r, what, 8, 8, origin)?, what, origin);
        let d = DdDecision {
            x,
            p: sym(&dd.P, "delay_dependent.P")?,
            q,
            s: sym(&dd.S, "delay_dependent.S")?,
            r: sym(&dd.R, "delay_dependent.R")?,
            s12: from_rows(&dd.S12, "delay_dependent.S12", 16, 16, origin)?,
            y: y.clone(),
            w: dd.sector.as_ref().map_or(0.0, |s| s.W),
            z: match &dd.sector {
                Some(s) => rule_rows(&s.Z, "delay_dependent.sector.Z", origin)?,
                None => [DMatrix::zeros(1, 8), DMatrix::zeros(1, 8)],
            },
            mu: dd.disturbance.map_or(0.0, |w| w.mu),
            sproc: dd.robust.as_ref().map_or(vec![], |r| r.multipliers.clone()),
            t,
        };
        if let Some(of) = &route.output {
            // The inequalities are those of the law K states: Y must be F X for its F.
            let fx = of.f_scaled(&route.base) * &d.x;
            for (j, yj) in d.y.iter().enumerate() {
                let off = (yj - &fx).amax();
                if off > 1e-9 * fx.amax().max(1e-12) {
                    return Err(RigError::usage(format!(
                        "{origin}: field 'Y[{j}]' is not (K C_y) X for the stated \
                         'delay_dependent.output_feedback.K' (off by {off:.3e})"
                    )));
                }
            }
        }
        let directions = route.n_multipliers();
        if d.sproc.len() != directions {
            return Err(RigError::usage(format!(
                "{origin}: field 'delay_dependent.robust.multipliers' holds {} values; the box's cover has {directions}",
                d.sproc.len()
            )));
        }
        if route.eps.is_none() && d.q.amax() != 0.0 {
            return Err(RigError::usage(format!(
                "{origin}: field 'Q' must be zero: a certificate without a rate bound has no Q term"
            )));
        }
        Ok((route, d))
    }

    /// The delay-dependent route the certificate states, with its decision matrices, for its
    /// parameters.
    pub fn stated_route(
        &self,
        origin: &str,
    ) -> Result<(Params, DelayDependent, DdDecision), RigError> {
        let dd = self.delay_dependent.as_ref().ok_or_else(|| {
            RigError::usage(format!("{origin}: not a delay-dependent certificate"))
        })?;
        let p = self.parameters(origin)?;
        let design = Design::with_friction(&p, self.placement, self.imax, self.kb, self.friction);
        let t = self.objective_a.powi(2) / design.s_u.powi(2) * (1.0 + 1e-9);
        let y = rule_rows(&self.Y, "Y", origin)?;
        let x = from_rows(&self.X, "X", 8, 8, origin)?;
        let q = from_rows(&self.Q, "Q", 8, 8, origin)?;
        let (route, d) = self.route_and_decision(&design, dd, (x, q, &y, t), origin)?;
        Ok((p, route, d))
    }

    /// A box's certificate: (DD1) and the current bound at every vertex of its parameter box,
    /// recomputed without the cover (`None` for a certificate without a box).
    pub fn vertex_check(&self) -> Result<Option<VertexReport>, RigError> {
        if self.delay_dependent.as_ref().and_then(|d| d.robust.as_ref()).is_none() {
            return Ok(None);
        }
        if let Some((nominal, corners, ds)) = self.stated_corners("the certificate")? {
            return Ok(Some(corners_vertex_check(&nominal, &corners, &ds)));
        }
        let (p, route, d) = self.stated_route("the certificate")?;
        Ok(route.vertex_check(&p, &d))
    }

    /// The recorded matrices re-checked for the plant of parameters `p` (a point of the box,
    /// say) without the box's cover: every inequality of the route at `p`, with a functional
    /// per corner at the corners' decisions interpolated to `p`.
    pub fn recheck_at(&self, p: &Params) -> Result<Vec<LmiCheck>, RigError> {
        let (_, route, mut d) = self.stated_route("the certificate")?;
        if let Some((_, corners, ds)) = self.stated_corners("the certificate")? {
            let w = corners.weights(p).ok_or_else(|| {
                RigError::usage(format!("the plant is outside the corners' box {:?}", corners.rel))
            })?;
            d = Corners::interpolate(&ds, &w);
        }
        let at = DelayDependent { base: design_for(&route.base, p), robust: None, ..route };
        d.sproc.clear();
        Ok(check_all(&at.inequalities(&d)))
    }

    /// Every field the certificate states besides its decision matrices must be what the
    /// design rebuilt from its parameters says: the delay-rate bound, the envelope, the
    /// scalings and every model matrix. (`solver` is a report of the run that made it, and
    /// `F`, `lmis` and the decision matrices are checked against each other after this.)
    fn stated_fields_match(&self, design: &Design, origin: &str) -> Result<(), RigError> {
        let bad = |field: &str, why: String| {
            Err(RigError::usage(format!("{origin}: field '{field}' {why}")))
        };
        // Theorem 2's rate bound is params.eps; the delay-dependent route's is params.eps
        // too, or none at all.
        let eps_ok = match self.method {
            Method::DelayIndependent => self.eps == Some(design.eps),
            Method::DelayDependent => self.eps.is_none() || self.eps == Some(design.eps),
        };
        if !eps_ok {
            let stated = self.eps.map_or("null".to_string(), |e| e.to_string());
            return bad(
                "eps",
                format!(
                    "= {stated} is not the design's delay-rate bound params.eps = {}",
                    design.eps
                ),
            );
        }
        if self.membership != Membership::Sector {
            return bad(
                "membership",
                "must be \"sector\", the construction the design poses".into(),
            );
        }
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-12);
        let vec_ok = |got: &[f64], want: &[f64]| {
            got.len() == want.len() && got.iter().zip(want).all(|(a, b)| close(*a, *b))
        };
        if !vec_ok(&self.envelope, &ENVELOPE) {
            return bad("envelope", format!("is not the design's envelope {ENVELOPE:?}"));
        }
        if !vec_ok(&self.scaling, design.scale.as_slice()) || !close(self.input_scale, design.s_u) {
            return bad(
                "scaling",
                "or 'input_scale' is not the design's (rebuilt from params)".into(),
            );
        }
        let b1 = DMatrix::from_column_slice(8, 1, design.b1.as_slice());
        let mats: [StatedMatrices; 7] = [
            (
                "A1",
                self.A1.iter().collect(),
                design.a.iter().map(|m| DMatrix::from_column_slice(8, 8, m.as_slice())).collect(),
            ),
            (
                "A2",
                self.A2.iter().collect(),
                vec![DMatrix::from_column_slice(8, 8, design.a_d.as_slice()); design.a.len()],
            ),
            ("B1", vec![&self.B1], vec![b1]),
            ("C", vec![&self.C], vec![design.c.clone()]),
            ("A1_scaled", self.A1_scaled.iter().collect(), design.a_s.to_vec()),
            (
                "A2_scaled",
                self.A2_scaled.iter().collect(),
                vec![design.a_d_s.clone(); design.a.len()],
            ),
            ("B1_scaled", vec![&self.B1_scaled], vec![design.b_s.clone()]),
        ];
        for (field, got, want) in mats {
            let same = got.len() == want.len()
                && got.iter().zip(&want).all(|(g, w)| {
                    g.len() == w.nrows()
                        && g.iter().enumerate().all(|(i, row)| {
                            row.len() == w.ncols()
                                && row.iter().enumerate().all(|(j, v)| close(*v, w[(i, j)]))
                        })
                });
            if !same {
                return bad(field, "is not the design's matrix (rebuilt from params)".into());
            }
        }
        Ok(())
    }

    /// The recorded inequalities are the ones the design poses, each as recomputed: a
    /// certificate that lacks one, or records another value, is refused.
    fn recorded_checks_match(&self, recomputed: &[LmiCheck], origin: &str) -> Result<(), RigError> {
        let what = format!("the {:?} design", self.placement);
        checks_match(&self.lmis, recomputed, "lmis", &what, origin)
    }

    /// The corners of a certificate with a functional per corner, and each corner's decision
    /// (X, Y and the objective the file's), every field checked against the corners the
    /// stated parameters give; `None` without corners.
    pub fn stated_corners(
        &self,
        origin: &str,
    ) -> Result<Option<(DelayDependent, Corners, Vec<DdDecision>)>, RigError> {
        let Some(part) = self.delay_dependent.as_ref().and_then(|d| d.corners.as_ref()) else {
            return Ok(None);
        };
        let bad = |field: &str, why: String| corner_error(origin, field, why);
        let (p, nominal, top) = self.stated_route(origin)?;
        if nominal.robust.is_none() {
            return Err(bad("", "needs the box's cover ('delay_dependent.robust')".into()));
        }
        let corners =
            Corners::new(&p, &nominal, corner_rel(part, origin)?).map_err(|e| bad("", e))?;
        if part.corners.len() != corners.routes.len() {
            return Err(bad(
                ".corners",
                format!(
                    "holds {} corners; {} parameters have {}",
                    part.corners.len(),
                    corners.rel.len(),
                    corners.routes.len()
                ),
            ));
        }
        let mut ds: Vec<DdDecision> = Vec::new();
        for (c, cp) in part.corners.iter().enumerate() {
            corner_fields_match(&corners, c, cp, origin)?;
            let d = corner_decision(&corners.routes[c], c, cp, &top, origin)?;
            if corners.shared_w && ds.first().is_some_and(|d0| d0.w != d.w) {
                return Err(bad(
                    &format!(".corners[{c}].sector.W"),
                    "differs from corner 0's: W multiplies B, which J_m moves, so it is one for all corners".into(),
                ));
            }
            ds.push(d);
        }
        Ok(Some((nominal, corners, ds)))
    }

    /// Each corner's inequalities hold for its recorded matrices, as recorded, and the file's
    /// own decision matrices are the corners' interpolated at the stated parameters.
    fn corners_hold(&self, origin: &str) -> Result<(), RigError> {
        let Some((_, corners, ds)) = self.stated_corners(origin)? else { return Ok(()) };
        let part = self.delay_dependent.as_ref().and_then(|d| d.corners.as_ref()).expect("corners");
        for (c, checks) in corners.checks(&ds).iter().enumerate() {
            if let Some(l) = checks.iter().find(|l| !l.satisfied) {
                return Err(RigError::usage(format!(
                    "{origin}: inequality '{}' does not hold at the corner {} for its recorded matrices (eigenvalues {:.3e}..{:.3e})",
                    l.name, corners.label(c), l.min_eig, l.max_eig
                )));
            }
            let field = format!("delay_dependent.corners.corners[{c}].lmis");
            checks_match(
                &part.corners[c].lmis,
                checks,
                &field,
                &format!("the corner {}", corners.label(c)),
                origin,
            )?;
        }
        let (_, _, top) = self.stated_route(origin)?;
        let w = corners.weights(&corners.p).expect("the stated parameters are inside their box");
        let mixed = Corners::interpolate(&ds, &w);
        let near = |a: &DMatrix<f64>, b: &DMatrix<f64>| {
            (a - b).amax() <= 1e-9 * a.amax().max(b.amax()).max(1e-12)
        };
        let same = near(&top.p, &mixed.p)
            && near(&top.q, &mixed.q)
            && near(&top.s, &mixed.s)
            && near(&top.r, &mixed.r)
            && near(&top.s12, &mixed.s12)
            && near(&top.z[0], &mixed.z[0])
            && near(&top.z[1], &mixed.z[1])
            && near(
                &DMatrix::from_row_slice(1, 2, &[top.w, top.mu]),
                &DMatrix::from_row_slice(1, 2, &[mixed.w, mixed.mu]),
            )
            && top.sproc.len() == mixed.sproc.len()
            && near(
                &DMatrix::from_row_slice(1, top.sproc.len(), &top.sproc),
                &DMatrix::from_row_slice(1, mixed.sproc.len(), &mixed.sproc),
            );
        if !same {
            return Err(RigError::usage(format!(
                "{origin}: field 'delay_dependent': its P, S, R, sector and multipliers are not the corners' interpolated at the stated parameters"
            )));
        }
        Ok(())
    }

    /// The delay-dependent route a certificate's part states, its parameters checked.
    fn delay_dependent_route(
        &self,
        base: Design,
        dd: &DelayDependentPart,
        origin: &str,
    ) -> Result<DelayDependent, RigError> {
        if !(dd.h_s.is_finite() && dd.h_s > 0.0) {
            return Err(RigError::usage(format!(
                "{origin}: field 'delay_dependent.h_s' must be a positive number of seconds"
            )));
        }
        if !(dd.lambda.is_finite() && dd.lambda > 0.0) {
            return Err(RigError::usage(format!(
                "{origin}: field 'delay_dependent.lambda' must be positive"
            )));
        }
        if dd.sector.is_some() && base.imax.is_none() {
            return Err(RigError::usage(format!(
                "{origin}: field 'delay_dependent.sector' needs a current limit ('imax')"
            )));
        }
        let saturation =
            if dd.sector.is_some() { Saturation::Sector } else { Saturation::Excluded };
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if let Some(w) = dd.disturbance {
            if !(positive(w.td_max) && positive(w.alpha) && w.mu.is_finite()) {
                return Err(RigError::usage(format!(
                    "{origin}: field 'delay_dependent.disturbance': td_max and alpha must be \
                     positive, mu finite"
                )));
            }
        }
        let disturbance = dd.disturbance.map(|w| Disturbance { td_max: w.td_max, alpha: w.alpha });
        // The slack's absence changes only how a solver's vector is read, not the inequalities.
        let rcc = if dd.S12.iter().flatten().all(|v| *v == 0.0) { Rcc::Zero } else { Rcc::Full };
        if let (Some(c), Some(r)) = (&dd.corners, &dd.robust) {
            if let Some(name) = c.rel.keys().find(|n| r.rel.get(*n).is_some_and(|v| *v != 0.0)) {
                return Err(RigError::usage(format!(
                    "{origin}: field 'delay_dependent.robust.rel.{name}': a corner parameter is not also in the cover"
                )));
            }
        }
        let robust = match &dd.robust {
            None => None,
            Some(r) => Some(self.robust_cover(&base, r, origin)?),
        };
        let output = match &dd.output_feedback {
            None => None,
            Some(o) => Some(output_feedback_of(o, robust.is_some(), origin)?),
        };
        let (h, eps, lambda) = (dd.h_s, self.eps, dd.lambda);
        Ok(DelayDependent {
            base,
            h,
            eps,
            lambda,
            saturation,
            rcc,
            disturbance,
            robust,
            output,
            statics: None,
        })
    }

    /// The cover of the box a certificate states, its fields checked.
    fn robust_cover(
        &self,
        base: &Design,
        r: &RobustPart,
        origin: &str,
    ) -> Result<Robust, RigError> {
        for (name, rel) in &r.rel {
            if !INERTIAS.iter().chain(&COEFFICIENTS).any(|n| n == name) {
                return Err(RigError::usage(format!(
                    "{origin}: field 'delay_dependent.robust.rel': '{name}' is not one of the box's parameters {:?} {:?}",
                    INERTIAS, COEFFICIENTS
                )));
            }
            if !(rel.is_finite() && *rel >= 0.0 && *rel < 0.5) {
                return Err(RigError::usage(format!(
                    "{origin}: field 'delay_dependent.robust.rel.{name}' must be in [0, 0.5), got {rel}"
                )));
            }
        }
        if !(r.h_margin.is_finite() && r.h_margin >= 1.0) {
            return Err(RigError::usage(format!(
                "{origin}: field 'delay_dependent.robust.h_margin' must be at least 1, got {}",
                r.h_margin
            )));
        }
        if base.placement != DesignPlacement::Io || base.friction != Friction::Polytope {
            return Err(RigError::usage(format!(
                "{origin}: field 'delay_dependent.robust': the box is posed for the friction polytope in the io placement"
            )));
        }
        let p = self.parameters(origin)?;
        let cover = Robust::new(&p, base, ParamBox { rel: r.rel.clone(), h_margin: r.h_margin });
        if !r.directions.is_empty() {
            let derived: Vec<_> = cover.directions.iter().map(DirectionPart::of).collect();
            if r.directions.len() != derived.len() {
                return Err(RigError::usage(format!(
                    "{origin}: field 'delay_dependent.robust.directions' holds {} directions; the box's cover has {}",
                    r.directions.len(),
                    derived.len()
                )));
            }
            if let Some(k) = (0..derived.len()).find(|&k| !r.directions[k].matches(&derived[k])) {
                return Err(RigError::usage(format!(
                    "{origin}: field 'delay_dependent.robust.directions[{k}]' is not the cover's direction of {} derived from the parameters",
                    derived[k].param
                )));
            }
        }
        Ok(cover)
    }

    /// The gains as fixed-size rows.
    pub fn gains(&self) -> [nalgebra::SMatrix<f64, 1, 8>; 2] {
        [0, 1].map(|j| nalgebra::SMatrix::<f64, 1, 8>::from_row_slice(&self.F[j]))
    }
}
