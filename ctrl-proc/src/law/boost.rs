//! The assist map of Fig. 1: reference current from T_sen and the vehicle speed V.
//!
//! I_r = k_b(V) · T_sen with k_b(V) = k_b0 / (1 + V / v_0): linear in torque (the paper gives
//! no curve) and falling with speed, the usual shape. The defaults give k_b = 3 A/(N·m) at
//! the paper's 13.9 m/s, an assist torque at the pinion of G_g K_a k_b = 2.5 times T_sen.

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Boost {
    /// Standstill gain k_b0 (A/(N·m)).
    pub k_b0: f64,
    /// Speed at which the gain has halved (m/s).
    pub v_0: f64,
}

impl Default for Boost {
    fn default() -> Self {
        Self { k_b0: 6.0, v_0: 13.9 }
    }
}

impl Boost {
    /// The gain k_b (A/(N·m)) whose assist torque at the pinion is `ratio` times T_sen:
    /// G_g K_a k_b = ratio (`synth --boost`, the frontier's boost ratios).
    pub fn gain_for_ratio(p: &plant_proc::Params, ratio: f64) -> f64 {
        ratio / (p.G_g * p.K_a)
    }

    /// The boost with gain `kb` (A/(N·m)) at speed `v`, keeping the default shape.
    pub fn with_gain_at(kb: f64, v: f64) -> Self {
        let v_0 = Self::default().v_0;
        Self { k_b0: kb * (1.0 + v / v_0), v_0 }
    }

    #[inline(always)]
    pub fn gain(&self, v: f64) -> f64 {
        self.k_b0 / (1.0 + v.max(0.0) / self.v_0)
    }

    /// Reference current I_r (A).
    #[inline(always)]
    pub fn reference(&self, t_sen: f64, v: f64) -> f64 {
        self.gain(v) * t_sen
    }
}
