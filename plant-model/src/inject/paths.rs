//! Delay lines of the measurement and command paths, at control-period resolution.

use rig_vocab::{DelayProfile, Inputs, MAX_OUTPUTS};

/// The measured vector: the plant's outputs in their order (the rest 0).
pub type Meas = nalgebra::SVector<f64, MAX_OUTPUTS>;

/// A ring of the last `cap` per-period values, indexed by period.
#[derive(Debug, Clone)]
struct Ring<T: Copy> {
    buf: Vec<T>,
    /// Period index of the newest value.
    newest: Option<u64>,
}

impl<T: Copy> Ring<T> {
    fn new(cap: usize, fill: T) -> Self {
        Self { buf: vec![fill; cap.max(2)], newest: None }
    }

    fn push(&mut self, k: u64, v: T) {
        let n = self.buf.len();
        self.buf[(k % n as u64) as usize] = v;
        self.newest = Some(k);
    }

    /// The value of period `j`, or the oldest one kept when `j` is older.
    fn get(&self, j: u64) -> T {
        let n = self.buf.len() as u64;
        let newest = self.newest.unwrap_or(0);
        let j = j.min(newest).max(newest.saturating_sub(n - 1));
        self.buf[(j % n) as usize]
    }
}

/// Periods of history a delay of up to `max_delay` seconds needs at period `dt`.
fn capacity(max_delay: f64, dt: f64) -> usize {
    (max_delay / dt).ceil() as usize + 3
}

/// The plant-to-controller path: the controller sees the plant at t - tau_meas(t), linearly
/// interpolated between period samples (the plant was at its first sample before t = 0).
#[derive(Debug, Clone)]
pub struct MeasurementPath {
    pub profile: DelayProfile,
    ring: Ring<Meas>,
    dt: f64,
}

impl MeasurementPath {
    pub fn new(profile: DelayProfile, max_delay: f64, dt: f64) -> Self {
        Self { profile, ring: Ring::new(capacity(max_delay, dt), Meas::zeros()), dt }
    }

    /// Records the true measurement of period k and returns the one the controller sees.
    #[inline]
    pub fn pass(&mut self, k: u64, t: f64, m: Meas) -> Meas {
        if self.ring.newest.is_none() {
            // Before the first sample the plant was at rest in its initial state.
            for j in 0..self.ring.buf.len() as u64 {
                self.ring.push(j, m);
            }
        }
        self.ring.push(k, m);
        let pos = (k as f64 - self.profile.at(t) / self.dt).max(0.0);
        let j = pos.floor();
        let frac = pos - j;
        let a = self.ring.get(j as u64);
        if frac <= 0.0 {
            return a;
        }
        a + (self.ring.get(j as u64 + 1) - a) * frac
    }
}

/// A command as the plant applies it over a period: the inputs, and which answer they are,
/// so that what the plant reports as applied is the answer the command path let through.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub u: Inputs,
    /// The sample it answered (u64::MAX: none).
    pub seq: u64,
    /// Its round trip (ns; 0 for none).
    pub rtt: u64,
}

impl Command {
    /// No command yet: zero inputs.
    pub const NONE: Command = Command { u: [0.0; rig_vocab::MAX_INPUTS], seq: u64::MAX, rtt: 0 };
}

/// The controller-to-plant path: over [t_k, t_k+1) the plant applies the command that
/// arrived round(tau_cmd(t_k)/dt) periods earlier (none, zero inputs, before the first one).
#[derive(Debug, Clone)]
pub struct CommandPath {
    pub profile: DelayProfile,
    ring: Ring<Command>,
    dt: f64,
}

impl CommandPath {
    pub fn new(profile: DelayProfile, max_delay: f64, dt: f64) -> Self {
        Self { profile, ring: Ring::new(capacity(max_delay, dt), Command::NONE), dt }
    }

    #[inline]
    pub fn pass(&mut self, k: u64, t: f64, c: Command) -> Command {
        self.ring.push(k, c);
        let d = (self.profile.at(t) / self.dt).round() as u64;
        if d > k {
            Command::NONE
        } else {
            self.ring.get(k - d)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measurement_path_delays_by_whole_and_fractional_periods() {
        let dt = 1e-3;
        let mut p = MeasurementPath::new(DelayProfile::Constant(2.5e-3), 0.01, dt);
        let mut seen = Vec::new();
        for k in 0..10u64 {
            let m = Meas::from_element(k as f64);
            seen.push(p.pass(k, k as f64 * dt, m)[0]);
        }
        // Period k sees k - 2.5, and the first sample before the start.
        assert_eq!(&seen[..4], &[0.0, 0.0, 0.0, 0.5]);
        assert!((seen[9] - 6.5).abs() < 1e-12);
    }

    #[test]
    fn command_path_holds_back_whole_periods() {
        let dt = 1e-3;
        let mut c = CommandPath::new(DelayProfile::Constant(3e-3), 0.01, dt);
        let cmd = |k: u64| Command { u: [10.0 + k as f64, 0.0, 0.0, 0.0], seq: k, rtt: 7 };
        let out: Vec<Command> = (0..8u64).map(|k| c.pass(k, k as f64 * dt, cmd(k))).collect();
        let u: Vec<f64> = out.iter().map(|c| c.u[0]).collect();
        assert_eq!(u, vec![0.0, 0.0, 0.0, 10.0, 11.0, 12.0, 13.0, 14.0]);
        // What is applied says which answer it is: none, then the one from 3 periods before.
        let seq: Vec<u64> = out.iter().map(|c| c.seq).collect();
        assert_eq!(seq, vec![u64::MAX, u64::MAX, u64::MAX, 0, 1, 2, 3, 4]);
    }
}
