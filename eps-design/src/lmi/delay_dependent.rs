//! The delay-dependent route: stability of the T-S fuzzy closed loop for every delay
//! tau(t) in [0, h], with a boost in the law, posed as LMIs (docs/controller.md, (DD1)-(DD8)).
//!
//! The closed loop of rule pair (i, j) is x' = A_ij x(t) + A_dj x(t - tau(t)):
//! - io placement: A_ij = A_i, A_dj = -B K_j (the controller acts on the delayed state);
//! - paper placement: A_ij = A_i - B K_j, A_dj = A_2 (the coupling is delayed).
//!
//! K_j = F_j + F_b is the whole gain of the law u = k_b T_sen - sum_j h_j F_j x: the boost
//! F_b = -k_b C on the measured torque plus the certified correction F_j.
//!
//! The Lyapunov-Krasovskii functional is
//! V = x'Px + int_{t-tau}^t x'Qx + int_{t-h}^t x'Sx + h int_{-h}^0 int_{t+s}^t x''R x'
//! with the Q term only when the delay's rate is bounded (tau' <= eps < 1). Its derivative is
//! bounded with the Wirtinger-based integral inequality (Seuret & Gouaisbaut, Automatica 49(9),
//! 2013, Lemma 3) on each of the two pieces of the R integral and the reciprocally convex
//! combination (Park, Ko & Jeong, Automatica 47(1), 2011, Lemma 1) for the time-varying split,
//! with Fridman's descriptor slack 0 = 2 (x'P_2' + x''P_3')(A_ij x + A_dj x_tau - x')
//! (Fridman & Shaked, IEEE TAC 47(11), 2002). With P_3 = lambda P_2, X = P_2^-1 and the
//! congruence diag(X, ..., X), every inequality is affine in (X, P̄, Q̄, S̄, R̄, S̄_12, Y_j) for
//! a fixed scalar lambda, which synthesis searches over.
//!
//! The LMIs are posed in the time unit h (t̂ = t / h: A_ij, A_dj times h, the delay bound 1,
//! the functional's Q and S per unit of t̂): the same conditions, with every block of order
//! one where the physical time unit put 1e-6 (h² R) beside 1e3 (the fastest modes) and the
//! interior-point solver stalled. lambda is then dimensionless (P_3 = lambda P_2 in t̂).
//!
//! The current limit enters in one of two ways ([`Saturation`]). `Excluded` asks the whole law's
//! current to stay under I_max over the ellipsoid V <= 1, so the loop there is linear; it is
//! the limit that then binds (with it dropped, the boost alone is certified). `Sector` lets the
//! law saturate, as the rig's does: with the dead zone psi(v) = v - sat(v) of the law's
//! v = -K_j x_tau (io; x in the paper's placement), the generalized sector condition
//! psi T (psi + G_j x_tau) <= 0 holds for any T > 0 wherever |(K_j - G_j) x_tau| <= I_max (Gomes da Silva Jr. & Tarbouriech, "Antiwindup
//! design with guaranteed regions of stability: an LMI-based approach", IEEE TAC 50(1), 2005,
//! Lemma 1; Tarbouriech, Garcia, Gomes da Silva Jr. & Queinnec, "Stability and Stabilization of
//! Linear Systems with Saturating Actuators", Springer 2011, Lemma 1.6). It joins the
//! derivative bound by the S-procedure, psi joins xi, and the region condition replaces the
//! linear current bound; with W = T^-1 and Z_j = G_j X it stays affine.
//!
//! The driver's torque enters as a bounded exogenous input ([`Disturbance`]): with
//! w = T_d / T̄ and the functional's integrals weighted by e^{alpha (s - t)}, (DD1) becomes
//! the bound V' + alpha V - mu w² < 0 (the descriptor gains B_2 w, the S, Q and R terms the
//! factor e^{-alpha h}), so that V(t) <= max(V(0), mu / alpha) for every |T_d(t)| <= T̄;
//! (DD9) mu <= alpha makes the level set V <= 1 invariant (Fridman, "Introduction to
//! Time-Delay Systems", Birkhäuser 2014, section 4.6; the same reachable-set bound as Zuo,
//! Ho & Wang, Automatica 46(5), 2010). Every region condition ((DD5), (DD6), (DD8)) is posed
//! over x'Px <= 1, which contains V <= 1, so the state under any such torque stays where
//! the model, the premises and the sector hold.
//!
//! With no rate bound the functional has no Q term and the conditions hold for any tau(t) in
//! [0, h], including the sawtooth t - t_k of a zero-order hold (the input-delay approach,
//! Fridman, Seuret & Richard, Automatica 40(8), 2004): a certificate for h covers a sampled
//! loop whose period plus transport delay stays below h.

use super::design::{Design, DesignPlacement, Inequality, Sense};
use super::matrix::{block, sym_from};
use super::output::OutputFeedback;
use super::robust::Robust;
use super::statics::StaticBoost;
use nalgebra::DMatrix;
use plant_model::model::eps::OMEGA_C;
use rig_vocab::SpecError;
use serde::{Deserialize, Serialize};

/// How the certificate treats the motor-current limit (module doc).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Saturation {
    /// The law never reaches I_max over the certified region (DD6): the loop there is linear.
    #[default]
    Excluded,
    /// The law may saturate; the dead zone's sector condition is part of the bound (DD8).
    Sector,
}

impl std::str::FromStr for Saturation {
    type Err = SpecError;

    fn from_str(s: &str) -> Result<Self, SpecError> {
        match s {
            "excluded" => Ok(Self::Excluded),
            "sector" => Ok(Self::Sector),
            _ => Err(SpecError::new("saturation", s, "expected excluded or sector")),
        }
    }
}

/// The reciprocally convex combination's slack S̄_12 in (DD2) (Park, Ko & Jeong 2011, Lemma 1).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Rcc {
    /// S̄_12 = 0: each piece of the R integral keeps its own Wirtinger bound, weighted by 1
    /// where the lemma gives 1/alpha >= 1. A special case of `Full`, so never less
    /// conservative in exact arithmetic; but xi then splits into cliques of 24 where the slack
    /// joins five blocks into one of 40, the solve is about five times faster, and on this
    /// plant clarabel certifies with it where it stops short with the slack (docs/controller.md,
    /// "The reciprocally convex slack").
    #[default]
    Zero,
    /// Park's free slack S̄_12 (2n x 2n).
    Full,
}

impl std::str::FromStr for Rcc {
    type Err = SpecError;

    fn from_str(s: &str) -> Result<Self, SpecError> {
        match s {
            "zero" => Ok(Self::Zero),
            "full" => Ok(Self::Full),
            _ => Err(SpecError::new("rcc", s, "expected zero or full")),
        }
    }
}

/// The driver's torque as a bounded input of the certified loop (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Disturbance {
    /// Bound T̄ on |T_d(t)| (N·m).
    pub td_max: f64,
    /// The functional's decay rate alpha (1/s): V' + alpha V - mu (T_d / T̄)² < 0.
    pub alpha: f64,
}

/// The design of the delay-dependent route: the model and scalings of [`Design`] (its `kb`
/// is the boost gain k_b), the delay bound h and the rate bound.
#[derive(Debug, Clone)]
pub struct DelayDependent {
    pub base: Design,
    /// Upper bound of the delay tau(t) (s).
    pub h: f64,
    /// Bound on tau'(t) (0 <= eps < 1); `None`: no bound (fast-varying, sampled data).
    pub eps: Option<f64>,
    /// The descriptor's scalar P_3 = lambda P_2, in the time unit h (dimensionless).
    pub lambda: f64,
    /// How the current limit is treated; `Sector` needs the base design's limit.
    pub saturation: Saturation,
    /// Whether the reciprocally convex slack S̄_12 is a decision variable.
    pub rcc: Rcc,
    /// The driver's torque, bounded; `None`: the hands-off loop (T_d = 0).
    pub disturbance: Option<Disturbance>,
    /// A box of parameter uncertainty and its cover; `None`: the stated parameters only.
    pub robust: Option<Robust>,
    /// A fixed correction on measured signals ([`super::output`]): Y_j = F X is then no
    /// decision and the route is an analysis of that law; `None`: Y_j are decisions.
    pub output: Option<OutputFeedback>,
    /// The affine family of (X, Y_j) that keeps the static boost ([`super::statics`]):
    /// F_j x_eq = 0 by construction; `None`: X and Y_j free.
    pub statics: Option<StaticBoost>,
}

/// The lengths of the decision vector's parts, in its order ([`DelayDependent::layout`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub x: usize,
    pub functional: usize,
    pub y: usize,
    pub rest: usize,
    pub t: usize,
}

/// The decision matrices of the delay-dependent route, scaled (x = T z, u = s_u v).
#[derive(Debug, Clone)]
pub struct DdDecision {
    /// X = P_2^-1, a full (non-symmetric) matrix.
    pub x: DMatrix<f64>,
    /// P̄ = X'PX, Q̄ = X'QX (zero without a rate bound), S̄ = X'SX, R̄ = X'RX.
    pub p: DMatrix<f64>,
    pub q: DMatrix<f64>,
    pub s: DMatrix<f64>,
    pub r: DMatrix<f64>,
    /// The reciprocally convex slack S̄_12 (2n x 2n, full; zero with [`Rcc::Zero`]).
    pub s12: DMatrix<f64>,
    /// Y_j = F_j X (scaled corrections).
    pub y: [DMatrix<f64>; 2],
    /// The sector condition's W = T^-1 and Z_j = G_j X (scaled); zero when the limit is
    /// excluded.
    pub w: f64,
    pub z: [DMatrix<f64>; 2],
    /// The disturbance's weight mu in V' + alpha V - mu w² < 0 (zero without one).
    pub mu: f64,
    /// The S-procedure's multipliers Θ_d of the parameter box's cover, each one's upper
    /// triangle ([`DelayDependent::multipliers`]).
    pub sproc: Vec<f64>,
    /// Bound on the squared worst-case correction |F_j x| over the ellipsoid (objective).
    pub t: f64,
}

impl DdDecision {
    /// The correction of the law, the mean of its two rules' F_j = Y_j X^-1 (scaled); `None`
    /// for a singular X.
    pub fn mean_correction(&self) -> Option<DMatrix<f64>> {
        Some((&self.y[0] + &self.y[1]) * 0.5 * self.x.clone().try_inverse()?)
    }
}

impl DelayDependent {
    /// The sector condition is posed: the law may saturate, and there is a limit to reach.
    pub fn sector(&self) -> bool {
        self.saturation == Saturation::Sector && self.base.imax.is_some()
    }

    /// The state dimension n (eight for the EPS; the route's stability part holds for any).
    pub fn n(&self) -> usize {
        self.base.b_s.nrows()
    }

    /// How the decision vector is laid out: the lengths of X, of the functional's P̄ S̄ R̄ Q̄
    /// S̄_12, of the Y_j, of the rest (the sector's W Z_j, mu, the multipliers) and of the
    /// objective t, in the order [`Self::decision`] reads them. A route with a functional per
    /// corner ([`super::corners`]) shares X, Y_j and t and gives each corner the others.
    pub fn layout(&self) -> Layout {
        let n = self.n();
        let sym = n * (n + 1) / 2;
        let q = if self.eps.is_some() { sym } else { 0 };
        let sector = if self.sector() { 1 + 2 * n } else { 0 };
        let s12 = match self.rcc {
            Rcc::Zero => 0,
            Rcc::Full => 4 * n * n,
        };
        let (x, y) = match (&self.output, &self.statics) {
            (Some(_), _) => (n * n, 0),
            (None, Some(_)) => (StaticBoost::x_vars(n), 2 * (n - 1)),
            (None, None) => (n * n, 2 * n),
        };
        let rest = sector + usize::from(self.disturbance.is_some()) + self.n_multipliers();
        Layout { x, functional: 3 * sym + q + s12, y, rest, t: 1 }
    }

    /// Number of scalar decision variables.
    pub fn n_vars(&self) -> usize {
        let l = self.layout();
        l.x + l.functional + l.y + l.rest + l.t
    }

    /// alpha in the time unit h, and the factor e^{-alpha h} of the functional's integrals
    /// (0 and 1 for the hands-off loop).
    fn decay(&self) -> (f64, f64) {
        let a = self.disturbance.map_or(0.0, |w| w.alpha * self.h);
        (a, (-a).exp())
    }

    /// The decision matrices from the solver's vector (the order [`Self::n_vars`] counts).
    pub fn decision(&self, v: &[f64]) -> DdDecision {
        let n = self.n();
        let sym = n * (n + 1) / 2;
        let mut at = 0;
        let mut take = |k: usize| {
            let s = &v[at..at + k];
            at += k;
            s
        };
        let x = match (&self.output, &self.statics) {
            (None, Some(sb)) => sb.x(take(StaticBoost::x_vars(n))),
            _ => DMatrix::from_row_slice(n, n, take(n * n)),
        };
        let p = sym_from(take(sym), n);
        let s = sym_from(take(sym), n);
        let r = sym_from(take(sym), n);
        let q = if self.eps.is_some() { sym_from(take(sym), n) } else { DMatrix::zeros(n, n) };
        let s12 = match self.rcc {
            Rcc::Zero => DMatrix::zeros(2 * n, 2 * n),
            Rcc::Full => DMatrix::from_row_slice(2 * n, 2 * n, take(4 * n * n)),
        };
        let (y1, y2) = match &self.output {
            Some(of) => {
                let y = of.f_scaled(&self.base) * &x;
                (y.clone(), y)
            }
            None => match &self.statics {
                Some(sb) => (sb.y(take(n - 1)), sb.y(take(n - 1))),
                None => {
                    (DMatrix::from_row_slice(1, n, take(n)), DMatrix::from_row_slice(1, n, take(n)))
                }
            },
        };
        let (w, z) = if self.sector() {
            let w = take(1)[0];
            let z1 = DMatrix::from_row_slice(1, n, take(n));
            (w, [z1, DMatrix::from_row_slice(1, n, take(n))])
        } else {
            (0.0, [DMatrix::zeros(1, n), DMatrix::zeros(1, n)])
        };
        let mu = if self.disturbance.is_some() { take(1)[0] } else { 0.0 };
        let sproc = take(self.n_multipliers()).to_vec();
        let t = take(1)[0];
        DdDecision { x, p, q, s, r, s12, y: [y1, y2], w, z, mu, sproc, t }
    }

    /// K_j X = Y_j + F_b X, the whole law's gain after the congruence (scaled).
    fn kx(&self, d: &DdDecision, j: usize) -> DMatrix<f64> {
        &d.y[j] + &self.base.f_ref_s * &d.x
    }

    /// h A_ij X and h A_dj X of the closed loop of rule pair (i, j), in the time unit h.
    fn loop_matrices(&self, d: &DdDecision, i: usize, j: usize) -> (DMatrix<f64>, DMatrix<f64>) {
        let b = &self.base;
        let bkx = &b.b_s * self.kx(d, j);
        let (m, nd) = match b.placement {
            DesignPlacement::Io => (&b.a_s[i] * &d.x, -bkx),
            DesignPlacement::Paper => (&b.a_s[i] * &d.x - bkx, &b.a_d_s * &d.x),
        };
        (m * self.h, nd * self.h)
    }

    /// (DD1): the derivative bound Phi_ij over xi = [x, x', x_tau, x_h, nu_1, nu_2] (and the
    /// dead zone psi with the sector condition), where nu_1, nu_2 are the averages of x over
    /// [t - tau, t] and [t - h, t - tau]. Phi_ij < 0 gives V' < 0 for every tau(t) in [0, h]
    /// (and tau' <= eps when bounded).
    pub fn phi(&self, d: &DdDecision, i: usize, j: usize) -> DMatrix<f64> {
        let (m, nd) = self.loop_matrices(d, i, j);
        let lam = self.lambda;
        let one_minus_eps = 1.0 - self.eps.unwrap_or(1.0);
        let n = self.n();
        let (alpha, decay) = self.decay();
        let sector = usize::from(self.sector());
        let dim = 6 * n + sector + usize::from(self.disturbance.is_some());
        let mut phi = DMatrix::<f64>::zeros(dim, dim);
        let mut put = |r: usize, c: usize, blk: &DMatrix<f64>| {
            let mut v = phi.view_mut((r * n, c * n), blk.shape());
            v += blk;
        };
        // Descriptor, P and the Q, S, R terms, upper blocks; symmetrised below.
        put(0, 0, &(&m + m.transpose() + &d.q + &d.s + &d.p * alpha));
        put(0, 1, &(&d.p - &d.x + m.transpose() * lam));
        put(1, 1, &((&d.x + d.x.transpose()) * (-lam) + &d.r));
        put(0, 2, &nd);
        put(1, 2, &(&nd * lam));
        put(2, 2, &(&d.q * (-one_minus_eps * decay)));
        put(3, 3, &(&d.s * (-decay)));
        if self.sector() {
            // u = sat(v) = v - psi: the descriptor's -B psi (time unit h), and the sector
            // condition's -2 psi T (psi + G_j x_c), both after the congruence by W, where x_c
            // is what the law reads: x_tau in io, x in the paper's placement.
            let bw = &self.base.b_s * (-d.w * self.h);
            let read = match self.base.placement {
                DesignPlacement::Io => 2,
                DesignPlacement::Paper => 0,
            };
            put(0, 6, &bw);
            put(1, 6, &(&bw * lam));
            put(read, 6, &(-d.z[j].transpose()));
            put(6, 6, &DMatrix::from_element(1, 1, -2.0 * d.w));
        }
        if let Some(dist) = self.disturbance {
            // The descriptor's B_2 w, w = T_d / T̄ (time unit h), and -mu w².
            let k = 6 * n + sector;
            let bw = &self.base.b_w_s * (dist.td_max * self.h);
            phi.view_mut((0, k), (n, 1)).copy_from(&bw);
            phi.view_mut((n, k), (n, 1)).copy_from(&(&bw * lam));
            phi[(k, k)] = -d.mu;
        }
        let upper = phi.upper_triangle();
        let mut phi = &upper + upper.transpose();
        for k in 0..dim {
            phi[(k, k)] *= 0.5;
        }
        // Minus Gamma' Psi Gamma: the Wirtinger terms of both pieces, combined.
        let g = gamma(n, dim);
        phi - g.transpose() * self.psi(d) * g * decay
    }

    /// (DD1) over the parameter box's cover (module doc of [`super::robust`]): Phi_ij
    /// bordered by the directions' rows L_ij and the multipliers; Phi_ij itself without a box.
    pub fn phi_robust(&self, d: &DdDecision, i: usize, j: usize) -> DMatrix<f64> {
        let phi = self.phi(d, i, j);
        let Some(robust) = &self.robust else { return phi };
        let (n, dim, lam) = (self.n(), phi.nrows(), self.lambda);
        let k: usize = robust.directions.iter().map(|d| d.rows.len()).sum();
        let mut out = phi.resize(dim + k, dim + k, 0.0);
        let mut at = dim;
        for (dir, theta) in robust.directions.iter().zip(self.multipliers(d)) {
            for (a, &ra) in dir.rows.iter().enumerate() {
                for (b, &rb) in dir.rows.iter().enumerate() {
                    let t = theta[(a, b)];
                    out[(ra, rb)] += t;
                    out[(ra, n + rb)] += t * lam;
                    out[(n + ra, rb)] += t * lam;
                    out[(n + ra, n + rb)] += t * lam * lam;
                    out[(at + a, at + b)] = -t;
                }
                let l = self.direction_row(d, dir, ra, (i, j), dim);
                out.view_mut((at + a, 0), (1, dim)).copy_from(&l);
                out.view_mut((0, at + a), (dim, 1)).copy_from(&l.transpose());
            }
            at += dir.rows.len();
        }
        out
    }

    /// The multiplier Θ_d of each direction of the box's cover (|rows| x |rows|, symmetric),
    /// read from the decision's `sproc` in the order [`Self::n_vars`] counts.
    pub fn multipliers(&self, d: &DdDecision) -> Vec<DMatrix<f64>> {
        let Some(robust) = &self.robust else { return vec![] };
        let mut at = 0;
        robust
            .directions
            .iter()
            .map(|dir| {
                let m = dir.rows.len();
                let t = sym_from(&d.sproc[at..at + m * (m + 1) / 2], m);
                at += m * (m + 1) / 2;
                t
            })
            .collect()
    }

    /// How many multipliers' entries the box's cover has.
    pub fn n_multipliers(&self) -> usize {
        self.robust
            .as_ref()
            .map_or(0, |r| r.directions.iter().map(|d| d.rows.len() * (d.rows.len() + 1) / 2).sum())
    }

    /// Row `r` of a direction's part ℓ of the descriptor's L over xi (io placement, time
    /// unit h): ΔA_i X on x, -(ΔB Y_j + Δ(B F_b) X) on x_tau, -ΔB W on psi, ΔB_w T̄ on w.
    fn direction_row(
        &self,
        d: &DdDecision,
        dir: &super::robust::Direction,
        r: usize,
        (i, j): (usize, usize),
        dim: usize,
    ) -> DMatrix<f64> {
        let (n, h) = (self.n(), self.h);
        let mut l = DMatrix::zeros(1, dim);
        let ax = dir.a[i].row(r) * &d.x * h;
        let bkx = (&d.y[j] * dir.b[(r, 0)] + dir.bf.row(r) * &d.x) * (-h);
        l.view_mut((0, 0), (1, n)).copy_from(&ax);
        l.view_mut((0, 2 * n), (1, n)).copy_from(&bkx);
        let sector = usize::from(self.sector());
        if self.sector() {
            l[(0, 6 * n)] = -h * d.w * dir.b[(r, 0)];
        }
        if let Some(dist) = self.disturbance {
            l[(0, 6 * n + sector)] = h * dist.td_max * dir.bw[(r, 0)];
        }
        l
    }

    /// Psi = [R̃, S̄_12; S̄_12', R̃] with R̃ = diag(R̄, 3 R̄): (DD2) asks Psi >= 0.
    fn psi(&self, d: &DdDecision) -> DMatrix<f64> {
        let z = DMatrix::<f64>::zeros(self.n(), self.n());
        let r3 = &d.r * 3.0;
        let rt = block(&[&[&d.r, &z], &[&z, &r3]]);
        let s12t = d.s12.transpose();
        block(&[&[&rt, &d.s12], &[&s12t, &rt]])
    }

    /// The ellipsoid the functional's level set V <= 1 keeps the state in contains the
    /// envelope when X + X' - P̄_0 >= E with P̄_0 = P̄ + Q̄ + S̄ (time unit h): that is
    /// (P + Q + S)^-1 = X P̄_0^-1 X' >= X + X' - P̄_0 (from (X - P̄_0) P̄_0^-1 (X - P̄_0)' >= 0),
    /// so a constant initial history in the envelope starts with V <= 1.
    fn p0(&self, d: &DdDecision) -> DMatrix<f64> {
        &d.p + &d.q + &d.s
    }

    /// (DD1)-(DD3) at `d`: the closed loop is stable for every delay in [0, h], for whatever
    /// system the base design holds (the EPS, or a test system whose delay margin is known).
    pub fn stability_inequalities(&self, d: &DdDecision) -> Vec<Inequality> {
        let mut out = Vec::new();
        let pairs: Vec<(usize, usize)> = match self.base.placement {
            // A_ij is affine in (i, j) and the premises differ (delayed or not): every pair,
            // of each plant rule (or friction vertex) with each gain rule.
            DesignPlacement::Io => {
                (0..self.base.a_s.len()).flat_map(|i| (0..2).map(move |j| (i, j))).collect()
            }
            // A common premise: the PDC relaxation, each rule and the pair's sum.
            DesignPlacement::Paper => vec![(0, 0), (1, 1)],
        };
        for (i, j) in pairs {
            out.push(Inequality {
                name: format!("(DD1) Phi_{}{} < 0", i + 1, j + 1),
                sense: Sense::NegativeDefinite,
                m: self.phi_robust(d, i, j),
            });
        }
        if let Some(r) = &self.robust {
            for (dir, theta) in r.directions.iter().zip(self.multipliers(d)) {
                out.push(Inequality {
                    name: format!("(DD10) Theta > 0 of {} ({:?})", dir.param, dir.kind),
                    sense: Sense::PositiveDefinite,
                    m: theta,
                });
            }
        }
        if self.base.placement == DesignPlacement::Paper {
            out.push(Inequality {
                name: "(DD1) Phi_12 + Phi_21 < 0".into(),
                sense: Sense::NegativeDefinite,
                m: self.phi(d, 0, 1) + self.phi(d, 1, 0),
            });
        }
        let named = |name: &str, sense, m| Inequality { name: name.into(), sense, m };
        out.push(named(
            "(DD2) Psi >= 0 (reciprocally convex)",
            Sense::PositiveSemidefinite,
            self.psi(d),
        ));
        out.push(named("(DD3) P > 0", Sense::PositiveDefinite, d.p.clone()));
        out.push(named("(DD3) R > 0", Sense::PositiveDefinite, d.r.clone()));
        out.push(named("(DD3) S >= 0", Sense::PositiveSemidefinite, d.s.clone()));
        if self.eps.is_some() {
            out.push(named("(DD3) Q >= 0", Sense::PositiveSemidefinite, d.q.clone()));
        }
        if self.disturbance.is_some() {
            let (alpha, _) = self.decay();
            out.push(named(
                "(DD9) V <= 1 invariant under |T_d| <= T_max (alpha - mu >= 0)",
                Sense::PositiveSemidefinite,
                DMatrix::from_element(1, 1, alpha - d.mu),
            ));
        }
        out
    }

    /// Every inequality of the route at `d`, in the sense the design writes it: stability,
    /// then the region it holds on, the current and the objective.
    pub fn inequalities(&self, d: &DdDecision) -> Vec<Inequality> {
        let named = |name: &str, sense, m| Inequality { name: name.into(), sense, m };
        let mut out = self.stability_inequalities(d);
        let p0 = self.p0(d);
        out.push(named(
            "(DD4) envelope inside V <= 1 (X + X' - P0 - E >= 0)",
            Sense::PositiveSemidefinite,
            &d.x + d.x.transpose() - &p0 - &self.base.envelope_s,
        ));
        let w = self.base.premise_max / self.base.scale[OMEGA_C];
        let xc = DMatrix::from_fn(self.n(), 1, |k, _| d.x[(OMEGA_C, k)]);
        let w2 = DMatrix::from_element(1, 1, w * w);
        out.push(named(
            &format!(
                "(DD5) premise range: |omega_c| <= {} rad/s over V <= 1",
                self.base.premise_max
            ),
            Sense::PositiveSemidefinite,
            block(&[&[&d.p, &xc], &[&xc.transpose(), &w2]]),
        ));
        if self.sector() {
            let w = DMatrix::from_element(1, 1, d.w);
            out.push(named("(DD8) sector multiplier W > 0", Sense::PositiveDefinite, w));
        }
        for j in 0..2 {
            match &self.robust {
                None => out.extend(self.current_bound(d, j)),
                Some(r) => {
                    for (end, f_ref) in ["low", "high"].iter().zip(&r.f_ref_ends) {
                        let at = DelayDependent {
                            base: Design { f_ref_s: f_ref.clone(), ..self.base.clone() },
                            robust: None,
                            ..self.clone()
                        };
                        out.extend(at.current_bound(d, j).map(|mut q| {
                            q.name = format!("{} at K_c's {end} end", q.name);
                            q
                        }));
                    }
                }
            }
            let t = DMatrix::from_element(1, 1, d.t);
            out.push(named(
                &format!("(DD7) objective bound rule {}", j + 1),
                Sense::PositiveSemidefinite,
                block(&[&[&d.p, &d.y[j].transpose()], &[&d.y[j], &t]]),
            ));
        }
        out
    }

    /// Rule j's bound on the current over V <= 1, scaled (I_max = s_u): (DD6) |K_j x| <= I_max
    /// when the limit is excluded, (DD8) |(K_j - G_j) x| <= I_max, where the sector condition
    /// holds, when the law may saturate; none without a limit.
    pub(crate) fn current_bound(&self, d: &DdDecision, j: usize) -> Option<Inequality> {
        self.base.imax?;
        let (name, kx) = if self.sector() {
            ("(DD8) saturation region", self.kx(d, j) - &d.z[j])
        } else {
            ("(DD6) current limit", self.kx(d, j))
        };
        let one = DMatrix::from_element(1, 1, 1.0);
        Some(Inequality {
            name: format!("{name} rule {}", j + 1),
            sense: Sense::PositiveSemidefinite,
            m: block(&[&[&d.p, &kx.transpose()], &[&kx, &one]]),
        })
    }

    /// Physical corrections F_j = s_u Y_j X^-1 T^-1.
    pub fn physical_gains(&self, d: &DdDecision) -> Option<[DMatrix<f64>; 2]> {
        self.base.physical_gains_of(&d.x, &d.y)
    }
}

/// Gamma: the Wirtinger vectors [x - x_tau; x + x_tau - 2 nu_1; x_tau - x_h; x_tau + x_h - 2 nu_2]
/// as rows of blocks over xi (of dimension `dim`, for n states: psi, when there, does not
/// enter).
fn gamma(n: usize, dim: usize) -> DMatrix<f64> {
    const ROWS: [[f64; 6]; 4] = [
        [1.0, 0.0, -1.0, 0.0, 0.0, 0.0],
        [1.0, 0.0, 1.0, 0.0, -2.0, 0.0],
        [0.0, 0.0, 1.0, -1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 1.0, 0.0, -2.0],
    ];
    let coarse = DMatrix::from_fn(4, 6, |r, c| ROWS[r][c]);
    let g = coarse.kronecker(&DMatrix::identity(n, n));
    g.resize_horizontally(dim, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant_model::{Params, Preset};

    const N: usize = plant_model::model::N_STATES;
    const SYM: usize = N * (N + 1) / 2;

    fn route(eps: Option<f64>) -> DelayDependent {
        let p = Params::preset(Preset::Realistic);
        let base = Design::new(&p, DesignPlacement::Io, Some(80.0), 3.0);
        DelayDependent {
            base,
            h: 2e-3,
            eps,
            lambda: 1e-3,
            saturation: Saturation::Excluded,
            rcc: Rcc::Full,
            disturbance: None,
            robust: None,
            output: None,
            statics: None,
        }
    }

    fn sector_route() -> DelayDependent {
        DelayDependent { saturation: Saturation::Sector, ..route(None) }
    }

    fn wavy(n: usize) -> Vec<f64> {
        (0..n).map(|k| (k as f64 * 0.37).sin()).collect()
    }

    #[test]
    fn the_sector_route_reads_its_multipliers_before_the_objective() {
        let r = sector_route();
        assert_eq!(r.n_vars(), route(None).n_vars() + 1 + 2 * N);
        let v: Vec<f64> = (0..r.n_vars()).map(|k| k as f64).collect();
        let d = r.decision(&v);
        let after_y = (r.n_vars() - 2 - 2 * N) as f64;
        assert_eq!(
            (d.w, d.z[0][0], d.z[1][N - 1]),
            (after_y, after_y + 1.0, after_y + 2.0 * N as f64)
        );
        assert_eq!(d.t, (r.n_vars() - 1) as f64);
        // Without a current limit there is nothing to saturate: the route is the linear one.
        let mut unlimited = sector_route();
        unlimited.base.imax = None;
        assert_eq!(
            unlimited.n_vars(),
            DelayDependent { saturation: Saturation::Excluded, ..unlimited.clone() }.n_vars()
        );
    }

    /// With no dead zone (W = 0, Z_j = 0) the sector bound is the linear one, bordered by
    /// zeros; W and Z_j enter only psi's row, as -h B W, -lambda h B W, -Z_j' and -2W.
    #[test]
    fn the_sector_terms_border_the_linear_bound() {
        let (lin, sec) = (route(None), sector_route());
        let v_lin = wavy(lin.n_vars());
        // The same decision with [W, Z_1, Z_2] = 0 put in before t.
        let (head, t) = v_lin.split_at(lin.n_vars() - 1);
        let v_sec: Vec<f64> = [head, &[0.0; 1 + 2 * N], t].concat();
        let (p_lin, p_sec) =
            (lin.phi(&lin.decision(&v_lin), 1, 0), sec.phi(&sec.decision(&v_sec), 1, 0));
        assert_eq!(p_sec.shape(), (6 * N + 1, 6 * N + 1));
        assert_eq!(p_sec.view((0, 0), (6 * N, 6 * N)), p_lin);
        assert!(p_sec.row(6 * N).iter().all(|x| *x == 0.0));
        let v = wavy(sec.n_vars());
        let d = sec.decision(&v);
        let p = sec.phi(&d, 1, 0);
        let psi_col = p.column(6 * N);
        let bw = &sec.base.b_s * (-d.w * sec.h);
        for k in 0..N {
            assert!((psi_col[k] - bw[k]).abs() < 1e-12);
            assert!((psi_col[N + k] - bw[k] * sec.lambda).abs() < 1e-12);
            assert!((psi_col[2 * N + k] + d.z[0][k]).abs() < 1e-12);
        }
        assert!((psi_col[6 * N] + 2.0 * d.w).abs() < 1e-12);
        assert!(psi_col.rows(3 * N, 3 * N).iter().all(|x| *x == 0.0));
    }

    /// Without the slack the route is the full one at S̄_12 = 0, read from a shorter vector.
    #[test]
    fn the_zero_slack_is_the_full_route_at_s12_zero() {
        let full = route(None);
        let zero = DelayDependent { rcc: Rcc::Zero, ..full.clone() };
        assert_eq!(zero.n_vars() + 4 * N * N, full.n_vars());
        let v = wavy(zero.n_vars());
        // X, P, S, R (no Q without a rate bound), then S̄_12.
        let at = N * N + 3 * SYM;
        let v_full: Vec<f64> = [&v[..at], &[0.0; 4 * N * N][..], &v[at..]].concat();
        let (dz, df) = (zero.decision(&v), full.decision(&v_full));
        assert!(dz.s12.iter().all(|x| *x == 0.0));
        assert_eq!((dz.t, &dz.y), (df.t, &df.y));
        for (i, j) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            assert_eq!(zero.phi(&dz, i, j), full.phi(&df, i, j));
        }
    }

    #[test]
    fn the_decision_vector_is_read_in_full() {
        for eps in [None, Some(0.5)] {
            let r = route(eps);
            let v: Vec<f64> = (0..r.n_vars()).map(|k| k as f64).collect();
            let d = r.decision(&v);
            assert_eq!(d.t, (r.n_vars() - 1) as f64);
            assert_eq!(d.x[(0, 1)], 1.0, "X is read row by row");
        }
    }

    #[test]
    fn gamma_maps_xi_to_the_wirtinger_vectors() {
        let g = gamma(N, 6 * N);
        // xi with x = 1, x' = 0, x_tau = 2, x_h = 3, nu_1 = 4, nu_2 = 5 in every component.
        let xi = DMatrix::from_fn(6 * N, 1, |r, _| [1.0, 0.0, 2.0, 3.0, 4.0, 5.0][r / N]);
        let eta = &g * xi;
        for (k, want) in [-1.0, 1.0 + 2.0 - 8.0, -1.0, 2.0 + 3.0 - 10.0].iter().enumerate() {
            assert_eq!(eta[k * N], *want);
        }
    }

    #[test]
    fn phi_is_symmetric_and_affine() {
        let r = route(Some(0.5));
        let v1: Vec<f64> = (0..r.n_vars()).map(|k| (k as f64 * 0.37).sin()).collect();
        let v2: Vec<f64> = (0..r.n_vars()).map(|k| (k as f64 * 0.91).cos()).collect();
        let mid: Vec<f64> = v1.iter().zip(&v2).map(|(a, b)| 0.5 * (a + b)).collect();
        let (p1, p2, pm) = (
            r.phi(&r.decision(&v1), 0, 1),
            r.phi(&r.decision(&v2), 0, 1),
            r.phi(&r.decision(&mid), 0, 1),
        );
        assert!((&p1 - p1.transpose()).amax() < 1e-12);
        assert!((&pm - (&p1 + &p2) * 0.5).amax() < 1e-9 * p1.amax().max(1.0));
    }
}
