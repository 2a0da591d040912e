//! The PDC law (21): u = -sum_i h_i(omega_c) F_i x, with certified gains, saturated at the
//! current limit; with a delay-dependent certificate the EPS's boost is added on the measured
//! torque, u = k_b T_sen - sum_i h_i F_i x, the structure that certificate covers.

use super::{saturate, ControlLaw, Measurement};
use eps_design::cert::Certificate;
use eps_design::fuzzy::{FuzzyModel, Membership};
use nalgebra::SMatrix;
use plant_proc::model::eps::OMEGA_C;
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
    /// "pdc", or "pdc_dd" for the law of a delay-dependent certificate.
    name: &'static str,
}

impl Pdc {
    pub fn new(gains: [Row8; 2], fuzzy: FuzzyModel, membership: Membership, limit: f64) -> Self {
        Self { gains, fuzzy, membership, limit, boost: Row8::zeros(), name: "pdc" }
    }

    /// The law of a loaded certificate, limited to its design current (or 80 A without one).
    pub fn from_certificate(c: &Certificate, origin: &str) -> Result<Self, RigError> {
        let p = c.parameters(origin)?;
        let fuzzy = FuzzyModel::new(&p);
        let boost = fuzzy.rules[0].c * c.law_boost();
        let limit = c.imax.unwrap_or(rig_vocab::defaults::CURRENT_LIMIT_A);
        let name = if c.max_delay().is_some() { "pdc_dd" } else { "pdc" };
        Ok(Self { boost, name, ..Self::new(c.gains(), fuzzy, c.membership, limit) })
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
        let [h1, h2] = self.fuzzy.membership(self.membership, m.x[OMEGA_C]);
        let u =
            (self.boost * m.x)[0] - (h1 * (self.gains[0] * m.x)[0] + h2 * (self.gains[1] * m.x)[0]);
        saturate(u, self.limit)
    }
}
