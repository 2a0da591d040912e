//! Theorem 2 synthesis: solve the design SDP with clarabel and check the result.

use super::sdp::{Sdp, SdpResult};
use eps_design::cert::{Certificate, SolverReport};
use eps_design::lmi::check::{check, check_all, LmiCheck};
use eps_design::lmi::corners::Corners;
use eps_design::lmi::delay_dependent::{DdDecision, DelayDependent};
use eps_design::lmi::design::{to_psd, Decision, Design, N_VARS};
use eps_design::lmi::output::{OutputFeedback, MEASURED};
use eps_design::lmi::statics::StaticBoost;
use plant_proc::Params;
use rig_vocab::RigError;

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
        report_of(&self.result)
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

/// What clarabel said about a solve, as a certificate records it.
fn report_of(r: &SdpResult) -> SolverReport {
    SolverReport {
        name: "clarabel 0.11".into(),
        status: format!("{:?}", r.status),
        iterations: r.iterations,
        solve_time_s: r.solve_time,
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

/// The delay-dependent route's answer for one lambda.
pub struct DdSynthesis {
    pub route: DelayDependent,
    pub result: SdpResult,
    pub decision: DdDecision,
    pub checks: Vec<LmiCheck>,
}

impl DdSynthesis {
    /// Every inequality holds when recomputed from the returned matrices. The solver's status
    /// is reported, not required: in the time unit h these problems often end in clarabel's
    /// NumericalError a few iterations short of its tolerances, at matrices that satisfy
    /// every inequality strictly, and those matrices are what the certificate claims.
    pub fn success(&self) -> bool {
        self.result.v.iter().all(|v| v.is_finite()) && self.checks.iter().all(|c| c.satisfied)
    }

    pub fn report(&self) -> SolverReport {
        report_of(&self.result)
    }

    /// The certificate of this synthesis for parameters `p` of `preset`.
    pub fn certificate(&self, preset: &str, p: &Params) -> Certificate {
        Certificate::new_delay_dependent(
            preset,
            p,
            &self.route,
            &self.decision,
            &self.checks,
            self.success(),
            self.report(),
        )
    }
}

/// A functional per corner of the box's corner parameters ([`Corners`]): the route at the
/// stated parameters with the corners' decisions interpolated there, and the corners' own.
pub struct CornerSynthesis {
    /// The route at the stated parameters (the cover of the box's other parameters), the
    /// solver's answer and the interpolated decision with its checks.
    pub nominal: DdSynthesis,
    pub corners: Corners,
    pub decisions: Vec<DdDecision>,
    pub checks: Vec<Vec<LmiCheck>>,
}

impl CornerSynthesis {
    /// Every inequality of every corner, and of the stated plant, holds when recomputed.
    pub fn success(&self) -> bool {
        self.nominal.success() && self.checks.iter().flatten().all(|c| c.satisfied)
    }

    /// The certificate of this synthesis for parameters `p` of `preset`.
    pub fn certificate(&self, preset: &str, p: &Params) -> Certificate {
        Certificate::new_corners(
            preset,
            p,
            &self.nominal.route,
            &self.corners,
            &self.decisions,
            (&self.nominal.checks, &self.checks),
            self.success(),
            self.nominal.report(),
        )
    }
}

/// Solves the corners' routes at once at their lambda: X, Y_j and the objective shared, the
/// rest each corner's own ([`Corners::decisions`]).
pub fn synthesize_corners(nominal: &DelayDependent, corners: Corners) -> CornerSynthesis {
    let n = corners.n_vars();
    let l = nominal.layout();
    let result = {
        let mut sdp = Sdp::new(n, |v| to_psd(corners.inequalities(&corners.decisions(v))));
        sdp.c[l.x + l.y] = 1.0;
        sdp.solve(300)
    };
    let decisions = corners.decisions(&result.v);
    let checks = corners.checks(&decisions);
    let w = corners.weights(&corners.p).expect("the stated parameters are inside their box");
    let decision = Corners::interpolate(&decisions, &w);
    let route = DelayDependent { lambda: corners.routes[0].lambda, ..nominal.clone() };
    let nominal_checks = check_all(&route.inequalities(&decision));
    let nominal = DdSynthesis { route, result, decision, checks: nominal_checks };
    CornerSynthesis { nominal, corners, decisions, checks }
}

/// [`synthesize_corners`] at each lambda, keeping the certified answer with the smallest
/// correction (or the last one tried).
pub fn synthesize_corners_search(
    nominal: &DelayDependent,
    corners: &Corners,
    lambdas: &[f64],
) -> CornerSynthesis {
    let mut best: Option<CornerSynthesis> = None;
    for &lambda in lambdas {
        let s = synthesize_corners(nominal, corners.with_lambda(lambda));
        let better = match &best {
            None => true,
            Some(b) => s.success() && (!b.success() || s.nominal.decision.t < b.nominal.decision.t),
        };
        if better {
            best = Some(s);
        }
    }
    best.expect("at least one lambda")
}

/// The descriptor scalars synthesis tries when none is given (time unit h): the range where
/// the realistic preset's designs are feasible, found by a sweep (docs/controller.md).
pub const LAMBDAS: [f64; 4] = [0.03, 0.06, 0.1, 0.2];

/// Solves `route` at each lambda (its own lambda is not used) and keeps the feasible answer
/// with the smallest correction (or, when none is feasible, the last one tried, for its
/// report).
pub fn synthesize_dd_search(route: &DelayDependent, lambdas: &[f64]) -> DdSynthesis {
    let mut best: Option<DdSynthesis> = None;
    for &lambda in lambdas {
        let s = synthesize_dd(DelayDependent { lambda, ..route.clone() });
        let better = match &best {
            None => true,
            Some(b) => s.success() && (!b.success() || s.decision.t < b.decision.t),
        };
        if better {
            best = Some(s);
        }
    }
    best.expect("at least one lambda")
}

/// A law on measured signals for `route` (docs/controller.md, "A law on measured signals"),
/// certified by the route's analysis of each candidate in turn: the bare boost (K = 0, the
/// torque map alone), then the full-state design of `route` with its correction projected
/// onto the measured signals ([`OutputFeedback::project`]). The first certified, and which
/// it is; when none is, the last answer (for its report) and why.
pub fn synthesize_output_feedback(
    route: &DelayDependent,
    lambdas: &[f64],
) -> (DdSynthesis, String) {
    let analyse = |of: OutputFeedback| {
        synthesize_dd_search(&DelayDependent { output: Some(of), ..route.clone() }, lambdas)
    };
    let bare = analyse(OutputFeedback { k: [0.0; 4] });
    if bare.success() {
        return (bare, "the bare boost (K = 0)".into());
    }
    let full = synthesize_dd_search(&DelayDependent { output: None, ..route.clone() }, lambdas);
    let projected =
        full.success().then(|| OutputFeedback::project(&full.route.base, &full.decision)).flatten();
    let Some(projected) = projected else {
        return (
            bare,
            "refused: the bare boost; the full-state design to project is infeasible".into(),
        );
    };
    let k = format!("K = {:?} on {:?}", projected.k, MEASURED);
    let s = analyse(projected);
    let what = match s.success() {
        true => format!("the full-state correction projected, {k} (the bare boost was refused)"),
        false => format!("refused: the bare boost and the projected full-state correction ({k})"),
    };
    (s, what)
}

/// A full-state law that keeps the static boost (docs/controller.md, "Keeping the static
/// boost"): the route's own design first (the best of `lambdas`), then the route re-solved at
/// its lambda over the family of (X, Y_j) around it in which F_j x_eq = 0
/// ([`StaticBoost`]). The second answer, and what happened; the first when it is refused, so
/// that no certified answer of this function is a law that does not keep the static boost.
/// An error when there is no family to build (no equilibrium of the bare boost's loop, which
/// main refuses before solving, or a singular X).
pub fn synthesize_static_boost(
    route: &DelayDependent,
    lambdas: &[f64],
) -> Result<(DdSynthesis, String), RigError> {
    let first = synthesize_dd_search(route, lambdas);
    if !first.success() {
        let why = "refused: the route's own design, which the family is built around";
        return Ok((first, why.into()));
    }
    let cancelled =
        |s: &DdSynthesis| StaticBoost::cancelled(&s.route.base, &s.decision.mean_correction()?);
    let before = cancelled(&first).unwrap_or(f64::NAN);
    let family = StaticBoost::around(&first.route.base, &first.decision.x).ok_or_else(|| {
        RigError::infeasible(
            "--keep-static-boost: no family around the route's own design (a singular X, or no \
             equilibrium of the bare boost's loop)",
        )
    })?;
    let second = synthesize_dd(DelayDependent { statics: Some(family), ..first.route.clone() });
    let what = match second.success() {
        true => format!(
            "certified: the correction cancels {:.1e} of the boost's static current (the route's \
             own design at lambda = {} cancelled {before:.3})",
            cancelled(&second).unwrap_or(f64::NAN),
            first.route.lambda
        ),
        false => format!(
            "refused: the family around the route's own design (lambda = {}, which cancelled \
             {before:.3} of the static current) is not certified",
            first.route.lambda
        ),
    };
    Ok((second, what))
}

/// Solves the delay-dependent route at the route's lambda: minimises the worst-case
/// correction |F_j x| over the ellipsoid, so the law stays as close to the boost as the
/// certificate allows.
pub fn synthesize_dd(route: DelayDependent) -> DdSynthesis {
    let n = route.n_vars();
    let result = {
        let mut sdp = Sdp::new(n, |v| to_psd(route.inequalities(&route.decision(v))));
        sdp.c[n - 1] = 1.0;
        sdp.solve(300)
    };
    let decision = route.decision(&result.v);
    let checks = check_all(&route.inequalities(&decision));
    DdSynthesis { route, result, decision, checks }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lmi::analysis::analyze;
    use eps_design::lmi::check::check_all;
    use eps_design::lmi::delay_dependent::{Rcc, Saturation};
    use eps_design::lmi::design::{to_psd, DesignPlacement};
    use nalgebra::DMatrix;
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

    /// The route applied to x' = -k x(t - tau(t)), a system whose delay margins are known:
    /// k h < pi/2 for a constant delay (the Hayes bound), k h < 3/2 for any delay in [0, h]
    /// (the 3/2 theorem: Myshkis; Yorke, J. Differential Equations 7, 1970). Placed as the
    /// delayed coupling (A_i = 0, B = 0, A_d = -k).
    fn delayed_integrator(k: f64, h: f64, eps: Option<f64>, rcc: Rcc) -> DelayDependent {
        let mut base =
            Design::new(&Params::preset(Preset::Realistic), DesignPlacement::Paper, None, 0.0);
        let zero = DMatrix::zeros(1, 1);
        base.a_s = vec![zero.clone(), zero.clone()];
        base.a_d_s = DMatrix::from_element(1, 1, -k);
        base.b_s = zero.clone();
        base.f_ref_s = zero;
        let saturation = Saturation::Excluded;
        DelayDependent {
            base,
            h,
            eps,
            lambda: 1.0,
            saturation,
            rcc,
            disturbance: None,
            robust: None,
            output: None,
            statics: None,
        }
    }

    /// Whether (DD1)-(DD3) hold for `route` at some lambda of `lambdas`.
    fn stable(route: &DelayDependent, lambdas: &[f64]) -> bool {
        lambdas.iter().any(|&lambda| {
            let r = DelayDependent { lambda, ..route.clone() };
            let sdp = Sdp::new(r.n_vars(), |v| to_psd(r.stability_inequalities(&r.decision(v))));
            let d = r.decision(&sdp.solve(200).v);
            check_all(&r.stability_inequalities(&d)).iter().all(|c| c.satisfied)
        })
    }

    /// The largest certified h of x' = -x(t - tau), by bisection on [lo, hi].
    fn largest_h(eps: Option<f64>, rcc: Rcc, (mut lo, mut hi): (f64, f64)) -> f64 {
        let lambdas = [0.25, 0.5, 1.0, 2.0, 4.0];
        assert!(stable(&delayed_integrator(1.0, lo, eps, rcc), &lambdas), "certified at {lo}");
        for _ in 0..12 {
            let mid = 0.5 * (lo + hi);
            if stable(&delayed_integrator(1.0, mid, eps, rcc), &lambdas) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// Measured: fast-varying k h = 1.22 without the slack and 1.33 with it (exact 1.5);
    /// rate bound 0, 1.40 with either (a constant delay's exact margin is pi/2 = 1.571).
    #[test]
    fn the_route_certifies_below_the_exact_delay_margin_and_near_it() {
        let mut fast = Vec::new();
        for rcc in [Rcc::Zero, Rcc::Full] {
            let any = largest_h(None, rcc, (0.1, 3.0));
            let constant = largest_h(Some(0.0), rcc, (0.1, 3.0));
            eprintln!("{rcc:?}: fast-varying k h = {any:.4}, rate bound 0: k h = {constant:.4}");
            // Sound: below the exact margins. Useful: within a fifth of them.
            assert!((1.2..1.5).contains(&any), "{rcc:?}: fast-varying {any}");
            let half_pi = std::f64::consts::FRAC_PI_2;
            assert!((0.8 * half_pi..half_pi).contains(&constant), "{rcc:?}: rate 0 {constant}");
            // A rate bound only adds the Q term: it never certifies less.
            assert!(constant >= any - 1e-3, "{rcc:?}: {constant} < {any}");
            fast.push(any);
        }
        // The slack only adds freedom (exact arithmetic): on this small problem it shows.
        assert!(fast[1] > fast[0] + 0.05, "{fast:?}");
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
