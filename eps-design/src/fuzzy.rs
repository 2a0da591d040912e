//! The Takagi-Sugeno fuzzy model of section 3.1: two rules on the premise z = omega_c.
//!
//! The only nonlinearity of the model in (14) is Coulomb friction, d·s(w), with s the smoothed
//! sign of the plant (`plant_model::model::friction`). Written as an equivalent damping
//! g(w)·w with g(w) = d·s(w)/w (the sector-nonlinearity construction of Tanaka & Wang), g is
//! bounded on the premise range; the two rules are the local models at its two bounds, and
//! the memberships blend them so that the friction is reproduced. Section 3.1 assumes that
//! column, motor and rack move together (omega_m = G_g omega_c, v_r = r_p omega_c); along that
//! chain, with the plant's consistent smoothing speeds, one membership reproduces all three
//! frictions exactly. See docs/controller.md.

use plant_model::model::friction::smooth_sign;
use plant_model::model::linear::{linear_model, FrictionGains};
use plant_model::model::Linearization;
use plant_model::Params;

/// Which plant a design certifies: how its three Coulomb frictions are posed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Friction {
    /// Section 3.1's surrogate: column, motor and rack move together (omega_m = G_g omega_c,
    /// v_r = r_p omega_c), so that one premise omega_c carries all three frictions; the two
    /// rules at the premise range's ends. The plant plant-proc integrates is not so tied.
    #[default]
    Chain,
    /// The plant as it is integrated: each friction over its own speed. Its equivalent
    /// damping g_k = d_k s(w_k)/w_k = d_k / sqrt(w_k² + w_s,k²) lies in (0, d_k / w_s,k] at
    /// every speed, so the plant's matrix is, at every state, a convex combination of the 8
    /// vertices with each g_k at 0 or at its bound ([`polytope_gains`]); no speed range is
    /// assumed.
    Polytope,
}

impl Friction {
    pub fn is_chain(&self) -> bool {
        *self == Self::Chain
    }
}

impl std::str::FromStr for Friction {
    type Err = rig_vocab::SpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "chain" => Ok(Self::Chain),
            "polytope" => Ok(Self::Polytope),
            _ => Err(rig_vocab::SpecError::new("friction", s, "expected chain or polytope")),
        }
    }
}

/// The 8 vertices of the friction polytope ([`Friction::Polytope`]): column, motor and rack
/// damping each at 0 or at its bound d / w_s, the column's bit the lowest.
pub fn polytope_gains(p: &Params) -> Vec<FrictionGains> {
    let bound = [p.d_cc / p.w_s_c, p.d_cm / p.w_s_m, p.d_cr / p.v_s_r];
    let at = |v: usize, k: usize| if v >> k & 1 == 1 { bound[k] } else { 0.0 };
    (0..8).map(|v| FrictionGains { g_c: at(v, 0), g_m: at(v, 1), g_r: at(v, 2) }).collect()
}

/// How the memberships h_1, h_2 are computed from z.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Membership {
    /// Sector construction on the column friction: h_1 = (g_c(z) - g_c,lo)/(g_c,hi - g_c,lo).
    Sector,
    /// Least squares over all three frictions (the paper's pseudo-inverse idea, made
    /// dimensionally consistent by measuring each friction in units of its Coulomb level).
    Lsq,
}

#[derive(Debug, Clone)]
pub struct FuzzyModel {
    /// Rule 1: |omega_c| at its smallest on the premise range, friction damping largest.
    /// Rule 2: |omega_c| at its largest, friction damping smallest.
    pub rules: [Linearization; 2],
    pub gains: [FrictionGains; 2],
    /// Premise range [omega_c_min, omega_c_max] (rad/s).
    pub range: (f64, f64),
    p: Params,
}

/// Equivalent friction dampings g = d·s(w)/w at column speed z, along the kinematic chain.
pub fn chain_gains(p: &Params, z: f64) -> FrictionGains {
    let g = |d: f64, w: f64, ws: f64| {
        if w == 0.0 {
            d / ws // the limit of d·s(w)/w at w = 0
        } else {
            d * smooth_sign(w, ws) / w
        }
    };
    FrictionGains {
        g_c: g(p.d_cc, z, p.w_s_c),
        g_m: g(p.d_cm, p.G_g * z, p.w_s_m),
        g_r: g(p.d_cr, p.r_p * z, p.v_s_r),
    }
}

impl FuzzyModel {
    pub fn new(p: &Params) -> Self {
        let (lo, hi) = (p.omega_c_min, p.omega_c_max);
        let z_small = if lo <= 0.0 && hi >= 0.0 { 0.0 } else { lo.abs().min(hi.abs()) };
        let z_large = lo.abs().max(hi.abs());
        let gains = [chain_gains(p, z_small), chain_gains(p, z_large)];
        let rules = [linear_model(p, gains[0]), linear_model(p, gains[1])];
        Self { rules, gains, range: (lo, hi), p: p.clone() }
    }

    pub fn params(&self) -> &Params {
        &self.p
    }

    /// Memberships [h_1, h_2] at premise z (clamped to the premise range): both >= 0, sum 1.
    #[inline]
    pub fn membership(&self, kind: Membership, z: f64) -> [f64; 2] {
        let z = z.clamp(self.range.0, self.range.1);
        let h2 = match kind {
            Membership::Sector => {
                let (hi, lo) = (self.gains[0].g_c, self.gains[1].g_c);
                let g = chain_gains(&self.p, z).g_c;
                if hi > lo {
                    (hi - g) / (hi - lo)
                } else {
                    0.0
                }
            }
            Membership::Lsq => {
                // Each friction's error in units of its own Coulomb level is
                // (h1 a_k1 + h2 a_k2 - a_k(z))·z with a = g·c_k/d_k, c_k the chain ratio of
                // body k; minimise the sum of their squares over h2 = 1 - h1.
                let p = &self.p;
                let g = chain_gains(p, z);
                let scale = [p.d_cc, p.d_cm / p.G_g, p.d_cr / p.r_p];
                let at = |f: &FrictionGains| [f.g_c, f.g_m, f.g_r];
                let (gz, g1, g2) = (at(&g), at(&self.gains[0]), at(&self.gains[1]));
                let (mut num, mut den) = (0.0, 0.0);
                for k in 0..3 {
                    if scale[k] > 0.0 {
                        let (a, a1, a2) = (gz[k] / scale[k], g1[k] / scale[k], g2[k] / scale[k]);
                        num += (a - a1) * (a2 - a1);
                        den += (a2 - a1) * (a2 - a1);
                    }
                }
                if den > 0.0 {
                    num / den
                } else {
                    0.0
                }
            }
        };
        let h2 = h2.clamp(0.0, 1.0);
        [1.0 - h2, h2]
    }

    /// Friction dampings of the blended model at z.
    pub fn blended_gains(&self, kind: Membership, z: f64) -> FrictionGains {
        let [h1, h2] = self.membership(kind, z);
        let (a, b) = (&self.gains[0], &self.gains[1]);
        FrictionGains {
            g_c: h1 * a.g_c + h2 * b.g_c,
            g_m: h1 * a.g_m + h2 * b.g_m,
            g_r: h1 * a.g_r + h2 * b.g_r,
        }
    }

    /// Largest error of the blended friction forces against the nonlinear ones, relative to
    /// each Coulomb level, over `n` points of the premise range along the kinematic chain.
    pub fn blend_error(&self, kind: Membership, n: usize) -> [f64; 3] {
        let p = &self.p;
        let mut worst = [0.0f64; 3];
        for k in 0..=n {
            let z = self.range.0 + (self.range.1 - self.range.0) * k as f64 / n as f64;
            let g = self.blended_gains(kind, z);
            let (wm, vr) = (p.G_g * z, p.r_p * z);
            let errs = [
                (g.g_c * z - p.d_cc * smooth_sign(z, p.w_s_c)) / p.d_cc,
                (g.g_m * wm - p.d_cm * smooth_sign(wm, p.w_s_m)) / p.d_cm,
                (g.g_r * vr - p.d_cr * smooth_sign(vr, p.v_s_r)) / p.d_cr,
            ];
            for (w, e) in worst.iter_mut().zip(errs) {
                *w = w.max(e.abs());
            }
        }
        worst
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant_model::Preset;

    #[test]
    fn memberships_are_a_partition_of_unity() {
        let m = FuzzyModel::new(&Params::preset(Preset::Realistic));
        for kind in [Membership::Sector, Membership::Lsq] {
            for z in [-100.0, -6.0, -0.3, 0.0, 0.01, 2.0, 6.0, 50.0] {
                let [h1, h2] = m.membership(kind, z);
                assert!(h1 >= 0.0 && h2 >= 0.0 && (h1 + h2 - 1.0).abs() < 1e-15);
            }
            assert_eq!(m.membership(kind, 0.0), [1.0, 0.0]);
            let top = m.range.1;
            assert!((m.membership(kind, top)[1] - 1.0).abs() < 1e-12, "at the range's end");
        }
    }

    /// With the plant's consistent smoothing speeds the blend is exact along the chain
    /// (to rounding); with an inconsistent motor smoothing the sector blend errs on the motor
    /// friction and the least-squares blend spreads the error over all three.
    #[test]
    fn blend_reproduces_friction() {
        let p = Params::preset(Preset::Paper);
        let m = FuzzyModel::new(&p);
        for kind in [Membership::Sector, Membership::Lsq] {
            let e = m.blend_error(kind, 2000);
            assert!(e.iter().all(|&x| x < 1e-9), "{kind:?}: {e:?}");
        }
        let mut q = p.clone();
        q.w_s_m = 10.0 * p.w_s_m;
        let m = FuzzyModel::new(&q);
        let sector = m.blend_error(Membership::Sector, 2000);
        let lsq = m.blend_error(Membership::Lsq, 2000);
        assert!(sector[0] < 1e-9, "{sector:?}");
        assert!(sector[1] > 0.05, "an inconsistent smoothing must show: {sector:?}");
        let worst = |e: &[f64; 3]| e.iter().copied().fold(0.0, f64::max);
        eprintln!("inconsistent smoothing: sector {sector:?}, lsq {lsq:?}");
        assert!(worst(&lsq) < worst(&sector), "{lsq:?} vs {sector:?}");
    }
}
