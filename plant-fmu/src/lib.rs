//! A plant given as an FMU: an FMI 2.0 Co-Simulation FMU behind the rig's plant interface
//! ([`PlantSystem`]), its inputs, outputs and parameters mapped by name.
//!
//! The FMU steps once per control period (`fmi2DoStep` over [t_k, t_k + dt) with its inputs
//! held, the zero-order hold of the plant interface); the rig's sub-steps are the FMU's own
//! business in Co-Simulation. Everything that can be wrong with the FMU or the mapping is
//! found in [`FmuPlant::load`], before any process starts: an archive that is not a zip, a
//! modelDescription.xml that does not parse, an FMU without Co-Simulation or without a binary
//! for this platform, a mapped name that does not exist or has the wrong causality or type.

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::schema::fmi2::{Causality, ScalarVariable, ScalarVariableElement};
use fmi::traits::FmiImport;
use plant_model::system::{PlantSystem, Signal, StepError};
use std::path::{Path, PathBuf};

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
    /// The FMU is of another FMI version than this importer takes.
    Version { file: PathBuf, found: String },
    /// The FMU has no Co-Simulation interface.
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
                "{}: FMI version {found}; this importer takes FMI 2.0 Co-Simulation",
                file.display()
            ),
            Self::NoCoSimulation { file } => {
                write!(f, "{}: the FMU has no Co-Simulation interface", file.display())
            }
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

/// A Co-Simulation FMU as a plant.
pub struct FmuPlant {
    file: PathBuf,
    inst: InstanceCS,
    /// Holds the unpacked FMU (its binary and resources) for as long as the instance lives.
    _import: Fmi2Import,
    inputs: Vec<Signal>,
    outputs: Vec<Signal>,
    in_vr: Vec<u32>,
    out_vr: Vec<u32>,
    set: Vec<(u32, f64)>,
    params: Vec<(Signal, f64)>,
    dt: f64,
    /// Periods stepped.
    k: u64,
    /// The outputs at the current time, read after each step (`read` takes `&self`).
    y: Vec<f64>,
}

/// A variable's causality and type in words, for errors.
fn kind_of(v: &ScalarVariable) -> String {
    let ty = match v.elem {
        ScalarVariableElement::Real(_) => "Real",
        ScalarVariableElement::Integer(_) => "Integer",
        ScalarVariableElement::Boolean(_) => "Boolean",
        ScalarVariableElement::String => "String",
        ScalarVariableElement::Enumeration => "Enumeration",
    };
    format!("a {ty} of causality {}", v.causality)
}

fn is_real(v: &ScalarVariable) -> bool {
    matches!(v.elem, ScalarVariableElement::Real(_))
}

impl FmuPlant {
    /// Loads the FMU at `file`, checks `mapping` against its modelDescription.xml,
    /// instantiates and initialises it at t = 0 for periods of `dt` seconds.
    pub fn load(file: &Path, mapping: &FmuMapping, dt: f64) -> Result<Self, FmuError> {
        let path = file.to_path_buf();
        let archive = |why: String| FmuError::Archive { file: path.clone(), why };
        let head = fmi::import::peek_descr_path(file).map_err(|e| match e {
            fmi::Error::Io(e) => archive(e.to_string()),
            fmi::Error::Zip(e) => archive(e.to_string()),
            e => FmuError::ModelDescription { file: path.clone(), why: e.to_string() },
        })?;
        if !head.fmi_version.starts_with("2.") {
            return Err(FmuError::Version { file: path, found: head.fmi_version });
        }
        let import: Fmi2Import = fmi::import::from_path(file).map_err(|e| match e {
            fmi::Error::Io(e) => archive(e.to_string()),
            fmi::Error::Zip(e) => archive(e.to_string()),
            e => FmuError::ModelDescription { file: path.clone(), why: e.to_string() },
        })?;
        let md = import.model_description();
        let Some(cs) = md.co_simulation.as_ref() else {
            return Err(FmuError::NoCoSimulation { file: path });
        };
        let lib = import
            .shared_lib_path(&cs.model_identifier)
            .map_err(|e| FmuError::Binary { file: path.clone(), why: e.to_string() })?;
        if !import.archive_path().join(&lib).is_file() {
            return Err(FmuError::Binary {
                file: path,
                why: format!(
                    "no binary for this platform ({} is not in the archive)",
                    lib.display()
                ),
            });
        }
        let find = |name: &str, role: &'static str, want: &[Causality]| {
            let known = |c: &[Causality]| {
                md.get_model_variables()
                    .filter(|v| c.contains(&v.causality) && is_real(v))
                    .map(|v| v.name.clone())
                    .collect::<Vec<_>>()
            };
            let v = md.get_model_variables().find(|v| v.name == name).ok_or_else(|| {
                FmuError::UnknownVariable {
                    file: path.clone(),
                    name: name.into(),
                    role,
                    known: known(want),
                }
            })?;
            if !is_real(v) || !want.contains(&v.causality) {
                return Err(FmuError::WrongVariable {
                    file: path.clone(),
                    name: name.into(),
                    role,
                    found: kind_of(v),
                });
            }
            Ok(v)
        };
        let signal =
            |v: &ScalarVariable| Signal::new(&v.name, "", v.description.as_deref().unwrap_or(""));
        let mut inputs = Vec::new();
        let mut in_vr = Vec::new();
        for n in &mapping.inputs {
            let v = find(n, "input", &[Causality::Input])?;
            inputs.push(signal(v));
            in_vr.push(v.value_reference);
        }
        let mut outputs = Vec::new();
        let mut out_vr = Vec::new();
        for n in &mapping.outputs {
            let v = find(n, "output", &[Causality::Output])?;
            outputs.push(signal(v));
            out_vr.push(v.value_reference);
        }
        let mut set = Vec::new();
        for (n, value) in &mapping.set {
            let v = find(n, "parameter", &[Causality::Parameter, Causality::Input])?;
            set.push((v.value_reference, *value));
        }
        let params = md
            .get_model_variables()
            .filter(|v| v.causality == Causality::Parameter)
            .filter_map(|v| match &v.elem {
                ScalarVariableElement::Real(r) => {
                    let given = mapping.set.iter().find(|(n, _)| *n == v.name).map(|(_, x)| *x);
                    given.or(r.start).map(|x| (signal(v), x))
                }
                _ => None,
            })
            .collect();
        let inst = import.instantiate_cs("plant", false, true).map_err(|e| FmuError::Binary {
            file: path.clone(),
            why: format!("the FMU does not instantiate: {e}"),
        })?;
        let n_out = outputs.len();
        let mut plant = Self {
            file: path,
            inst,
            _import: import,
            inputs,
            outputs,
            in_vr,
            out_vr,
            set,
            params,
            dt,
            k: 0,
            y: vec![0.0; n_out],
        };
        plant.initialise()?;
        Ok(plant)
    }

    /// The FMU's name for errors.
    pub fn file(&self) -> &Path {
        &self.file
    }

    fn call(&self, call: &'static str, e: impl std::fmt::Display) -> FmuError {
        FmuError::Call { file: self.file.clone(), call, why: e.to_string() }
    }

    /// Start values, initialisation at t = 0, and the outputs there.
    fn initialise(&mut self) -> Result<(), FmuError> {
        self.inst
            .setup_experiment(None, 0.0, None)
            .map_err(|e| self.call("fmi2SetupExperiment", e))?;
        self.inst
            .enter_initialization_mode()
            .map_err(|e| self.call("fmi2EnterInitializationMode", e))?;
        let (vr, v): (Vec<u32>, Vec<f64>) = self.set.iter().copied().unzip();
        if !vr.is_empty() {
            self.inst.set_real(&vr, &v).map_err(|e| self.call("fmi2SetReal", e))?;
        }
        self.inst
            .exit_initialization_mode()
            .map_err(|e| self.call("fmi2ExitInitializationMode", e))?;
        self.k = 0;
        self.fetch().map_err(|e| self.call("fmi2GetReal", e.why))
    }

    fn fetch(&mut self) -> Result<(), StepError> {
        if self.out_vr.is_empty() {
            return Ok(());
        }
        self.inst
            .get_real(&self.out_vr, &mut self.y)
            .map(drop)
            .map_err(|e| StepError { why: format!("fmi2GetReal: {e}") })
    }
}

impl PlantSystem for FmuPlant {
    fn inputs(&self) -> &[Signal] {
        &self.inputs
    }

    fn outputs(&self) -> &[Signal] {
        &self.outputs
    }

    /// A Co-Simulation FMU keeps its states to itself.
    fn states(&self) -> &[Signal] {
        &[]
    }

    fn parameters(&self) -> Vec<(Signal, f64)> {
        self.params.clone()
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
        if !self.in_vr.is_empty() {
            self.inst
                .set_real(&self.in_vr, u)
                .map_err(|e| StepError { why: format!("fmi2SetReal at t = {t} s: {e}") })?;
        }
        self.inst
            .do_step(t, self.dt, true)
            .map_err(|e| StepError { why: format!("fmi2DoStep at t = {t} s: {e}") })?;
        self.k += 1;
        self.fetch()
    }

    fn reset(&mut self) {
        // fmi2Reset then the same initialisation; an FMU that refuses stays where it is, and
        // its next step says so.
        if self.inst.reset().is_ok() {
            let _ = self.initialise();
        }
    }
}
