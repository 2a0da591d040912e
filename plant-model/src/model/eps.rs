//! Equations (1)-(13) of Li, Zhao & Chen (2009), with the corrections listed in docs/model.md.

use super::friction::smooth_sign;
use crate::params::Params;
use nalgebra::SVector;

/// The state's names and units, as every file and flag spells them.
pub use rig_vocab::state::{N_STATES, STATE_NAMES, STATE_UNITS};

/// x = [theta_c, omega_c, theta_m, omega_m, x_r, v_r, beta, gamma] (section 2, after (14)).
pub type State = SVector<f64, N_STATES>;

pub const THETA_C: usize = 0;
pub const OMEGA_C: usize = 1;
pub const THETA_M: usize = 2;
pub const OMEGA_M: usize = 3;
pub const X_R: usize = 4;
pub const V_R: usize = 5;
pub const BETA: usize = 6;
pub const GAMMA: usize = 7;

/// The states that the model sees through the delay tau(t): [theta_c, theta_m, x_r].
/// theta_m and x_r drive the motor-rack coupling T_a of (5) and (7); theta_c and x_r the
/// torque sensor of (3).
pub type Lagged = SVector<f64, 3>;
pub const LAG_THETA_C: usize = 0;
pub const LAG_THETA_M: usize = 1;
pub const LAG_X_R: usize = 2;

/// Picks the lagged components out of a full state.
#[inline(always)]
pub fn lagged(x: &State) -> Lagged {
    Lagged::new(x[THETA_C], x[THETA_M], x[X_R])
}

/// The rates of the lagged states: [omega_c, omega_m, v_r], which the delay line uses for
/// cubic interpolation.
#[inline(always)]
pub fn lagged_rates(x: &State) -> Lagged {
    Lagged::new(x[OMEGA_C], x[OMEGA_M], x[V_R])
}

/// The exogenous inputs, held constant by the caller over whatever interval it chooses.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Inputs {
    /// Motor current I_m = u (A).
    pub i_m: f64,
    /// Driver torque on the hand wheel T_d (N·m).
    pub t_d: f64,
    /// Road disturbance force on the rack (N); not in the paper's equations, added to (5).
    pub f_road: f64,
}

/// The model with its parameter-derived constants precomputed once.
#[derive(Debug, Clone)]
pub struct EpsModel {
    p: Params,
    inv_j_c: f64,
    inv_j_m: f64,
    inv_m_r: f64,
    inv_r_p: f64,
    g_g_over_r_p: f64,
    inv_m_v: f64,
    inv_i_z: f64,
    /// delta_f = k_theta theta_c + k_x x_r (parameter `delta_f_rack`).
    k_theta: f64,
    k_x: f64,
    /// The single-track model's coefficients of (8)-(10), which depend on the speed V only.
    l_f_over_v: f64,
    /// -(C_f + C_r) and M V + (l_f C_f - l_r C_r) / V in (8).
    beta_beta: f64,
    beta_gamma: f64,
    /// l_f C_f - l_r C_r, (l_f² C_f + l_r² C_r) / V and l_f C_f in (9).
    cfr: f64,
    gamma_gamma: f64,
    gamma_delta: f64,
}

impl EpsModel {
    pub fn new(p: &Params) -> Self {
        let cfr = p.l_f * p.C_f - p.l_r * p.C_r;
        Self {
            p: p.clone(),
            inv_j_c: 1.0 / p.J_c,
            inv_j_m: 1.0 / p.J_m,
            inv_m_r: 1.0 / p.M_r,
            inv_r_p: 1.0 / p.r_p,
            g_g_over_r_p: p.G_g / p.r_p,
            inv_m_v: 1.0 / (p.M * p.V),
            inv_i_z: 1.0 / p.I_z,
            k_theta: (1.0 - p.delta_f_rack) / p.G_sc,
            k_x: p.delta_f_rack / (p.r_p * p.G_sc),
            l_f_over_v: p.l_f / p.V,
            beta_beta: -(p.C_f + p.C_r),
            beta_gamma: p.M * p.V + cfr / p.V,
            cfr,
            gamma_gamma: (p.l_f * p.l_f * p.C_f + p.l_r * p.l_r * p.C_r) / p.V,
            gamma_delta: p.l_f * p.C_f,
        }
    }

    pub fn params(&self) -> &Params {
        &self.p
    }

    /// Torsion-bar torque K_c(theta_c - x_r/r_p): the undelayed form inside (2) and (5).
    #[inline(always)]
    pub fn torsion_torque(&self, theta_c: f64, x_r: f64) -> f64 {
        self.p.K_c * (theta_c - x_r * self.inv_r_p)
    }

    /// Torque sensor output, eq. (3), from the lagged states x(t - tau(t)).
    #[inline(always)]
    pub fn t_sen(&self, lag: &Lagged) -> f64 {
        self.torsion_torque(lag[LAG_THETA_C], lag[LAG_X_R])
    }

    /// Effective assist torque at the motor shaft, T_a = K_m(theta_m - G_g x_r / r_p),
    /// evaluated on the lagged states as in (7).
    #[inline(always)]
    pub fn t_a(&self, lag: &Lagged) -> f64 {
        self.p.K_m * (lag[LAG_THETA_M] - self.g_g_over_r_p * lag[LAG_X_R])
    }

    /// Front steer angle delta_f: theta_c / G_sc as printed after (13), or from the rack.
    #[inline(always)]
    pub fn delta_f(&self, x: &State) -> f64 {
        self.k_theta * x[THETA_C] + self.k_x * x[X_R]
    }

    /// Rack reaction force F_r, eqs. (10)-(13).
    #[inline(always)]
    pub fn rack_force(&self, x: &State) -> f64 {
        let p = &self.p;
        let delta_f = self.delta_f(x);
        let alpha_f = delta_f - (x[BETA] + self.l_f_over_v * x[GAMMA]); // (10)
        let f_y = p.C_f * alpha_f; // (11)
        let t_align = p.T_p * f_y; // (12)
        t_align * self.inv_r_p // (13)
    }

    /// dx/dt for state `x`, lagged states `lag` = x(t - tau(t)) and inputs `inp`.
    #[inline]
    pub fn rhs(&self, x: &State, lag: &Lagged, inp: &Inputs) -> State {
        let p = &self.p;
        let (theta_c, omega_c) = (x[THETA_C], x[OMEGA_C]);
        let omega_m = x[OMEGA_M];
        let (x_r, v_r) = (x[X_R], x[V_R]);
        let (beta, gamma) = (x[BETA], x[GAMMA]);

        let t_tb = self.torsion_torque(theta_c, x_r);
        let t_a = self.t_a(lag);
        let f_c = p.d_cc * smooth_sign(omega_c, p.w_s_c);
        let f_m = p.d_cm * smooth_sign(omega_m, p.w_s_m);
        let f_r = p.d_cr * smooth_sign(v_r, p.v_s_r);
        let delta_f = self.delta_f(x);

        // (2): column, with the undelayed torsion-bar torque.
        let omega_c_dot = (inp.t_d - t_tb - p.B_c * omega_c - f_c) * self.inv_j_c;
        // (7): motor, coupled to the rack through the delayed T_a.
        let omega_m_dot = (p.K_a * inp.i_m - t_a - p.B_m * omega_m - f_m) * self.inv_j_m;
        // (5): rack; T_sen inside (5) is the undelayed torsion torque, as in A1 of (14).
        let v_r_dot = ((t_tb + p.G_g * t_a) * self.inv_r_p
            - p.K_t * x_r
            - self.rack_force(x)
            - p.B_r * v_r
            - f_r
            + inp.f_road)
            * self.inv_m_r;
        // (8), single-track slip angle, in its standard form (docs/model.md).
        let beta_dot =
            (self.beta_beta * beta - self.beta_gamma * gamma + p.C_f * delta_f) * self.inv_m_v;
        // (9), yaw rate.
        let gamma_dot = (-self.cfr * beta - self.gamma_gamma * gamma + self.gamma_delta * delta_f)
            * self.inv_i_z;

        State::from([
            omega_c,     // (1)
            omega_c_dot, // (2)
            omega_m,     // (6)
            omega_m_dot, // (7)
            v_r,         // (4)
            v_r_dot,     // (5)
            beta_dot,    // (8)
            gamma_dot,   // (9)
        ])
    }
}
