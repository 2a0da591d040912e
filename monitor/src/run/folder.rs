//! The run folder's data files and plots (docs/run-folder.md).

use super::summary::Summary;
use crate::stats::Figure;
use crate::tally::Tally;
use rig_analysis::plot::{histograms, panels, Panel};
use rig_vocab::RigError;
use shm_schema::PlantSample;
use std::path::Path;

pub fn io(path: &Path, e: impl std::fmt::Display) -> RigError {
    RigError::run(format!("{}: {e}", path.display()))
}

/// One CSV file, written by `rows` and flushed; any error names the file.
fn write_csv(
    path: &Path,
    rows: impl FnOnce(&mut csv::Writer<std::fs::File>) -> csv::Result<()>,
) -> Result<(), RigError> {
    let mut w = csv::Writer::from_path(path).map_err(|e| io(path, e))?;
    rows(&mut w).map_err(|e| io(path, e))?;
    w.flush().map_err(|e| io(path, e))
}

/// The run folder's plots (its data files stream during the run: crate::record).
pub fn write_folder(
    out: &Path,
    s: &Summary,
    ss: &[PlantSample],
    tally: &Tally,
) -> Result<(), RigError> {
    // Plots: T_sen and T_d (the EPS's), and the round-trip histogram.
    if s.signals.as_ref() == Some(&shm_schema::Signals::eps()) {
        let t: Vec<f64> = ss.iter().map(|x| x.t).collect();
        use rig_vocab::state::{T_D, T_SEN};
        let td: Vec<f64> = ss.iter().map(|x| x.y_true[T_D]).collect();
        let ts: Vec<f64> = ss.iter().map(|x| x.y[T_SEN]).collect();
        panels(
            &out.join("tsen.png"),
            "torque (N·m)",
            &[Panel {
                title: format!("{} | {}", s.scenario, s.mode),
                series: vec![("T_d", &t, &td), ("T_sen", &t, &ts)],
            }],
        )?;
    }
    latency_histograms(out, tally)?;
    Ok(())
}

/// The latency figures a run folder plots and exports, by their summary.json names.
fn latency_figures(t: &Tally) -> [(&'static str, &Figure); 6] {
    [
        ("round_trip_ns", &t.rtt),
        ("measurement_hop_ns", &t.hops.measurement),
        ("controller_exec_ns", &t.exec),
        ("command_hop_ns", &t.hops.command),
        ("wake_latency_ns", &t.wake),
        ("period_jitter_ns", &t.jitter),
    ]
}

/// latency_histograms.csv (every recorded value at the histogram's resolution, per figure:
/// what a plot or another tool overlays across runs) and latency_histograms.png (log count
/// against log µs, a curve per figure).
fn latency_histograms(out: &Path, tally: &Tally) -> Result<(), RigError> {
    let figures = latency_figures(tally);
    write_csv(&out.join("latency_histograms.csv"), |w| {
        w.write_record(["figure", "value_ns", "count"])?;
        for (name, f) in figures {
            for (v, n) in f.recorded() {
                w.write_record([name, &v.to_string(), &n.to_string()])?;
            }
        }
        Ok(())
    })?;
    let curves: Vec<_> = figures
        .iter()
        .enumerate()
        .map(|(k, (name, f))| f.hist_curve(name.trim_end_matches("_ns"), k, false))
        .collect();
    histograms(
        &out.join("latency_histograms.png"),
        "latency histograms (every sample of the run)",
        &curves,
    )
}
