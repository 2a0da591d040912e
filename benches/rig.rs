//! Rig performance (issue 4, section 8), measured in one run against baselines from the same
//! run: the sensor-to-actuator round trip against a bare iceoryx2 ping-pong of the same
//! payloads, lockstep throughput, and the plant's 1 kHz timing against cyclictest.
//!
//! cargo bench --bench rig         (installs rt-tests for cyclictest when run as root)
//! Writes target/bench-rig/report.json.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn sh(cmd: &mut Command) -> std::process::Output {
    let o = cmd.output().expect("cannot run command");
    assert!(o.status.success(), "{:?} failed: {}", cmd, String::from_utf8_lossy(&o.stderr));
    o
}

fn scenario(dir: &Path, name: &str, mode: &str, rate: f64, duration: f64, bin: &Path) -> PathBuf {
    let text = format!(
        "name = \"{name}\"\npreset = \"realistic\"\nmode = \"{mode}\"\nrate_hz = {rate}\nduration = {duration}\ntd = \"sine:2:2\"\n\
         plant_args = [\"--timer\", \"hybrid\"]\n[controller]\ncommand = [\"{}\", \"run\", \"--wait\", \"busy\", \"--cert\", \"{}\"]\n",
        bin.join("ctrl-proc").display(),
        root().join("scenarios/cert_realistic_io.json").display()
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn monitor_run(bin: &Path, sc: &Path, out: &Path) -> (serde_json::Value, f64) {
    let t0 = Instant::now();
    sh(Command::new(bin.join("monitor")).args([
        "run",
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    let wall = t0.elapsed().as_secs_f64();
    let s =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    (s, wall)
}

/// Steps per second between the first and the last sample's publish stamps.
fn steps_per_s(out: &Path) -> f64 {
    let text = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = head.iter().position(|h| *h == "t_pub_ns").unwrap();
    let stamps: Vec<f64> = lines.map(|l| l.split(',').nth(i).unwrap().parse().unwrap()).collect();
    (stamps.len() - 1) as f64 / ((stamps[stamps.len() - 1] - stamps[0]) * 1e-9)
}

/// p99 (µs) from cyclictest's histogram output, or None when cyclictest is unavailable.
fn cyclictest_p99(loops: u64) -> Option<(f64, f64, f64)> {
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
        .args(["-t1", "-i1000", "-l", &loops.to_string(), "-q", "-h", "2000", "-p", "0"])
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&o.stdout);
    let mut hist: Vec<(f64, f64)> = Vec::new();
    let mut max = f64::NAN;
    for line in text.lines() {
        let parts: Vec<&str> = line.split_whitespace().collect();
        if parts.len() == 2 && !line.starts_with('#') {
            if let (Ok(v), Ok(c)) = (parts[0].parse::<f64>(), parts[1].parse::<f64>()) {
                hist.push((v, c));
            }
        }
        if line.starts_with("# Max Latencies:") {
            max = parts.last().and_then(|v| v.parse().ok()).unwrap_or(f64::NAN);
        }
    }
    let total: f64 = hist.iter().map(|h| h.1).sum();
    if total == 0.0 {
        return None;
    }
    let quant = |q: f64| {
        let mut acc = 0.0;
        for &(v, c) in &hist {
            acc += c;
            if acc >= q * total {
                return v;
            }
        }
        f64::NAN
    };
    Some((quant(0.5), quant(0.99), max))
}

fn main() {
    let status = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(["build", "--release", "--bins", "-q"])
        .current_dir(root())
        .status()
        .unwrap();
    assert!(status.success());
    let bin = root().join("target/release");
    let dir = root().join("target/bench-rig");
    let _ = std::fs::create_dir_all(&dir);

    let pp =
        sh(Command::new(bin.join("monitor"))
            .args(["pingpong", "--n", "50000", "--warmup", "5000"]));
    let pp: serde_json::Value = serde_json::from_slice(&pp.stdout).unwrap();

    let sc = scenario(&dir, "rt1k", "realtime", 1000.0, 10.0, &bin);
    let (rt, _) = monitor_run(&bin, &sc, &dir.join("rt1k"));
    let us = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN) / 1000.0;
    let r = &rt["round_trip_ns"];
    let (p50_ratio, p999_ratio) =
        (us(&r["p50"]) / us(&pp["p50"]), us(&r["p99_9"]) / us(&pp["p99_9"]));

    let sc = scenario(&dir, "ls10k", "lockstep", 10_000.0, 10.0, &bin);
    let (ls10, _) = monitor_run(&bin, &sc, &dir.join("ls10k"));
    let ls10_rate = steps_per_s(&dir.join("ls10k"));
    let sc = scenario(&dir, "ls1k", "lockstep", 1000.0, 20.0, &bin);
    let (_, _) = monitor_run(&bin, &sc, &dir.join("ls1k"));
    let ls1_rate = steps_per_s(&dir.join("ls1k"));

    let cyc = cyclictest_p99(10_000);

    println!("rig bench (one run, this machine)");
    println!(
        "  bare ping-pong round trip      p50 {:8.2} µs  p99.9 {:8.2} µs",
        us(&pp["p50"]),
        us(&pp["p99_9"])
    );
    println!(
        "  rig round trip, 1 kHz, busy    p50 {:8.2} µs  p99.9 {:8.2} µs",
        us(&r["p50"]),
        us(&r["p99_9"])
    );
    println!("  ratio rig / ping-pong          p50 {p50_ratio:8.2}     p99.9 {p999_ratio:8.2}   (targets 1.2, 1.5)");
    println!(
        "  1 kHz run: {} samples, {} gaps, {} overruns",
        rt["samples"], rt["sample_gaps"], rt["overruns"]
    );
    println!(
        "  plant period jitter p99 {:8.2} µs, wake latency p50 {:8.2} µs p99 {:8.2} µs",
        us(&rt["period_jitter_ns"]["p99"]),
        us(&rt["wake_latency_ns"]["p50"]),
        us(&rt["wake_latency_ns"]["p99"])
    );
    match cyc {
        Some((p50, p99, max)) => println!(
            "  cyclictest 1 kHz wake latency p50 {p50:8.2} µs p99 {p99:8.2} µs max {max} µs"
        ),
        None => println!("  cyclictest: not available"),
    }
    println!("  lockstep throughput: {ls10_rate:.0} steps/s at dt = 0.1 ms, {ls1_rate:.0} steps/s at dt = 1 ms (target 200000); gaps {}", ls10["sample_gaps"]);
    let report = serde_json::json!({
        "pingpong_ns": pp,
        "rig_round_trip_ns": r,
        "ratio_p50": p50_ratio,
        "ratio_p99_9": p999_ratio,
        "rig_1khz": rt,
        "lockstep_steps_per_s_dt_0_1ms": ls10_rate,
        "lockstep_steps_per_s_dt_1ms": ls1_rate,
        "cyclictest_us": cyc.map(|(a, b, c)| serde_json::json!({"p50": a, "p99": b, "max": c})),
    });
    std::fs::write(dir.join("report.json"), serde_json::to_string_pretty(&report).unwrap())
        .unwrap();
}
