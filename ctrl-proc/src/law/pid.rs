//! The PID baseline in the spirit of Fig. 1.
//!
//! Fig. 1 closes a PID loop from the reference current I_r of the assist map to the measured
//! motor current. The paper's model has no armature dynamics (u = I_m), so that loop is moved
//! to what the current is for: the assist torque the motor delivers to the pinion,
//! G_g T_a = G_g K_m (theta_m - G_g x_r / r_p). With e = G_g K_a I_r - G_g T_a (N·m),
//!
//! u = sat(I_r + (K_p e + K_i ∫e dt - K_d G_g dT_a/dt) / (G_g K_a)),
//!
//! derivative on the measurement (dT_a/dt = K_m(omega_m - G_g v_r / r_p), no differencing),
//! and conditional integration as anti-windup: the integrator holds while the output is
//! saturated and the error would drive it further.

use super::{saturate, Boost, ControlLaw, Measurement};
use plant_proc::model::eps::{OMEGA_M, THETA_M, V_R, X_R};
use plant_proc::Params;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PidGains {
    /// Proportional gain on the assist-torque error (N·m per N·m).
    pub kp: f64,
    /// Integral gain (1/s).
    pub ki: f64,
    /// Derivative gain (s).
    pub kd: f64,
}

impl Default for PidGains {
    fn default() -> Self {
        Self { kp: 0.5, ki: 20.0, kd: 2e-4 }
    }
}

#[derive(Debug, Clone)]
pub struct Pid {
    pub boost: Boost,
    pub gains: PidGains,
    limit: f64,
    k_m: f64,
    g_g: f64,
    r_p: f64,
    /// G_g K_a: pinion torque per ampere (N·m/A).
    torque_per_amp: f64,
    integral: f64,
}

impl Pid {
    pub fn new(p: &Params, boost: Boost, gains: PidGains, limit: f64) -> Self {
        Self {
            boost,
            gains,
            limit,
            k_m: p.K_m,
            g_g: p.G_g,
            r_p: p.r_p,
            torque_per_amp: p.G_g * p.K_a,
            integral: 0.0,
        }
    }
}

impl ControlLaw for Pid {
    fn name(&self) -> &'static str {
        "pid"
    }

    fn reset(&mut self) {
        self.integral = 0.0;
    }

    #[inline]
    fn update(&mut self, m: &Measurement, dt: f64) -> f64 {
        let (i_r, e, d) = self.terms(m);
        let g_ = &self.gains;
        let unsat = |integral: f64| i_r + (g_.kp * e + g_.ki * integral - d) / self.torque_per_amp;
        let trial = self.integral + e * dt;
        let u_trial = unsat(trial);
        // Conditional integration: hold the integrator when it would deepen the saturation.
        if u_trial.abs() <= self.limit || (u_trial > 0.0) != (e > 0.0) {
            self.integral = trial;
        }
        saturate(unsat(self.integral), self.limit)
    }

    /// Bumpless transfer: the integrator such that the first update returns `u_applied`.
    fn take_over(&mut self, u_applied: f64, m: &Measurement, dt: f64) {
        let (i_r, e, d) = self.terms(m);
        let g_ = &self.gains;
        if g_.ki != 0.0 && u_applied.is_finite() && i_r.is_finite() && e.is_finite() {
            let u = u_applied.clamp(-self.limit, self.limit);
            self.integral = ((u - i_r) * self.torque_per_amp - g_.kp * e + d) / g_.ki - e * dt;
        }
    }
}

impl Pid {
    /// The boost reference (A), the assist-torque error (N·m) and the derivative term (N·m).
    #[inline]
    fn terms(&self, m: &Measurement) -> (f64, f64, f64) {
        let x = &m.x;
        let i_r = self.boost.reference(m.t_sen, m.v);
        let g = self.g_g / self.r_p;
        let t_a = self.k_m * (x[THETA_M] - g * x[X_R]);
        let t_a_rate = self.k_m * (x[OMEGA_M] - g * x[V_R]);
        let e = self.torque_per_amp * i_r - self.g_g * t_a;
        (i_r, e, self.gains.kd * self.g_g * t_a_rate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant_proc::model::State;
    use plant_proc::Preset;

    #[test]
    fn saturates_and_does_not_wind_up() {
        let p = Params::preset(Preset::Realistic);
        let mut pid = Pid::new(&p, Boost::default(), PidGains::default(), 80.0);
        let m = Measurement { t: 0.0, x: State::zeros(), t_sen: 100.0, v: 13.9 };
        for _ in 0..10_000 {
            assert_eq!(pid.update(&m, 1e-3), 80.0);
        }
        let held = pid.integral;
        assert!(held.abs() < 1.0, "integrator wound up to {held}");
        let zero = Measurement { t_sen: 0.0, ..m };
        assert!(pid.update(&zero, 1e-3).abs() < 80.0, "leaves saturation at once");
        assert_eq!(pid.update(&Measurement { t_sen: f64::NAN, ..m }, 1e-3), 0.0);
    }

    #[test]
    fn take_over_is_bumpless() {
        let p = Params::preset(Preset::Realistic);
        let mut pid = Pid::new(&p, Boost::with_gain_at(3.0, 13.9), PidGains::default(), 80.0);
        let mut x = State::zeros();
        x[THETA_M] = 0.3;
        x[OMEGA_M] = 2.0;
        let m = Measurement { t: 1.0, x, t_sen: 1.2, v: 13.9 };
        pid.take_over(17.5, &m, 1e-3);
        assert!((pid.update(&m, 1e-3) - 17.5).abs() < 1e-9);
    }
}
