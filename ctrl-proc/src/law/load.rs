//! Building a law from a certificate or a gains file, for the simulator and the process.
//!
//! A gains file is TOML:
//!
//! ```toml
//! law = "pid"            # or "pdc"
//! kp = 0.5               # pid: assist-torque PID gains (docs/controller.md)
//! ki = 20.0
//! kd = 2e-4
//! kb = 3.0               # pid: boost gain at the vehicle speed V (A per N·m)
//! imax = 80.0            # both: current limit (A)
//! F1 = [0, 0, 0, 0, 0, 0, 0, 0]   # pdc: gains per rule (A per unit of state)
//! F2 = [0, 0, 0, 0, 0, 0, 0, 0]
//! ```

use super::{Boost, ControlLaw, Pdc, Pid, PidGains};
use eps_design::cert::Certificate;
use eps_design::fuzzy::{FuzzyModel, Membership};
use nalgebra::SMatrix;
use plant_proc::Params;
use rig_vocab::RigError;
use std::path::Path;

/// Loads the law of a certificate (always a PDC) or of a gains file.
pub fn load_law(
    cert: Option<&Path>,
    gains: Option<&Path>,
    p: &Params,
) -> Result<Box<dyn ControlLaw + Send>, RigError> {
    match (cert, gains) {
        (Some(c), None) => {
            let cert = Certificate::load(c)?;
            Ok(Box::new(Pdc::from_certificate(&cert, &c.display().to_string())?))
        }
        (None, Some(g)) => gains_file(g, p),
        _ => Err(RigError::usage("give exactly one of --cert FILE and --gains FILE")),
    }
}

/// Where in `text` a TOML error is: " at line L (`the line`)", or nothing without a span.
fn place(text: &str, e: &toml::de::Error) -> String {
    let Some(span) = e.span() else { return String::new() };
    let start = span.start.min(text.len());
    let line = text[..start].matches('\n').count() + 1;
    let content = text.lines().nth(line - 1).unwrap_or("").trim();
    format!(" at line {line} (`{content}`)")
}

fn gains_file(path: &Path, p: &Params) -> Result<Box<dyn ControlLaw + Send>, RigError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| RigError::usage(format!("{origin}: cannot read: {e}")))?;
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        RigError::usage(format!("{origin}: malformed TOML{}: {}", place(&text, &e), e.message()))
    })?;
    let num = |key: &str, default: Option<f64>| -> Result<f64, RigError> {
        match table.get(key) {
            Some(toml::Value::Float(f)) if f.is_finite() => Ok(*f),
            Some(toml::Value::Integer(i)) => Ok(*i as f64),
            Some(_) => {
                Err(RigError::usage(format!("{origin}: field '{key}' must be a finite number")))
            }
            None => default
                .ok_or_else(|| RigError::usage(format!("{origin}: field '{key}' is missing"))),
        }
    };
    let imax = num("imax", Some(rig_vocab::defaults::CURRENT_LIMIT_A))?;
    if imax <= 0.0 {
        return Err(RigError::usage(format!("{origin}: field 'imax' must be positive")));
    }
    let known = ["law", "kp", "ki", "kd", "kb", "imax", "F1", "F2"];
    if let Some(k) = table.keys().find(|k| !known.contains(&k.as_str())) {
        return Err(RigError::usage(format!("{origin}: unknown field '{k}'")));
    }
    match table.get("law").and_then(|v| v.as_str()) {
        Some("pid") => {
            let d = PidGains::default();
            let g = PidGains {
                kp: num("kp", Some(d.kp))?,
                ki: num("ki", Some(d.ki))?,
                kd: num("kd", Some(d.kd))?,
            };
            let kb = num("kb", Some(3.0))?;
            Ok(Box::new(Pid::new(p, Boost::with_gain_at(kb, p.V), g, imax)))
        }
        Some("pdc") => {
            let row = |key: &str| -> Result<SMatrix<f64, 1, 8>, RigError> {
                let arr = table.get(key).and_then(|v| v.as_array()).ok_or_else(|| {
                    RigError::usage(format!(
                        "{origin}: field '{key}' must be an array of 8 numbers"
                    ))
                })?;
                let vals: Vec<f64> = arr
                    .iter()
                    .map(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
                    .collect::<Option<_>>()
                    .filter(|v: &Vec<f64>| v.len() == 8 && v.iter().all(|x| x.is_finite()))
                    .ok_or_else(|| {
                        RigError::usage(format!(
                            "{origin}: field '{key}' must be an array of 8 finite numbers"
                        ))
                    })?;
                Ok(SMatrix::<f64, 1, 8>::from_row_slice(&vals))
            };
            Ok(Box::new(Pdc::new(
                [row("F1")?, row("F2")?],
                FuzzyModel::new(p),
                Membership::Sector,
                imax,
            )))
        }
        _ => Err(RigError::usage(format!("{origin}: field 'law' must be \"pid\" or \"pdc\""))),
    }
}
