//! The run's samples and commands as an MCAP file (JSON messages with JSON schemas), which
//! Foxglove and PlotJuggler open. Log times are the publish stamps (CLOCK_MONOTONIC ns).

use rig_vocab::RigError;
use rig_vocab::STATE_NAMES;
use serde_json::{json, Map, Value};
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

fn sample_json(s: &PlantSample) -> Value {
    let mut m = Map::new();
    m.insert("seq".into(), s.seq.into());
    m.insert("t".into(), s.t.into());
    for (n, v) in STATE_NAMES.iter().zip(s.x) {
        m.insert((*n).into(), v.into());
    }
    for (k, v) in
        [("T_sen", s.t_sen), ("T_d", s.t_d), ("v", s.v), ("tau", s.tau), ("u_applied", s.u_applied)]
    {
        m.insert(k.into(), v.into());
    }
    for (k, v) in [("tau_meas", s.tau_meas), ("tau_cmd", s.tau_cmd), ("T_sen_true", s.t_sen_true)] {
        m.insert(k.into(), v.into());
    }
    for (n, v) in STATE_NAMES.iter().zip(s.x_true) {
        m.insert(format!("{n}_true"), v.into());
    }
    m.insert("faults".into(), s.faults.into());
    m.insert("flags".into(), s.flags.into());
    m.insert("wake_latency_ns".into(), s.wake_latency_ns.into());
    m.insert("round_trip_ns".into(), s.round_trip_ns.into());
    Value::Object(m)
}

/// Writes `run.mcap` with topics /plant/sample and /ctrl/command.
pub fn write(path: &Path, ss: &[PlantSample], cs: &[CurrentCommand]) -> Result<(), RigError> {
    let err = |e: &dyn std::fmt::Display| RigError::run(format!("{}: {e}", path.display()));
    let file = std::fs::File::create(path).map_err(|e| err(&e))?;
    let mut w = mcap::Writer::new(std::io::BufWriter::new(file)).map_err(|e| err(&e))?;
    let mut sample_props: Vec<(&str, &str)> = vec![("seq", "integer"), ("t", "number")];
    sample_props.extend(STATE_NAMES.iter().map(|n| (*n, "number")));
    let truth: Vec<String> = STATE_NAMES.iter().map(|n| format!("{n}_true")).collect();
    sample_props.extend(truth.iter().map(|n| (n.as_str(), "number")));
    sample_props.extend([
        ("T_sen", "number"),
        ("T_d", "number"),
        ("v", "number"),
        ("tau", "number"),
        ("u_applied", "number"),
        ("tau_meas", "number"),
        ("tau_cmd", "number"),
        ("T_sen_true", "number"),
        ("faults", "integer"),
        ("flags", "integer"),
        ("wake_latency_ns", "integer"),
        ("round_trip_ns", "integer"),
    ]);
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
