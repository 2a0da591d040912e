//! The EPS plant of Li, Zhao & Chen (2009), as `plant-model` integrates it, exported as an FMU
//! (FMI 3.0 Co-Simulation) so that any FMI master (FMPy, a Simulink or Modelica tool, the rig
//! itself) runs the plant the rig runs natively.
//!
//! The FMU is `plant_model::system::Eps` behind the FMI API that `fmi-export` implements
//! (instance states, the C functions, value references): one input, the motor current `I_m`;
//! the twelve outputs of the EPS layout (`rig_vocab::state::EPS_OUTPUTS`); as parameters, every
//! parameter of `plant_model::params` (start values: the paper preset) and the run's plant
//! configuration (control period, sub-step bound, the sinusoidal driver torque). The plant is
//! built when initialisation ends, from the parameters then set; a `doStep` advances it by a
//! whole number of control periods with `I_m` held, exactly `Plant::step` per period, so the
//! FMU and the native plant agree bit for bit for the same inputs.
//!
//! `plant-proc export-fmu` writes the archive: this crate's shared library under
//! `binaries/x86_64-linux/` and the [`model_description`] it builds from the same table of
//! variables.

use fmi::fmi3::{Fmi3Error, Fmi3Res};
use fmi::schema::fmi3 as schema;
use fmi_export::fmi3::{
    CSDoStepResult, Context, Model, ModelGetSet, ModelGetSetStates, ModelLoggingCategory,
    ModelMetadata, UserModel,
};
use plant_model::discrete::{Plant, PlantConfig, DEFAULT_MAX_SUBSTEP};
use plant_model::signals::DriverTorque;
use plant_model::system::{Eps, PlantSystem};
use plant_model::{Params, Preset};
use rig_vocab::state::{EPS_INPUTS, EPS_OUTPUTS};
use std::sync::OnceLock;

/// The model identifier: the shared library is `binaries/x86_64-linux/eps.so`.
pub const MODEL_IDENTIFIER: &str = "eps";

/// The FMU's instantiation token. A new table of variables (another order, another name) is
/// another FMU: change it with them, so that an importer holding an old modelDescription.xml
/// is refused at instantiation rather than reading the wrong values.
pub const INSTANTIATION_TOKEN: &str = "{5c1382ab-eps0-4f3a-9c2d-000000000004}";

/// What a variable is to the FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Input,
    Output,
    /// Fixed before initialisation ends: the plant is built from it then.
    Parameter,
}

/// One variable of the FMU; its value reference is its index in [`variables`] plus one (0 is
/// `time`).
#[derive(Debug, Clone)]
pub struct Var {
    pub name: &'static str,
    pub unit: &'static str,
    pub doc: &'static str,
    pub role: Role,
    /// Start value (inputs and parameters; an output's is what it is before the first step).
    pub start: f64,
}

/// The plant configuration the FMU takes as parameters beyond the model's, with its defaults
/// (those of `plant-proc run`): name, unit, meaning.
const CONFIG: [(&str, &str, &str); 4] = [
    ("dt", "s", "control period: the plant is sampled and I_m held over it; a doStep is a whole number of them"),
    ("max_substep", "s", "upper bound on the RK4 sub-step, dt / ceil(dt / max_substep)"),
    ("td_amp", "N·m", "amplitude of the driver torque T_d = td_amp sin(2 pi td_freq t)"),
    ("td_freq", "Hz", "frequency of the driver torque"),
];
const CONFIG_START: [f64; 4] = [1e-3, DEFAULT_MAX_SUBSTEP, 2.0, 2.0];

/// Index of the first parameter among [`variables`].
const FIRST_PARAM: usize = EPS_INPUTS.len() + EPS_OUTPUTS.len();

const OUTPUT_DOCS: [&str; 4] = [
    "measured torque sensor, eq. (3), delayed",
    "driver torque on the hand wheel",
    "vehicle speed (the parameter V)",
    "delay of the motor-rack coupling now",
];

/// Every variable, in value-reference order: the input, the outputs, the plant configuration,
/// the model's parameters.
pub fn variables() -> &'static [Var] {
    static VARS: OnceLock<Vec<Var>> = OnceLock::new();
    VARS.get_or_init(|| {
        let n_x = EPS_OUTPUTS.len() - OUTPUT_DOCS.len();
        let input = |(name, unit): (&'static str, &'static str)| Var {
            name,
            unit,
            doc: "motor current command, eq. (4), held over each period",
            role: Role::Input,
            start: 0.0,
        };
        let output = |(i, &(name, unit)): (usize, &(&'static str, &'static str))| Var {
            name,
            unit,
            doc: if i < n_x { "state of (14)" } else { OUTPUT_DOCS[i - n_x] },
            role: Role::Output,
            start: 0.0,
        };
        let config = CONFIG.iter().zip(CONFIG_START).map(|(&(name, unit, doc), start)| Var {
            name,
            unit,
            doc,
            role: Role::Parameter,
            start,
        });
        let paper = Params::preset(Preset::Paper);
        let params = plant_model::params::SPECS.iter().map(|s| Var {
            name: param_name(s.name),
            unit: s.unit,
            doc: s.doc.trim(),
            role: Role::Parameter,
            start: paper.get(s.name).unwrap_or(f64::NAN),
        });
        EPS_INPUTS
            .into_iter()
            .map(input)
            .chain(EPS_OUTPUTS.iter().enumerate().map(output))
            .chain(config)
            .chain(params)
            .collect()
    })
}

/// The FMU's log categories. A master that instantiates with logging on gets `logEvents`
/// (the reasons of errors, initialisation); `logCalls`, one message per API call (a doStep
/// per period), only when it asks for it by name: a rig plant logging every period would do
/// I/O on the real-time path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub enum Log {
    #[default]
    Events,
    Calls,
}

impl Log {
    const NAMES: [(Log, &'static str, &'static str); 2] = [
        (Log::Events, "logEvents", "errors and their reasons, initialisation"),
        (Log::Calls, "logCalls", "every FMI call (each doStep): only when asked for by name"),
    ];
}

impl std::fmt::Display for Log {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = Self::NAMES.iter().find(|(c, ..)| c == self).map_or("", |(_, n, _)| n);
        f.write_str(name)
    }
}

impl std::str::FromStr for Log {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let found = Self::NAMES.iter().find(|(_, n, _)| *n == s).map(|(c, ..)| *c);
        found.ok_or_else(|| format!("unknown log category {s}"))
    }
}

impl ModelLoggingCategory for Log {
    /// The categories that logging on at instantiation switches on: `logCalls` is not one.
    fn all_categories() -> impl Iterator<Item = Self> {
        [Log::Events].into_iter()
    }
    fn trace_category() -> Self {
        Log::Calls
    }
    fn error_category() -> Self {
        Log::Events
    }
}

/// The FMU's name of the model parameter `name`: its own, but for the constant delay `tau`,
/// whose name the output `tau` (the delay now) has.
pub fn param_name(name: &'static str) -> &'static str {
    if name == "tau" {
        "tau_0"
    } else {
        name
    }
}

/// The FMU's state: every variable's value, and the plant once initialisation has ended.
#[derive(Debug, Default)]
pub struct EpsFmu {
    values: Vec<f64>,
    sys: Option<Eps>,
}

impl EpsFmu {
    /// The plant the parameters describe (what exiting initialisation builds).
    fn build(&self) -> Result<Eps, String> {
        let v = |i: usize| self.values[FIRST_PARAM + i];
        let mut p = Params::preset(Preset::Paper);
        for (k, s) in plant_model::params::SPECS.iter().enumerate() {
            p.set(s.name, v(CONFIG.len() + k), "parameter").map_err(|e| e.msg)?;
        }
        p.validate().map_err(|e| e.msg)?;
        let mut cfg = PlantConfig::new(&p);
        cfg.dt = v(0);
        cfg.max_substep = v(1);
        let driver = DriverTorque::Sine { amp: v(2), freq: v(3) };
        let plant = Plant::new(&p, &cfg, driver).map_err(|e| e.msg)?;
        Ok(Eps::new(plant, &p))
    }

    /// Periods of the plant in a communication step of `h` seconds, if it is a whole number.
    fn periods_in(&self, h: f64) -> Option<u64> {
        let dt = self.values[FIRST_PARAM];
        let n = (h / dt).round();
        (n >= 1.0 && (n * dt - h).abs() <= 1e-9 * h).then_some(n as u64)
    }
}

impl Model for EpsFmu {
    const MODEL_NAME: &'static str = "EPS (Li, Zhao & Chen 2009)";
    const INSTANTIATION_TOKEN: &'static str = INSTANTIATION_TOKEN;
    const MAX_EVENT_INDICATORS: usize = 0;
    const SUPPORTS_MODEL_EXCHANGE: bool = false;
    const SUPPORTS_CO_SIMULATION: bool = true;
    const SUPPORTS_SCHEDULED_EXECUTION: bool = false;

    fn build_metadata(
        variables: &mut schema::ModelVariables,
        structure: &mut schema::ModelStructure,
        vr_offset: u32,
        _prefix: Option<&str>,
    ) -> u32 {
        use schema::{AppendToModelVariables, Causality, Initial, Variability};
        for (i, v) in self::variables().iter().enumerate() {
            let vr = vr_offset + i as u32;
            let (causality, variability, start, initial) = match v.role {
                Role::Input => (Causality::Input, Variability::Continuous, Some(v.start), None),
                Role::Output => {
                    (Causality::Output, Variability::Continuous, None, Some(Initial::Calculated))
                }
                Role::Parameter => {
                    (Causality::Parameter, Variability::Fixed, Some(v.start), Some(Initial::Exact))
                }
            };
            let mut f = schema::FmiFloat64::new(
                v.name.into(),
                vr,
                Some(v.doc.into()),
                causality,
                variability,
                start.map(|s| vec![s]),
                initial,
            );
            f.declared_type = (!v.unit.is_empty()).then(|| type_name(v.unit));
            f.append_to_variables(variables);
            if v.role == Role::Output {
                let unknown = || schema::Fmi3Unknown { value_reference: vr, ..Default::default() };
                structure.unknowns.push(schema::VariableDependency::Output(unknown()));
                structure.unknowns.push(schema::VariableDependency::InitialUnknown(unknown()));
            }
        }
        self::variables().len() as u32
    }

    fn set_start_values(&mut self) {
        self.values = variables().iter().map(|v| v.start).collect();
        self.sys = None;
    }
}

impl ModelGetSet<EpsFmu> for EpsFmu {
    const FIELD_COUNT: usize = 0;

    fn get_float64(
        &self,
        vr: u32,
        values: &mut [f64],
        _context: &dyn Context<EpsFmu>,
    ) -> Result<usize, Fmi3Error> {
        let v = self.values.get(vr as usize).ok_or(Fmi3Error::Error)?;
        *values.first_mut().ok_or(Fmi3Error::Error)? = *v;
        Ok(1)
    }

    fn set_float64(
        &mut self,
        vr: u32,
        values: &[f64],
        context: &dyn Context<EpsFmu>,
    ) -> Result<usize, Fmi3Error> {
        let i = vr as usize;
        let var = variables().get(i).ok_or(Fmi3Error::Error)?;
        let refuse = |why: &str| {
            context.log(Fmi3Error::Error.into(), Log::Events, format_args!("{}: {why}", var.name));
            Err(Fmi3Error::Error)
        };
        match var.role {
            Role::Output => return refuse("an output cannot be set"),
            Role::Parameter if self.sys.is_some() => {
                return refuse("a parameter is fixed once initialisation has ended")
            }
            _ => {}
        }
        self.values[i] = *values.first().ok_or(Fmi3Error::Error)?;
        Ok(1)
    }
}

impl ModelGetSetStates for EpsFmu {
    const NUM_STATES: usize = 0;

    fn get_continuous_states(&self, _states: &mut [f64]) -> Result<(), Fmi3Error> {
        Ok(())
    }

    fn set_continuous_states(&mut self, _states: &[f64]) -> Result<(), Fmi3Error> {
        Ok(())
    }

    fn get_continuous_state_derivatives(&mut self, _d: &mut [f64]) -> Result<(), Fmi3Error> {
        Ok(())
    }
}

impl UserModel for EpsFmu {
    type LoggingCategory = Log;

    fn configurate(&mut self, context: &dyn Context<Self>) -> Result<(), Fmi3Error> {
        match self.build() {
            Ok(sys) => {
                self.sys = Some(sys);
                self.calculate_values(context).map(drop)
            }
            Err(why) => {
                context.log(
                    Fmi3Error::Error.into(),
                    Log::Events,
                    format_args!("the plant cannot be built: {why}"),
                );
                Err(Fmi3Error::Error)
            }
        }
    }

    fn calculate_values(&mut self, _context: &dyn Context<Self>) -> Result<Fmi3Res, Fmi3Error> {
        if let Some(sys) = &self.sys {
            let outputs = EPS_INPUTS.len()..FIRST_PARAM;
            sys.read(&mut self.values[outputs]);
        }
        Ok(Fmi3Res::OK)
    }

    fn do_step(
        &mut self,
        context: &mut dyn Context<Self>,
        t: f64,
        h: f64,
        _no_set_fmu_state_prior_to_current_point: bool,
    ) -> Result<CSDoStepResult, Fmi3Error> {
        let Some(n) = self.periods_in(h) else {
            context.log(
                Fmi3Error::Error.into(),
                Log::Events,
                format_args!(
                    "doStep of {h} s at t = {t} s: not a whole number of control periods dt = {} s",
                    self.values[FIRST_PARAM]
                ),
            );
            return Err(Fmi3Error::Error);
        };
        let u = [self.values[0]];
        let sys = self.sys.as_mut().ok_or(Fmi3Error::Error)?;
        for _ in 0..n {
            sys.step(&u).map_err(|_| Fmi3Error::Error)?;
        }
        context.set_time(t + h);
        Ok(CSDoStepResult::completed(t + h))
    }
}

fmi_export::export_fmu!(EpsFmu);

/// The name of the type definition that carries `unit` (FMI 3.0 puts a unit on a type).
fn type_name(unit: &str) -> String {
    format!("unit {unit}")
}

/// The FMU's modelDescription.xml, made from [`variables`] as the library's metadata is; units
/// as type definitions (one per unit) with their unit definitions.
pub fn model_description() -> Result<String, String> {
    let ModelMetadata { model_variables, model_structure, .. } = EpsFmu::build_toplevel_metadata();
    let mut units: Vec<&str> =
        variables().iter().map(|v| v.unit).filter(|u| !u.is_empty()).collect();
    units.sort_unstable();
    units.dedup();
    let types = units
        .iter()
        .map(|u| {
            schema::TypeDefinition::Float64(schema::Float64Type {
                name: type_name(u),
                unit: Some(u.to_string()),
                ..Default::default()
            })
        })
        .collect();
    let md = schema::Fmi3ModelDescription {
        fmi_version: "3.0".into(),
        model_name: EpsFmu::MODEL_NAME.into(),
        instantiation_token: INSTANTIATION_TOKEN.into(),
        description: Some(
            "Electric power steering plant, eqs. (1)-(14) of Li, Zhao & Chen (2009), as the eps-hil \
             rig integrates it (fixed-step RK4, delay line of the motor-rack coupling)"
                .into(),
        ),
        generation_tool: Some(format!("eps-hil plant-proc {}", env!("CARGO_PKG_VERSION"))),
        co_simulation: Some(schema::Fmi3CoSimulation {
            model_identifier: MODEL_IDENTIFIER.into(),
            can_handle_variable_communication_step_size: Some(true),
            fixed_internal_step_size: None,
            ..Default::default()
        }),
        unit_definitions: Some(schema::UnitDefinitions {
            units: units.iter().map(|u| schema::Fmi3Unit { name: u.to_string(), ..Default::default() }).collect(),
        }),
        type_definitions: Some(schema::TypeDefinitions { type_definitions: types }),
        log_categories: Some(schema::LogCategories {
            categories: Log::NAMES
                .iter()
                .map(|(_, name, doc)| schema::Category {
                    name: name.to_string(),
                    description: Some(doc.to_string()),
                    ..Default::default()
                })
                .collect(),
        }),
        default_experiment: Some(schema::DefaultExperiment {
            start_time: Some(0.0),
            stop_time: Some(1.0),
            step_size: Some(CONFIG_START[0]),
            ..Default::default()
        }),
        model_variables,
        model_structure,
        ..Default::default()
    };
    fmi::schema::traits::FmiModelDescription::serialize(&md).map_err(|e| e.to_string())
}
