//! Every physical parameter of the EPS model, with its unit and its source.
//!
//! Names follow the paper's symbols with underscores (`J_c`, `K_m`, `d_cc`, ...), in files and
//! on the command line alike. Two presets: `paper` (Table 1 exactly as printed) and `realistic`
//! (Table 1 with `J_c = 0.04`). Values the paper uses without giving them are the same in both
//! presets and are documented, with their source, in `docs/model.md`.

use rig_vocab::RigError;
use serde::Serialize;
use std::path::Path;

/// Where a parameter value comes from, printed by `plant-proc params` and in docs/model.md.
const T1: &str = "Table 1";
const PH: &str = "Parmar & Hung 2004 (a public range)";
const AS: &str = "assumed (no public figure; see docs/model.md)";

macro_rules! parameters {
    ($( $(#[doc = $doc:expr])* $name:ident : $unit:expr, $src:expr, paper = $paper:expr, realistic = $real:expr ;)*) => {
        /// The effective parameter set of one run. Field names are the paper's symbols.
        #[allow(non_snake_case)]
        #[derive(Debug, Clone, PartialEq, Serialize)]
        pub struct Params {
            $( $(#[doc = $doc])* pub $name: f64, )*
        }

        /// Name, unit, source and one-line meaning of every parameter, in declaration order.
        pub const SPECS: &[ParamSpec] = &[
            $( ParamSpec { name: stringify!($name), unit: $unit, source: $src, doc: concat!($($doc),*) }, )*
        ];

        impl Params {
            fn preset_values(preset: Preset) -> Self {
                match preset {
                    Preset::Paper => Self { $( $name: $paper, )* },
                    Preset::Realistic => Self { $( $name: $real, )* },
                }
            }

            /// The value of the parameter called `name`, if there is one.
            pub fn get(&self, name: &str) -> Option<f64> {
                match name {
                    $( stringify!($name) => Some(self.$name), )*
                    _ => None,
                }
            }

            fn slot(&mut self, name: &str) -> Option<&mut f64> {
                match name {
                    $( stringify!($name) => Some(&mut self.$name), )*
                    _ => None,
                }
            }
        }
    };
}

parameters! {
    /// Front cornering stiffness.
    C_f: "N/rad", T1, paper = 126_000.0, realistic = 126_000.0;
    /// Rear cornering stiffness.
    C_r: "N/rad", T1, paper = 126_000.0, realistic = 126_000.0;
    /// Motor gear ratio (motor shaft to pinion).
    G_g: "-", T1, paper = 16.5, realistic = 16.5;
    /// Steering system ratio (hand wheel angle to front wheel angle).
    G_sc: "-", T1, paper = 20.0, realistic = 20.0;
    /// Vehicle yaw moment of inertia.
    I_z: "kg·m²", T1, paper = 4240.0, realistic = 4240.0;
    /// Steering column moment of inertia. Table 1 prints 11.4, almost surely a typo
    /// (column mode near 0.5 Hz); the realistic preset uses 0.04.
    J_c: "kg·m²", "Table 1 (paper); Parmar & Hung 2004 (realistic)", paper = 11.4, realistic = 0.04;
    /// Motor moment of inertia.
    J_m: "kg·m²", T1, paper = 0.0005, realistic = 0.0005;
    /// Motor torque constant.
    K_a: "N·m/A", T1, paper = 0.05, realistic = 0.05;
    /// Torsion bar (steering column) stiffness; Table 1 prints the unit as N·m.
    K_c: "N·m/rad", T1, paper = 114.6, realistic = 114.6;
    /// Motor-to-pinion torsional stiffness.
    K_m: "N·m/rad", T1, paper = 125.0, realistic = 125.0;
    /// Distance from the centre of gravity to the front axle.
    l_f: "m", T1, paper = 1.0, realistic = 1.0;
    /// Distance from the centre of gravity to the rear axle.
    l_r: "m", T1, paper = 1.8, realistic = 1.8;
    /// Vehicle mass.
    M: "kg", T1, paper = 1814.0, realistic = 1814.0;
    /// Rack and wheel assembly mass.
    M_r: "kg", T1, paper = 32.0, realistic = 32.0;
    /// Pinion radius.
    r_p: "m", T1, paper = 0.007, realistic = 0.007;
    /// Caster (pneumatic plus mechanical) trail.
    T_p: "m", T1, paper = 0.033, realistic = 0.033;
    /// Vehicle speed.
    V: "m/s", "section 4 (13.9 m/s)", paper = 13.9, realistic = 13.9;
    /// Steering column viscous damping.
    B_c: "N·m·s/rad", PH, paper = 0.36, realistic = 0.36;
    /// Motor viscous damping.
    B_m: "N·m·s/rad", PH, paper = 0.0033, realistic = 0.0033;
    /// Rack viscous damping.
    B_r: "N·s/m", PH, paper = 3820.0, realistic = 3820.0;
    /// Rack centring (tyre and linkage) stiffness.
    K_t: "N/m", PH, paper = 50_000.0, realistic = 50_000.0;
    /// Coulomb friction level of the steering column.
    d_cc: "N·m", AS, paper = 0.2, realistic = 0.2;
    /// Coulomb friction level of the motor shaft.
    d_cm: "N·m", AS, paper = 0.02, realistic = 0.02;
    /// Coulomb friction level of the rack.
    d_cr: "N", AS, paper = 200.0, realistic = 200.0;
    /// Smoothing speed of the column friction: sign(w) is replaced by w / sqrt(w² + w_s²).
    w_s_c: "rad/s", AS, paper = 0.1, realistic = 0.1;
    /// Smoothing speed of the motor-shaft friction, G_g·w_s_c so that one premise (omega_c)
    /// describes all three frictions (section 3.1).
    w_s_m: "rad/s", AS, paper = 1.65, realistic = 1.65;
    /// Smoothing speed of the rack friction, r_p·w_s_c.
    v_s_r: "m/s", AS, paper = 0.0007, realistic = 0.0007;
    /// Where the front steer angle comes from: 0 is the paper's delta_f = theta_c / G_sc (after
    /// (13)); 1 is delta_f = x_r / (r_p G_sc), the wheels following the rack. With the paper's
    /// choice and J_c = 0.04 the undamped model flutters (docs/model.md); values in between blend.
    delta_f_rack: "-", "docs/model.md (model choice)", paper = 0.0, realistic = 1.0;
    /// Constant transmission delay of the motor-rack coupling and the torque sensor, eqs. (3),
    /// (5), (7); the paper gives no value. Also the default upper bound of a delay profile.
    tau: "s", AS, paper = 0.0, realistic = 0.0;
    /// Bound on the delay rate dtau/dt used by the LMI design (section 3.1 requires eps < 1).
    eps: "-", AS, paper = 0.5, realistic = 0.5;
    /// Lower end of the fuzzy premise range of omega_c (section 3.1; the paper gives no
    /// value). The design requires the certified ellipsoid to stay inside it
    /// (docs/controller.md, "Premise range"): the io designs' ellipsoids reach about 62 rad/s,
    /// so the range is ±80 rad/s (with ±6 rad/s no io design is feasible).
    omega_c_min: "rad/s", AS, paper = -80.0, realistic = -80.0;
    /// Upper end of the fuzzy premise range of omega_c (section 3.1).
    omega_c_max: "rad/s", AS, paper = 80.0, realistic = 80.0;
    /// Standard deviation of the white noise on the measured T_sen (applied only when enabled).
    sigma_sen: "N·m", AS, paper = 0.05, realistic = 0.05;
    /// Standard deviation of the road disturbance force on the rack (applied only when enabled).
    sigma_road: "N", AS, paper = 100.0, realistic = 100.0;
    /// Corner frequency of the first-order (Gauss-Markov) road disturbance.
    f_road: "Hz", AS, paper = 5.0, realistic = 5.0;
}

/// Metadata of one parameter.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ParamSpec {
    pub name: &'static str,
    pub unit: &'static str,
    pub source: &'static str,
    pub doc: &'static str,
}

/// The named parameter sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// Table 1 exactly as printed (J_c = 11.4 kg·m²).
    Paper,
    /// Table 1 with J_c = 0.04 kg·m², the usual column inertia.
    Realistic,
}

impl Preset {
    pub const NAMES: &'static [&'static str] = &["paper", "realistic"];

    pub fn from_name(name: &str) -> Result<Self, RigError> {
        match name {
            "paper" => Ok(Self::Paper),
            "realistic" => Ok(Self::Realistic),
            other => Err(RigError::usage(format!(
                "unknown preset '{other}' (expected one of: {})",
                Self::NAMES.join(", ")
            ))),
        }
    }
}

impl Params {
    /// The preset's values, already validated.
    pub fn preset(preset: Preset) -> Self {
        Self::preset_values(preset)
    }

    /// Sets one parameter by name; `origin` names where the assignment came from in errors.
    pub fn set(&mut self, name: &str, value: f64, origin: &str) -> Result<(), RigError> {
        let slot = self
            .slot(name)
            .ok_or_else(|| RigError::usage(format!("{origin}: unknown parameter '{name}'")))?;
        if !value.is_finite() {
            return Err(RigError::usage(format!(
                "{origin}: parameter '{name}' must be a finite number, got {value}"
            )));
        }
        *slot = value;
        Ok(())
    }

    /// Applies `NAME=VALUE` as given to `--set`.
    pub fn set_assignment(&mut self, assignment: &str) -> Result<(), RigError> {
        let (name, value) = assignment
            .split_once('=')
            .ok_or_else(|| RigError::usage(format!("--set '{assignment}': expected NAME=VALUE")))?;
        let name = name.trim();
        let value: f64 = value.trim().parse().map_err(|_| {
            RigError::usage(format!("--set {name}: '{}' is not a number", value.trim()))
        })?;
        self.set(name, value, "--set")
    }

    /// Applies a TOML file of `NAME = VALUE` lines (a flat table of numbers).
    pub fn apply_toml_file(&mut self, path: &Path) -> Result<(), RigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| RigError::usage(format!("{}: cannot read: {e}", path.display())))?;
        self.apply_toml_str(&text, &path.display().to_string())
    }

    /// Applies TOML text; `origin` (usually the file name) prefixes every error.
    pub fn apply_toml_str(&mut self, text: &str, origin: &str) -> Result<(), RigError> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            RigError::usage(format!("{origin}: malformed TOML: {}", e.message()))
        })?;
        for (name, value) in &table {
            let v = match value {
                toml::Value::Float(f) => *f,
                toml::Value::Integer(i) => *i as f64,
                other => {
                    return Err(RigError::usage(format!(
                        "{origin}: parameter '{name}' must be a number, got {}",
                        other.type_str()
                    )))
                }
            };
            self.set(name, v, origin)?;
        }
        Ok(())
    }

    /// Builds the effective set: preset, then the file, then each `--set`, then validation.
    pub fn resolve(preset: &str, config: Option<&Path>, sets: &[String]) -> Result<Self, RigError> {
        let mut p = Self::preset(Preset::from_name(preset)?);
        if let Some(path) = config {
            p.apply_toml_file(path)?;
        }
        for s in sets {
            p.set_assignment(s)?;
        }
        p.validate()?;
        Ok(p)
    }

    /// Rejects values for which the model is undefined or physically meaningless.
    pub fn validate(&self) -> Result<(), RigError> {
        let positive = [
            "J_c", "J_m", "M", "M_r", "I_z", "r_p", "G_g", "G_sc", "V", "w_s_c", "w_s_m", "v_s_r",
            "f_road",
        ];
        let non_negative = [
            "C_f",
            "C_r",
            "K_a",
            "K_c",
            "K_m",
            "K_t",
            "B_c",
            "B_m",
            "B_r",
            "d_cc",
            "d_cm",
            "d_cr",
            "tau",
            "eps",
            "sigma_sen",
            "sigma_road",
            "l_f",
            "l_r",
            "T_p",
        ];
        for spec in SPECS {
            let v = self.get(spec.name).unwrap_or(f64::NAN);
            if !v.is_finite() {
                return Err(RigError::usage(format!(
                    "parameter '{}' must be finite, got {v}",
                    spec.name
                )));
            }
        }
        for name in positive {
            let v = self.get(name).unwrap_or(f64::NAN);
            if v <= 0.0 {
                return Err(RigError::usage(format!(
                    "parameter '{name}' must be positive, got {v}"
                )));
            }
        }
        for name in non_negative {
            let v = self.get(name).unwrap_or(f64::NAN);
            if v < 0.0 {
                return Err(RigError::usage(format!(
                    "parameter '{name}' must not be negative, got {v}"
                )));
            }
        }
        if self.eps >= 1.0 {
            return Err(RigError::usage(format!(
                "parameter 'eps' must be below 1 (section 3.1), got {}",
                self.eps
            )));
        }
        if self.delta_f_rack > 1.0 {
            return Err(RigError::usage(format!(
                "parameter 'delta_f_rack' must lie in [0, 1], got {}",
                self.delta_f_rack
            )));
        }
        if self.omega_c_min >= self.omega_c_max {
            return Err(RigError::usage(format!(
                "parameter 'omega_c_min' ({}) must be below 'omega_c_max' ({})",
                self.omega_c_min, self.omega_c_max
            )));
        }
        Ok(())
    }

    /// Every parameter as (name, value, unit, source), in declaration order.
    pub fn table(&self) -> Vec<ParamRow> {
        SPECS
            .iter()
            .map(|s| ParamRow {
                name: s.name,
                value: self.get(s.name).unwrap_or(f64::NAN),
                unit: s.unit,
                source: s.source,
                meaning: s.doc.trim(),
            })
            .collect()
    }
}

/// One row of `plant-proc params`.
#[derive(Debug, Clone, Serialize)]
pub struct ParamRow {
    pub name: &'static str,
    pub value: f64,
    pub unit: &'static str,
    pub source: &'static str,
    pub meaning: &'static str,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_differ_only_in_j_c_and_steer_angle() {
        let p = Params::preset(Preset::Paper);
        let r = Params::preset(Preset::Realistic);
        p.validate().unwrap();
        r.validate().unwrap();
        for s in SPECS {
            if s.name != "J_c" && s.name != "delta_f_rack" {
                assert_eq!(p.get(s.name), r.get(s.name), "{}", s.name);
            }
        }
        assert_eq!(p.J_c, 11.4);
        assert_eq!(r.J_c, 0.04);
        assert_eq!((p.delta_f_rack, r.delta_f_rack), (0.0, 1.0));
    }

    /// The paper preset is Table 1 as printed (plus V of section 4), value for value.
    #[test]
    fn paper_preset_is_table_1() {
        let p = Params::preset(Preset::Paper);
        let table_1 = [
            ("C_f", 126_000.0),
            ("C_r", 126_000.0),
            ("G_g", 16.5),
            ("G_sc", 20.0),
            ("I_z", 4240.0),
            ("J_c", 11.4),
            ("J_m", 0.0005),
            ("K_a", 0.05),
            ("K_c", 114.6),
            ("K_m", 125.0),
            ("l_f", 1.0),
            ("l_r", 1.8),
            ("M", 1814.0),
            ("M_r", 32.0),
            ("r_p", 0.007),
            ("T_p", 0.033),
            ("V", 13.9),
        ];
        for (name, v) in table_1 {
            assert_eq!(p.get(name), Some(v), "{name}");
        }
    }

    #[test]
    fn overrides_apply_in_order_and_errors_name_the_item() {
        let mut p = Params::preset(Preset::Paper);
        p.apply_toml_str("J_c = 0.05\nK_t = 40000", "f.toml").unwrap();
        p.set_assignment("J_c=0.06").unwrap();
        assert_eq!(p.J_c, 0.06);
        assert_eq!(p.K_t, 40000.0);
        let e = p.apply_toml_str("J_x = 1.0", "f.toml").unwrap_err();
        assert!(e.msg.contains("f.toml") && e.msg.contains("J_x"), "{}", e.msg);
        let e = p.apply_toml_str("J_c = [", "f.toml").unwrap_err();
        assert!(e.msg.contains("malformed TOML"), "{}", e.msg);
        let e = p.set_assignment("M_r=nan").unwrap_err();
        assert!(e.msg.contains("M_r"), "{}", e.msg);
        let e = Params::resolve("paper", None, &["M_r=-1".into()]).unwrap_err();
        assert!(e.msg.contains("M_r") && e.msg.contains("positive"), "{}", e.msg);
        let e = Params::resolve("papr", None, &[]).unwrap_err();
        assert!(e.msg.contains("papr"), "{}", e.msg);
    }
}
