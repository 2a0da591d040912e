//! The injector of one run: the measurement and command paths, and the faults.

use super::paths::{Command, CommandPath, Meas, MeasurementPath};
use super::schedule::DelaySchedule;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rig_vocab::RigError;
use rig_vocab::{Channel, DelayProfile, Fault, FaultKind, Inputs, Placement, MAX_OUTPUTS};

/// Faults a run can hold at once, scheduled and live together (storage fixed at start).
pub const MAX_FAULTS: usize = 32;

#[derive(Debug, Clone, Copy)]
struct Slot {
    fault: Fault,
    /// The measurement (stuck) or the inputs (freeze) captured when the fault began.
    held: Option<Meas>,
}

/// What the controller is given for one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observed {
    /// The plant's outputs as measured, in their order (the rest 0).
    pub y: Meas,
    /// No measurement this period (a dropout fault): the controller must not answer.
    pub dropout: bool,
    /// Active fault bits, 1 << FaultKind.
    pub faults: u32,
}

#[derive(Debug, Clone)]
pub struct Injector {
    meas: MeasurementPath,
    cmd: CommandPath,
    reach: f64,
    faults: Vec<Slot>,
    rng: ChaCha8Rng,
    last_command: Inputs,
}

impl Injector {
    /// Paths sized for delays up to `max_delay` (s) at period `dt`, and the scheduled faults.
    pub fn new(
        dt: f64,
        max_delay: f64,
        meas: DelayProfile,
        cmd: DelayProfile,
        faults: &[Fault],
        seed: u64,
    ) -> Result<Self, RigError> {
        if faults.len() > MAX_FAULTS {
            return Err(RigError::usage(format!("at most {MAX_FAULTS} faults per run")));
        }
        let reach = max_delay.max(meas.max()).max(cmd.max());
        let mut v = Vec::with_capacity(MAX_FAULTS);
        v.extend(faults.iter().map(|&fault| Slot { fault, held: None }));
        Ok(Self {
            meas: MeasurementPath::new(meas, reach, dt),
            cmd: CommandPath::new(cmd, reach, dt),
            reach,
            faults: v,
            // Its own stream, so that faults do not shift the plant's noise sequence.
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0xFA17_FA17),
            last_command: Inputs::default(),
        })
    }

    /// No delays and no faults: the controller sees the plant as it is.
    pub fn transparent(dt: f64) -> Self {
        let z = DelayProfile::Constant(0.0);
        Self::new(dt, 0.0, z, z, &[], 0).expect("no faults is within the limit")
    }

    pub fn tau(&self, p: Placement, t: f64) -> f64 {
        match p {
            Placement::Plant => f64::NAN,
            Placement::Measurement => self.meas.profile.at(t),
            Placement::Command => self.cmd.profile.at(t),
        }
    }

    /// Switches the measurement or command path's profile; refused beyond the paths' reach.
    pub fn set_delay(&mut self, p: Placement, d: DelayProfile) -> Result<(), RigError> {
        if d.max() > self.reach + 1e-12 {
            return Err(RigError::usage(format!(
                "{} delay {:.6} s is beyond the reach {:.6} s (raise the scenario's max_delay, or plant-proc's --max-delay)",
                p.name(),
                d.max(),
                self.reach
            )));
        }
        match p {
            Placement::Plant => {
                return Err(RigError::usage("the plant's own delay is set on the plant"))
            }
            Placement::Measurement => self.meas.profile = d,
            Placement::Command => self.cmd.profile = d,
        }
        Ok(())
    }

    /// Adds a fault (live); refused when the fixed storage is full.
    pub fn add_fault(&mut self, f: Fault) -> Result<(), RigError> {
        if self.faults.len() == MAX_FAULTS {
            return Err(RigError::usage(format!("at most {MAX_FAULTS} faults per run")));
        }
        self.faults.push(Slot { fault: f, held: None });
        Ok(())
    }

    /// Ends every fault at time t.
    pub fn clear_faults(&mut self, t: f64) {
        for s in &mut self.faults {
            if s.fault.active(t) {
                s.fault.duration = t - s.fault.start;
            }
        }
    }

    pub fn active_bits(&self, t: f64) -> u32 {
        self.faults
            .iter()
            .filter(|s| s.fault.active(t))
            .fold(0, |b, s| b | 1 << s.fault.kind as u32)
    }

    /// The controller's view of the true outputs `y` of period k at time t: delayed on the
    /// measurement path, then with the active sensor faults. At most MAX_OUTPUTS are kept.
    #[inline]
    pub fn observe(&mut self, k: u64, t: f64, y: &[f64]) -> Observed {
        let n = y.len().min(MAX_OUTPUTS);
        let mut truth = Meas::zeros();
        truth.as_mut_slice()[..n].copy_from_slice(&y[..n]);
        let mut m = self.meas.pass(k, t, truth);
        let mut dropout = false;
        for s in self.faults.iter_mut() {
            let f = s.fault;
            if !f.active(t) {
                s.held = None;
                continue;
            }
            if !f.kind.on_sensor() {
                continue;
            }
            let ch = f.channel;
            match f.kind {
                FaultKind::Stuck => {
                    let held = *s.held.get_or_insert(m);
                    apply(&mut m, n, ch, |i, _| held[i]);
                }
                FaultKind::Offset => apply(&mut m, n, ch, |_, v| v + f.value),
                FaultKind::Gain => apply(&mut m, n, ch, |_, v| v * f.value),
                FaultKind::Noise => {
                    for i in 0..n {
                        if ch.covers(i) {
                            let n: f64 = StandardNormal.sample(&mut self.rng);
                            m[i] += f.value * n;
                        }
                    }
                }
                FaultKind::Dropout => dropout = true,
                _ => {}
            }
        }
        if dropout {
            m.as_mut_slice()[..n].fill(f64::NAN);
        }
        Observed { y: m, dropout, faults: self.active_bits(t) }
    }

    /// A command's inputs on their way to the plant at time t: None when lost, else what
    /// arrives (a range or NaN fault acts on every input).
    #[inline]
    pub fn corrupt(&mut self, t: f64, u: Inputs) -> Option<Inputs> {
        let mut out = Some(u);
        for s in self.faults.iter_mut() {
            let f = s.fault;
            if !f.active(t) {
                continue;
            }
            match f.kind {
                FaultKind::CmdFreeze => {
                    let last = self.last_command;
                    let held = s.held.get_or_insert_with(|| {
                        Meas::from_fn(|i, _| last.get(i).copied().unwrap_or(0.0))
                    });
                    let held: Inputs = std::array::from_fn(|i| held[i]);
                    out = out.map(|_| held);
                }
                FaultKind::CmdDrop => out = None,
                FaultKind::CmdRange => out = out.map(|_| [f.value; rig_vocab::MAX_INPUTS]),
                FaultKind::CmdNan => out = out.map(|_| [f64::NAN; rig_vocab::MAX_INPUTS]),
                _ => {}
            }
        }
        if let Some(u) = out {
            self.last_command = u;
        }
        out
    }

    /// The command the plant applies over [t_k, t_k+1) when `c` is the command of period k.
    #[inline]
    pub fn command_path(&mut self, k: u64, t: f64, c: Command) -> Command {
        self.cmd.pass(k, t, c)
    }
}

#[inline]
fn apply(m: &mut Meas, n: usize, ch: Channel, f: impl Fn(usize, f64) -> f64) {
    for i in 0..n {
        if ch.covers(i) {
            m[i] = f(i, m[i]);
        }
    }
}

/// Applies the schedule's events due at period start `t` (s) to the plant and the injector,
/// from `*next` on; returns how many were refused (beyond the delay lines' reach).
pub fn apply_due(
    sched: &DelaySchedule,
    next: &mut usize,
    t: f64,
    plant: &mut dyn crate::system::PlantSystem,
    inj: &mut Injector,
) -> u64 {
    let mut refused = 0;
    while *next < sched.events.len() && sched.events[*next].t <= t + 1e-12 {
        let e = sched.events[*next];
        let ok = match e.placement {
            Placement::Plant => plant.set_delay(e.profile).is_ok(),
            p => inj.set_delay(p, e.profile).is_ok(),
        };
        refused += u64::from(!ok);
        *next += 1;
    }
    refused
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fault(s: &str) -> Fault {
        Fault::parse(s).unwrap()
    }

    #[test]
    fn sensor_faults_act_on_their_channel_and_window() {
        let dt = 1e-3;
        let z = DelayProfile::Constant(0.0);
        let faults = [
            fault("offset:T_sen:2@0.002+0.002"),
            fault("stuck:omega_c@0.003+0.002"),
            fault("dropout@0.006+0.001"),
        ];
        let mut inj = Injector::new(dt, 0.0, z, z, &faults, 1).unwrap();
        let mut out = Vec::new();
        for k in 0..8u64 {
            let mut y = [k as f64; 12];
            y[8] = 10.0 * k as f64;
            out.push(inj.observe(k, k as f64 * dt, &y));
        }
        assert_eq!(out[1].y[8], 10.0);
        assert_eq!((out[2].y[8], out[3].y[8], out[4].y[8]), (22.0, 32.0, 40.0));
        assert_eq!((out[3].y[1], out[4].y[1], out[5].y[1]), (3.0, 3.0, 5.0));
        assert_eq!(out[4].y[0], 4.0, "stuck omega_c leaves theta_c alone");
        assert!(out[6].dropout && out[6].y[8].is_nan() && out[6].y[11].is_nan());
        assert_eq!(out[6].y[12], 0.0, "beyond the plant's outputs nothing is measured");
        assert!(!out[7].dropout);
        assert_eq!(out[3].faults, 1 << 2 | 1 << 1);
    }

    #[test]
    fn command_faults_freeze_drop_and_replace() {
        let z = DelayProfile::Constant(0.0);
        let faults = [
            fault("cmd-freeze@1+1"),
            fault("cmd-drop@3+1"),
            fault("cmd-range:1e6@5+1"),
            fault("cmd-nan@7+1"),
        ];
        let mut inj = Injector::new(1e-3, 0.0, z, z, &faults, 1).unwrap();
        let u = |a: f64| [a, -a, 0.0, 0.0];
        assert_eq!(inj.corrupt(0.5, u(4.0)), Some(u(4.0)));
        assert_eq!(inj.corrupt(1.5, u(9.0)), Some(u(4.0)), "every input frozen");
        assert_eq!(inj.corrupt(3.5, u(9.0)), None);
        assert_eq!(inj.corrupt(5.5, u(9.0)), Some([1e6; 4]));
        assert!(inj.corrupt(7.5, u(9.0)).unwrap().iter().all(|v| v.is_nan()));
        assert_eq!(inj.corrupt(8.5, u(9.0)), Some(u(9.0)));
    }

    #[test]
    fn live_faults_are_bounded_and_cleared() {
        let mut inj = Injector::transparent(1e-3);
        for _ in 0..MAX_FAULTS {
            inj.add_fault(fault("gain:2@0")).unwrap();
        }
        assert!(inj.add_fault(fault("gain:2@0")).is_err());
        assert_ne!(inj.active_bits(1.0), 0);
        inj.clear_faults(1.0);
        assert_eq!(inj.active_bits(1.0), 0);
        let e = inj.set_delay(Placement::Command, DelayProfile::Constant(0.01)).unwrap_err();
        // The limit and both ways to raise it: a scenario's key and plant-proc's flag.
        let said = e.to_string();
        assert!(said.contains("beyond the reach 0.000000 s"), "{said}");
        assert!(said.contains("the scenario's max_delay, or plant-proc's --max-delay"), "{said}");
    }
}
