//! The recording: run.mcap in simulated time with its events and metadata, read back with the
//! official `mcap` reader; the CSVs' columns; a SIGKILLed monitor's files; the live view.

use crate::common::rig::{monitor, pdc_controller, read_csv, scenario, spawn_monitor, with_lines};
use crate::common::{bin, root, scratch, stderr};
use mcap::records::Record;
use monitor::record::proto::{decode, Decoded};
use shm_schema::columns::SampleColumns;
use shm_schema::Signals;

fn sample_columns() -> Vec<String> {
    SampleColumns::new(&Signals::eps()).names
}
use std::collections::BTreeMap;
use std::path::Path;

/// Every message of a run.mcap by topic: (log time, payload); `whole` says the file must end
/// with its summary, else only its complete chunks are read.
fn messages(path: &Path, whole: bool) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let bytes = std::fs::read(path).unwrap();
    let opts = if whole { Default::default() } else { mcap::read::Options::IgnoreEndMagic.into() };
    let mut out: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new_with_options(&bytes, opts).unwrap() {
        let Ok(m) = m else {
            assert!(!whole, "a finished run.mcap reads to its end");
            break;
        };
        out.entry(m.channel.topic.clone()).or_default().push((m.log_time, m.data.to_vec()));
    }
    out
}

fn metadata(path: &Path) -> BTreeMap<String, BTreeMap<String, String>> {
    let bytes = std::fs::read(path).unwrap();
    mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .filter_map(|r| match r.unwrap() {
            Record::Metadata(m) => Some((m.name, m.metadata)),
            _ => None,
        })
        .collect()
}

/// A sample message's field by samples.csv's column name.
fn field(data: &[u8], name: &str) -> Decoded {
    let k = sample_columns().iter().position(|c| c == name).unwrap() as u32 + 1;
    decode(data).unwrap().into_iter().find(|(n, _)| *n == k).unwrap().1
}

/// A lockstep run's run.mcap (encoded after the loop): four channels, every sample and command, log time = the run's
/// epoch + simulated time (3 s of samples span exactly 3 s of log time, though the run took
/// a fraction of a second), the fields of samples.csv by name, NaN kept (a dropout), the
/// events (the dropout, the scheduled delay change, the checks, the final sample) and the
/// metadata records; the CSVs have the same columns.
#[test]
fn a_lockstep_recording_is_in_simulated_time_with_its_events() {
    let d = scratch("rig_recording");
    let sc = scenario(&d, "rec", "lockstep", 3.0, "sine:2:2", &pdc_controller());
    with_lines(
        &sc,
        "faults = [\"dropout@1+0.01\"]\ndelay_events = [\"2=command:const:0.002\"]\nmax_delay = 0.01\nchecks = [\"sample_gaps == 0\"]",
    );
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    // A lockstep run without a live view encodes after the loop, and removes its spool.
    let said: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(said["recording_encoded_after_s"].is_number(), "{}", said["recording_encoded_after_s"]);
    assert!(!out.join(".recording.spool").exists());
    let path = out.join("run.mcap");
    let summary = mcap::Summary::read(&std::fs::read(&path).unwrap()).unwrap().expect("a summary");
    let topics: Vec<&str> = summary.channels.values().map(|c| c.topic.as_str()).collect();
    for t in ["/plant/sample", "/ctrl/command", "/rig/events", "/monitor/figures"] {
        assert!(topics.contains(&t), "{t} missing: {topics:?}");
    }
    for c in summary.channels.values() {
        let s = c.schema.as_ref().expect("every channel has a schema");
        assert_eq!((c.message_encoding.as_str(), s.encoding.as_str()), ("protobuf", "protobuf"));
    }

    let m = messages(&path, true);
    let samples = &m["/plant/sample"];
    assert_eq!(samples.len(), 3001);
    // Every sample is answered, the final one included, but the 10 the dropout kept from
    // the controller.
    assert_eq!(m["/ctrl/command"].len(), 3001 - 10);
    let meta = metadata(&path);
    let run = &meta["eps_hil.run"];
    let epoch: u64 = run["epoch_unix_ns"].parse().unwrap();
    assert!(epoch > 1_700_000_000_000_000_000, "a wall-clock epoch: {epoch}");
    assert_eq!(samples[0].0, epoch);
    assert_eq!(samples[3000].0 - samples[0].0, 3_000_000_000, "log time is simulated time");
    assert!(run["scenario_toml"].contains("dropout@1+0.01"));
    assert!(run["plant_command"].contains("plant-proc"));
    assert_eq!(meta["eps_hil.summary"]["completed"], "true");
    for (k, (_, data)) in samples.iter().enumerate() {
        assert_eq!(field(data, "seq"), Decoded::Varint(k as u64));
        assert_eq!(decode(data).unwrap().len(), sample_columns().len());
    }
    let theta_c = |k: usize| field(&samples[k].1, "theta_c").as_f64().unwrap();
    assert!(theta_c(1005).is_nan() && theta_c(900).is_finite(), "the dropout's NaN is kept");
    assert_eq!(field(&samples[500].1, "u_seq"), Decoded::Varint(499));

    let events: Vec<String> =
        m["/rig/events"].iter().map(|(_, d)| String::from_utf8_lossy(d).into_owned()).collect();
    let has = |s: &str| events.iter().any(|e| e.contains(s));
    assert!(has("fault on: dropout") && has("fault over: dropout"), "{events:?}");
    assert!(has("delay on the command path"), "{events:?}");
    assert!(has("pass: sample_gaps == 0") && has("final sample"), "{events:?}");

    let (head, rows) = read_csv(&out.join("samples.csv"));
    let names = sample_columns();
    assert_eq!(head, names);
    assert_eq!(rows.len(), 3001);
    let (head, rows) = read_csv(&out.join("commands.csv"));
    assert_eq!(head, ["answers_seq", "I_m", "t_recv_ns", "t_pub_ns", "exec_ns", "controller"]);
    assert_eq!(rows.len(), 2991);
    let (head, rows) = read_csv(&out.join("latency_histograms.csv"));
    assert_eq!(head, ["figure", "value_ns", "count"]);
    let counted: f64 = rows.iter().map(|r| r[2]).sum();
    assert!(counted > 3000.0, "the histograms hold every sample's figures ({counted})");
}

/// A monitor SIGKILLed mid-run leaves a run.mcap whose complete chunks the `mcap` reader
/// still yields, in order, and CSVs readable up to their last flush.
#[test]
fn a_killed_monitor_leaves_a_readable_recording() {
    let d = scratch("rig_recording_kill");
    let sc = scenario(&d, "reckill", "realtime", 20.0, "sine:2:2", &pdc_controller());
    let out = d.join("run");
    let mut m = spawn_monitor(&sc, &out);
    // Until a second flush has written samples (lines beyond the header), then a while on.
    let lines =
        || std::fs::read_to_string(out.join("samples.csv")).map_or(0, |t| t.lines().count());
    let t0 = std::time::Instant::now();
    while lines() < 2 && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    std::thread::sleep(std::time::Duration::from_millis(2500));
    m.kill().unwrap();
    m.wait().unwrap();
    let msgs = messages(&out.join("run.mcap"), false);
    let samples = msgs.get("/plant/sample").map(Vec::as_slice).unwrap_or_default();
    assert!(samples.len() > 100, "{} samples recovered", samples.len());
    for (k, (_, data)) in samples.iter().enumerate() {
        assert_eq!(field(data, "seq"), Decoded::Varint(k as u64), "in order, none missing");
    }
    let text = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    let whole = text.lines().filter(|l| l.split(',').count() == sample_columns().len()).count();
    assert!(whole > 100, "{whole} whole rows in samples.csv");
    assert!(!out.join("summary.json").exists(), "no verdict for a run that did not finish");
}

/// `monitor run --live 127.0.0.1:0` of `sc` into `out`: the monitor, the address its live view
/// printed, and the rest of its stderr, drained in the background (a full pipe would stall the
/// monitor).
fn live_monitor(
    sc: &Path,
    out: &Path,
) -> (std::process::Child, String, std::thread::JoinHandle<String>) {
    use std::io::BufRead as _;
    let mut m = std::process::Command::new(bin("monitor"))
        .args(["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(["--live", "127.0.0.1:0"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = std::io::BufReader::new(m.stderr.take().unwrap());
    let mut line = String::new();
    let addr = loop {
        line.clear();
        assert!(err.read_line(&mut line).unwrap() > 0, "the monitor ended before serving");
        if let Some(rest) = line.split("live on ws://").nth(1) {
            break rest.split_whitespace().next().unwrap().to_string();
        }
    };
    let rest = std::thread::spawn(move || std::io::read_to_string(err).unwrap_or_default());
    (m, addr, rest)
}

/// `monitor run --live`: a Foxglove WebSocket client connects during a real-time run, finds
/// the channels advertised with their schemas, subscribes, and receives samples it decodes,
/// stamped in simulated time (1 ms apart per period); the run completes as usual.
#[test]
fn a_websocket_client_watches_a_running_rig() {
    use tungstenite::client::IntoClientRequest as _;
    use tungstenite::Message;
    let d = scratch("rig_live_view");
    let sc = scenario(&d, "live", "realtime", 8.0, "sine:2:2", &pdc_controller());
    let out = d.join("run");
    let (mut m, addr, rest) = live_monitor(&sc, &out);

    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(req).expect("the live view accepts a client");
    let mut channels: BTreeMap<String, u64> = BTreeMap::new();
    while !channels.contains_key("/plant/sample") {
        if let Message::Text(t) = ws.read().unwrap() {
            let v: serde_json::Value = serde_json::from_str(&t).unwrap();
            if v["op"] == "advertise" {
                for c in v["channels"].as_array().unwrap() {
                    assert_eq!(c["schemaEncoding"], "protobuf", "{c}");
                    channels.insert(c["topic"].as_str().unwrap().into(), c["id"].as_u64().unwrap());
                }
            }
        }
    }
    for t in ["/ctrl/command", "/rig/events", "/monitor/figures"] {
        assert!(channels.contains_key(t), "{t} not advertised: {channels:?}");
    }
    let sub = serde_json::json!({"op": "subscribe", "subscriptions": [
        {"id": 1, "channelId": channels["/plant/sample"]},
        {"id": 2, "channelId": channels["/monitor/figures"]}]});
    ws.send(Message::Text(sub.to_string().into())).unwrap();
    let (mut got, mut figures, mut times) = (Vec::new(), 0, 0);
    while got.len() < 200 || figures == 0 || times == 0 {
        let Message::Binary(b) = ws.read().unwrap() else { continue };
        // Opcode 2: the server's clock (simulated time), 1: a message on a subscription.
        times += usize::from(b[0] == 2);
        if b[0] != 1 {
            continue;
        }
        let sub_id = u32::from_le_bytes(b[1..5].try_into().unwrap());
        let stamp = u64::from_le_bytes(b[5..13].try_into().unwrap());
        if sub_id == 2 {
            figures += 1;
            continue;
        }
        let Decoded::Varint(seq) = field(&b[13..], "seq") else { panic!("seq") };
        got.push((seq, stamp));
    }
    let _ = ws.close(None);
    for w in got.windows(2) {
        assert!(w[1].0 > w[0].0, "samples in order");
        assert_eq!(w[1].1 - w[0].1, (w[1].0 - w[0].0) * 1_000_000, "stamped in simulated time");
    }
    let status = m.wait().unwrap();
    let text = rest.join().unwrap();
    assert!(status.success(), "{text}");
}

/// The live view with a client nobody here wrote: npm's @foxglove/ws-protocol, which offers
/// only the older subprotocol name `foxglove.websocket.v1` (as Lichtblick and PlotJuggler
/// do), connects during a real-time run, is answered in its own subprotocol, sees the server,
/// the channels and the clock, and receives 300 samples stamped in simulated time; the run
/// completes as usual.
#[test]
fn a_third_party_foxglove_client_with_the_older_subprotocol_watches_a_running_rig() {
    let node_modules = root().join("target/node/node_modules");
    assert!(
        node_modules.join("@foxglove/ws-protocol").exists(),
        "run `bash .ci/setup` first: {} lacks @foxglove/ws-protocol",
        node_modules.display()
    );
    let d = scratch("rig_live_view_ws_protocol");
    let sc = scenario(&d, "live_ws", "realtime", 6.0, "sine:2:2", &pdc_controller());
    let out = d.join("run");
    let (mut m, addr, rest) = live_monitor(&sc, &out);
    let o = std::process::Command::new("node")
        .arg(root().join("tests/live/ws_protocol_client.js"))
        .args([&addr, "300"])
        .env("NODE_PATH", &node_modules)
        .output()
        .expect("node");
    let seen: serde_json::Value = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|_| panic!("{}", String::from_utf8_lossy(&o.stderr)));
    assert!(o.status.success(), "{seen} {}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(seen["subprotocol"], "foxglove.websocket.v1", "{seen}");
    assert_eq!(seen["server"], "eps-hil monitor", "{seen}");
    let topics: Vec<&str> =
        seen["topics"].as_array().unwrap().iter().map(|t| t.as_str().unwrap()).collect();
    for t in ["/plant/sample", "/ctrl/command", "/rig/events", "/monitor/figures"] {
        assert!(topics.contains(&t), "{t} not advertised: {seen}");
    }
    assert_eq!(seen["messages"], 300, "{seen}");
    assert!(seen["times"].as_u64().unwrap() > 0, "{seen}");
    let stamps: Vec<u64> = seen["stamps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().parse().unwrap())
        .collect();
    assert_eq!(
        stamps[1] - stamps[0],
        1_000_000,
        "consecutive samples 1 ms apart in simulated time"
    );
    let status = m.wait().unwrap();
    let text = rest.join().unwrap();
    assert!(status.success(), "{text}");
}

/// A --live address that cannot be served is a usage error naming the flag, before anything
/// starts.
#[test]
fn a_live_address_in_use_is_a_usage_error() {
    let d = scratch("rig_live_in_use");
    let sc = scenario(&d, "liveuse", "lockstep", 0.2, "sine:2:2", &pdc_controller());
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let o = crate::common::run(
        "monitor",
        &[
            "run",
            "--scenario",
            sc.to_str().unwrap(),
            "--out",
            d.join("run").to_str().unwrap(),
            "--live",
            &addr,
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains(&format!("--live {addr}")), "{}", stderr(&o));
}

/// `[record] format`: "csv-and-parquet" writes samples.parquet and commands.parquet beside the
/// CSVs, read back here with the `parquet` crate: the same column names in the same order,
/// typed, every value equal to the CSV's (f64 bit for bit; NaN where the CSV has NaN), the
/// units in the file's metadata as in columns.csv; "parquet" writes them instead of the CSVs.
#[test]
fn a_parquet_recording_equals_the_csvs() {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    let d = scratch("rig_recording_parquet");
    let sc = scenario(&d, "recpq", "lockstep", 2.0, "sine:2:2", &pdc_controller());
    let text = std::fs::read_to_string(&sc).unwrap();
    std::fs::write(&sc, format!("{text}\n[record]\nformat = \"csv-and-parquet\"\n")).unwrap();
    let out = d.join("both");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let units = std::fs::read_to_string(out.join("columns.csv")).unwrap();
    for file in ["samples", "commands"] {
        let (head, rows) = read_csv(&out.join(format!("{file}.csv")));
        let f = std::fs::File::open(out.join(format!("{file}.parquet"))).unwrap();
        let reader = SerializedFileReader::new(f).unwrap();
        let meta = reader.metadata().file_metadata();
        let names: Vec<String> =
            meta.schema_descr().columns().iter().map(|c| c.name().to_string()).collect();
        assert_eq!(names, head, "{file}: the CSV's columns");
        let kv = meta.key_value_metadata().unwrap();
        let u: serde_json::Value = serde_json::from_str(
            kv.iter().find(|k| k.key == "units").unwrap().value.as_deref().unwrap(),
        )
        .unwrap();
        for line in units.lines().skip(1).filter(|l| l.starts_with(&format!("{file}.csv,"))) {
            let parts: Vec<&str> = line.splitn(3, ',').collect();
            assert_eq!(u[parts[1]], parts[2], "{file}: {line}");
        }
        let mut n = 0;
        for (k, r) in reader.get_row_iter(None).unwrap().enumerate() {
            let r = r.unwrap();
            for (j, (_, v)) in r.get_column_iter().enumerate() {
                let x = match v {
                    Field::Double(x) => *x,
                    Field::Long(x) => *x as f64,
                    Field::ULong(x) => *x as f64,
                    Field::Str(_) => continue,
                    other => panic!("{file}: {} is {other:?}", head[j]),
                };
                let c = rows[k][j];
                assert!(
                    x.to_bits() == c.to_bits() || x == c,
                    "{file} row {k} {}: {x} vs {c}",
                    head[j]
                );
            }
            n += 1;
        }
        assert_eq!(n, rows.len(), "{file}: every row");
        assert!(n > 1900, "{file}: {n} rows");
    }
    let only = d.join("parquet_only");
    std::fs::write(&sc, format!("{text}\n[record]\nformat = \"parquet\"\n")).unwrap();
    let o = monitor(&sc, &only);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(only.join("samples.parquet").is_file() && only.join("run.mcap").is_file());
    assert!(!only.join("samples.csv").exists() && !only.join("commands.csv").exists());
    std::fs::write(&sc, format!("{text}\n[record]\nformat = \"hdf5\"\n")).unwrap();
    let o = monitor(&sc, &d.join("bad"));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("record.format") || stderr(&o).contains("hdf5"), "{}", stderr(&o));
}

/// report.html, the page a person reads: it names the verdict and the checks with their
/// values, embeds its plots, and loads in a real browser (Debian's headless Chromium, which
/// .ci/setup installs) without a console error, its screenshot far from blank.
#[test]
fn the_run_report_loads_in_a_browser_and_is_not_blank() {
    let d = scratch("rig_report");
    let sc = scenario(&d, "report", "lockstep", 2.0, "sine:2:2", &pdc_controller());
    let text = std::fs::read_to_string(&sc).unwrap();
    let checked = "checks = [\"sample_gaps == 0\", \"samples >= 2001\"]\n\n[controller]";
    std::fs::write(&sc, text.replace("[controller]", checked)).unwrap();
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(page.contains("badge pass\">PASS"), "the run passed");
    assert!(page.contains("<td class=\"l\">samples &gt;= 2001</td><td>2001</td>"), "{page}");
    assert!(
        page.matches("data:image/png;base64,").count() == 3,
        "tsen.png, signals.png and the histograms"
    );
    assert!(!page.contains("<script") && !page.contains("http"), "self-contained");

    let Some(shot) = crate::common::screenshot(&out.join("report.html"), &d.join("report.png"))
    else {
        return;
    };
    let green = shot.pixels.iter().filter(|p| p[1] > 100 && p[0] < 60 && p[2] < 90).count();
    assert_eq!((shot.width, shot.height), (1200, 1800));
    let ink = shot.ink();
    assert!(
        ink * 50 > shot.pixels.len(),
        "{ink} of {} pixels are not near white",
        shot.pixels.len()
    );
    assert!(green > 100, "the PASS badge is drawn ({green} green pixels)");
}
