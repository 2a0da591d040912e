//! The cells of a campaign: one lockstep run per (controller, placement, delay, frequency,
//! preset), and what the controller's certificate promises for each.

use super::spec::Spec;
use crate::scenario::{Controller, Scenario};
use eps_design::cert::Certificate;
use plant_proc::{Params, Preset};
use rig_vocab::{DelayProfile, Mode, Placement, RigError};
use std::path::Path;

/// "measurement+command" and the like.
pub fn placements(s: &str) -> Option<Vec<Placement>> {
    let v: Option<Vec<Placement>> = s.split('+').map(Placement::parse).collect();
    v.filter(|v| !v.is_empty())
}

/// The region a certificate covers: the plant it was designed for (its parameters), delays at
/// these placements whose total rises at most `eps` (infinite: any rate), of any bound
/// (Theorem 2 is delay-independent) or, for a delay-dependent certificate, at most
/// `max_delay` with the zero-order hold's period in it.
#[derive(Debug, Clone)]
pub struct Coverage {
    /// The plant the certificate is about: a cell of any other plant is not certified.
    pub plant: Params,
    pub placements: Vec<Placement>,
    pub eps: f64,
    pub max_delay: Option<f64>,
    /// The control period (s): a sampled io loop's delay is the path delays plus up to one
    /// period of hold (the input-delay approach).
    pub period: f64,
    pub file: String,
}

impl Coverage {
    pub fn load(path: &Path, period: f64) -> Result<Self, RigError> {
        let c = Certificate::load(path)?;
        // Io: u = -F x(t - tau), a delay on either path, or the sum of both.
        let placements = c.placement.covers().to_vec();
        Ok(Self {
            plant: c.parameters(&path.display().to_string())?,
            placements,
            eps: c.eps.unwrap_or(f64::INFINITY),
            max_delay: c.max_delay(),
            period,
            file: path.display().to_string(),
        })
    }

    /// Whether a cell of this plant with this profile on these placements lies in the
    /// certified region: the plant is the certificate's, parameter for parameter, every
    /// delayed path is one the design modelled, the loop's total delay rises no faster than
    /// eps (two io paths with the same profile add their rates), and, under a delay-dependent
    /// certificate, it stays at most h with the hold's period added. Each path's delay is the
    /// one the rig applies: the command path's in whole periods (`CommandPath`), so a varying
    /// delay there is a staircase (an infinite rise rate wherever it steps) up to the rounded
    /// maximum.
    pub fn covers(&self, plant: &Params, at: &[Placement], profile: &DelayProfile) -> bool {
        if *plant != self.plant || !at.iter().all(|p| self.placements.contains(p)) {
            return false;
        }
        let applied = |p: &Placement| match p {
            Placement::Command => command_path_delay(profile, self.period),
            _ => (profile.max(), profile.max_rate()),
        };
        let (total, rate) =
            at.iter().map(applied).fold((0.0, 0.0), |(m, r), (mi, ri)| (m + mi, r + ri));
        // The io design's delay is the controller's: the hold's period is part of it.
        let hold =
            if self.placements.contains(&Placement::Measurement) { self.period } else { 0.0 };
        let within_h = self.max_delay.is_none_or(|h| total + hold <= h + 1e-12);
        within_h && rate <= self.eps + 1e-12
    }
}

/// The largest delay and rise rate of `profile` as the command path applies it at period
/// `dt`: rounded to whole periods. Every varying profile starts at 0, so it is a staircase
/// from 0 unless its maximum rounds to 0 as well.
fn command_path_delay(profile: &DelayProfile, dt: f64) -> (f64, f64) {
    let top = (profile.max() / dt).round() * dt;
    let steps = !matches!(profile, DelayProfile::Constant(_)) && top > 0.0;
    (top, if steps { f64::INFINITY } else { 0.0 })
}

#[derive(Debug, Clone)]
pub struct Cell {
    pub id: usize,
    pub controller: usize,
    pub placement: String,
    /// The rise-rate column: a number, or infinite for the jump column.
    pub eps: f64,
    pub tau: f64,
    pub profile: DelayProfile,
    pub freq: f64,
    pub preset: String,
    pub certified: Option<bool>,
}

impl Cell {
    /// The scenario of this cell in the given mode.
    pub fn scenario(&self, spec: &Spec, mode: Mode) -> Scenario {
        let d = Some(self.profile);
        let at = placements(&self.placement).unwrap_or_default();
        let on = |p: Placement| if at.contains(&p) { d } else { None };
        Scenario {
            name: format!("{}_{}", spec.name, self.id),
            // One process runs many cells at once: each needs a rig of its own.
            instance: Some(format!("c{}-{}-{mode}", std::process::id(), self.id)),
            preset: self.preset.clone(),
            set: Vec::new(),
            mode,
            rate_hz: spec.rate_hz,
            duration: spec.duration,
            td: format!("sine:{}:{}", spec.amplitude, self.freq),
            fmu: None,
            delay: on(Placement::Plant),
            delay_meas: on(Placement::Measurement),
            delay_cmd: on(Placement::Command),
            faults: Vec::new(),
            excitation_end: Some(spec.excitation_end),
            ripple_from: None,
            noise: false,
            road: false,
            seed: 1,
            delay_events: Vec::new(),
            max_delay: Some(self.tau),
            timer: None,
            substep: None,
            monitor_cpu: None,
            // A campaign keeps its own placement of workers: no auto layout per cell.
            layout: crate::layout::Given::None,
            plant: Default::default(),
            plant_args: None,
            controller: Controller {
                command: spec.controller[self.controller].command.clone(),
                host: spec.controller[self.controller].host.clone(),
            },
            swap: None,
            swap_to: Vec::new(),
            record_every: 1,
            record: Default::default(),
            check_texts: Vec::new(),
            checks: Vec::new(),
            origin: format!("campaign {} cell {}", spec.name, self.id),
        }
    }
}

/// Every cell, controllers outermost, then placement, frequency, preset, tau, and the columns:
/// each rising profile at each eps, then the jumps (one column shared by every profile's map).
pub fn cells(spec: &Spec, coverage: &[Option<Coverage>]) -> Vec<Cell> {
    let g = &spec.grid;
    let mut out = Vec::new();
    let mut columns: Vec<(&str, f64)> = Vec::new();
    for p in &g.profile {
        columns.extend(g.eps.iter().map(|&e| (p.as_str(), e)));
    }
    if g.jump {
        columns.push(("jump", f64::INFINITY));
    }
    for (ci, _) in spec.controller.iter().enumerate() {
        for placement in &g.placement {
            for &freq in &g.freq_hz {
                for preset in &g.preset {
                    // The spec's presets are checked when it is read.
                    let plant = Preset::from_name(preset).ok().map(Params::preset);
                    for &tau in &g.tau {
                        for &(kind, eps) in &columns {
                            let id = out.len();
                            let profile = match kind {
                                "jump" => DelayProfile::Jump { max: tau, period: spec.jump_period },
                                "ramp" => DelayProfile::Ramp { max: tau, eps },
                                "random" => {
                                    DelayProfile::Random { max: tau, eps, seed: id as u64 + 1 }
                                }
                                _ => DelayProfile::Saw { max: tau, eps },
                            };
                            let at = placements(placement).unwrap_or_default();
                            let certified = coverage[ci].as_ref().map(|c| {
                                plant.as_ref().is_some_and(|p| c.covers(p, &at, &profile))
                            });
                            out.push(Cell {
                                id,
                                controller: ci,
                                placement: placement.clone(),
                                eps,
                                tau,
                                profile,
                                freq,
                                preset: preset.clone(),
                                certified,
                            });
                        }
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn io_coverage_adds_the_rates_of_both_paths_and_excludes_the_plant() {
        let realistic = Params::preset(Preset::Realistic);
        let c = Coverage {
            plant: realistic.clone(),
            placements: vec![Placement::Measurement, Placement::Command],
            eps: 0.5,
            max_delay: None,
            period: 1e-3,
            file: String::new(),
        };
        let saw = |eps| DelayProfile::Saw { max: 0.01, eps };
        assert!(c.covers(&realistic, &[Placement::Measurement], &saw(0.5)));
        assert!(!c.covers(&realistic, &[Placement::Measurement], &saw(0.9)));
        assert!(!c.covers(&realistic, &[Placement::Plant], &saw(0.1)));
        assert!(!c.covers(&realistic, &[Placement::Measurement, Placement::Command], &saw(0.5)));
        // The command path applies a rising delay as a staircase of whole periods: it jumps.
        assert!(!c.covers(&realistic, &[Placement::Measurement, Placement::Command], &saw(0.25)));
        assert!(!c.covers(&realistic, &[Placement::Command], &saw(0.25)));
        let c_io = |d| DelayProfile::Constant(d);
        assert!(c.covers(&realistic, &[Placement::Measurement, Placement::Command], &c_io(0.01)));
        // One that never reaches half a period is 0 on the command path.
        let small = DelayProfile::Saw { max: 0.4e-3, eps: 0.25 };
        assert!(c.covers(&realistic, &[Placement::Measurement, Placement::Command], &small));
        let jump = DelayProfile::Jump { max: 0.01, period: 0.1 };
        assert!(!c.covers(&realistic, &[Placement::Command], &jump));
        assert_eq!(placements("measurement+command").map(|v| v.len()), Some(2));
        // A cell of another plant is outside whatever its delays are.
        let paper = Params::preset(Preset::Paper);
        assert!(!c.covers(&paper, &[Placement::Measurement], &saw(0.5)));
        assert!(placements("plant+wheel").is_none());
    }

    #[test]
    fn a_delay_dependent_coverage_bounds_the_delay_with_the_hold_in_it() {
        let realistic = Params::preset(Preset::Realistic);
        let c = Coverage {
            plant: realistic.clone(),
            placements: vec![Placement::Measurement, Placement::Command],
            eps: f64::INFINITY,
            max_delay: Some(5e-3),
            period: 1e-3,
            file: String::new(),
        };
        let jump = |max| DelayProfile::Jump { max, period: 0.1 };
        assert!(
            c.covers(&realistic, &[Placement::Measurement], &jump(4e-3)),
            "4 ms + 1 ms of hold"
        );
        assert!(!c.covers(&realistic, &[Placement::Measurement], &jump(4.5e-3)));
        assert!(!c.covers(&realistic, &[Placement::Measurement, Placement::Command], &jump(3e-3)));
        assert!(c.covers(&realistic, &[Placement::Measurement, Placement::Command], &jump(2e-3)));
        // Under h = 2 ms: 0.5 ms asked of the command path is 1 ms applied, 0.5 + 1 + 1 > 2.
        let c2 = Coverage { max_delay: Some(2e-3), ..c.clone() };
        let both = [Placement::Measurement, Placement::Command];
        assert!(!c2.covers(&realistic, &both, &jump(0.5e-3)));
        assert!(c2.covers(&realistic, &[Placement::Measurement], &jump(1e-3)));
        assert!(c2.covers(&realistic, &both, &jump(0.4e-3)), "0.4 + 0 + 1");
        assert!(!c.covers(&realistic, &[Placement::Plant], &jump(1e-3)));
    }
}
