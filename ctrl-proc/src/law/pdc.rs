//! The PDC law (21): u = -sum_i h_i(omega_c) F_i x, with certified gains, saturated at the
//! current limit; with a delay-dependent certificate the EPS's boost is added on the measured
//! torque, u = k_b T_sen - sum_i h_i F_i x, the structure that certificate covers. A
//! certificate of a law on measured signals gives u = k_b T_sen - K y, y = (theta_c, T_sen,
//! theta_m, omega_m) as the plant's outputs report them: a fault on a sensor reaches it.

use super::{saturate, ControlLaw, Measurement};
use eps_design::cert::Certificate;
use eps_design::fuzzy::{FuzzyModel, Membership};
use nalgebra::SMatrix;
use plant_proc::model::eps::{OMEGA_C, OMEGA_M, THETA_C, THETA_M};
use rig_vocab::RigError;

type Row8 = SMatrix<f64, 1, 8>;

#[derive(Debug, Clone)]
pub struct Pdc {
    gains: [Row8; 2],
    fuzzy: FuzzyModel,
    membership: Membership,
    limit: f64,
    /// k_b C: the boost's current per unit of state (k_b T_sen = boost x); zero for Theorem 2.
    boost: Row8,
    /// "pdc", "pdc_dd" for the law of a delay-dependent certificate, "sof_dd" for one on
    /// measured signals.
    name: &'static str,
    /// The boost k_b on the measured T_sen and the correction K on the measured signals,
    /// which replace `boost` and `gains` for a law on measured signals.
    output: Option<(f64, [f64; 4])>,
}

impl Pdc {
    pub fn new(gains: [Row8; 2], fuzzy: FuzzyModel, membership: Membership, limit: f64) -> Self {
        Self { gains, fuzzy, membership, limit, boost: Row8::zeros(), name: "pdc", output: None }
    }

    /// The law of a loaded certificate, limited to its design current (or 80 A without one).
    pub fn from_certificate(c: &Certificate, origin: &str) -> Result<Self, RigError> {
        let p = c.parameters(origin)?;
        let fuzzy = FuzzyModel::new(&p);
        let boost = fuzzy.rules[0].c * c.law_boost();
        let limit = c.imax.unwrap_or(rig_vocab::defaults::CURRENT_LIMIT_A);
        let output = c.output_feedback().map(|k| (c.law_boost(), k));
        let name = match (output, c.max_delay()) {
            (Some(_), _) => "sof_dd",
            (None, Some(_)) => "pdc_dd",
            (None, None) => "pdc",
        };
        Ok(Self { boost, name, output, ..Self::new(c.gains(), fuzzy, c.membership, limit) })
    }

    pub fn gains(&self) -> &[Row8; 2] {
        &self.gains
    }
}

impl ControlLaw for Pdc {
    fn name(&self) -> &'static str {
        self.name
    }

    fn reset(&mut self) {}

    #[inline]
    fn update(&mut self, m: &Measurement, _dt: f64) -> f64 {
        if let Some((k_b, k)) = self.output {
            let y = [m.x[THETA_C], m.t_sen, m.x[THETA_M], m.x[OMEGA_M]];
            let ky = k[0] * y[0] + k[1] * y[1] + k[2] * y[2] + k[3] * y[3];
            return saturate(k_b * m.t_sen - ky, self.limit);
        }
        let [h1, h2] = self.fuzzy.membership(self.membership, m.x[OMEGA_C]);
        let u =
            (self.boost * m.x)[0] - (h1 * (self.gains[0] * m.x)[0] + h2 * (self.gains[1] * m.x)[0]);
        saturate(u, self.limit)
    }
}
