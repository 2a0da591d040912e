//! A box of parameter uncertainty in the delay-dependent route: every inertia, stiffness and
//! damping of the plant anywhere within ±rel of its value, at once (docs/controller.md,
//! "A parameter box").
//!
//! Each state row of the plant that carries dynamics is one inertia's reciprocal times a row
//! affine in the stiffnesses and dampings (and the friction gains, already vertices of the
//! polytope): ω_c' over J_c, ω_m' over J_m (with B_1 = K_a / J_m and the boost's
//! B_1 k_b C, C = K_c [1, -1/r_p]), v_r' over M_r, β' over M V, γ' over I_z. Write one row as
//! g c(p) with g = 1/J in [g_0 / (1 + rel_J), g_0 / (1 - rel_J)] and c affine in the
//! coefficients p_k, each in [1 - rel_k, 1 + rel_k] p_k,0. Then
//!
//!   g c - g_0 c_0 = (g - g_0) c_0 + g_0 (c - c_0) + (g - g_0)(c - c_0)
//!     = δ_J [f_J g_0 c_0] + Σ_k δ_k [g_0 rel_k p_k,0 ∂c/∂p_k] + Σ_k δ_Jk [f_J g_0 rel_k p_k,0 ∂c/∂p_k]
//!
//! with f_J = 1/(1 - rel_J) - 1, δ_J = (g/g_0 - 1) / f_J, δ_k = (p_k/p_k,0 - 1) / rel_k and
//! δ_Jk = δ_J δ_k, every one in [-1, 1]. So the box's loop lies in the nominal loop plus
//! Σ_d δ_d M_d L_d, |δ_d| <= 1, one [`Direction`] per inertia (its row), per coefficient (every
//! row it enters at once, so that a coupling's two ends move together, as a physical spring
//! does) and per (coefficient, row) product: a cover, wider than the box (the products move
//! on their own), never narrower. The bracketed rows are computed from the model itself, as
//! the difference of the design at one moved parameter and the nominal one; a test rebuilds
//! the loop at random points of the box from them with these δ.
//!
//! The descriptor term of (DD1) is sym(Ē' L) with Ē' = [I; λI; 0 ...]; a direction adds
//! sym(δ M ℓ) with M = Ē' [e_r ...] over its rows and ℓ those rows of L. For every |δ| <= 1 and
//! Θ > 0, sym(δ M ℓ) <= M Θ M' + ℓ' Θ^-1 ℓ (from (M Θ^½ - δ ℓ' Θ^-½)(...)' >= 0), so (DD1)
//! holds over the cover when
//!
//!   [ Φ_ij + Σ_d M_d Θ_d M_d'    ℓ_ij' ]
//!   [ ℓ_ij              -diag(Θ_d) ] < 0,
//!
//! affine in the decision matrices and the multipliers Θ_d (the S-procedure for norm-bounded
//! uncertainty: Petersen, Systems & Control Letters 8(4), 1987; Xie, Fu & de Souza, IEEE TAC
//! 37(8), 1992; with a full Θ_d for a scalar that repeats over several rows). The current bound
//! depends on the box through C only (K_c), affinely, so it is posed at K_c's two ends.
//!
//! Independently of the cover, the loop's matrices are multi-affine in (1/J_c, 1/J_m, 1/M_r,
//! 1/M, 1/I_z, K_c, K_m, K_t, C_f, C_r, B_c, B_m, B_r), so Φ_ij over the box is a convex
//! combination of its values at the box's vertices: [`DelayDependent::vertex_check`] checks
//! every vertex with Φ_ij alone.
//!
//! The functional's quadratic term is one P for the whole box (quadratic stability). That
//! limits what it can cover on this plant: the motor-rack mode (about 740 Hz, damping ratio
//! about 1.3 %) moves with K_m and M_r, and one quadratic form cannot follow a lightly damped
//! mode whose frequency moves by more than about its damping ratio (docs/controller.md,
//! "A parameter box").

use super::delay_dependent::DelayDependent;
use super::design::Design;
use nalgebra::DMatrix;
use plant_model::Params;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The box's inertias: each one divides the rows it enters.
pub const INERTIAS: [&str; 5] = ["J_c", "J_m", "M_r", "M", "I_z"];
/// The box's stiffnesses and dampings: each enters its rows affinely.
pub const COEFFICIENTS: [&str; 8] = ["K_c", "K_m", "K_t", "C_f", "C_r", "B_c", "B_m", "B_r"];

/// The uncertainty a robust certificate states.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamBox {
    /// Each named parameter of [`INERTIAS`] and [`COEFFICIENTS`] anywhere in [1 - rel, 1 + rel]
    /// times its stated value, independently (a parameter not named is as stated).
    pub rel: BTreeMap<String, f64>,
    /// The LMIs are posed at h_margin times the certified delay bound.
    pub h_margin: f64,
}

/// What a direction of the cover moves (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// An inertia's reciprocal about its value: (g - g_0) c_0, in the one row it divides.
    Inertia,
    /// A stiffness or damping at the stated inertias: g_0 (c - c_0), in every row it enters
    /// at once, so that the moved loop is a physical one (a coupling's two ends together).
    Coefficient,
    /// The product of both moves, (g - g_0)(c - c_0), in one row: second order, a twentieth
    /// of the coefficient's own at ±5 %.
    Cross,
}

/// One direction of the cover (module doc), scaled: the change of the loop's data in `rows`.
#[derive(Debug, Clone)]
pub struct Direction {
    pub param: &'static str,
    pub kind: Kind,
    pub rows: Vec<usize>,
    /// ΔA_s of each plant vertex, ΔB_s, Δ(B_s F_b) and ΔB_w,s: zero outside `rows`.
    pub a: Vec<DMatrix<f64>>,
    pub b: DMatrix<f64>,
    pub bf: DMatrix<f64>,
    pub bw: DMatrix<f64>,
}

/// The box as the route poses it.
#[derive(Debug, Clone)]
pub struct Robust {
    pub param_box: ParamBox,
    pub directions: Vec<Direction>,
    /// F_b (scaled) at K_c (1 - rel) and K_c (1 + rel).
    pub f_ref_ends: [DMatrix<f64>; 2],
}

/// The loop's data the box moves, scaled.
struct LoopData {
    a: Vec<DMatrix<f64>>,
    b: DMatrix<f64>,
    bf: DMatrix<f64>,
    bw: DMatrix<f64>,
}

impl LoopData {
    fn of(d: &Design) -> Self {
        Self { a: d.a_s.clone(), b: d.b_s.clone(), bf: &d.b_s * &d.f_ref_s, bw: d.b_w_s.clone() }
    }

    /// `factor` (self - base) in `rows` only, as a direction of `param`.
    fn delta(
        &self,
        base: &Self,
        (param, kind): (&'static str, Kind),
        rows: Vec<usize>,
        factor: f64,
    ) -> Direction {
        let keep = |m: &DMatrix<f64>, b: &DMatrix<f64>| {
            DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| {
                if rows.contains(&i) {
                    factor * (m[(i, j)] - b[(i, j)])
                } else {
                    0.0
                }
            })
        };
        Direction {
            param,
            kind,
            a: self.a.iter().zip(&base.a).map(|(m, b)| keep(m, b)).collect(),
            b: keep(&self.b, &base.b),
            bf: keep(&self.bf, &base.bf),
            bw: keep(&self.bw, &base.bw),
            rows,
        }
    }

    /// The rows in which `self` differs from `base`.
    fn rows_changed(&self, base: &Self) -> Vec<usize> {
        let n = self.b.nrows();
        let differs = |m: &DMatrix<f64>, b: &DMatrix<f64>, r: usize| {
            (0..m.ncols()).any(|j| m[(r, j)] != b[(r, j)])
        };
        (0..n)
            .filter(|&r| {
                self.a.iter().zip(&base.a).any(|(m, b)| differs(m, b, r))
                    || differs(&self.b, &base.b, r)
                    || differs(&self.bf, &base.bf, r)
                    || differs(&self.bw, &base.bw, r)
            })
            .collect()
    }
}

/// `p` with `name` multiplied by `factor`.
pub fn scaled(p: &Params, name: &str, factor: f64) -> Params {
    let mut q = p.clone();
    let v = p.get(name).expect("a parameter of the box");
    q.set(name, v * factor, "the parameter box").expect("a finite value");
    q
}

/// The design `base` poses, rebuilt for parameters `p`.
pub fn design_for(base: &Design, p: &Params) -> Design {
    Design::with_friction(p, base.placement, base.imax, base.kb, base.friction)
}

impl ParamBox {
    /// Every parameter of the box at `rel`.
    pub fn uniform(rel: f64, h_margin: f64) -> Self {
        let rel = INERTIAS.iter().chain(&COEFFICIENTS).map(|n| (n.to_string(), rel)).collect();
        Self { rel, h_margin }
    }

    /// The relative half-width of `name` (0: not in the box).
    pub fn rel_of(&self, name: &str) -> f64 {
        self.rel.get(name).copied().unwrap_or(0.0)
    }

    /// The box's parameters, inertias first, each with its half-width.
    pub fn moved(&self) -> Vec<(&'static str, f64)> {
        INERTIAS
            .iter()
            .chain(&COEFFICIENTS)
            .map(|n| (*n, self.rel_of(n)))
            .filter(|(_, r)| *r > 0.0)
            .collect()
    }
}

impl Robust {
    /// The cover of `param_box` around the design `base` of parameters `p`.
    pub fn new(p: &Params, base: &Design, param_box: ParamBox) -> Self {
        let nominal = LoopData::of(base);
        // g's largest move about g_0 in each row: from J (1 - rel), (1/(1 - rel) - 1) g_0.
        let mut f = [0.0; 8];
        let mut directions = Vec::new();
        for &param in &INERTIAS {
            let rel = param_box.rel_of(param);
            if rel == 0.0 {
                continue;
            }
            let moved = LoopData::of(&design_for(base, &scaled(p, param, 1.0 - rel)));
            for row in moved.rows_changed(&nominal) {
                f[row] = 1.0 / (1.0 - rel) - 1.0;
                directions.push(moved.delta(&nominal, (param, Kind::Inertia), vec![row], 1.0));
            }
        }
        for &param in &COEFFICIENTS {
            let rel = param_box.rel_of(param);
            if rel == 0.0 {
                continue;
            }
            let moved = LoopData::of(&design_for(base, &scaled(p, param, 1.0 + rel)));
            let rows = moved.rows_changed(&nominal);
            for &row in rows.iter().filter(|r| f[**r] > 0.0) {
                directions.push(moved.delta(&nominal, (param, Kind::Cross), vec![row], f[row]));
            }
            directions.push(moved.delta(&nominal, (param, Kind::Coefficient), rows, 1.0));
        }
        let rel = param_box.rel_of("K_c");
        let f_ref_ends =
            [1.0 - rel, 1.0 + rel].map(|f| design_for(base, &scaled(p, "K_c", f)).f_ref_s);
        Self { param_box, directions, f_ref_ends }
    }
}

/// What checking Φ_ij at every vertex of the box found.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VertexReport {
    /// Parameter vertices (2 to the number of parameters the box moves), and the blocks checked there (each with every plant
    /// vertex and gain rule, and each current bound).
    pub vertices: usize,
    pub blocks: usize,
    /// Blocks that do not hold.
    pub failed: usize,
    /// The smallest -λ_max(Φ) / ||Φ||_2 over the vertices' (DD1) blocks: how far from failing
    /// the nearest is, relative to its own size.
    pub min_relative_margin: f64,
}

impl DelayDependent {
    /// (DD1) and the current bounds evaluated at every vertex of the route's box (the route
    /// without its cover, for the parameters of each vertex), at decision `d` (module doc).
    /// `None` for a route without a box.
    pub fn vertex_check(
        &self,
        p: &Params,
        d: &super::delay_dependent::DdDecision,
    ) -> Option<VertexReport> {
        let robust = self.robust.as_ref()?;
        Some(self.vertex_check_over(p, &robust.param_box.moved(), &|_| d))
    }

    /// (DD1) and the current bounds at every vertex of the box of `names` (each with its
    /// half-width) around `p`, the route without its cover, at the decision `decision` gives
    /// for the vertex (bit k of its index: parameter k at (1 + rel)).
    pub fn vertex_check_over<'a>(
        &self,
        p: &Params,
        names: &[(&'static str, f64)],
        decision: &dyn Fn(usize) -> &'a super::delay_dependent::DdDecision,
    ) -> VertexReport {
        let mut report = VertexReport {
            vertices: 1 << names.len(),
            blocks: 0,
            failed: 0,
            min_relative_margin: f64::INFINITY,
        };
        // The route without its cover, its plant replaced at each vertex.
        let mut at = DelayDependent { robust: None, ..self.clone() };
        for v in 0..report.vertices {
            let d = decision(v);
            let mut q = p.clone();
            for (k, (name, rel)) in names.iter().enumerate() {
                let f = if v >> k & 1 == 1 { 1.0 + rel } else { 1.0 - rel };
                q = scaled(&q, name, f);
            }
            at.base = design_for(&self.base, &q);
            for i in 0..at.base.a_s.len() {
                for j in 0..2 {
                    let phi = at.phi(d, i, j);
                    let eig = nalgebra::SymmetricEigen::new(phi).eigenvalues;
                    let (hi, norm) = eig.iter().fold((f64::NEG_INFINITY, 0.0_f64), |(h, n), e| {
                        (h.max(*e), n.max(e.abs()))
                    });
                    report.blocks += 1;
                    report.failed += usize::from(hi >= 0.0);
                    report.min_relative_margin = report.min_relative_margin.min(-hi / norm);
                }
            }
            for j in 0..2 {
                if let Some(q) = at.current_bound(d, j) {
                    let lo = super::check::min_eig(&q.m);
                    report.blocks += 1;
                    report.failed += usize::from(lo < 0.0);
                }
            }
        }
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::Friction;
    use crate::lmi::design::DesignPlacement;
    use plant_model::{Params, Preset};

    /// The cover contains the box: at random points of it, the loop's data equal the nominal
    /// plus Σ δ_d (direction d) with the δ of the module doc, each in [-1, 1].
    #[test]
    fn the_cover_rebuilds_the_loop_at_points_of_the_box() {
        let p = Params::preset(Preset::Realistic);
        let base =
            Design::with_friction(&p, DesignPlacement::Io, Some(80.0), 3.0, Friction::Polytope);
        let rel = 0.05;
        let r = Robust::new(&p, &base, ParamBox::uniform(rel, 1.0));
        // 5 inertias, 8 coefficients, and a cross term per (coefficient, row it enters): 14.
        assert_eq!(r.directions.len(), 5 + 8 + 14);
        let mut seed = 12345u64;
        let mut uniform = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..20 {
            let u: Vec<(&str, f64)> =
                INERTIAS.iter().chain(&COEFFICIENTS).map(|n| (*n, uniform() * rel)).collect();
            let mut q = p.clone();
            for (n, x) in &u {
                q = scaled(&q, n, 1.0 + x);
            }
            let truth = LoopData::of(&design_for(&base, &q));
            // g / g_0 of each row's inertia (1 for a row without one).
            let mut ratio = [1.0; 8];
            for d in r.directions.iter().filter(|d| d.kind == Kind::Inertia) {
                let x = u.iter().find(|(n, _)| *n == d.param).unwrap().1;
                ratio[d.rows[0]] = 1.0 / (1.0 + x);
            }
            let f = 1.0 / (1.0 - rel) - 1.0;
            let mut rebuilt = LoopData::of(&base);
            for d in &r.directions {
                let x = u.iter().find(|(n, _)| *n == d.param).unwrap().1;
                let delta = match d.kind {
                    Kind::Inertia => (ratio[d.rows[0]] - 1.0) / f,
                    Kind::Coefficient => x / rel,
                    Kind::Cross => (ratio[d.rows[0]] - 1.0) / f * x / rel,
                };
                assert!(delta.abs() <= 1.0, "{} rows {:?}: δ = {delta}", d.param, d.rows);
                for (m, a) in rebuilt.a.iter_mut().zip(&d.a) {
                    *m += a * delta;
                }
                rebuilt.b += &d.b * delta;
                rebuilt.bf += &d.bf * delta;
                rebuilt.bw += &d.bw * delta;
            }
            let close = |x: &DMatrix<f64>, y: &DMatrix<f64>| (x - y).amax() <= 1e-9 * y.amax();
            for (m, t) in rebuilt.a.iter().zip(&truth.a) {
                assert!(close(m, t), "A: {}", (m - t).amax());
            }
            assert!(close(&rebuilt.b, &truth.b) && close(&rebuilt.bw, &truth.bw));
            assert!(close(&rebuilt.bf, &truth.bf), "B F_b: {}", (&rebuilt.bf - &truth.bf).amax());
        }
    }
}
