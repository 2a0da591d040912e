//! Rig performance, measured in one run against baselines from the same
//! run: the sensor-to-actuator round trip against a bare iceoryx2 ping-pong of the same
//! payloads, lockstep throughput, and the plant's 1 kHz timing against cyclictest.
//!
//! cargo bench --bench rig         (installs rt-tests for cyclictest when run as root)
//! Writes target/bench-rig/report.json.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

#[path = "../tests/common/netns.rs"]
mod netns;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn sh(cmd: &mut Command) -> std::process::Output {
    let o = cmd.output().expect("cannot run command");
    assert!(o.status.success(), "{:?} failed: {}", cmd, String::from_utf8_lossy(&o.stderr));
    o
}

/// The two-core layout of docs/performance.md "Timing": controller alone on CPU 1, plant and monitor on
/// CPU 0; the real-time plant at SCHED_FIFO 80 with mlockall, spinning the last half period (the lockstep plant spins and
/// would starve the monitor on its core at FIFO, so it stays SCHED_OTHER).
fn scenario(dir: &Path, name: &str, mode: &str, rate: f64, duration: f64, bin: &Path) -> PathBuf {
    let fifo = if mode == "realtime" { "fifo = 80\nmlock = true\n" } else { "" };
    // Spin half of each period: on a virtual machine, waking from idle is what costs most.
    let timer = format!("hybrid:{}", (500_000.0 / rate) as u64);
    let text = format!(
        "name = \"{name}\"\npreset = \"realistic\"\nmode = \"{mode}\"\nrate_hz = {rate}\nduration = {duration}\ntd = \"sine:2:2\"\n\
         monitor_cpu = 0\ntimer = \"{timer}\"\n[plant]\ncpu = 0\n{fifo}\
         [controller]\ncommand = [\"{}\", \"run\", \"--wait\", \"busy\", \"--cpu\", \"1\", \"--cert\", \"{}\"]\n",
        bin.join("ctrl-proc").display(),
        root().join("scenarios/cert_realistic_io.json").display()
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn monitor_run(bin: &Path, sc: &Path, out: &Path) -> (serde_json::Value, f64) {
    monitor_run_with(bin, sc, out, &[])
}

fn monitor_run_with(bin: &Path, sc: &Path, out: &Path, extra: &[&str]) -> (serde_json::Value, f64) {
    let t0 = Instant::now();
    sh(Command::new(bin.join("monitor"))
        .args([
            "run",
            "--force",
            "--scenario",
            sc.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(extra));
    let wall = t0.elapsed().as_secs_f64();
    let s =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    (s, wall)
}

/// Steps per second between the first and the last recorded sample's publish stamps (the
/// samples' numbers count the steps, whatever `record_every`).
fn steps_per_s(out: &Path) -> f64 {
    let text = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (iseq, it) = (col("seq"), col("t_pub_ns"));
    let rows: Vec<(f64, f64)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[iseq].parse().unwrap(), f[it].parse().unwrap())
        })
        .collect();
    let (a, b) = (rows[0], rows[rows.len() - 1]);
    (b.0 - a.0) / ((b.1 - a.1) * 1e-9)
}

/// cyclictest at 1 kHz with the real-time plant's scheduling (SCHED_FIFO 80, CPU 0,
/// mlockall): its wake latency p50, p99 and max, and its period jitter p99 in the monitor's
/// definition (|actual - ideal period| = |L_k - L_k-1| for successive latencies L), all in µs;
/// None when cyclictest is unavailable.
fn cyclictest(loops: u64) -> Option<serde_json::Value> {
    let have =
        Command::new("sh").args(["-c", "command -v cyclictest"]).output().ok()?.status.success();
    if !have {
        let root_user =
            Command::new("id").arg("-u").output().ok().map(|o| o.stdout == b"0\n").unwrap_or(false);
        if !root_user {
            eprintln!("rig bench: cyclictest missing; install rt-tests to compare");
            return None;
        }
        let _ = Command::new("sh").args(["-c", "apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq rt-tests >/dev/null"]).status();
    }
    let o = Command::new("cyclictest")
        .args(["-t1", "-i1000", "-d0", "-l", &loops.to_string(), "-v"])
        .args(["-p", "80", "-a", "0", "-m"])
        .output()
        .ok()?;
    // -v prints "thread: loop: latency" per wake-up.
    let lat: Vec<f64> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split(':').map(str::trim).collect();
            (f.len() == 3).then(|| f[2].parse().ok()).flatten()
        })
        .collect();
    if lat.len() < 2 {
        return None;
    }
    let jitter: Vec<f64> = lat.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    let q = |v: &[f64], p: f64| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * p).round() as usize]
    };
    Some(serde_json::json!({
        "p50": q(&lat, 0.5), "p99": q(&lat, 0.99), "max": q(&lat, 1.0),
        "period_jitter_p99": q(&jitter, 0.99),
    }))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

fn pingpong(bin: &Path, args: &[&str]) -> serde_json::Value {
    let o = sh(Command::new(bin.join("monitor")).arg("pingpong").args(args));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Where the live view is served in the bench, and a Foxglove WebSocket client that connects
/// to it (retrying until the monitor serves), subscribes to every channel and reads until the
/// run ends: the live view's whole cost, a viewer included. Returns the messages it received.
const LIVE: &str = "127.0.0.1:18765";

fn live_client() -> std::thread::JoinHandle<u64> {
    use tungstenite::client::IntoClientRequest as _;
    use tungstenite::Message;
    std::thread::spawn(|| {
        let t0 = Instant::now();
        let mut ws = loop {
            let mut req = format!("ws://{LIVE}").into_client_request().unwrap();
            req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
            match tungstenite::connect(req) {
                Ok((ws, _)) => break ws,
                Err(_) if t0.elapsed().as_secs() < 60 => {
                    std::thread::sleep(std::time::Duration::from_millis(5))
                }
                Err(e) => panic!("live view: {e}"),
            }
        };
        let mut n = 0;
        while let Ok(m) = ws.read() {
            match m {
                Message::Text(t) => {
                    let v: serde_json::Value = serde_json::from_str(&t).unwrap_or_default();
                    if v["op"] == "advertise" {
                        let subs: Vec<serde_json::Value> = v["channels"]
                            .as_array()
                            .into_iter()
                            .flatten()
                            .map(|c| serde_json::json!({"id": c["id"], "channelId": c["id"]}))
                            .collect();
                        let sub = serde_json::json!({"op": "subscribe", "subscriptions": subs});
                        let _ = ws.send(Message::Text(sub.to_string().into()));
                    }
                }
                Message::Binary(_) => n += 1,
                _ => {}
            }
        }
        n
    })
}

/// The lockstep loop's own speed: a 50 s run at 1 kHz (a campaign cell's dt) unpinned, as
/// campaign cells run, that records every 1000th sample only, so that no writer competes with
/// the loop; steps per second between its first and last recorded publish stamps.
fn loop_limit(bin: &Path, dir: &Path) -> f64 {
    let sc = dir.join("loop_limit.toml");
    let text = format!(
        "name = \"loop_limit\"\npreset = \"realistic\"\nmode = \"lockstep\"\nrate_hz = 1000\nduration = 50\n\
         td = \"sine:2:2\"\nrecord_every = 1000\n[controller]\ncommand = [\"{}\", \"run\", \"--cert\", \"{}\"]\n",
        bin.join("ctrl-proc").display(),
        root().join("scenarios/cert_realistic_io.json").display()
    );
    std::fs::write(&sc, text).unwrap();
    let out = dir.join("loop_limit");
    monitor_run(bin, &sc, &out);
    steps_per_s(&out)
}

/// The shipped campaign's lockstep cells (320 of 5 s at 1 kHz; no real-time rechecks), timed
/// whole, with `extra` flags (`--rig-per-cell`): (cells per second, steps per second, wall s,
/// cells that failed). A failed cell (a loaded machine) does not end the bench: it is counted
/// and reported beside the figures, which it disturbed.
fn campaign_speed(bin: &Path, dir: &Path, extra: &[&str]) -> (f64, f64, f64, usize) {
    let spec = std::fs::read_to_string(root().join("scenarios/campaign_delay_independence.toml"))
        .unwrap()
        .replace("realtime_sample = 6", "realtime_sample = 0")
        .replace("{scenario}", &root().join("scenarios").display().to_string());
    let sp = dir.join("campaign.toml");
    std::fs::write(&sp, spec).unwrap();
    let out = dir.join("campaign");
    let t0 = Instant::now();
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(bin.join("monitor"))
        .args(["-q", "campaign", "--spec"])
        .arg(&sp)
        .arg("--out")
        .arg(&out)
        .args(extra)
        .output()
        .expect("cannot run the campaign");
    let wall = t0.elapsed().as_secs_f64();
    // Exit 1 is a campaign with failed cells, whose rows are still written; anything else is
    // no campaign at all.
    assert!(
        matches!(o.status.code(), Some(0 | 1)),
        "campaign {extra:?}: {:?} {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let cells = runs.lines().count() - 1;
    let failed = runs.lines().filter(|l| l.contains(",error,")).count();
    if failed > 0 {
        eprintln!("campaign {extra:?}: {failed} of {cells} cells failed (the machine was loaded?)");
    }
    (cells as f64 / wall, cells as f64 * 5.0 * 1000.0 / wall, wall, failed)
}

/// Campaign throughput against the loop's own limit, measured `n` times in turn: the loop
/// alone, the campaign on workers, the campaign with a rig per cell.
fn campaign_speeds(bin: &Path, dir: &Path, n: usize) -> Vec<serde_json::Value> {
    let mut speeds = Vec::new();
    for _ in 0..n {
        let limit = loop_limit(bin, dir);
        let (cells_per_s, steps_per_s, wall, failed) = campaign_speed(bin, dir, &[]);
        let (per_cell_cells_per_s, _, per_cell_wall, per_cell_failed) =
            campaign_speed(bin, dir, &["--rig-per-cell"]);
        speeds.push(serde_json::json!({
            "loop_limit_steps_per_s": limit,
            "campaign_cells_per_s": cells_per_s,
            "campaign_steps_per_s": steps_per_s,
            "campaign_wall_s": wall,
            "ratio": steps_per_s / limit,
            "rig_per_cell_cells_per_s": per_cell_cells_per_s,
            "rig_per_cell_wall_s": per_cell_wall,
            "failed_cells": failed,
            "rig_per_cell_failed_cells": per_cell_failed,
        }));
    }
    speeds
}

fn print_campaign(speeds: &[serde_json::Value]) {
    let f = |c: &serde_json::Value, k: &str| c[k].as_f64().unwrap_or(f64::NAN);
    for (i, c) in speeds.iter().enumerate() {
        println!(
            "  campaign {i}: 320 lockstep cells in {:.1} s on workers = {:.1} cells/s = {:.0} steps/s; the loop alone {:.0} steps/s; ratio {:.2} (goal >= 0.33, <= 20 s); a rig per cell {:.1} s ({:.1} cells/s), workers {:.2}x faster",
            f(c, "campaign_wall_s"),
            f(c, "campaign_cells_per_s"),
            f(c, "campaign_steps_per_s"),
            f(c, "loop_limit_steps_per_s"),
            f(c, "ratio"),
            f(c, "rig_per_cell_wall_s"),
            f(c, "rig_per_cell_cells_per_s"),
            f(c, "rig_per_cell_wall_s") / f(c, "campaign_wall_s"),
        );
        let failed = (f(c, "failed_cells"), f(c, "rig_per_cell_failed_cells"));
        if failed.0 + failed.1 > 0.0 {
            println!(
                "  campaign {i}: DISTURBED, {} cells failed on workers and {} with a rig per cell",
                failed.0, failed.1
            );
        }
    }
}

/// Rounds of each measurement; figures are medians over the rounds, taken in turn so that a
/// noisy minute of this shared machine hits rig and baseline alike.
const ROUNDS: usize = 3;

type Rounds = Vec<serde_json::Value>;

/// `cargo bench --bench rig -- PART`: one part alone, its figures printed and written to
/// target/bench-rig/PART.json; false when no part was named.
fn one_part(bin: &Path, dir: &Path) -> bool {
    type Part = (&'static str, fn(&Path, &Path) -> Rounds, fn(&[serde_json::Value]));
    let parts: [Part; 5] = [
        // The bridge against a bare Zenoh round trip.
        ("bridge", bridge_rounds, print_bridge),
        // The demo's real-time run, layout auto against none.
        ("layout", layout_rounds, print_layout),
        // The EPS as an FMU against the native plant.
        ("fmu", fmu_rounds, print_fmu),
        // The lockstep loop recorded as CSV, as Parquet, and (nearly) unrecorded.
        ("record", record_rounds, print_record),
        // The campaign figures alone.
        ("campaign", |bin, dir| campaign_speeds(bin, dir, 3), print_campaign),
    ];
    let asked = |name: &str| std::env::args().any(|a| a == name);
    let Some((name, run, print)) = parts.into_iter().find(|(name, ..)| asked(name)) else {
        return false;
    };
    let rounds = run(bin, dir);
    print(&rounds);
    let text = serde_json::to_string_pretty(&serde_json::json!({ name: rounds }));
    std::fs::write(dir.join(format!("{name}.json")), text.unwrap()).unwrap();
    true
}

fn main() {
    let status = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(["build", "--release", "--workspace", "--bins", "-q"])
        .current_dir(root())
        .status()
        .unwrap();
    assert!(status.success());
    let bin = root().join("target/release");
    let dir = root().join("target/bench-rig");
    let _ = std::fs::create_dir_all(&dir);
    let us = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN) / 1000.0;
    if one_part(&bin, &dir) {
        return;
    }

    // Baselines: iceoryx2 ping-pong of the rig's payloads, back to back (as iceoryx2's own
    // benchmark), and paced at 1 kHz with the real-time plant's timer, core and priority.
    let free = ["--n", "50000", "--warmup", "5000", "--cpu-ping", "0", "--cpu-pong", "1"];
    let paced = "--n 10000 --warmup 500 --cpu-ping 0 --cpu-pong 1 --rate 1000 --timer hybrid:500 \
                 --fifo 80 --mlock";
    let paced: Vec<&str> = paced.split_whitespace().collect();
    let paced10 =
        "--n 50000 --warmup 5000 --cpu-ping 0 --cpu-pong 1 --rate 10000 --timer hybrid:50 \
                   --fifo 80 --mlock";
    let paced10: Vec<&str> = paced10.split_whitespace().collect();
    let sc_rt = scenario(&dir, "rt1k", "realtime", 1000.0, 10.0, &bin);
    let sc_rt10 = scenario(&dir, "rt10k", "realtime", 10_000.0, 5.0, &bin);
    let sc_ls10 = scenario(&dir, "ls10k", "lockstep", 10_000.0, 10.0, &bin);
    let sc_ls1 = scenario(&dir, "ls1k", "lockstep", 1000.0, 50.0, &bin);
    let mut rounds = Vec::new();
    for i in 0..ROUNDS {
        let pp_free = pingpong(&bin, &free);
        let pp_paced = pingpong(&bin, &paced);
        let pp_paced10 = pingpong(&bin, &paced10);
        let out = dir.join(format!("rt1k-{i}"));
        let (rt, _) = monitor_run(&bin, &sc_rt, &out);
        let viewer = live_client();
        let (rt_live, _) =
            monitor_run_with(&bin, &sc_rt, &dir.join(format!("rt1k-live-{i}")), &["--live", LIVE]);
        let live_messages = viewer.join().unwrap_or(0);
        let (rt10, _) = monitor_run(&bin, &sc_rt10, &dir.join(format!("rt10k-{i}")));
        let out10 = dir.join(format!("ls10k-{i}"));
        let (ls10, _) = monitor_run(&bin, &sc_ls10, &out10);
        let out1 = dir.join(format!("ls1k-{i}"));
        let (ls1, _) = monitor_run(&bin, &sc_ls1, &out1);
        let cyc = cyclictest(10_000);
        rounds.push(serde_json::json!({
            "pingpong_ns": pp_free,
            "pingpong_paced_1khz_ns": pp_paced,
            "pingpong_paced_10khz_ns": pp_paced10,
            "rig_1khz": rt,
            "rig_1khz_live": rt_live,
            "live_messages_received": live_messages,
            "rig_10khz": rt10,
            "lockstep_steps_per_s_dt_0_1ms": steps_per_s(&out10),
            "lockstep_steps_per_s_dt_1ms": steps_per_s(&out1),
            "lockstep_gaps": ls10["sample_gaps"].as_u64().unwrap_or(u64::MAX)
                + ls1["sample_gaps"].as_u64().unwrap_or(u64::MAX),
            "cyclictest_us": cyc,
        }));
    }
    let speeds = campaign_speeds(&bin, &dir, 2);
    let med = |f: &dyn Fn(&serde_json::Value) -> f64| median(rounds.iter().map(f).collect());
    // Figures of one round: a rig run's round trip, a ping-pong's, and their ratio.
    type Of = Box<dyn Fn(&serde_json::Value) -> f64>;
    let rtt = |run: &'static str, q: &'static str| -> Of {
        Box::new(move |r| us(&r[run]["round_trip_ns"][q]))
    };
    let pp = |k: &'static str, q: &'static str| -> Of { Box::new(move |r| us(&r[k][q])) };
    let over = |run: &'static str, k: &'static str, q: &'static str| -> Of {
        Box::new(move |r| us(&r[run]["round_trip_ns"][q]) / us(&r[k][q]))
    };
    let ratio = |k: &'static str, q: &'static str| over("rig_1khz", k, q);
    let (free_k, paced_k, paced10_k) =
        ("pingpong_ns", "pingpong_paced_1khz_ns", "pingpong_paced_10khz_ns");
    let ratio10 = |k: &'static str, q: &'static str| over("rig_10khz", k, q);
    let jit = |r: &serde_json::Value| us(&r["rig_1khz"]["period_jitter_ns"]["p99"]);
    let wake = |r: &serde_json::Value| us(&r["rig_1khz"]["wake_latency_ns"]["p99"]);
    let cyc = |k: &'static str| {
        move |r: &serde_json::Value| r["cyclictest_us"][k].as_f64().unwrap_or(f64::NAN)
    };
    let num = |k: &'static str| move |r: &serde_json::Value| r[k].as_f64().unwrap_or(f64::NAN);

    println!("rig bench: medians of {ROUNDS} rounds (each round: baselines, then the rig)");
    let line = |label: &str, a: &Of, b: &Of, unit: &str| {
        println!("  {label:<30} p50 {:8.2}{unit}  p99.9 {:8.2}{unit}", med(a), med(b));
    };
    line("ping-pong, back to back", &pp(free_k, "p50"), &pp(free_k, "p99_9"), " µs");
    line("ping-pong, paced 1 kHz", &pp(paced_k, "p50"), &pp(paced_k, "p99_9"), " µs");
    line("ping-pong, paced 10 kHz", &pp(paced10_k, "p50"), &pp(paced10_k, "p99_9"), " µs");
    line("rig round trip, 1 kHz, busy", &rtt("rig_1khz", "p50"), &rtt("rig_1khz", "p99_9"), " µs");
    line("ratio rig / paced ping-pong", &ratio(paced_k, "p50"), &ratio(paced_k, "p99_9"), "");
    println!("  (targets: p50 1.2, p99.9 1.5)");
    line("ratio rig / back-to-back", &ratio(free_k, "p50"), &ratio(free_k, "p99_9"), "");
    line(
        "rig round trip, 10 kHz, busy",
        &rtt("rig_10khz", "p50"),
        &rtt("rig_10khz", "p99_9"),
        " µs",
    );
    line(
        "ratio rig / paced ping-pong",
        &ratio10(paced10_k, "p50"),
        &ratio10(paced10_k, "p99_9"),
        "",
    );
    line("ratio rig / back-to-back", &ratio10(free_k, "p50"), &ratio10(free_k, "p99_9"), "");
    line(
        "rig round trip, 1 kHz, --live",
        &rtt("rig_1khz_live", "p50"),
        &rtt("rig_1khz_live", "p99_9"),
        " µs",
    );
    let live_ratio = |q: &'static str| -> Of {
        Box::new(move |r| {
            us(&r["rig_1khz_live"]["round_trip_ns"][q]) / us(&r["rig_1khz"]["round_trip_ns"][q])
        })
    };
    line("ratio --live / without", &live_ratio("p50"), &live_ratio("p99_9"), "");
    println!(
        "  (the live viewer received {:.0} messages per run, median)",
        med(&num("live_messages_received"))
    );
    for (run, label) in [("rig_1khz", "1 kHz"), ("rig_10khz", "10 kHz")] {
        let part = |k: &'static str| med(&|r: &serde_json::Value| us(&r[run][k]["p50"]));
        println!(
            "  rig {label:<6} p50 parts: measurement hop {:.2}, controller turn {:.2}, command hop {:.2} µs",
            part("measurement_hop_ns"),
            part("controller_exec_ns"),
            part("command_hop_ns")
        );
    }
    for (i, r) in rounds.iter().enumerate() {
        let x = &r["rig_1khz"];
        println!(
            "  round {i}: 1 kHz run {} samples, {} gaps, {} overruns; 10 kHz run {} gaps, {} overruns; lockstep gaps {}",
            x["samples"], x["sample_gaps"], x["overruns"], r["rig_10khz"]["sample_gaps"],
            r["rig_10khz"]["overruns"], r["lockstep_gaps"]
        );
    }
    println!(
        "  plant 1 kHz period jitter p99 {:8.2} µs, wake latency p99 {:8.2} µs",
        med(&jit),
        med(&wake)
    );
    println!(
        "  cyclictest 1 kHz (FIFO 80, CPU 0)  period jitter p99 {:8.2} µs, wake latency p99 {:8.2} µs",
        med(&cyc("period_jitter_p99")),
        med(&cyc("p99"))
    );
    println!(
        "  plant / cyclictest p99: period jitter {:.2}, wake latency {:.2}   (target <= 1)",
        med(&|r| jit(r) / cyc("period_jitter_p99")(r)),
        med(&|r| wake(r) / cyc("p99")(r))
    );
    println!(
        "  lockstep throughput: {:.0} steps/s at dt = 0.1 ms, {:.0} steps/s at dt = 1 ms (target 200000)",
        med(&num("lockstep_steps_per_s_dt_0_1ms")),
        med(&num("lockstep_steps_per_s_dt_1ms"))
    );
    print_campaign(&speeds);
    let report = serde_json::json!({
        "campaign": speeds,
        "rounds": rounds,
        "median": {
            "ratio_p50_paced": med(&ratio(paced_k, "p50")),
            "ratio_p99_9_paced": med(&ratio(paced_k, "p99_9")),
            "ratio_p50_back_to_back": med(&ratio(free_k, "p50")),
            "ratio_p50_live_over_without": med(&live_ratio("p50")),
            "ratio_p99_9_live_over_without": med(&live_ratio("p99_9")),
            "ratio_p99_9_back_to_back": med(&ratio(free_k, "p99_9")),
            "ratio_p50_10khz_paced": med(&ratio10(paced10_k, "p50")),
            "ratio_p99_9_10khz_paced": med(&ratio10(paced10_k, "p99_9")),
            "ratio_p50_10khz_back_to_back": med(&ratio10(free_k, "p50")),
            "ratio_p99_9_10khz_back_to_back": med(&ratio10(free_k, "p99_9")),
            "plant_jitter_p99_us": med(&jit),
            "plant_wake_p99_us": med(&wake),
            "cyclictest_p99_us": med(&cyc("p99")),
            "cyclictest_period_jitter_p99_us": med(&cyc("period_jitter_p99")),
            "ratio_jitter_p99_plant_cyclictest": med(&|r| jit(r) / cyc("period_jitter_p99")(r)),
            "ratio_wake_p99_plant_cyclictest": med(&|r| wake(r) / cyc("p99")(r)),
            "lockstep_steps_per_s_dt_0_1ms": med(&num("lockstep_steps_per_s_dt_0_1ms")),
            "lockstep_steps_per_s_dt_1ms": med(&num("lockstep_steps_per_s_dt_1ms")),
        },
    });
    std::fs::write(dir.join("report.json"), serde_json::to_string_pretty(&report).unwrap())
        .unwrap();
}

/// The bridge's round trip over a veth pair between two network namespaces against a bare
/// The demo's real-time scenario (scenarios/paper_2Hz_realtime.toml, 8 s at 1 kHz) with
/// `layout = "auto"` (its default) and `"none"` (everything unpinned, the default before),
/// interleaved, 5 rounds.
fn layout_rounds(bin: &Path, dir: &Path) -> Vec<serde_json::Value> {
    let sc = root().join("scenarios/paper_2Hz_realtime.toml");
    let mut rounds = Vec::new();
    for i in 0..5 {
        let mut round = serde_json::Map::new();
        for layout in ["auto", "none"] {
            let out = dir.join(format!("layout-{layout}-{i}"));
            let set = format!("layout=\"{layout}\"");
            let (s, _) = monitor_run_with(bin, &sc, &out, &["--set", &set]);
            round.insert(
                layout.into(),
                serde_json::json!({
                    "overruns": s["overruns"],
                    "watchdog_events": s["watchdog_events"],
                    "period_jitter_p99_ns": s["period_jitter_ns"]["p99"],
                    "round_trip_p99_9_ns": s["round_trip_ns"]["p99_9"],
                    "why": s["layout"]["why"],
                }),
            );
        }
        eprintln!("layout bench: round {i} done");
        rounds.push(serde_json::Value::Object(round));
    }
    rounds
}

fn print_layout(rounds: &[serde_json::Value]) {
    let n = |r: &serde_json::Value, k: &str, f: &str| r[k][f].as_f64().unwrap_or(f64::NAN);
    let mut kept = 0;
    println!("layout bench: the demo's real-time run, auto against none, {} rounds", rounds.len());
    for (i, r) in rounds.iter().enumerate() {
        let (a, z) = (n(r, "auto", "overruns"), n(r, "none", "overruns"));
        // "At most a tenth of the overruns": with none at 0, auto must be at 0 too.
        let ok = a <= z / 10.0;
        kept += usize::from(ok);
        println!(
            "  round {i}: overruns auto {a} / none {z} ({}); period jitter p99 {:.1} / {:.1} µs; \
             watchdog events {} / {}; auto: {}",
            if ok { "at most a tenth" } else { "MORE than a tenth" },
            n(r, "auto", "period_jitter_p99_ns") / 1e3,
            n(r, "none", "period_jitter_p99_ns") / 1e3,
            n(r, "auto", "watchdog_events"),
            n(r, "none", "watchdog_events"),
            r["auto"]["why"][0].as_str().unwrap_or("?")
        );
    }
    println!(
        "  auto had at most a tenth of none's overruns in {kept} of {} rounds (goal: 4 of 5)",
        rounds.len()
    );
}

/// The scenario `native` (at `rate` Hz) with the exported EPS FMU `fmu` as its plant: the same
/// realistic plant, driver torque and control period, as the FMU's parameters.
fn as_fmu(native: &Path, fmu: &Path, rate: f64) -> PathBuf {
    let outputs: Vec<String> =
        rig_vocab::state::EPS_OUTPUTS.iter().map(|(n, _)| format!("{n:?}")).collect();
    let table = format!(
        "[fmu]\nfile = {:?}\ninputs = [\"I_m\"]\noutputs = [{}]\nset = {{ J_c = 0.04, delta_f_rack = 1, dt = {:?} }}\n",
        fmu.display().to_string(),
        outputs.join(", "),
        1.0 / rate
    );
    let text = std::fs::read_to_string(native).unwrap();
    let text = text
        .replace("preset = \"realistic\"\n", "")
        .replace("td = \"sine:2:2\"\n", "")
        .replace("[controller]", &format!("{table}[controller]"));
    let p = native
        .with_file_name(format!("{}_fmu.toml", native.file_stem().unwrap().to_string_lossy()));
    std::fs::write(&p, text).unwrap();
    p
}

/// Round by round, native then FMU: lockstep throughput at 1 kHz (20 s) and the 10 kHz
/// real-time round trip (5 s, the pinned layout), with the EPS as the native plant and as the
/// FMU `plant-proc export-fmu` writes.
fn fmu_rounds(bin: &Path, dir: &Path) -> Vec<serde_json::Value> {
    let fmu = dir.join("eps.fmu");
    sh(Command::new(bin.join("plant-proc")).args(["export-fmu", "--force", "--out"]).arg(&fmu));
    let ls = scenario(dir, "fmu_ls1k", "lockstep", 1000.0, 20.0, bin);
    let rt = scenario(dir, "fmu_rt10k", "realtime", 10_000.0, 5.0, bin);
    let (ls_fmu, rt_fmu) = (as_fmu(&ls, &fmu, 1000.0), as_fmu(&rt, &fmu, 10_000.0));
    let mut rounds = Vec::new();
    for i in 0..ROUNDS {
        let mut round = serde_json::Map::new();
        for (plant, ls, rt) in [("native", &ls, &rt), ("fmu", &ls_fmu, &rt_fmu)] {
            let out = dir.join(format!("fmu-ls-{plant}-{i}"));
            let (s, _) = monitor_run(bin, ls, &out);
            let (r, _) = monitor_run(bin, rt, &dir.join(format!("fmu-rt-{plant}-{i}")));
            round.insert(
                plant.into(),
                serde_json::json!({
                    "lockstep_steps_per_s": steps_per_s(&out),
                    "lockstep_gaps": s["sample_gaps"],
                    "rt10k_round_trip_ns": r["round_trip_ns"],
                    "rt10k_overruns": r["overruns"],
                    "rt10k_gaps": r["sample_gaps"],
                }),
            );
        }
        eprintln!("fmu bench: round {i} done");
        rounds.push(serde_json::Value::Object(round));
    }
    rounds
}

fn print_fmu(rounds: &[serde_json::Value]) {
    let med = |plant: &str, f: &dyn Fn(&serde_json::Value) -> f64| {
        median(rounds.iter().map(|r| f(&r[plant])).collect())
    };
    let steps = |r: &serde_json::Value| r["lockstep_steps_per_s"].as_f64().unwrap_or(f64::NAN);
    let rt = |q: &'static str| {
        move |r: &serde_json::Value| r["rt10k_round_trip_ns"][q].as_f64().unwrap_or(f64::NAN)
    };
    println!("fmu bench: medians of {} rounds, native plant then the EPS as an FMU", rounds.len());
    let (sn, sf) = (med("native", &steps), med("fmu", &steps));
    println!(
        "  lockstep 1 kHz: native {sn:.0} steps/s, FMU {sf:.0} steps/s, ratio {:.2} (goal >= 0.7)",
        sf / sn
    );
    for q in ["p50", "p99", "p99_9"] {
        let (a, b) = (med("native", &rt(q)), med("fmu", &rt(q)));
        println!(
            "  10 kHz round trip {q}: native {:.1} µs, FMU {:.1} µs, ratio {:.2}",
            a / 1e3,
            b / 1e3,
            b / a
        );
    }
    for (i, r) in rounds.iter().enumerate() {
        println!(
            "  round {i}: steps/s {:.0} / {:.0}; 10 kHz overruns {} / {}, gaps {} / {}",
            steps(&r["native"]),
            steps(&r["fmu"]),
            r["native"]["rt10k_overruns"],
            r["fmu"]["rt10k_overruns"],
            r["native"]["rt10k_gaps"],
            r["fmu"]["rt10k_gaps"]
        );
    }
}

/// Zenoh ping-pong of the same payloads over the same pair, round by round: a lockstep run
/// through the bridge minus the same run with the controller on the plant's host is what the
/// bridge adds. The controller host's agent and pong stay up across the rounds.
fn bridge_rounds(bin: &Path, dir: &Path) -> Vec<serde_json::Value> {
    let net = match netns::NetPair::new() {
        Ok(n) => n,
        Err(why) => {
            eprintln!("bridge bench: SKIPPED, cannot make two network namespaces: {why}");
            return Vec::new();
        }
    };
    let spawn = |args: &[&str]| {
        net.command(&net.ctrl_ns, &bin.join("rig-bridge"))
            .args(args)
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    let (agent_at, pong_at) = (net.endpoint(7447), net.endpoint(7448));
    let mut agent = spawn(&["serve", "--listen", &agent_at]);
    let mut pong = spawn(&["pong", "--listen", &pong_at]);
    let here = scenario(dir, "br_here", "lockstep", 1000.0, 10.0, bin);
    let far = dir.join("br_far.toml");
    // The controller at the agent waits as ctrl-proc does by default (it spins a while, then
    // yields), not spinning pinned to CPU 1 as the local run's: here both hosts share this
    // machine's two cores with the bridges and Zenoh's threads, which a spinning controller
    // would starve.
    let local_ctrl = format!(
        "\"{}\", \"run\", \"--wait\", \"busy\", \"--cpu\", \"1\"",
        bin.join("ctrl-proc").display()
    );
    let text = std::fs::read_to_string(&here)
        .unwrap()
        .replace(&local_ctrl, "\"{bin}/ctrl-proc\", \"run\"");
    assert!(text.contains("{bin}/ctrl-proc"), "the bench scenario's controller changed");
    std::fs::write(&far, format!("{text}host = \"{agent_at}\"\n")).unwrap();
    let mut rounds = Vec::new();
    for i in 0..ROUNDS {
        let o = sh(net.command(&net.plant_ns, &bin.join("rig-bridge")).args([
            "ping",
            "--connect",
            &pong_at,
            "--count",
            "10000",
            "--warmup",
            "500",
        ]));
        let bare: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let (local, _) = monitor_run(bin, &here, &dir.join(format!("br_here-{i}")));
        let t0 = Instant::now();
        sh(net.command(&net.plant_ns, &bin.join("monitor")).args([
            "run",
            "--force",
            "--scenario",
            far.to_str().unwrap(),
            "--out",
            dir.join(format!("br_far-{i}")).to_str().unwrap(),
        ]));
        let wall = t0.elapsed().as_secs_f64();
        let summary = std::fs::read_to_string(dir.join(format!("br_far-{i}/summary.json")));
        let bridged: serde_json::Value = serde_json::from_str(&summary.unwrap()).unwrap();
        let p50 = |v: &serde_json::Value| v["round_trip_ns"]["p50"].as_f64().unwrap_or(f64::NAN);
        let added = p50(&bridged) - p50(&local);
        let bare_p50 = bare["p50_ns"].as_f64().unwrap_or(f64::NAN);
        rounds.push(serde_json::json!({
            "bare_zenoh_ns": bare,
            "local_round_trip_ns": local["round_trip_ns"],
            "bridged_round_trip_ns": bridged["round_trip_ns"],
            "bridged_beyond_host": bridged["beyond_host"],
            "bridged_samples": bridged["samples"],
            "bridged_wall_s": wall,
            "added_p50_ns": added,
            "ratio_to_bare": added / bare_p50,
        }));
    }
    let _ = Command::new("kill")
        .args(["-TERM", &agent.id().to_string(), &pong.id().to_string()])
        .status();
    let _ = (agent.wait(), pong.wait());
    rounds
}

fn print_bridge(rounds: &[serde_json::Value]) {
    println!("| round | bare Zenoh p50 (µs) | local round trip p50 | bridged p50 | added p50 | ratio to bare | network p50 | remote hops p50 |");
    println!("|---|---|---|---|---|---|---|---|");
    let us = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN) / 1000.0;
    for (i, r) in rounds.iter().enumerate() {
        println!(
            "| {i} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.1} | {:.1} |",
            us(&r["bare_zenoh_ns"]["p50_ns"]),
            us(&r["local_round_trip_ns"]["p50"]),
            us(&r["bridged_round_trip_ns"]["p50"]),
            us(&r["added_p50_ns"]),
            r["ratio_to_bare"].as_f64().unwrap_or(f64::NAN),
            us(&r["bridged_beyond_host"]["network_ns"]["p50"]),
            us(&r["bridged_beyond_host"]["remote_hops_ns"]["p50"]),
        );
    }
    let ratios: Vec<f64> =
        rounds.iter().map(|r| r["ratio_to_bare"].as_f64().unwrap_or(f64::NAN)).collect();
    println!("median ratio of the bridge's added round trip to a bare Zenoh round trip: {:.2} (goal <= 1.2)", median(ratios));
}

/// Steps per second between the first and last sample of a samples.parquet (as
/// [`steps_per_s`]).
fn parquet_steps_per_s(out: &Path) -> f64 {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    let f = std::fs::File::open(out.join("samples.parquet")).unwrap();
    let reader = SerializedFileReader::new(f).unwrap();
    let names: Vec<String> = reader
        .metadata()
        .file_metadata()
        .schema_descr()
        .columns()
        .iter()
        .map(|c| c.name().to_string())
        .collect();
    let col = |n: &str| names.iter().position(|h| h == n).unwrap();
    let (iseq, it) = (col("seq"), col("t_pub_ns"));
    let rows: Vec<(f64, f64)> = reader
        .get_row_iter(None)
        .unwrap()
        .map(|r| {
            let r = r.unwrap();
            let get = |i: usize| match r.get_column_iter().nth(i).map(|(_, v)| v) {
                Some(parquet::record::Field::ULong(x)) => *x as f64,
                Some(parquet::record::Field::Long(x)) => *x as f64,
                other => panic!("{other:?}"),
            };
            (get(iseq), get(it))
        })
        .collect();
    let (a, b) = (rows[0], rows[rows.len() - 1]);
    (b.0 - a.0) / ((b.1 - a.1) * 1e-9)
}

/// Round by round, interleaved: the 10 kHz lockstep run (10 s, 100,000 steps, the pinned
/// layout) with every 1000th sample recorded (the loop's own speed), every sample as CSV, and
/// every sample as Parquet; run.mcap is written in all three.
fn record_rounds(bin: &Path, dir: &Path) -> Vec<serde_json::Value> {
    let base = scenario(dir, "rec_ls10k", "lockstep", 10_000.0, 10.0, bin);
    let text = std::fs::read_to_string(&base).unwrap();
    let variant = |name: &str, extra: &str| {
        let p = dir.join(format!("rec_ls10k_{name}.toml"));
        std::fs::write(&p, format!("{text}{extra}")).unwrap();
        p
    };
    let sparse = dir.join("rec_ls10k_sparse.toml");
    std::fs::write(
        &sparse,
        text.replace("td = \"sine:2:2\"\n", "td = \"sine:2:2\"\nrecord_every = 1000\n"),
    )
    .unwrap();
    let csv = variant("csv", "");
    let parquet = variant("parquet", "[record]\nformat = \"parquet\"\n");
    let mut rounds = Vec::new();
    for i in 0..ROUNDS {
        let mut round = serde_json::Map::new();
        for (name, sc) in [("every_1000th", &sparse), ("csv", &csv), ("parquet", &parquet)] {
            let out = dir.join(format!("rec-{name}-{i}"));
            let (s, wall) = monitor_run(bin, sc, &out);
            let steps =
                if name == "parquet" { parquet_steps_per_s(&out) } else { steps_per_s(&out) };
            round.insert(
                name.into(),
                serde_json::json!({
                    "steps_per_s": steps,
                    "wall_s": wall,
                    "gaps": s["sample_gaps"],
                    "encoded_after_s": s["recording_encoded_after_s"],
                    "stalls": s["recording_stalls"],
                }),
            );
        }
        eprintln!("record bench: round {i} done");
        rounds.push(serde_json::Value::Object(round));
    }
    rounds
}

fn print_record(rounds: &[serde_json::Value]) {
    let steps = |r: &serde_json::Value, k: &str| r[k]["steps_per_s"].as_f64().unwrap_or(f64::NAN);
    let med = |k: &str| median(rounds.iter().map(|r| steps(r, k)).collect());
    let base = med("every_1000th");
    println!("record bench: medians of {} rounds, 10 kHz lockstep, 100,000 steps", rounds.len());
    for k in ["every_1000th", "csv", "parquet"] {
        println!(
            "  {k}: {:.0} steps/s, {:.2} of every_1000th's (goal for a recording: >= 0.85)",
            med(k),
            med(k) / base
        );
    }
    for (i, r) in rounds.iter().enumerate() {
        println!(
            "  round {i}: {:.0} / {:.0} / {:.0} steps/s",
            steps(r, "every_1000th"),
            steps(r, "csv"),
            steps(r, "parquet")
        );
    }
    // The loop's speed is not the whole run's: a lockstep recording is encoded after the loop.
    let wall = |k: &str| {
        median(rounds.iter().map(|r| r[k]["wall_s"].as_f64().unwrap_or(f64::NAN)).collect())
    };
    let after = |k: &str| {
        median(rounds.iter().map(|r| r[k]["encoded_after_s"].as_f64().unwrap_or(0.0)).collect())
    };
    for k in ["every_1000th", "csv", "parquet"] {
        println!(
            "  {k}: the whole run {:.2} s of wall time (median), of which {:.2} s encoding after the loop",
            wall(k),
            after(k)
        );
    }
}
