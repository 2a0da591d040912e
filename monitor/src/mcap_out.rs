//! The run's samples and commands as an MCAP file (JSON messages with JSON schemas), which
//! Foxglove and PlotJuggler open. Log times are the publish stamps (CLOCK_MONOTONIC ns). A
//! sample's fields are samples.csv's columns, by the same names (shm_schema::columns).

use rig_vocab::RigError;
use serde_json::{json, Map, Value};
use shm_schema::columns::{sample_columns, Value as Cell};
use shm_schema::{name_of, CurrentCommand, PlantSample};
use std::collections::BTreeMap;
use std::path::Path;

fn schema(props: &[(&str, &str)]) -> Vec<u8> {
    let mut p = Map::new();
    for (name, ty) in props {
        p.insert((*name).into(), json!({ "type": ty }));
    }
    serde_json::to_vec(&json!({ "type": "object", "properties": p })).unwrap_or_default()
}

/// A sample as a JSON object with samples.csv's column names.
fn sample_json(s: &PlantSample) -> Value {
    let mut m = Map::new();
    for c in sample_columns() {
        let v = match c.get(s) {
            Cell::Float(v) => v.into(),
            Cell::Int(v) => v.into(),
            Cell::UInt(v) => v.into(),
        };
        m.insert(c.name().into_owned(), v);
    }
    Value::Object(m)
}

/// Writes `run.mcap` with topics /plant/sample and /ctrl/command.
pub fn write(path: &Path, ss: &[PlantSample], cs: &[CurrentCommand]) -> Result<(), RigError> {
    let err = |e: &dyn std::fmt::Display| RigError::run(format!("{}: {e}", path.display()));
    let file = std::fs::File::create(path).map_err(|e| err(&e))?;
    let mut w = mcap::Writer::new(std::io::BufWriter::new(file)).map_err(|e| err(&e))?;
    let names: Vec<(String, &str)> =
        sample_columns().map(|c| (c.name().into_owned(), c.json_type())).collect();
    let sample_props: Vec<(&str, &str)> = names.iter().map(|(n, t)| (n.as_str(), *t)).collect();
    let s_schema = w
        .add_schema("eps_hil.PlantSample", "jsonschema", &schema(&sample_props))
        .map_err(|e| err(&e))?;
    let c_schema = w
        .add_schema(
            "eps_hil.CurrentCommand",
            "jsonschema",
            &schema(&[
                ("answers_seq", "integer"),
                ("i_m", "number"),
                ("exec_ns", "integer"),
                ("controller", "string"),
            ]),
        )
        .map_err(|e| err(&e))?;
    let meta = BTreeMap::new();
    let s_chan = w.add_channel(s_schema, "/plant/sample", "json", &meta).map_err(|e| err(&e))?;
    let c_chan = w.add_channel(c_schema, "/ctrl/command", "json", &meta).map_err(|e| err(&e))?;
    // One JSON message on a channel, stamped with its publish time.
    let mut put =
        |channel_id: u16, sequence: usize, stamp: u64, v: &Value| -> Result<(), RigError> {
            let data = serde_json::to_vec(v).map_err(|e| err(&e))?;
            let h = mcap::records::MessageHeader {
                channel_id,
                sequence: sequence as u32,
                log_time: stamp,
                publish_time: stamp,
            };
            w.write_to_known_channel(&h, &data).map_err(|e| err(&e))
        };
    for (i, s) in ss.iter().enumerate() {
        put(s_chan, i, s.t_pub_ns, &sample_json(s))?;
    }
    for (i, c) in cs.iter().enumerate() {
        let v = json!({ "answers_seq": c.answers_seq, "i_m": c.i_m, "exec_ns": c.exec_ns, "controller": name_of(&c.controller) });
        put(c_chan, i, c.t_pub_ns, &v)?;
    }
    w.finish().map_err(|e| err(&e))?;
    Ok(())
}
