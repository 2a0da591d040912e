//! The offline simulator: the plant driven by an open-loop command, one row per period.

use crate::discrete::{Plant, Sample};
use crate::model::STATE_NAMES;
use crate::signals::CommandInput;
use rig_vocab::RigError;
use std::io::Write;

/// CSV header of `plant-proc simulate`.
pub fn csv_header() -> String {
    let mut h = String::from("t");
    for n in STATE_NAMES {
        h.push(',');
        h.push_str(n);
    }
    h.push_str(",T_sen,T_d,u");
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
/// `u` is the command applied over the period that starts at the sample.
pub fn run(plant: &mut Plant, u: &CommandInput, n: u64, mut each: impl FnMut(&Sample, f64)) {
    for _ in 0..n {
        let s = plant.sample();
        let i_m = u.at(s.t);
        each(&s, i_m);
        plant.step(i_m);
    }
    let s = plant.sample();
    each(&s, u.at(s.t));
}

/// Writes one CSV row in the order of [`csv_header`].
pub fn write_row(w: &mut impl Write, s: &Sample, u: f64) -> std::io::Result<()> {
    write!(w, "{}", s.t)?;
    for v in s.x.iter() {
        write!(w, ",{v}")?;
    }
    writeln!(w, ",{},{},{}", s.t_sen, s.t_d, u)
}
