//! Sensor noise on T_sen and road disturbance on the rack, from one seeded generator so that
//! a run is reproducible. Both are off unless switched on.

use crate::params::Params;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

/// Which disturbances a run applies.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DisturbanceSwitch {
    /// White noise of std `sigma_sen` on the measured T_sen, one draw per control period.
    pub noise: bool,
    /// First-order Gauss-Markov force of std `sigma_road` and corner `f_road` on the rack.
    pub road: bool,
}

#[derive(Debug, Clone)]
pub struct Disturbances {
    rng: ChaCha8Rng,
    on: DisturbanceSwitch,
    sigma_sen: f64,
    sigma_road: f64,
    /// exp(-2π f_road dt): the exact one-period decay, so the road force's statistics do not
    /// depend on the control period.
    decay: f64,
    f_road: f64,
}

impl Disturbances {
    pub fn new(p: &Params, dt: f64, on: DisturbanceSwitch, seed: u64) -> Self {
        let mut d = Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            on,
            sigma_sen: p.sigma_sen,
            sigma_road: p.sigma_road,
            decay: (-2.0 * PI * p.f_road * dt).exp(),
            f_road: 0.0,
        };
        if on.road {
            d.f_road = d.sigma_road * d.normal(); // start in the stationary distribution
        }
        d
    }

    #[inline]
    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    /// Noise to add to the next T_sen sample (N·m).
    #[inline]
    pub fn sensor_noise(&mut self) -> f64 {
        if self.on.noise {
            self.sigma_sen * self.normal()
        } else {
            0.0
        }
    }

    /// Road force for the coming period (N), advanced by one period.
    #[inline]
    pub fn road_force(&mut self) -> f64 {
        let f = self.f_road;
        if self.on.road {
            let w = self.normal();
            self.f_road = self.decay * self.f_road
                + self.sigma_road * (1.0 - self.decay * self.decay).sqrt() * w;
        }
        f
    }
}
