//! A plant given as an FMU behind the rig's plant interface ([`PlantSystem`]), its inputs,
//! outputs and parameters mapped by name: FMI 2.0 or 3.0 Co-Simulation, or FMI 3.0 Model
//! Exchange.
//!
//! A Co-Simulation FMU steps once per control period (`fmi2DoStep` or `fmi3DoStep` over
//! [t_k, t_k + dt), its inputs held, the zero-order hold of the plant interface); its
//! sub-steps are its own business. A Model Exchange FMU gives the derivatives of its states
//! and the rig integrates them ([`Rk4`]: classical RK4 over the run's sub-steps, the inputs
//! held). Everything that can be wrong with the FMU or the mapping is found in
//! [`FmuPlant::load`], before any process starts: an archive that is not a zip, a
//! modelDescription.xml that does not parse, an FMU with no interface the rig steps or without
//! a binary for this platform, a mapped name that does not exist or has the wrong causality or
//! type.

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi3::import::Fmi3Import;
use fmi::schema::fmi2::ScalarVariableElement;
use fmi::schema::fmi3::{InitializableVariableTrait, Variable};
use fmi::traits::FmiImport;
use plant_model::discrete::DEFAULT_MAX_SUBSTEP;
use plant_model::system::{PlantSystem, Signal, StepError};
use std::path::{Path, PathBuf};

/// Writes an FMU's log messages (the `fmi` crate passes its logger callback to the `log`
/// facade) to stderr as `PROCESS: fmu LEVEL: CATEGORY: MESSAGE`, where the monitor, which
/// relays the plant's stderr, makes each a run event. Once per process; a second call does
/// nothing.
pub fn forward_log(process: &'static str) {
    struct Forward(&'static str);
    impl log::Log for Forward {
        fn enabled(&self, m: &log::Metadata) -> bool {
            m.level() <= log::Level::Info
        }
        fn log(&self, r: &log::Record) {
            // The fmi crate's FMI 3.0 callback names its records "fmu", its FMI 2.0 one
            // "logger" (the target being the category, or the instance's name).
            let from_fmu = matches!(r.module_path(), Some("fmu") | Some("logger"));
            if from_fmu && self.enabled(r.metadata()) {
                let level = match r.level() {
                    log::Level::Error => "error",
                    log::Level::Warn => "warning",
                    _ => "info",
                };
                eprintln!("{}: fmu {level}: {}: {}", self.0, r.target(), r.args());
            }
        }
        fn flush(&self) {}
    }
    let logger: &'static Forward = Box::leak(Box::new(Forward(process)));
    if log::set_logger(logger).is_ok() {
        log::set_max_level(log::LevelFilter::Info);
    }
}

/// An FMU log line of [`forward_log`]'s: the process that wrote it, its level (error, warning
/// or info) and the text after it, or None for another line.
pub fn fmu_log_line(line: &str) -> Option<(&str, &str, &str)> {
    let (process, rest) = line.split_once(": fmu ")?;
    let (level, text) = rest.split_once(": ")?;
    ["error", "warning", "info"].contains(&level).then_some((process, level, text))
}

/// Which FMU variables the rig drives and reads, by name, and the values it sets at start.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FmuMapping {
    /// Real inputs (causality input), in the order of the plant's inputs.
    pub inputs: Vec<String>,
    /// Real outputs (causality output), in the order of the plant's outputs.
    pub outputs: Vec<String>,
    /// Start values set before initialisation: real parameters or inputs, by name.
    pub set: Vec<(String, f64)>,
}

/// What is wrong with an FMU or its mapping; each names the file.
#[derive(Debug, Clone, PartialEq)]
pub enum FmuError {
    /// The file cannot be read, or is not a zip archive.
    Archive { file: PathBuf, why: String },
    /// modelDescription.xml is missing or does not parse.
    ModelDescription { file: PathBuf, why: String },
    /// The FMU is of an FMI version this importer does not take (1.0).
    Version { file: PathBuf, found: String },
    /// The FMU has no interface the rig steps: Co-Simulation (FMI 2.0, 3.0) or Model
    /// Exchange (FMI 3.0).
    NoCoSimulation { file: PathBuf },
    /// No binary for this platform, or one that does not load.
    Binary { file: PathBuf, why: String },
    /// A mapped name the FMU does not have.
    UnknownVariable { file: PathBuf, name: String, role: &'static str, known: Vec<String> },
    /// A mapped variable of the wrong causality or type.
    WrongVariable { file: PathBuf, name: String, role: &'static str, found: String },
    /// The FMU refused a call (instantiation, initialisation, a set or get).
    Call { file: PathBuf, call: &'static str, why: String },
}

impl std::fmt::Display for FmuError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Archive { file, why } => {
                write!(f, "{}: not an FMU archive: {why}", file.display())
            }
            Self::ModelDescription { file, why } => {
                write!(f, "{}: invalid modelDescription.xml: {why}", file.display())
            }
            Self::Version { file, found } => write!(
                f,
                "{}: FMI version {found}; this importer takes FMI 2.0 and 3.0 Co-Simulation",
                file.display()
            ),
            Self::NoCoSimulation { file } => write!(
                f,
                "{}: the FMU has neither Co-Simulation nor (FMI 3.0) Model Exchange",
                file.display()
            ),
            Self::Binary { file, why } => write!(f, "{}: {why}", file.display()),
            Self::UnknownVariable { file, name, role, known } => write!(
                f,
                "{}: the {role} '{name}' is not a variable of the FMU (its {role}s: {})",
                file.display(),
                if known.is_empty() { "none".to_string() } else { known.join(", ") }
            ),
            Self::WrongVariable { file, name, role, found } => {
                let a = if role.starts_with(['a', 'e', 'i', 'o', 'u']) { "an" } else { "a" };
                write!(
                    f,
                    "{}: '{name}' cannot be mapped as {a} {role}: it is {found}",
                    file.display()
                )
            }
            Self::Call { file, call, why } => write!(f, "{}: {call}: {why}", file.display()),
        }
    }
}

impl std::error::Error for FmuError {}

/// A variable of either version's modelDescription.xml, as the mapping sees it.
struct Var {
    name: String,
    vr: u32,
    /// FMI's word: input, output, parameter, local, ...
    causality: String,
    /// Its type: "Real" (FMI 2.0) or "Float64" (FMI 3.0) are what the rig maps.
    ty: &'static str,
    description: String,
    start: Option<f64>,
    /// Its unit, from the type it declares (both versions put units on types), or "".
    unit: String,
}

impl Var {
    fn is_real(&self) -> bool {
        matches!(self.ty, "Real" | "Float64")
    }

    fn signal(&self) -> Signal {
        Signal::new(&self.name, &self.unit, &self.description)
    }
}

fn vars2(md: &fmi::schema::fmi2::Fmi2ModelDescription) -> Vec<Var> {
    use fmi::schema::fmi2::SimpleTypeElement;
    let unit_of = |declared: &Option<String>| -> String {
        let types = md.type_definitions.as_ref().map(|t| t.types.as_slice()).unwrap_or(&[]);
        let t = types.iter().find(|t| Some(&t.name) == declared.as_ref());
        match t.map(|t| &t.elem) {
            Some(SimpleTypeElement::Real(r)) => r.unit.clone().unwrap_or_default(),
            _ => String::new(),
        }
    };
    md.get_model_variables()
        .map(|v| {
            let unit = match &v.elem {
                ScalarVariableElement::Real(r) => unit_of(&r.declared_type),
                _ => String::new(),
            };
            let (ty, start) = match &v.elem {
                ScalarVariableElement::Real(r) => ("Real", r.start),
                ScalarVariableElement::Integer(_) => ("Integer", None),
                ScalarVariableElement::Boolean(_) => ("Boolean", None),
                ScalarVariableElement::String => ("String", None),
                ScalarVariableElement::Enumeration => ("Enumeration", None),
            };
            Var {
                name: v.name.clone(),
                vr: v.value_reference,
                causality: v.causality.to_string(),
                ty,
                description: v.description.clone().unwrap_or_default(),
                start,
                unit,
            }
        })
        .collect()
}

fn vars3(md: &fmi::schema::fmi3::Fmi3ModelDescription) -> Vec<Var> {
    use fmi::schema::fmi3::TypeDefinition;
    let unit_of = |declared: &Option<String>| -> String {
        let types = md.type_definitions.as_ref().map(|t| t.type_definitions.as_slice());
        let unit = types.unwrap_or(&[]).iter().find_map(|t| match t {
            TypeDefinition::Float64(f) if Some(&f.name) == declared.as_ref() => f.unit.clone(),
            _ => None,
        });
        unit.unwrap_or_default()
    };
    let all = &md.model_variables;
    all.variables
        .iter()
        .zip(all.iter_abstract())
        .map(|(v, a)| {
            let (ty, start) = match v {
                Variable::Float64(f) => ("Float64", f.start().and_then(|s| s.first().copied())),
                Variable::Float32(_) => ("Float32", None),
                Variable::Boolean(_) => ("Boolean", None),
                Variable::String(_) => ("String", None),
                Variable::Binary(_) => ("Binary", None),
                Variable::Clock(_) => ("Clock", None),
                _ => ("integer", None),
            };
            Var {
                name: a.name().to_string(),
                vr: a.value_reference(),
                causality: a.causality().to_string(),
                ty,
                description: a.description().unwrap_or_default().to_string(),
                start,
                unit: match v {
                    Variable::Float64(f) => unit_of(&f.declared_type),
                    _ => String::new(),
                },
            }
        })
        .collect()
}

/// The instance of either version, with the unpacked FMU (its binary and resources) it runs
/// from, held for as long as the instance lives. One per plant, made once: the sizes of the two
/// are of no account.
#[allow(clippy::large_enum_variant)]
enum Instance {
    V2 { inst: fmi::fmi2::instance::InstanceCS, _import: Fmi2Import },
    V3 { inst: fmi::fmi3::instance::InstanceCS, _import: Fmi3Import },
    V3Me { inst: fmi::fmi3::instance::InstanceME, _import: Fmi3Import, rk4: Rk4 },
}

/// Which interface of the FMU the rig steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

/// The rig's integrator of a Model Exchange FMU: classical RK4 over `n_sub` equal sub-steps
/// of a period, the inputs held; each stage sets the time and the states and reads the
/// derivatives, and each completed sub-step is reported to the FMU (fmi3CompletedIntegratorStep),
/// an event it asks for handled at once (event iteration, then back to continuous time). Its
/// buffers are made at initialisation: a step allocates nothing.
struct Rk4 {
    n_sub: u64,
    x: Vec<f64>,
    stage: Vec<f64>,
    k: [Vec<f64>; 4],
}

impl Rk4 {
    fn new(n_sub: u64) -> Self {
        Self { n_sub, x: Vec::new(), stage: Vec::new(), k: Default::default() }
    }

    /// Sizes the buffers for the FMU's states and reads them.
    fn start(&mut self, inst: &mut fmi::fmi3::instance::InstanceME) -> Result<(), String> {
        use fmi::fmi3::ModelExchange as _;
        let n = inst
            .get_number_of_continuous_states()
            .map_err(|e| format!("fmi3GetNumberOfContinuousStates: {e}"))?;
        self.x = vec![0.0; n];
        self.stage = vec![0.0; n];
        self.k = std::array::from_fn(|_| vec![0.0; n]);
        inst.get_continuous_states(&mut self.x)
            .map(drop)
            .map_err(|e| format!("fmi3GetContinuousStates: {e}"))
    }

    /// Derivatives at `(t, x)` into `dx`.
    fn f(
        inst: &mut fmi::fmi3::instance::InstanceME,
        t: f64,
        x: &[f64],
        dx: &mut [f64],
    ) -> Result<(), String> {
        use fmi::fmi3::ModelExchange as _;
        inst.set_time(t).map_err(|e| format!("fmi3SetTime: {e}"))?;
        inst.set_continuous_states(x).map_err(|e| format!("fmi3SetContinuousStates: {e}"))?;
        inst.get_continuous_state_derivatives(dx)
            .map(drop)
            .map_err(|e| format!("fmi3GetContinuousStateDerivatives: {e}"))
    }

    /// One period of `dt` from `t`.
    fn period(
        &mut self,
        inst: &mut fmi::fmi3::instance::InstanceME,
        t: f64,
        dt: f64,
    ) -> Result<(), String> {
        use fmi::fmi3::ModelExchange as _;
        let h = dt / self.n_sub as f64;
        let [k1, k2, k3, k4] = &mut self.k;
        for j in 0..self.n_sub {
            let t0 = t + j as f64 * h;
            Self::f(inst, t0, &self.x, k1)?;
            for (s, (x, d)) in self.stage.iter_mut().zip(self.x.iter().zip(k1.iter())) {
                *s = x + 0.5 * h * d;
            }
            Self::f(inst, t0 + 0.5 * h, &self.stage, k2)?;
            for (s, (x, d)) in self.stage.iter_mut().zip(self.x.iter().zip(k2.iter())) {
                *s = x + 0.5 * h * d;
            }
            Self::f(inst, t0 + 0.5 * h, &self.stage, k3)?;
            for (s, (x, d)) in self.stage.iter_mut().zip(self.x.iter().zip(k3.iter())) {
                *s = x + h * d;
            }
            Self::f(inst, t0 + h, &self.stage, k4)?;
            for (i, x) in self.x.iter_mut().enumerate() {
                *x += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            inst.set_time(t0 + h).map_err(|e| format!("fmi3SetTime: {e}"))?;
            inst.set_continuous_states(&self.x)
                .map_err(|e| format!("fmi3SetContinuousStates: {e}"))?;
            let (mut event, mut terminate) = (false, false);
            inst.completed_integrator_step(true, &mut event, &mut terminate)
                .map_err(|e| format!("fmi3CompletedIntegratorStep: {e}"))?;
            if terminate {
                return Err("the FMU asks to terminate the simulation".into());
            }
            if event {
                use fmi::fmi3::Common as _;
                inst.enter_event_mode().map_err(|e| format!("fmi3EnterEventMode: {e}"))?;
                settle(inst)?;
                inst.get_continuous_states(&mut self.x)
                    .map_err(|e| format!("fmi3GetContinuousStates: {e}"))?;
            }
        }
        Ok(())
    }
}

/// Event iteration of a Model Exchange FMU in event mode, then continuous-time mode.
fn settle(inst: &mut fmi::fmi3::instance::InstanceME) -> Result<(), String> {
    use fmi::fmi3::{Common as _, ModelExchange as _};
    let mut flags = fmi::EventFlags::default();
    for _ in 0..100 {
        inst.update_discrete_states(&mut flags)
            .map_err(|e| format!("fmi3UpdateDiscreteStates: {e}"))?;
        if flags.terminate_simulation {
            return Err("the FMU asks to terminate the simulation".into());
        }
        if !flags.discrete_states_need_update {
            return inst
                .enter_continuous_time_mode()
                .map(drop)
                .map_err(|e| format!("fmi3EnterContinuousTimeMode: {e}"));
        }
    }
    Err("fmi3UpdateDiscreteStates: no fixed point after 100 event iterations".into())
}

/// FMI 3.0 initialisation at t = 0 with the start values `v` of `vr`, either interface.
fn init3<I: fmi::fmi3::Common + fmi::fmi3::GetSet>(
    inst: &mut I,
    vr: &[u32],
    v: &[f64],
) -> Result<(), (&'static str, String)> {
    let e = |call| move |e: fmi::fmi3::Fmi3Error| (call, e.to_string());
    inst.enter_initialization_mode(None, 0.0, None).map_err(e("fmi3EnterInitializationMode"))?;
    if !vr.is_empty() {
        inst.set_float64(vr, v).map_err(e("fmi3SetFloat64"))?;
    }
    inst.exit_initialization_mode().map_err(e("fmi3ExitInitializationMode"))?;
    Ok(())
}

impl Instance {
    /// Initialisation at t = 0 with the start values `set`.
    fn initialise(&mut self, set: &[(u32, f64)]) -> Result<(), (&'static str, String)> {
        let (vr, v): (Vec<u32>, Vec<f64>) = set.iter().copied().unzip();
        match self {
            Self::V2 { inst, .. } => {
                use fmi::fmi2::instance::Common as _;
                let e = |call| move |e: fmi::fmi2::Fmi2Error| (call, e.to_string());
                inst.setup_experiment(None, 0.0, None).map_err(e("fmi2SetupExperiment"))?;
                inst.enter_initialization_mode().map_err(e("fmi2EnterInitializationMode"))?;
                if !vr.is_empty() {
                    inst.set_real(&vr, &v).map_err(e("fmi2SetReal"))?;
                }
                inst.exit_initialization_mode().map_err(e("fmi2ExitInitializationMode"))?;
            }
            Self::V3 { inst, .. } => init3(inst, &vr, &v)?,
            Self::V3Me { inst, rk4, .. } => {
                init3(inst, &vr, &v)?;
                settle(inst).map_err(|why| ("initialisation's event iteration", why))?;
                rk4.start(inst).map_err(|why| ("reading the states", why))?;
            }
        }
        Ok(())
    }

    fn set(&mut self, vr: &[u32], v: &[f64]) -> Result<(), String> {
        match self {
            Self::V2 { inst, .. } => {
                use fmi::fmi2::instance::Common as _;
                inst.set_real(vr, v).map(drop).map_err(|e| format!("fmi2SetReal: {e}"))
            }
            Self::V3 { inst, .. } => {
                use fmi::fmi3::GetSet as _;
                inst.set_float64(vr, v).map(drop).map_err(|e| format!("fmi3SetFloat64: {e}"))
            }
            Self::V3Me { inst, .. } => {
                use fmi::fmi3::GetSet as _;
                inst.set_float64(vr, v).map(drop).map_err(|e| format!("fmi3SetFloat64: {e}"))
            }
        }
    }

    fn get(&mut self, vr: &[u32], out: &mut [f64]) -> Result<(), String> {
        match self {
            Self::V2 { inst, .. } => {
                use fmi::fmi2::instance::Common as _;
                inst.get_real(vr, out).map(drop).map_err(|e| format!("fmi2GetReal: {e}"))
            }
            Self::V3 { inst, .. } => {
                use fmi::fmi3::GetSet as _;
                inst.get_float64(vr, out).map(drop).map_err(|e| format!("fmi3GetFloat64: {e}"))
            }
            Self::V3Me { inst, .. } => {
                use fmi::fmi3::GetSet as _;
                inst.get_float64(vr, out).map(drop).map_err(|e| format!("fmi3GetFloat64: {e}"))
            }
        }
    }

    fn step(&mut self, t: f64, dt: f64) -> Result<(), String> {
        match self {
            Self::V2 { inst, .. } => {
                use fmi::fmi2::instance::CoSimulation as _;
                inst.do_step(t, dt, true).map(drop).map_err(|e| format!("fmi2DoStep: {e}"))
            }
            Self::V3 { inst, .. } => {
                use fmi::fmi3::CoSimulation as _;
                let (mut event, mut terminate, mut early, mut last) = (false, false, false, t);
                inst.do_step(t, dt, true, &mut event, &mut terminate, &mut early, &mut last)
                    .map_err(|e| format!("fmi3DoStep: {e}"))?;
                if terminate {
                    return Err("fmi3DoStep: the FMU asks to terminate the simulation".into());
                }
                if early {
                    return Err(format!("fmi3DoStep: the step ended early, at t = {last} s"));
                }
                Ok(())
            }
            Self::V3Me { inst, rk4, .. } => rk4.period(inst, t, dt),
        }
    }

    fn reset(&mut self) -> bool {
        match self {
            Self::V2 { inst, .. } => {
                use fmi::fmi2::instance::Common as _;
                inst.reset().is_ok()
            }
            Self::V3 { inst, .. } => {
                use fmi::fmi3::Common as _;
                inst.reset().is_ok()
            }
            Self::V3Me { inst, .. } => {
                use fmi::fmi3::Common as _;
                inst.reset().is_ok()
            }
        }
    }
}

/// A Co-Simulation FMU as a plant.
pub struct FmuPlant {
    file: PathBuf,
    inst: Instance,
    /// The FMI version of the FMU's modelDescription.xml.
    version: String,
    /// The mapping, resolved.
    m: Mapped,
    dt: f64,
    /// Periods stepped.
    k: u64,
    /// The outputs at the current time, read after each step (`read` takes `&self`).
    y: Vec<f64>,
}

/// The unpacked FMU of either version.
#[allow(clippy::large_enum_variant)]
enum Import {
    V2(Fmi2Import),
    V3(Fmi3Import),
}

/// The FMU at `file` unpacked: the import, its variables and its FMI version, once it is known
/// to be a zip with a modelDescription.xml of FMI 2.0 or 3.0, with Co-Simulation and a binary
/// for this platform.
fn unpack(file: &Path) -> Result<(Import, Vec<Var>, String, Interface), FmuError> {
    let path = file.to_path_buf();
    let archive = |why: String| FmuError::Archive { file: path.clone(), why };
    let unpack = |e: fmi::Error| match e {
        fmi::Error::Io(e) => archive(e.to_string()),
        fmi::Error::Zip(e) => archive(e.to_string()),
        e => FmuError::ModelDescription { file: path.clone(), why: e.to_string() },
    };
    let head = fmi::import::peek_descr_path(file).map_err(unpack)?;
    let version = head.fmi_version.clone();
    let import = if version.starts_with("2.") {
        Import::V2(fmi::import::from_path(file).map_err(unpack)?)
    } else if version.starts_with("3.") {
        Import::V3(fmi::import::from_path(file).map_err(unpack)?)
    } else {
        return Err(FmuError::Version { file: path, found: version });
    };
    // Co-Simulation where the FMU has it; FMI 3.0 Model Exchange otherwise.
    let (vars, id, lib, dir, interface) = match &import {
        Import::V2(i) => {
            let md = i.model_description();
            let id = md.co_simulation.as_ref().map(|c| c.model_identifier.clone());
            let lib = id.as_ref().map(|id| i.shared_lib_path(id));
            (vars2(md), id, lib, i.archive_path(), Interface::CoSimulation)
        }
        Import::V3(i) => {
            let md = i.model_description();
            let cs = md.co_simulation.as_ref().map(|c| c.model_identifier.clone());
            let me = md.model_exchange.as_ref().map(|c| c.model_identifier.clone());
            let interface =
                if cs.is_some() { Interface::CoSimulation } else { Interface::ModelExchange };
            let id = cs.or(me);
            let lib = id.as_ref().map(|id| i.shared_lib_path(id));
            (vars3(md), id, lib, i.archive_path(), interface)
        }
    };
    if id.is_none() {
        return Err(FmuError::NoCoSimulation { file: path });
    }
    let lib = lib
        .unwrap_or_else(|| Ok(PathBuf::new()))
        .map_err(|e| FmuError::Binary { file: path.clone(), why: e.to_string() })?;
    if !dir.join(&lib).is_file() {
        return Err(FmuError::Binary {
            file: path,
            why: format!("no binary for this platform ({} is not in the archive)", lib.display()),
        });
    }
    Ok((import, vars, version, interface))
}

/// A mapping resolved against an FMU's variables: the plant's signals and the value
/// references behind them.
struct Mapped {
    inputs: Vec<Signal>,
    outputs: Vec<Signal>,
    in_vr: Vec<u32>,
    out_vr: Vec<u32>,
    set: Vec<(u32, f64)>,
    params: Vec<(Signal, f64)>,
}

/// Each mapped name found among `vars` with a causality its role allows and a real type, or
/// the error naming `path`, the name and what the FMU has instead.
fn map(vars: &[Var], mapping: &FmuMapping, path: &Path) -> Result<Mapped, FmuError> {
    let find = |name: &str, role: &'static str, want: &[&str]| {
        let v = vars.iter().find(|v| v.name == name).ok_or_else(|| FmuError::UnknownVariable {
            file: path.to_path_buf(),
            name: name.into(),
            role,
            known: vars
                .iter()
                .filter(|v| v.is_real() && want.contains(&v.causality.as_str()))
                .map(|v| v.name.clone())
                .collect(),
        })?;
        if !v.is_real() || !want.contains(&v.causality.as_str()) {
            return Err(FmuError::WrongVariable {
                file: path.to_path_buf(),
                name: name.into(),
                role,
                found: format!("a {} of causality {}", v.ty, v.causality),
            });
        }
        Ok(v)
    };
    let mut m = Mapped {
        inputs: Vec::new(),
        outputs: Vec::new(),
        in_vr: Vec::new(),
        out_vr: Vec::new(),
        set: Vec::new(),
        params: Vec::new(),
    };
    for n in &mapping.inputs {
        let v = find(n, "input", &["input"])?;
        m.inputs.push(v.signal());
        m.in_vr.push(v.vr);
    }
    for n in &mapping.outputs {
        let v = find(n, "output", &["output"])?;
        m.outputs.push(v.signal());
        m.out_vr.push(v.vr);
    }
    for (n, value) in &mapping.set {
        let v = find(n, "parameter", &["parameter", "input"])?;
        m.set.push((v.vr, *value));
    }
    m.params = vars
        .iter()
        .filter(|v| v.is_real() && v.causality == "parameter")
        .filter_map(|v| {
            let given = mapping.set.iter().find(|(n, _)| *n == v.name).map(|(_, x)| *x);
            given.or(v.start).map(|x| (v.signal(), x))
        })
        .collect();
    Ok(m)
}

/// What an FMU offers the rig: its real inputs, outputs and parameters (with their start
/// values), read from its modelDescription.xml without instantiating it.
#[derive(Debug, Clone, PartialEq)]
pub struct Description {
    pub fmi_version: String,
    /// The interface the rig would step.
    pub interface: Interface,
    pub inputs: Vec<Signal>,
    pub outputs: Vec<Signal>,
    pub parameters: Vec<(Signal, Option<f64>)>,
}

/// The [`Description`] of the FMU at `file`, with every check of [`FmuPlant::load`] but the
/// mapping's.
pub fn describe(file: &Path) -> Result<Description, FmuError> {
    let (_, vars, fmi_version, interface) = unpack(file)?;
    let of = |c: &'static str| vars.iter().filter(move |v| v.is_real() && v.causality == c);
    Ok(Description {
        fmi_version,
        interface,
        inputs: of("input").map(Var::signal).collect(),
        outputs: of("output").map(Var::signal).collect(),
        parameters: of("parameter").map(|v| (v.signal(), v.start)).collect(),
    })
}

/// The mapped inputs and outputs of the FMU at `file`, with their units, once `mapping` is
/// checked against its modelDescription.xml exactly as [`FmuPlant::load`] checks it, but
/// without loading its binary: what a process that will not run the FMU (the monitor, before
/// it starts the plant) can know of it.
pub fn check(file: &Path, mapping: &FmuMapping) -> Result<(Vec<Signal>, Vec<Signal>), FmuError> {
    let (_, vars, ..) = unpack(file)?;
    let m = map(&vars, mapping, file)?;
    Ok((m.inputs, m.outputs))
}

impl FmuPlant {
    /// Loads the FMU at `file`, checks `mapping` against its modelDescription.xml,
    /// instantiates and initialises it at t = 0 for periods of `dt` seconds.
    pub fn load(file: &Path, mapping: &FmuMapping, dt: f64) -> Result<Self, FmuError> {
        Self::load_named(file, mapping, dt, "plant")
    }

    /// As [`FmuPlant::load`], the instance named `instance` (what its log messages name).
    pub fn load_named(
        file: &Path,
        mapping: &FmuMapping,
        dt: f64,
        instance: &str,
    ) -> Result<Self, FmuError> {
        let path = file.to_path_buf();
        let (import, vars, version, interface) = unpack(file)?;
        let m = map(&vars, mapping, &path)?;
        let not_instantiated = |e: fmi::Error| FmuError::Binary {
            file: path.clone(),
            why: format!("the FMU does not instantiate: {e}"),
        };
        // Debug logging on, every category: the FMU's messages reach forward_log's logger
        // (an FMU that cannot switch it on still runs).
        let inst = match import {
            Import::V2(i) => {
                use fmi::fmi2::instance::Common as _;
                let mut inst = i.instantiate_cs(instance, false, true).map_err(not_instantiated)?;
                let _ = inst.set_debug_logging(true, &[]);
                Instance::V2 { inst, _import: i }
            }
            Import::V3(i) if interface == Interface::ModelExchange => {
                use fmi::fmi3::{Common as _, Fmi3Model as _};
                let mut inst = i.instantiate_me(instance, false, true).map_err(not_instantiated)?;
                let _ = inst.set_debug_logging(true, &[]);
                let n_sub = (dt / DEFAULT_MAX_SUBSTEP - 1e-9).ceil().max(1.0) as u64;
                Instance::V3Me { inst, _import: i, rk4: Rk4::new(n_sub) }
            }
            Import::V3(i) => {
                use fmi::fmi3::{Common as _, Fmi3Model as _};
                let mut inst = i
                    .instantiate_cs(instance, false, true, false, false, &[])
                    .map_err(not_instantiated)?;
                let _ = inst.set_debug_logging(true, &[]);
                Instance::V3 { inst, _import: i }
            }
        };
        let y = vec![0.0; m.outputs.len()];
        let mut plant = Self { file: path, inst, version, m, dt, k: 0, y };
        plant.initialise()?;
        Ok(plant)
    }

    /// A Model Exchange FMU integrated with sub-steps of at most `max_substep` seconds
    /// (dt / ceil(dt / max_substep), as the native plant; the default is the native plant's
    /// 50 µs); a Co-Simulation FMU takes its own, and this changes nothing.
    pub fn with_max_substep(mut self, max_substep: f64) -> Self {
        if let Instance::V3Me { rk4, .. } = &mut self.inst {
            rk4.n_sub = (self.dt / max_substep - 1e-9).ceil().max(1.0) as u64;
        }
        self
    }

    /// The interface the rig steps.
    pub fn interface(&self) -> Interface {
        match self.inst {
            Instance::V3Me { .. } => Interface::ModelExchange,
            _ => Interface::CoSimulation,
        }
    }

    /// The FMU's file.
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// The FMI version its modelDescription.xml states ("2.0", "3.0").
    pub fn fmi_version(&self) -> &str {
        &self.version
    }

    /// Start values, initialisation at t = 0, and the outputs there.
    fn initialise(&mut self) -> Result<(), FmuError> {
        let call = |(call, why): (&'static str, String)| FmuError::Call {
            file: self.file.clone(),
            call,
            why,
        };
        self.inst.initialise(&self.m.set).map_err(call)?;
        self.k = 0;
        self.fetch().map_err(|e| FmuError::Call {
            file: self.file.clone(),
            call: "reading the outputs",
            why: e.why,
        })
    }

    fn fetch(&mut self) -> Result<(), StepError> {
        if self.m.out_vr.is_empty() {
            return Ok(());
        }
        self.inst.get(&self.m.out_vr, &mut self.y).map_err(|why| StepError { why })
    }
}

impl PlantSystem for FmuPlant {
    fn inputs(&self) -> &[Signal] {
        &self.m.inputs
    }

    fn outputs(&self) -> &[Signal] {
        &self.m.outputs
    }

    /// A Co-Simulation FMU keeps its states to itself.
    fn states(&self) -> &[Signal] {
        &[]
    }

    fn parameters(&self) -> Vec<(Signal, f64)> {
        self.m.params.clone()
    }

    fn period(&self) -> f64 {
        self.dt
    }

    fn time(&self) -> f64 {
        self.k as f64 * self.dt
    }

    fn read(&self, out: &mut [f64]) {
        out.copy_from_slice(&self.y);
    }

    fn step(&mut self, u: &[f64]) -> Result<(), StepError> {
        let t = self.time();
        let at = |why: String| StepError { why: format!("{why} (at t = {t} s)") };
        if !self.m.in_vr.is_empty() {
            self.inst.set(&self.m.in_vr, u).map_err(at)?;
        }
        self.inst.step(t, self.dt).map_err(at)?;
        self.k += 1;
        self.fetch()
    }

    fn reset(&mut self) {
        // The FMU's reset, then the same initialisation; an FMU that refuses stays where it
        // is, and its next step says so.
        if self.inst.reset() {
            let _ = self.initialise();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_lines_are_read_back_and_other_lines_are_not() {
        let l = "plant-proc: fmu warning: logStatusWarning: the step was short";
        assert_eq!(
            fmu_log_line(l),
            Some(("plant-proc", "warning", "logStatusWarning: the step was short"))
        );
        assert_eq!(fmu_log_line("plant-proc: error: no such file"), None);
        assert_eq!(fmu_log_line("ctrl-proc: fmu debug: x"), None, "only the levels written");
    }
}
