//! The linear form (14) of the model, corrected (docs/model.md, "Differences from the print").
//!
//! dx/dt = A1 x(t) + A2 x(t - tau) + B1 u + B2 T_d + B_road F_road, T_sen = C x(t - tau).
//! Coulomb friction enters A1 as an equivalent damping g (per unit of velocity) added to the
//! viscous one: the Jacobian uses g = d·s'(w) at the operating point; the T-S sector model of
//! the controller crate uses g = d·s(w)/w. Both come from [`a1_with_friction`].

use super::eps::*;
use super::friction::smooth_sign_slope;
use crate::params::Params;
use nalgebra::{SMatrix, SVector};

pub type Mat8 = SMatrix<f64, N_STATES, N_STATES>;
pub type Vec8 = SVector<f64, N_STATES>;
pub type Row8 = SMatrix<f64, 1, N_STATES>;

/// The matrices of (14), physical units, state order of [`STATE_NAMES`].
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    pub a1: Mat8,
    pub a2: Mat8,
    pub b1: Vec8,
    pub b2: Vec8,
    /// Input matrix of the road force on the rack (not in the paper).
    pub b_road: Vec8,
    pub c: Row8,
}

/// Equivalent friction dampings: column (N·m·s/rad), motor (N·m·s/rad), rack (N·s/m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionGains {
    pub g_c: f64,
    pub g_m: f64,
    pub g_r: f64,
}

/// A1 of (14) with the friction terms a22, a44, a66 written as viscous plus `g`.
pub fn a1_with_friction(p: &Params, g: FrictionGains) -> Mat8 {
    let mut a = Mat8::zeros();
    let cfr = p.l_f * p.C_f - p.l_r * p.C_r;
    a[(THETA_C, OMEGA_C)] = 1.0; // (1); the print puts this 1 in column 1
    a[(OMEGA_C, THETA_C)] = -p.K_c / p.J_c;
    a[(OMEGA_C, OMEGA_C)] = -(p.B_c + g.g_c) / p.J_c; // a22
    a[(OMEGA_C, X_R)] = p.K_c / (p.J_c * p.r_p);
    a[(THETA_M, OMEGA_M)] = 1.0;
    a[(OMEGA_M, OMEGA_M)] = -(p.B_m + g.g_m) / p.J_m; // a44
    a[(X_R, V_R)] = 1.0;
    // delta_f = k_theta theta_c + k_x x_r; the print has k_theta = 1/G_sc, k_x = 0.
    let k_theta = (1.0 - p.delta_f_rack) / p.G_sc;
    let k_x = p.delta_f_rack / (p.r_p * p.G_sc);
    let fr = p.T_p * p.C_f / (p.M_r * p.r_p); // dF_r/d(delta_f) / M_r
    a[(V_R, THETA_C)] = p.K_c / (p.M_r * p.r_p) - fr * k_theta; // a61
    a[(V_R, X_R)] = -(p.K_c + p.K_t * p.r_p * p.r_p) / (p.M_r * p.r_p * p.r_p) - fr * k_x;
    a[(V_R, V_R)] = -(p.B_r + g.g_r) / p.M_r; // a66
    a[(V_R, BETA)] = p.T_p * p.C_f / (p.M_r * p.r_p);
    a[(V_R, GAMMA)] = p.T_p * p.C_f * p.l_f / (p.V * p.M_r * p.r_p); // the print has a minus
    let beta_delta = p.C_f / (p.M * p.V); // the print has -C_f/G_sc for the theta_c entry
    a[(BETA, THETA_C)] = beta_delta * k_theta;
    a[(BETA, X_R)] = beta_delta * k_x;
    a[(BETA, BETA)] = -(p.C_f + p.C_r) / (p.M * p.V);
    a[(BETA, GAMMA)] = -1.0 - cfr / (p.M * p.V * p.V); // a78
    let gamma_delta = p.C_f * p.l_f / p.I_z;
    a[(GAMMA, THETA_C)] = gamma_delta * k_theta;
    a[(GAMMA, X_R)] = gamma_delta * k_x;
    a[(GAMMA, BETA)] = -cfr / p.I_z; // a87
    a[(GAMMA, GAMMA)] = -(p.C_f * p.l_f * p.l_f + p.C_r * p.l_r * p.l_r) / (p.I_z * p.V); // a88
    a
}

/// A2 of (14): the delayed motor-rack coupling, in columns theta_m and x_r (the print puts
/// it in columns omega_m and v_r, and has the wrong sign on the x_r term of row 6).
pub fn a2(p: &Params) -> Mat8 {
    let mut a = Mat8::zeros();
    a[(OMEGA_M, THETA_M)] = -p.K_m / p.J_m;
    a[(OMEGA_M, X_R)] = p.G_g * p.K_m / (p.J_m * p.r_p);
    a[(V_R, THETA_M)] = p.G_g * p.K_m / (p.M_r * p.r_p);
    a[(V_R, X_R)] = -p.G_g * p.G_g * p.K_m / (p.M_r * p.r_p * p.r_p);
    a
}

/// B1, B2, B_road and C of (14) (C corrected: -K_c/r_p sits in column x_r).
fn input_output(p: &Params) -> (Vec8, Vec8, Vec8, Row8) {
    let mut b1 = Vec8::zeros();
    b1[OMEGA_M] = p.K_a / p.J_m;
    let mut b2 = Vec8::zeros();
    b2[OMEGA_C] = 1.0 / p.J_c;
    let mut b_road = Vec8::zeros();
    b_road[V_R] = 1.0 / p.M_r;
    let mut c = Row8::zeros();
    c[THETA_C] = p.K_c;
    c[X_R] = -p.K_c / p.r_p;
    (b1, b2, b_road, c)
}

/// The linear model with the given friction representation.
pub fn linear_model(p: &Params, g: FrictionGains) -> Linearization {
    let (b1, b2, b_road, c) = input_output(p);
    Linearization { a1: a1_with_friction(p, g), a2: a2(p), b1, b2, b_road, c }
}

/// The state at which `linearize` evaluates the Jacobian: all positions zero, the column
/// turning at `omega_c`, motor and rack moving with it (omega_m = G_g omega_c,
/// v_r = r_p omega_c), the assumption of section 3.1.
pub fn operating_point(p: &Params, omega_c: f64) -> State {
    let mut x = State::zeros();
    x[OMEGA_C] = omega_c;
    x[OMEGA_M] = p.G_g * omega_c;
    x[V_R] = p.r_p * omega_c;
    x
}

/// Jacobian of the nonlinear model at [`operating_point`]`(p, omega_c)`.
pub fn linearize(p: &Params, omega_c: f64) -> Linearization {
    let x = operating_point(p, omega_c);
    let g = FrictionGains {
        g_c: p.d_cc * smooth_sign_slope(x[OMEGA_C], p.w_s_c),
        g_m: p.d_cm * smooth_sign_slope(x[OMEGA_M], p.w_s_m),
        g_r: p.d_cr * smooth_sign_slope(x[V_R], p.v_s_r),
    };
    linear_model(p, g)
}

/// Matrix as an array of rows, for JSON output.
pub fn rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    (0..R).map(|i| (0..C).map(|j| m[(i, j)]).collect()).collect()
}
