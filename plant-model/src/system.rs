//! The plant interface: what the rig needs of any plant, whatever computes it.
//!
//! Modelled on ros2_control's hardware interface (`read(); update(); write()` over named,
//! typed interfaces) and Drake's LeafSystem (named ports, a discrete update per period): a
//! plant has named inputs (what the controller drives), outputs (what it publishes each
//! period), states and parameters, each with its unit; it steps over one control period with
//! its inputs held (zero-order hold) and resets to where it was built. Model, discretisation
//! and simulation stay apart as in python-control: the continuous model is `model`, its
//! discretisation `discrete`, and a run over this interface is [`run`].
//!
//! The native EPS ([`Eps`]) is the first implementation; anything else the rig drives (an
//! FMU, say) is another.

use crate::discrete::{Plant, Sample};
use crate::model::N_STATES;
use crate::params::Params;
use rig_vocab::DelayProfile;

/// A named quantity of a plant: its name as every file and flag spells it, its unit (SI, as
/// written in CSV headers and the recording), and what it is.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Signal {
    pub name: String,
    pub unit: String,
    pub doc: String,
}

impl Signal {
    pub fn new(name: &str, unit: &str, doc: &str) -> Self {
        Self { name: name.into(), unit: unit.into(), doc: doc.into() }
    }
}

/// A step the plant could not take; the run that asked for it fails with the reason.
#[derive(Debug, Clone, PartialEq)]
pub struct StepError {
    pub why: String,
}

impl std::fmt::Display for StepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.why)
    }
}

/// A plant as the rig drives it. `read` and `step` are the real-time path: they allocate
/// nothing, take no lock and do no I/O.
pub trait PlantSystem {
    /// The inputs the controller drives, in the order `step` takes them.
    fn inputs(&self) -> &[Signal];
    /// What the plant gives each period, in the order `read` writes them.
    fn outputs(&self) -> &[Signal];
    /// The continuous states, in order (for records and diagnosis; no controller needs them).
    fn states(&self) -> &[Signal];
    /// The parameters it was built with, by name, with their values.
    fn parameters(&self) -> Vec<(Signal, f64)>;
    /// The control period (s).
    fn period(&self) -> f64;
    /// Simulated time (s): periods stepped times the period.
    fn time(&self) -> f64;
    /// The outputs at the current time into `out` (as long as `outputs()`).
    fn read(&self, out: &mut [f64]);
    /// Advances one period with the inputs `u` (as long as `inputs()`) held.
    fn step(&mut self, u: &[f64]) -> Result<(), StepError>;
    /// Back to the state and time it was built with.
    fn reset(&mut self);
    /// Switches the delay of the plant's own delay line from the period that starts now (the
    /// EPS's motor-rack coupling, `Placement::Plant`); a plant without one refuses.
    fn set_delay(&mut self, delay: DelayProfile) -> Result<(), StepError> {
        Err(StepError { why: format!("this plant has no delay line of its own for {delay}") })
    }
}

/// The paper's EPS plant, (1)-(13) integrated by `discrete::Plant` (its delay line, driver
/// torque and disturbances inside), as a [`PlantSystem`]: input the motor current I_m; outputs
/// the eight states, the measured torque T_sen, the driver torque T_d, the vehicle speed v and
/// the delay tau of the motor-rack coupling, in the order of `rig_vocab::state::EPS_OUTPUTS`
/// (the layout every EPS law binds by name).
#[derive(Debug, Clone)]
pub struct Eps {
    plant: Plant,
    initial: Plant,
    params: Params,
    inputs: Vec<Signal>,
    outputs: Vec<Signal>,
    states: Vec<Signal>,
    /// Vehicle speed (m/s): the parameter V, constant over a run.
    v: f64,
}

/// What each EPS output after the states is.
const EPS_EXTRA_DOCS: [&str; 4] = [
    "measured torque sensor, eq. (3), delayed, with sensor noise when on",
    "driver torque on the hand wheel",
    "vehicle speed (the parameter V)",
    "delay of the motor-rack coupling now",
];

impl Eps {
    /// The plant `plant` (built from `params`) as a system; `reset` returns to it as it is now.
    pub fn new(plant: Plant, params: &Params) -> Self {
        use rig_vocab::state::{EPS_INPUTS, EPS_OUTPUTS};
        let doc =
            |i: usize| if i < N_STATES { "state of (14)" } else { EPS_EXTRA_DOCS[i - N_STATES] };
        let outputs: Vec<Signal> =
            EPS_OUTPUTS.iter().enumerate().map(|(i, (n, u))| Signal::new(n, u, doc(i))).collect();
        Self {
            initial: plant.clone(),
            plant,
            params: params.clone(),
            inputs: vec![Signal::new(EPS_INPUTS[0].0, EPS_INPUTS[0].1, "motor current command u")],
            states: outputs[..N_STATES].to_vec(),
            outputs,
            v: params.V,
        }
    }

    /// The discrete plant inside.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The sample of the plant now.
    pub fn sample(&self) -> Sample {
        self.plant.sample()
    }

    /// The sample that outputs `y` (in the order of `outputs()`) are, at time `t`, period `k`.
    pub fn sample_of(t: f64, k: u64, y: &[f64]) -> Sample {
        Sample {
            t,
            k,
            x: crate::model::State::from_column_slice(&y[..N_STATES]),
            t_sen: y[N_STATES],
            t_d: y[N_STATES + 1],
            tau: y[N_STATES + 3],
        }
    }
}

impl PlantSystem for Eps {
    fn inputs(&self) -> &[Signal] {
        &self.inputs
    }

    fn outputs(&self) -> &[Signal] {
        &self.outputs
    }

    fn states(&self) -> &[Signal] {
        &self.states
    }

    fn parameters(&self) -> Vec<(Signal, f64)> {
        let rows = self.params.table();
        rows.into_iter().map(|r| (Signal::new(r.name, r.unit, r.meaning), r.value)).collect()
    }

    fn period(&self) -> f64 {
        self.plant.dt()
    }

    fn time(&self) -> f64 {
        self.plant.time()
    }

    #[inline]
    fn read(&self, out: &mut [f64]) {
        let s = self.plant.sample();
        out[..N_STATES].copy_from_slice(s.x.as_slice());
        out[N_STATES] = s.t_sen;
        out[N_STATES + 1] = s.t_d;
        out[N_STATES + 2] = self.v;
        out[N_STATES + 3] = s.tau;
    }

    #[inline]
    fn step(&mut self, u: &[f64]) -> Result<(), StepError> {
        self.plant.step(u[0]);
        Ok(())
    }

    fn reset(&mut self) {
        self.plant = self.initial.clone();
    }

    fn set_delay(&mut self, delay: DelayProfile) -> Result<(), StepError> {
        self.plant.set_delay(delay).map_err(|e| StepError { why: e.msg })
    }
}

/// Runs `n` periods of `sys`, calling `each(t, outputs, inputs)` for the first period and
/// after every one, the inputs being what `policy(t, outputs)` asks for the period that
/// starts there (an open-loop command, or a controller). The outputs and inputs buffers are
/// made once: the loop allocates nothing.
pub fn run(
    sys: &mut dyn PlantSystem,
    n: u64,
    mut policy: impl FnMut(f64, &[f64], &mut [f64]),
    mut each: impl FnMut(f64, &[f64], &[f64]),
) -> Result<(), StepError> {
    let mut y = vec![0.0; sys.outputs().len()];
    let mut u = vec![0.0; sys.inputs().len()];
    for _ in 0..n {
        let t = sys.time();
        sys.read(&mut y);
        policy(t, &y, &mut u);
        each(t, &y, &u);
        sys.step(&u)?;
    }
    let t = sys.time();
    sys.read(&mut y);
    policy(t, &y, &mut u);
    each(t, &y, &u);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discrete::PlantConfig;
    use crate::signals::DriverTorque;
    use crate::Preset;

    fn p_v() -> f64 {
        Params::preset(Preset::Realistic).V
    }

    fn eps() -> (Plant, Eps) {
        let p = Params::preset(Preset::Realistic);
        let mut cfg = PlantConfig::new(&p);
        cfg.delay = rig_vocab::DelayProfile::Constant(2e-3);
        cfg.max_delay = 2e-3;
        let plant = Plant::new(&p, &cfg, DriverTorque::Sine { amp: 2.0, freq: 2.0 }).unwrap();
        let sys = Eps::new(plant.clone(), &p);
        (plant, sys)
    }

    /// Driving the EPS through the interface is driving the plant: the same outputs, bit for
    /// bit, for the same inputs; reset goes back to the start.
    #[test]
    fn the_eps_through_the_interface_is_the_plant() {
        let (mut plant, mut sys) = eps();
        assert_eq!(sys.inputs().len(), 1);
        assert_eq!(sys.outputs().len(), N_STATES + 4);
        assert_eq!(sys.outputs()[N_STATES].name, "T_sen");
        let names: Vec<&str> = sys.outputs().iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, rig_vocab::state::EPS_OUTPUTS.map(|(n, _)| n));
        assert!(sys.parameters().iter().any(|(s, v)| s.name == "J_c" && *v == 0.04));
        let mut y = vec![0.0; sys.outputs().len()];
        for k in 0..500 {
            let u = 3.0 * (k as f64 * 0.01).sin();
            sys.read(&mut y);
            assert_eq!(Eps::sample_of(sys.time(), k, &y), plant.sample(), "period {k}");
            sys.step(&[u]).unwrap();
            plant.step(u);
        }
        sys.reset();
        assert_eq!(sys.time(), 0.0);
        assert_eq!(sys.sample(), eps().0.sample());
        sys.read(&mut y);
        assert_eq!(y[N_STATES + 2], p_v(), "v is the parameter V");
        // Its delay line switches through the interface, within its reach only.
        assert!(sys.set_delay(rig_vocab::DelayProfile::Constant(1e-3)).is_ok());
        assert!(sys.set_delay(rig_vocab::DelayProfile::Constant(1.0)).is_err());
    }
}
