//! Live control messages from the command line (`monitor set-delay`, `monitor fault`).

use plant_proc::cli::flag_error;
use rig_vocab::{DelayProfile, Fault, Placement, RigError};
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
/// "when the plant sees it".
pub fn fault(spec: &str) -> Result<RigControl, RigError> {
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
    let f = Fault::parse(&scheduled).map_err(|e| flag_error("spec", e))?;
    Ok(fault_message(&f))
}
