//! The run folder's data files and plots (docs/run-folder.md).

use super::summary::Summary;
use crate::stats::Figure;
use rig_analysis::plot::{panels, Panel};
use rig_vocab::RigError;
use shm_schema::columns::{sample_columns, sample_header};
use shm_schema::{name_of, CurrentCommand, PlantSample};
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

pub fn write_folder(
    out: &Path,
    s: &Summary,
    ss: &[PlantSample],
    cs: &[CurrentCommand],
    rtt: &Figure,
) -> Result<(), RigError> {
    write_csv(&out.join("samples.csv"), |w| {
        w.write_record(sample_header().split(','))?;
        let mut field = String::new();
        for x in ss {
            for c in sample_columns() {
                use std::fmt::Write as _;
                field.clear();
                let _ = write!(field, "{}", c.get(x));
                w.write_field(&field)?;
            }
            w.write_record(None::<&[u8]>)?;
        }
        Ok(())
    })?;
    // The controller's name is the one free text: the csv crate quotes it ("pdc,v2").
    write_csv(&out.join("commands.csv"), |w| {
        w.write_record(["answers_seq", "i_m", "t_recv_ns", "t_pub_ns", "exec_ns", "controller"])?;
        for c in cs {
            w.write_record([
                c.answers_seq.to_string(),
                c.i_m.to_string(),
                c.t_recv_ns.to_string(),
                c.t_pub_ns.to_string(),
                c.exec_ns.to_string(),
                name_of(&c.controller),
            ])?;
        }
        Ok(())
    })?;
    crate::mcap_out::write(&out.join("run.mcap"), ss, cs)?;
    // Plots: T_sen and T_d, and the round-trip histogram.
    let t: Vec<f64> = ss.iter().map(|x| x.t).collect();
    let td: Vec<f64> = ss.iter().map(|x| x.t_d).collect();
    let ts: Vec<f64> = ss.iter().map(|x| x.t_sen).collect();
    panels(
        &out.join("tsen.png"),
        "torque (N·m)",
        &[Panel {
            title: format!("{} | {}", s.scenario, s.mode),
            series: vec![("T_d", &t, &td), ("T_sen", &t, &ts)],
        }],
    )?;
    let b = rtt.buckets(250);
    if !b.is_empty() {
        let x: Vec<f64> = b.iter().map(|(v, _)| *v as f64 / 1000.0).collect();
        let y: Vec<f64> = b.iter().map(|(_, c)| *c as f64).collect();
        panels(
            &out.join("round_trip_histogram.png"),
            "periods",
            &[Panel {
                title: "sensor-to-actuator round trip (µs)".into(),
                series: vec![("count", &x, &y)],
            }],
        )?;
    }
    Ok(())
}
