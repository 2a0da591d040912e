//! K_m, M_r and J_m over a parameter box with a functional of their own at each corner
//! (docs/controller.md, "K_m and M_r: a functional per corner").
//!
//! One quadratic form over the whole box cannot follow the motor-rack mode (about 740 Hz,
//! damping ratio about 1.3 %), whose frequency moves with the motor-rack stiffness K_m, the
//! rack mass M_r and the motor inertia J_m ([`super::robust`]). Here the law (X, Y_j) and the
//! objective t are one for the box, and every other decision (the functional's P̄ S̄ R̄ Q̄
//! S̄_12, the sector's Z_j, mu, the cover's multipliers Θ_d, and the sector's W unless a corner
//! parameter moves B) is posed at each of the 2^k corners κ_c of the k parameters of
//! [`CORNER_PARAMS`] in the box, with that corner's plant and the cover of the box's other
//! parameters built there.
//!
//! Why the corners' LMIs cover the box between them: write κ for (K_m, 1/M_r, 1/J_m). Every
//! inequality is affine in the decisions. The loop's data are affine in each coordinate of κ
//! (K_m enters the ω_m and v_r rows as a stiffness, 1/M_r divides the v_r row, 1/J_m the ω_m
//! row and B_1 = K_a / J_m; K_m / M_r and K_m / J_m are bilinear), so are the cover's
//! directions computed at κ, and the decisions that differ per corner never multiply
//! κ-dependent data: the sector's W multiplies B alone, so it is shared when J_m is a corner
//! parameter, and B_w and the boost's F_b, which no corner parameter moves ([`Corners::new`]
//! refuses a model where one would), multiply shared decisions only. X and Y_j, which do
//! multiply the data, are shared. So with
//! D(κ) = Σ_c w_c(κ) D_c, the multi-affine interpolation of the corners' own
//! decisions, each inequality at κ with D(κ) is Σ_c w_c(κ) times the same inequality at κ_c
//! with D_c: a convex combination of matrices each of the right sign. The plant of parameters
//! κ then has the functional V with P̄(κ), and its certified region is x'P(κ)x <= 1.

use super::check::{check_all, LmiCheck};
use super::delay_dependent::{DdDecision, DelayDependent};
use super::design::Inequality;
use super::robust::{design_for, scaled, Robust, INERTIAS};
use nalgebra::DMatrix;
use plant_model::Params;

/// The box's parameters that can get a functional per corner: the motor-rack mode's
/// stiffness and masses.
pub const CORNER_PARAMS: [&str; 3] = ["K_m", "M_r", "J_m"];

/// The route at the corners of the box's corner parameters.
#[derive(Debug, Clone)]
pub struct Corners {
    /// Each corner parameter in the box with its half-width, in [`CORNER_PARAMS`]' order.
    pub rel: Vec<(&'static str, f64)>,
    /// The stated parameters.
    pub p: Params,
    /// Corner c's route: its plant, and the cover of the box's other parameters built there.
    /// Bit k of c is parameter k at (1 + rel), else (1 - rel).
    pub routes: Vec<DelayDependent>,
    /// Each corner's parameters.
    pub params: Vec<Params>,
    /// The sector's W is one for all corners: a corner parameter moves B, which W multiplies.
    pub shared_w: bool,
}

impl Corners {
    /// The corner parameters a box gets by default: those of [`CORNER_PARAMS`] `route`'s box
    /// moves, when it moves K_m or M_r (one functional follows J_m alone; docs/controller.md).
    pub fn by_default(route: &DelayDependent) -> Vec<&'static str> {
        let Some(r) = &route.robust else { return vec![] };
        let moved: Vec<_> =
            CORNER_PARAMS.iter().copied().filter(|n| r.param_box.rel_of(n) > 0.0).collect();
        if moved.iter().any(|n| *n == "K_m" || *n == "M_r") {
            moved
        } else {
            vec![]
        }
    }

    /// `route` (its box over every parameter) split into the route at the stated parameters
    /// with the cover of the others, and the corners of `names` (each of [`CORNER_PARAMS`],
    /// moved by the box); `None` for no names.
    pub fn split(
        p: &Params,
        route: &DelayDependent,
        names: &[&'static str],
    ) -> Option<Result<(DelayDependent, Self), String>> {
        let r = route.robust.as_ref()?;
        if names.is_empty() {
            return None;
        }
        let mut rel = Vec::new();
        for n in CORNER_PARAMS.iter().filter(|n| names.contains(n)) {
            match r.param_box.rel_of(n) {
                v if v > 0.0 => rel.push((*n, v)),
                _ => return Some(Err(format!("{n} is not in the box"))),
            }
        }
        let mut others = r.param_box.clone();
        for (name, _) in &rel {
            others.rel.insert(name.to_string(), 0.0);
        }
        let nominal =
            DelayDependent { robust: Some(Robust::new(p, &route.base, others)), ..route.clone() };
        Some(Self::new(p, &nominal, rel).map(|c| (nominal, c)))
    }

    /// The corners of `rel` around `nominal` (the route at `p` with the cover of the box's
    /// other parameters). An error when the corners' argument does not apply: a corner
    /// parameter that moves B_w or the boost's F_b, or a law with an affine family
    /// (static boost) or a fixed correction, whose matrices would differ per corner.
    pub fn new(
        p: &Params,
        nominal: &DelayDependent,
        rel: Vec<(&'static str, f64)>,
    ) -> Result<Self, String> {
        if nominal.statics.is_some() || nominal.output.is_some() {
            return Err("a functional per corner is posed for a full-state correction only".into());
        }
        let mut routes = Vec::new();
        let mut params = Vec::new();
        let mut shared_w = false;
        for c in 0..1usize << rel.len() {
            let mut q = p.clone();
            for (k, (name, r)) in rel.iter().enumerate() {
                q = scaled(&q, name, if c >> k & 1 == 1 { 1.0 + r } else { 1.0 - r });
            }
            let base = design_for(&nominal.base, &q);
            let b = &nominal.base;
            if base.b_w_s != b.b_w_s || base.f_ref_s != b.f_ref_s {
                return Err(format!(
                    "{:?} move B_w or the boost: the corners' decisions would multiply them",
                    rel.iter().map(|(n, _)| *n).collect::<Vec<_>>()
                ));
            }
            shared_w |= base.b_s != b.b_s && nominal.sector();
            let robust =
                nominal.robust.as_ref().map(|r| Robust::new(&q, &base, r.param_box.clone()));
            routes.push(DelayDependent { base, robust, ..nominal.clone() });
            params.push(q);
        }
        Ok(Self { rel, p: p.clone(), routes, params, shared_w })
    }

    /// The corners' routes at another descriptor scalar.
    pub fn with_lambda(&self, lambda: f64) -> Self {
        let routes = self.routes.iter().map(|r| DelayDependent { lambda, ..r.clone() }).collect();
        Self { routes, ..self.clone() }
    }

    /// Number of scalar decision variables: X, Y_j and t once (and W when shared), the rest
    /// per corner.
    pub fn n_vars(&self) -> usize {
        let l = self.routes[0].layout();
        let w = usize::from(self.shared_w);
        l.x + l.y + l.t + w + self.routes.len() * (l.functional + l.rest - w)
    }

    /// Each corner's decision from the solver's vector: [X, Y_j, t, (W), corner 0's own,
    /// ...], each corner's own being its functional and then its rest (W, the rest's first
    /// entry with the sector, left out when shared).
    pub fn decisions(&self, v: &[f64]) -> Vec<DdDecision> {
        let l = self.routes[0].layout();
        let w = usize::from(self.shared_w);
        let (x, rest) = v.split_at(l.x);
        let (y, rest) = rest.split_at(l.y);
        let (t, rest) = rest.split_at(l.t);
        let (shared_w, own) = rest.split_at(w);
        own.chunks(l.functional + l.rest - w)
            .zip(&self.routes)
            .map(|(mine, route)| {
                let (functional, rest) = mine.split_at(l.functional);
                let local: Vec<f64> = [x, functional, y, shared_w, rest, t].concat();
                route.decision(&local)
            })
            .collect()
    }

    /// Every corner's inequalities at its decision, each name prefixed with its corner.
    pub fn inequalities(&self, ds: &[DdDecision]) -> Vec<Inequality> {
        self.routes
            .iter()
            .zip(ds)
            .enumerate()
            .flat_map(|(c, (r, d))| {
                let at = self.label(c);
                r.inequalities(d).into_iter().map(move |mut q| {
                    q.name = format!("{at}: {}", q.name);
                    q
                })
            })
            .collect()
    }

    /// Each corner's inequalities recomputed at its decision.
    pub fn checks(&self, ds: &[DdDecision]) -> Vec<Vec<LmiCheck>> {
        self.routes.iter().zip(ds).map(|(r, d)| check_all(&r.inequalities(d))).collect()
    }

    /// Corner c in words: "K_m -5%, M_r +5%".
    pub fn label(&self, c: usize) -> String {
        let each = self.rel.iter().enumerate().map(|(k, (name, r))| {
            let sign = if c >> k & 1 == 1 { '+' } else { '-' };
            format!("{name} {sign}{}%", r * 100.0)
        });
        each.collect::<Vec<_>>().join(", ")
    }

    /// The weight of each corner at the plant of parameters `q`: the product over the corner
    /// parameters of the linear interpolation in K_m, and in 1/M_r for an inertia (the
    /// coordinates in which the loop is affine). `None` outside the box.
    pub fn weights(&self, q: &Params) -> Option<Vec<f64>> {
        let mut s = Vec::new();
        for (name, r) in &self.rel {
            let (v0, v) = (self.p.get(name)?, q.get(name)?);
            let coord = |x: f64| if INERTIAS.contains(name) { 1.0 / x } else { x };
            let (lo, hi) = (coord(v0 * (1.0 - r)), coord(v0 * (1.0 + r)));
            let sk = (coord(v) - lo) / (hi - lo);
            if !(-1e-12..=1.0 + 1e-12).contains(&sk) {
                return None;
            }
            s.push(sk.clamp(0.0, 1.0));
        }
        let weight = |c: usize| {
            s.iter()
                .enumerate()
                .map(|(k, sk)| if c >> k & 1 == 1 { *sk } else { 1.0 - sk })
                .product()
        };
        Some((0..self.routes.len()).map(weight).collect())
    }

    /// The decision at the plant whose corner weights are `w`: the corners' own decisions
    /// interpolated, X, Y_j and t shared.
    pub fn interpolate(ds: &[DdDecision], w: &[f64]) -> DdDecision {
        let mix = |f: &dyn Fn(&DdDecision) -> DMatrix<f64>| {
            ds.iter()
                .zip(w)
                .fold(DMatrix::zeros(f(&ds[0]).nrows(), f(&ds[0]).ncols()), |acc, (d, wc)| {
                    acc + f(d) * *wc
                })
        };
        let num = |f: &dyn Fn(&DdDecision) -> f64| ds.iter().zip(w).map(|(d, wc)| f(d) * wc).sum();
        let sproc = (0..ds[0].sproc.len())
            .map(|k| ds.iter().zip(w).map(|(d, wc)| d.sproc[k] * wc).sum())
            .collect();
        DdDecision {
            x: ds[0].x.clone(),
            p: mix(&|d| d.p.clone()),
            q: mix(&|d| d.q.clone()),
            s: mix(&|d| d.s.clone()),
            r: mix(&|d| d.r.clone()),
            s12: mix(&|d| d.s12.clone()),
            y: ds[0].y.clone(),
            w: num(&|d| d.w),
            z: [mix(&|d| d.z[0].clone()), mix(&|d| d.z[1].clone())],
            mu: num(&|d| d.mu),
            sproc,
            t: ds[0].t,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::Friction;
    use crate::lmi::delay_dependent::{Rcc, Saturation};
    use crate::lmi::design::{Design, DesignPlacement};
    use crate::lmi::robust::ParamBox;
    use plant_model::Preset;

    fn boxed(rel: f64) -> (Params, DelayDependent) {
        let p = Params::preset(Preset::Realistic);
        let base =
            Design::with_friction(&p, DesignPlacement::Io, Some(80.0), 1.0, Friction::Polytope);
        let robust = Some(Robust::new(&p, &base, ParamBox::uniform(rel, 1.1)));
        let route = DelayDependent {
            base,
            h: 0.0011,
            eps: None,
            lambda: 0.1,
            saturation: Saturation::Sector,
            rcc: Rcc::Zero,
            disturbance: None,
            robust,
            output: None,
            statics: None,
        };
        (p, route)
    }

    /// The corners' argument holds for the model: every corner's inequality, at decisions
    /// drawn at random, interpolated to a plant inside the box, equals that plant's own
    /// inequality at the interpolated decisions (K_m, M_r and J_m, eight corners, W shared).
    /// That is what makes the corners a certificate of the box between them; with W per
    /// corner the same comparison fails ((DD1) off by 1e-4).
    #[test]
    fn an_inequality_inside_the_box_is_the_corners_interpolated() {
        let (p, route) = boxed(0.05);
        let names = Corners::by_default(&route);
        let (nominal, corners) = Corners::split(&p, &route, &names).unwrap().unwrap();
        assert_eq!(corners.routes.len(), 8);
        assert!(corners.shared_w, "J_m moves B: W is shared");
        assert!(nominal.robust.as_ref().unwrap().param_box.rel_of("K_m") == 0.0);
        let mut seed = 11u64;
        let mut draw = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let v: Vec<f64> = (0..corners.n_vars()).map(|_| draw()).collect();
        let ds = corners.decisions(&v);
        let q = scaled(&scaled(&p, "K_m", 1.0 + 0.05 * 0.3), "M_r", 1.0 - 0.05 * 0.7);
        let q = scaled(&q, "J_m", 1.0 + 0.05 * 0.55);
        let w = corners.weights(&q).unwrap();
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12 && w.iter().all(|x| *x >= 0.0));
        let at = design_for(&nominal.base, &q);
        let robust = nominal.robust.as_ref().map(|r| Robust::new(&q, &at, r.param_box.clone()));
        let here = DelayDependent { base: at, robust, ..nominal.clone() };
        let own = here.inequalities(&Corners::interpolate(&ds, &w));
        let each: Vec<_> = corners.routes.iter().zip(&ds).map(|(r, d)| r.inequalities(d)).collect();
        for (k, q) in own.iter().enumerate() {
            let mixed =
                each.iter().zip(&w).fold(q.m.clone() * 0.0, |acc, (e, wc)| acc + &e[k].m * *wc);
            let off = (&q.m - &mixed).amax();
            assert!(off <= 1e-9 * q.m.amax().max(1.0), "{}: off by {off:e}", q.name);
        }
        // The stated parameters' weights, and a plant outside the box has none.
        let w0 = corners.weights(&p).unwrap();
        assert!((w0[0] - 0.5 * 0.475 * 0.475).abs() < 1e-12, "{w0:?}");
        assert!(corners.weights(&scaled(&p, "K_m", 1.1)).is_none());
    }
}
