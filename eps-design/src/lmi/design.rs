//! The design problem of Theorem 2 in scaled coordinates: the matrices, the operating
//! envelope, and every inequality as a function of the decision matrices (X, Q, Y_1, Y_2, t).
//!
//! The same function [`Design::inequalities`] poses the SDP and, evaluated at a returned or
//! loaded certificate, recomputes each inequality's extreme eigenvalue.

use crate::fuzzy::{polytope_gains, Friction, FuzzyModel};
use nalgebra::{DMatrix, DVector};
use plant_model::model::eps::{OMEGA_C, OMEGA_M, THETA_C, THETA_M, V_R, X_R};
use plant_model::model::linear::Mat8;
use plant_model::model::linear::{linear_model, FrictionGains};
use plant_model::model::N_STATES;
use plant_model::Params;
use serde::{Deserialize, Serialize};

use super::matrix::block;
use rig_vocab::{Placement, SpecError};

const N: usize = N_STATES;

/// Where the delay acts in the design model (docs/controller.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DesignPlacement {
    /// The paper's: the motor-rack coupling A_2 is delayed; the controller sees x(t).
    Paper,
    /// The rig's transport delay: the plant is undelayed, the controller acts on x(t - tau).
    Io,
}

impl DesignPlacement {
    /// The rig's delay placements a certificate of this design covers.
    pub fn covers(self) -> &'static [Placement] {
        match self {
            Self::Paper => &[Placement::Plant],
            Self::Io => &[Placement::Measurement, Placement::Command],
        }
    }
}

impl std::str::FromStr for DesignPlacement {
    type Err = SpecError;

    fn from_str(s: &str) -> Result<Self, SpecError> {
        match s {
            "paper" => Ok(Self::Paper),
            "io" => Ok(Self::Io),
            _ => Err(SpecError::new("placement", s, "expected paper or io")),
        }
    }
}

/// Half-axes of the operating envelope in deformation coordinates d: torsion-bar twist
/// theta_c - x_r/r_p (rad) and its rate, motor-coupling twist theta_m - G_g x_r/r_p (rad) and
/// its rate, then x_r, v_r, beta, gamma. The envelope is the ellipsoid sum (d_k/r_k)² <= 1,
/// which the design's ellipsoid x'X^-1x <= 1 must contain.
pub const ENVELOPE: [f64; N] = [0.05, 5.0, 0.03, 100.0, 3.5e-3, 0.042, 0.05, 0.3];

/// Margin of the strict inequalities, in scaled units.
pub const STRICTNESS: f64 = 1e-6;

/// Sense of an inequality as the paper writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sense {
    /// M < 0: satisfied when the largest eigenvalue is negative.
    NegativeDefinite,
    /// M <= 0.
    NegativeSemidefinite,
    /// M > 0.
    PositiveDefinite,
    /// M >= 0.
    PositiveSemidefinite,
}

/// One inequality evaluated at given decision matrices.
pub struct Inequality {
    pub name: String,
    pub sense: Sense,
    pub m: DMatrix<f64>,
}

/// The decision matrices, scaled.
#[derive(Debug, Clone)]
pub struct Decision {
    pub x: DMatrix<f64>,
    pub q: DMatrix<f64>,
    pub y: [DMatrix<f64>; 2],
    /// Bound on the squared worst-case deviation from the reference law (objective).
    pub t: f64,
}

pub const N_VARS: usize = 2 * (N * (N + 1) / 2) + 2 * N + 1;

impl Decision {
    pub fn from_vec(v: &[f64]) -> Self {
        let s = N * (N + 1) / 2;
        let x = super::matrix::sym_from(&v[..s], N);
        let q = super::matrix::sym_from(&v[s..2 * s], N);
        let y1 = DMatrix::from_row_slice(1, N, &v[2 * s..2 * s + N]);
        let y2 = DMatrix::from_row_slice(1, N, &v[2 * s + N..2 * s + 2 * N]);
        Self { x, q, y: [y1, y2], t: v[2 * s + 2 * N] }
    }
}

/// Everything the LMIs need, in scaled coordinates x = T z, u = s_u v.
#[derive(Debug, Clone)]
pub struct Design {
    pub placement: DesignPlacement,
    pub eps: f64,
    /// Motor-current limit (A); `None` drops the limit.
    pub imax: Option<f64>,
    /// Reference assist gain k_b (A per N·m of T_sen): the objective keeps F close to -k_b C.
    pub kb: f64,
    /// Diagonal of T.
    pub scale: DVector<f64>,
    /// Input scale s_u (A).
    pub s_u: f64,
    /// The plant it certifies (section 3.1's chain, or each friction on its own speed).
    pub friction: Friction,
    /// Physical matrices: non-delayed A of each plant rule (the two rules of the chain, or
    /// the 8 vertices of the friction polytope), delayed A_d, B_1, C.
    pub a: Vec<Mat8>,
    pub a_d: Mat8,
    pub b1: DVector<f64>,
    pub c: DMatrix<f64>,
    /// Scaled versions.
    pub a_s: Vec<DMatrix<f64>>,
    pub a_d_s: DMatrix<f64>,
    pub b_s: DMatrix<f64>,
    /// The driver torque's input matrix B_2 of (14), scaled (T^-1 B_2, per N·m).
    pub b_w_s: DMatrix<f64>,
    pub f_ref_s: DMatrix<f64>,
    /// The envelope ellipsoid's shape matrix E (x'E^-1x <= 1), scaled.
    pub envelope_s: DMatrix<f64>,
    /// The premise range's bound on |omega_c| (rad/s): min(|omega_c_min|, omega_c_max).
    pub premise_max: f64,
}

fn dm(m: &Mat8) -> DMatrix<f64> {
    DMatrix::from_column_slice(N, N, m.as_slice())
}

/// The envelope's half-axis end points in physical coordinates.
pub fn envelope_vertices(p: &Params) -> Vec<DVector<f64>> {
    // x = S^{-1} d, with d the deformation coordinates of ENVELOPE.
    let mut s = DMatrix::<f64>::identity(N, N);
    s[(THETA_C, X_R)] = -1.0 / p.r_p;
    s[(OMEGA_C, V_R)] = -1.0 / p.r_p;
    s[(THETA_M, X_R)] = -p.G_g / p.r_p;
    s[(OMEGA_M, V_R)] = -p.G_g / p.r_p;
    let s_inv = s.try_inverse().expect("unit triangular");
    (0..N)
        .map(|k| {
            let mut d = DVector::zeros(N);
            d[k] = ENVELOPE[k];
            &s_inv * d
        })
        .collect()
}

impl Design {
    /// The design of section 3.1's chain model ([`Friction::Chain`]).
    pub fn new(p: &Params, placement: DesignPlacement, imax: Option<f64>, kb: f64) -> Self {
        Self::with_friction(p, placement, imax, kb, Friction::Chain)
    }

    /// The design for the plant `friction` describes. The friction polytope is posed in the
    /// io placement (every plant vertex with every gain rule); the paper's placement keeps
    /// the chain, whose common premise its PDC relaxation needs.
    pub fn with_friction(
        p: &Params,
        placement: DesignPlacement,
        imax: Option<f64>,
        kb: f64,
        friction: Friction,
    ) -> Self {
        let fm = FuzzyModel::new(p);
        let friction = if placement == DesignPlacement::Io { friction } else { Friction::Chain };
        let (a, a_d) = match (placement, friction) {
            (DesignPlacement::Paper, _) => (vec![fm.rules[0].a1, fm.rules[1].a1], fm.rules[0].a2),
            (DesignPlacement::Io, Friction::Chain) => (
                vec![fm.rules[0].a1 + fm.rules[0].a2, fm.rules[1].a1 + fm.rules[1].a2],
                Mat8::zeros(),
            ),
            (DesignPlacement::Io, Friction::Polytope) => {
                let vertex = |g: &FrictionGains| {
                    let l = linear_model(p, *g);
                    l.a1 + l.a2
                };
                (polytope_gains(p).iter().map(vertex).collect(), Mat8::zeros())
            }
        };
        let b1 = DVector::from_column_slice(fm.rules[0].b1.as_slice());
        let c = DMatrix::from_row_slice(1, N, fm.rules[0].c.as_slice());
        let vertices = envelope_vertices(p);
        // T: the largest magnitude each state takes over the envelope vertices.
        let scale = DVector::from_fn(N, |i, _| {
            vertices.iter().map(|v| v[i].abs()).fold(0.0, f64::max).max(1e-12)
        });
        let s_u = imax.unwrap_or(rig_vocab::defaults::CURRENT_LIMIT_A);
        let t = DMatrix::from_diagonal(&scale);
        let t_inv = DMatrix::from_diagonal(&scale.map(|v| 1.0 / v));
        let sc = |m: &Mat8| &t_inv * dm(m) * &t;
        let b_s = &t_inv * DMatrix::from_column_slice(N, 1, b1.as_slice()) * s_u;
        let b_w_s = &t_inv * DMatrix::from_column_slice(N, 1, fm.rules[0].b2.as_slice());
        // u = k_b T_sen = k_b C x = -F_ref x.
        let f_ref_s = (&c * (-kb)) * &t / s_u;
        // E = sum_k v_k v_k' over the half-axis vertices v_k = S^-1 r_k e_k.
        let envelope_s = vertices.iter().fold(DMatrix::zeros(N, N), |acc, v| {
            let z = v.component_div(&scale);
            acc + &z * z.transpose()
        });
        Self {
            placement,
            eps: p.eps,
            imax,
            kb,
            a_s: a.iter().map(sc).collect(),
            friction,
            a_d_s: sc(&a_d),
            scale,
            s_u,
            a,
            a_d,
            b1,
            c,
            b_s,
            b_w_s,
            f_ref_s,
            envelope_s,
            premise_max: p.omega_c_min.abs().min(p.omega_c_max.abs()),
        }
    }

    /// The block matrix of (25) for plant rule i and gain rule j (not yet symmetrised over
    /// the pair); the paper's single B_1 puts -B_1 Y_j in the (1,1) block for the state
    /// delay, and in the off-diagonal block when the command acts on x(t - tau).
    fn m(&self, d: &Decision, i: usize, j: usize) -> DMatrix<f64> {
        let (x, q) = (&d.x, &d.q);
        let a = &self.a_s[i];
        let by = &self.b_s * &d.y[j];
        let mut tl = x * a.transpose() + a * x + q / (1.0 - self.eps);
        let mut off = &self.a_d_s * x;
        match self.placement {
            DesignPlacement::Paper => tl -= &by + by.transpose(),
            DesignPlacement::Io => off -= by,
        }
        let neg_q = -q;
        block(&[&[&tl, &off], &[&off.transpose(), &neg_q]])
    }

    /// The stability inequalities and Q > 0 at `d`; with the gains fixed (Y_j = F_j X) they
    /// are Theorem 1's (24) after the congruence X = P^-1, Q = X S X.
    ///
    /// Which blocks must hold depends on whose memberships weigh the gains. In the paper's
    /// placement the controller sees x(t) and shares the plant's memberships h_i h_j, so the
    /// PDC relaxation applies: (25) for i = j and (26), the sum over the pair. In the io
    /// placement the controller's memberships come from the delayed omega_c(t - tau), the
    /// plant's from omega_c(t): the products h_i(t) h_j(t - tau) are unrelated, and every
    /// block N_ij must be negative definite on its own (Tanaka & Wang, "Fuzzy Control Systems
    /// Design and Analysis", 2001, ch. 2: the relaxed conditions need a common premise).
    pub fn stability_inequalities(&self, d: &Decision) -> Vec<Inequality> {
        let mut out = Vec::new();
        match self.placement {
            DesignPlacement::Paper => {
                for i in 0..2 {
                    out.push(Inequality {
                        name: format!("(25) rule {}", i + 1),
                        sense: Sense::NegativeDefinite,
                        m: self.m(d, i, i),
                    });
                }
                // (26), with the cross term written for the pair: G_12 + G_21 (the print
                // drops B_1 Y_i).
                out.push(Inequality {
                    name: "(26) rules 1,2".into(),
                    sense: Sense::NegativeDefinite,
                    m: self.m(d, 0, 1) + self.m(d, 1, 0),
                });
            }
            DesignPlacement::Io => {
                let plant = match self.friction {
                    Friction::Chain => "rule",
                    Friction::Polytope => "vertex",
                };
                let pairs = (0..self.a_s.len()).flat_map(|i| (0..2).map(move |j| (i, j)));
                for (i, j) in pairs {
                    out.push(Inequality {
                        name: format!(
                            "N_{}{} plant {plant} {}, gain rule {}",
                            i + 1,
                            j + 1,
                            i + 1,
                            j + 1
                        ),
                        sense: Sense::NegativeDefinite,
                        m: self.m(d, i, j),
                    });
                }
            }
        }
        out.push(Inequality {
            name: "Q > 0".into(),
            sense: Sense::PositiveDefinite,
            m: d.q.clone(),
        });
        out
    }

    /// The premise bound: over the design ellipsoid x'X^-1x <= 1 the largest |omega_c| is
    /// sqrt(X_cc) (physical X_cc = scale_c² X_cc scaled); it must stay inside the premise range
    /// the memberships are defined on, or the fuzzy model would not hold where the
    /// certificate claims stability.
    fn premise_inequality(&self, d: &Decision) -> Inequality {
        let w = self.premise_max / self.scale[OMEGA_C];
        Inequality {
            name: format!(
                "premise range: |omega_c| <= {} rad/s over x'X^-1x <= 1",
                self.premise_max
            ),
            sense: Sense::PositiveSemidefinite,
            m: DMatrix::from_element(1, 1, w * w - d.x[(OMEGA_C, OMEGA_C)]),
        }
    }

    /// Every inequality of the design at `d`, in the sense the paper writes it.
    pub fn inequalities(&self, d: &Decision) -> Vec<Inequality> {
        let mut out = self.stability_inequalities(d);
        out.push(self.premise_inequality(d));
        let one = DMatrix::from_element(1, 1, 1.0);
        out.push(Inequality {
            name: "envelope inside x'X^-1x <= 1 (X - E >= 0)".into(),
            sense: Sense::PositiveSemidefinite,
            m: &d.x - &self.envelope_s,
        });
        for j in 0..2 {
            if self.imax.is_some() {
                let y = &d.y[j];
                out.push(Inequality {
                    name: format!("current limit rule {}", j + 1),
                    sense: Sense::PositiveSemidefinite,
                    m: block(&[&[&d.x, &y.transpose()], &[y, &one]]),
                });
            }
            let dev = &d.y[j] - &self.f_ref_s * &d.x;
            let t = DMatrix::from_element(1, 1, d.t);
            out.push(Inequality {
                name: format!("objective bound rule {}", j + 1),
                sense: Sense::PositiveSemidefinite,
                m: block(&[&[&d.x, &dev.transpose()], &[&dev, &t]]),
            });
        }
        out
    }

    /// The inequalities as PSD blocks for the solver, strict ones with the margin.
    pub fn psd_blocks(&self, d: &Decision) -> Vec<DMatrix<f64>> {
        to_psd(self.inequalities(d))
    }

    /// Scaled gain rows F_j T / s_u of physical gains.
    pub fn scaled_gains(&self, f: &[DMatrix<f64>; 2]) -> [DMatrix<f64>; 2] {
        let t = DMatrix::from_diagonal(&self.scale);
        [&f[0] * &t / self.s_u, &f[1] * &t / self.s_u]
    }
}

/// PSD blocks for the solver, every inequality posed with the margin [`STRICTNESS`] (scaled
/// units), the semidefinite ones too: the answer then holds each by more than the solver's
/// tolerance, and the check ([`super::check`]) needs none. (A tolerance on the semidefinite
/// ones once passed two shipped certificates whose inequalities an exact check found false:
/// docs/controller.md, "An exact check".)
pub fn to_psd(inequalities: Vec<Inequality>) -> Vec<DMatrix<f64>> {
    inequalities
        .into_iter()
        .map(|q| {
            let n = q.m.nrows();
            let margin = DMatrix::<f64>::identity(n, n) * STRICTNESS;
            match q.sense {
                Sense::NegativeDefinite | Sense::NegativeSemidefinite => -q.m - margin,
                Sense::PositiveDefinite | Sense::PositiveSemidefinite => q.m - margin,
            }
        })
        .collect()
}

impl Design {
    /// Physical gains F_j = s_u Y_j X^-1 T^-1 from scaled decision matrices.
    pub fn physical_gains(&self, d: &Decision) -> Option<[DMatrix<f64>; 2]> {
        self.physical_gains_of(&d.x, &d.y)
    }

    /// Physical gains F_j = s_u Y_j X^-1 T^-1 of scaled Y_j = F_j X (any route).
    pub fn physical_gains_of(
        &self,
        x: &DMatrix<f64>,
        y: &[DMatrix<f64>; 2],
    ) -> Option<[DMatrix<f64>; 2]> {
        let x_inv = x.clone().try_inverse()?;
        let t_inv = DMatrix::from_diagonal(&self.scale.map(|v| 1.0 / v));
        let f = |y: &DMatrix<f64>| y * &x_inv * &t_inv * self.s_u;
        Some([f(&y[0]), f(&y[1])])
    }
}
