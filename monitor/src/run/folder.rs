//! The run folder's data files and plots (docs/run-folder.md).

use super::summary::Summary;
use crate::stats::Figure;
use rig_analysis::plot::{panels, Panel};
use rig_vocab::RigError;
use shm_schema::columns::{sample_columns, sample_header};
use shm_schema::{name_of, CurrentCommand, PlantSample};
use std::io::Write;
use std::path::Path;

pub fn io(path: &Path, e: impl std::fmt::Display) -> RigError {
    RigError::run(format!("{}: {e}", path.display()))
}

pub fn write_folder(
    out: &Path,
    s: &Summary,
    ss: &[PlantSample],
    cs: &[CurrentCommand],
    rtt: &Figure,
) -> Result<(), RigError> {
    let p = out.join("samples.csv");
    let mut w = std::io::BufWriter::new(std::fs::File::create(&p).map_err(|e| io(&p, e))?);
    writeln!(w, "{}", sample_header()).map_err(|e| io(&p, e))?;
    for x in ss {
        for (i, c) in sample_columns().enumerate() {
            let sep = if i == 0 { "" } else { "," };
            write!(w, "{sep}{}", c.get(x)).map_err(|e| io(&p, e))?;
        }
        writeln!(w).map_err(|e| io(&p, e))?;
    }
    w.flush().map_err(|e| io(&p, e))?;
    let p = out.join("commands.csv");
    let mut w = std::io::BufWriter::new(std::fs::File::create(&p).map_err(|e| io(&p, e))?);
    writeln!(w, "answers_seq,i_m,t_recv_ns,t_pub_ns,exec_ns,controller").map_err(|e| io(&p, e))?;
    for c in cs {
        writeln!(
            w,
            "{},{},{},{},{},{}",
            c.answers_seq,
            c.i_m,
            c.t_recv_ns,
            c.t_pub_ns,
            c.exec_ns,
            name_of(&c.controller)
        )
        .map_err(|e| io(&p, e))?;
    }
    w.flush().map_err(|e| io(&p, e))?;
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
