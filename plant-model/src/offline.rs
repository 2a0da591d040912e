//! The offline simulator: the plant driven by an open-loop command, one row per period.

use crate::discrete::{Plant, Sample};
use crate::model::STATE_NAMES;
use crate::signals::CommandInput;
use crate::system::Eps;
use rig_vocab::RigError;
use std::io::Write;

/// CSV header of `plant-proc simulate`.
pub fn csv_header() -> String {
    let mut h = String::from("t");
    for n in STATE_NAMES {
        h.push(',');
        h.push_str(n);
    }
    h.push_str(",T_sen,T_d,I_m");
    h
}

/// Number of control periods in `duration` seconds at period `dt`.
pub fn periods(duration: f64, dt: f64) -> Result<u64, RigError> {
    if !(duration.is_finite() && duration > 0.0) {
        return Err(RigError::usage(format!(
            "--duration must be a positive number of seconds, got {duration}"
        )));
    }
    Ok((duration / dt).round() as u64)
}

/// Runs `n` periods, calling `each(sample, u)` for the initial sample and after every period;
/// `u` is the command applied over the period that starts at the sample. The run goes through
/// the plant interface ([`crate::system::run`] over [`Eps`]), as any plant's would.
pub fn run(plant: &mut Plant, u: &CommandInput, n: u64, mut each: impl FnMut(&Sample, f64)) {
    let params = plant.model().params().clone();
    let mut sys = Eps::new(plant.clone(), &params);
    let mut k = plant.sample().k;
    let result = crate::system::run(
        &mut sys,
        n,
        |t, _, out| out[0] = u.at(t),
        |t, y, inputs| {
            each(&Eps::sample_of(t, k, y), inputs[0]);
            k += 1;
        },
    );
    debug_assert!(result.is_ok(), "the native EPS never fails a step");
    *plant = sys.plant().clone();
}

/// Writes one CSV row in the order of [`csv_header`].
pub fn write_row(w: &mut impl Write, s: &Sample, u: f64) -> std::io::Result<()> {
    write!(w, "{}", s.t)?;
    for v in s.x.iter() {
        write!(w, ",{v}")?;
    }
    writeln!(w, ",{},{},{}", s.t_sen, s.t_d, u)
}
