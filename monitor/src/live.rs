//! Live control messages from the command line (`monitor set-delay`, `monitor fault`).

use plant_proc::cli::flag_error;
use rig_vocab::{DelayProfile, FaultSpec, Placement, RigError};
use shm_schema::wire::{delay_message, fault_message};
use shm_schema::{control, RigControl};

pub fn delay(spec: &str, at: &str) -> Result<RigControl, RigError> {
    let p = Placement::parse(at).ok_or_else(|| {
        RigError::usage(format!("--at '{at}': expected plant, measurement or command"))
    })?;
    let d = DelayProfile::parse(spec).map_err(|e| flag_error("delay", e))?;
    Ok(delay_message(p, d))
}

/// `KIND[:CHANNEL][:VALUE][+DURATION]`: the scheduled syntax without the start, which is
/// "when the plant sees it". Its channel is resolved by `outputs`, given the spec as read
/// (the running plant's output names, which only the rig knows).
pub fn fault(
    spec: &str,
    outputs: impl FnOnce() -> Result<Vec<String>, RigError>,
) -> Result<RigControl, RigError> {
    if spec == "clear" {
        return Ok(RigControl::bare(control::CLEAR_FAULTS));
    }
    if spec.contains('@') {
        return Err(RigError::usage(format!(
            "--spec '{spec}': a live fault starts now; drop the @START"
        )));
    }
    let scheduled = match spec.split_once('+') {
        Some((what, dur)) => format!("{what}@0+{dur}"),
        None => format!("{spec}@0"),
    };
    let f = FaultSpec::parse(&scheduled).map_err(|e| flag_error("spec", e))?;
    let names = outputs()?;
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let f = f.resolve(&names).map_err(|e| flag_error("spec", e))?;
    Ok(fault_message(&f))
}
