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

/// The two-core layout of README "Timing": controller alone on CPU 1, plant and monitor on
/// CPU 0; the real-time plant at SCHED_FIFO 80 with mlockall (the lockstep plant spins and
/// would starve the monitor on its core at FIFO, so it stays SCHED_OTHER).
fn scenario(dir: &Path, name: &str, mode: &str, rate: f64, duration: f64, bin: &Path) -> PathBuf {
    let fifo = if mode == "realtime" { ", \"--fifo\", \"80\", \"--mlock\"" } else { "" };
    let text = format!(
        "name = \"{name}\"\npreset = \"realistic\"\nmode = \"{mode}\"\nrate_hz = {rate}\nduration = {duration}\ntd = \"sine:2:2\"\n\
         monitor_cpu = 0\nplant_args = [\"--timer\", \"hybrid\", \"--cpu\", \"0\"{fifo}]\n\
         [controller]\ncommand = [\"{}\", \"run\", \"--wait\", \"busy\", \"--cpu\", \"1\", \"--cert\", \"{}\"]\n",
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

/// p50, p99 and max (µs) of cyclictest's wake latency at 1 kHz, with the real-time plant's
/// scheduling (SCHED_FIFO 80, CPU 0, mlockall), or None when cyclictest is unavailable.
fn cyclictest(loops: u64) -> Option<(f64, f64, f64)> {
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
        .args(["-t1", "-i1000", "-l", &loops.to_string(), "-q", "-h", "2000"])
        .args(["-p", "80", "-a", "0", "-m"])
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

/// Rounds of each measurement; figures are medians over the rounds, taken in turn so that a
/// noisy minute of this shared machine hits rig and baseline alike.
const ROUNDS: usize = 3;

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

    // Baselines: iceoryx2 ping-pong of the rig's payloads, back to back (as iceoryx2's own
    // benchmark), and paced at 1 kHz with the real-time plant's timer, core and priority.
    let free = ["--n", "50000", "--warmup", "5000", "--cpu-ping", "0", "--cpu-pong", "1"];
    let paced = [
        "--n",
        "10000",
        "--warmup",
        "500",
        "--cpu-ping",
        "0",
        "--cpu-pong",
        "1",
        "--rate",
        "1000",
        "--fifo",
        "80",
        "--mlock",
    ];
    let sc_rt = scenario(&dir, "rt1k", "realtime", 1000.0, 10.0, &bin);
    let sc_ls10 = scenario(&dir, "ls10k", "lockstep", 10_000.0, 10.0, &bin);
    let sc_ls1 = scenario(&dir, "ls1k", "lockstep", 1000.0, 50.0, &bin);
    let mut rounds = Vec::new();
    for i in 0..ROUNDS {
        let pp_free = pingpong(&bin, &free);
        let pp_paced = pingpong(&bin, &paced);
        let out = dir.join(format!("rt1k-{i}"));
        let (rt, _) = monitor_run(&bin, &sc_rt, &out);
        let out10 = dir.join(format!("ls10k-{i}"));
        let (ls10, _) = monitor_run(&bin, &sc_ls10, &out10);
        let out1 = dir.join(format!("ls1k-{i}"));
        let (ls1, _) = monitor_run(&bin, &sc_ls1, &out1);
        let cyc = cyclictest(10_000);
        rounds.push(serde_json::json!({
            "pingpong_ns": pp_free,
            "pingpong_paced_1khz_ns": pp_paced,
            "rig_1khz": rt,
            "lockstep_steps_per_s_dt_0_1ms": steps_per_s(&out10),
            "lockstep_steps_per_s_dt_1ms": steps_per_s(&out1),
            "lockstep_gaps": ls10["sample_gaps"].as_u64().unwrap_or(u64::MAX)
                + ls1["sample_gaps"].as_u64().unwrap_or(u64::MAX),
            "cyclictest_us": cyc.map(|(a, b, c)| serde_json::json!({"p50": a, "p99": b, "max": c})),
        }));
    }
    let med = |f: &dyn Fn(&serde_json::Value) -> f64| median(rounds.iter().map(f).collect());
    let rt = |q: &'static str| move |r: &serde_json::Value| us(&r["rig_1khz"]["round_trip_ns"][q]);
    let pp = |k: &'static str, q: &'static str| move |r: &serde_json::Value| us(&r[k][q]);
    let ratio = |k: &'static str, q: &'static str| {
        move |r: &serde_json::Value| us(&r["rig_1khz"]["round_trip_ns"][q]) / us(&r[k][q])
    };
    let (free_k, paced_k) = ("pingpong_ns", "pingpong_paced_1khz_ns");
    let jit = |r: &serde_json::Value| us(&r["rig_1khz"]["period_jitter_ns"]["p99"]);
    let wake = |r: &serde_json::Value| us(&r["rig_1khz"]["wake_latency_ns"]["p99"]);
    let cyc99 = |r: &serde_json::Value| r["cyclictest_us"]["p99"].as_f64().unwrap_or(f64::NAN);
    let num = |k: &'static str| move |r: &serde_json::Value| r[k].as_f64().unwrap_or(f64::NAN);

    println!("rig bench: medians of {ROUNDS} rounds (each round: baselines, then the rig)");
    println!(
        "  ping-pong, back to back       p50 {:8.2} µs  p99.9 {:8.2} µs",
        med(&pp(free_k, "p50")),
        med(&pp(free_k, "p99_9"))
    );
    println!(
        "  ping-pong, paced 1 kHz        p50 {:8.2} µs  p99.9 {:8.2} µs",
        med(&pp(paced_k, "p50")),
        med(&pp(paced_k, "p99_9"))
    );
    println!(
        "  rig round trip, 1 kHz, busy   p50 {:8.2} µs  p99.9 {:8.2} µs",
        med(&rt("p50")),
        med(&rt("p99_9"))
    );
    println!(
        "  ratio rig / paced ping-pong   p50 {:8.2}     p99.9 {:8.2}   (targets 1.2, 1.5)",
        med(&ratio(paced_k, "p50")),
        med(&ratio(paced_k, "p99_9"))
    );
    println!(
        "  ratio rig / back-to-back      p50 {:8.2}     p99.9 {:8.2}",
        med(&ratio(free_k, "p50")),
        med(&ratio(free_k, "p99_9"))
    );
    for (i, r) in rounds.iter().enumerate() {
        let x = &r["rig_1khz"];
        println!(
            "  round {i}: 1 kHz run {} samples, {} gaps, {} overruns; lockstep gaps {}",
            x["samples"], x["sample_gaps"], x["overruns"], r["lockstep_gaps"]
        );
    }
    println!(
        "  plant 1 kHz period jitter p99 {:8.2} µs, wake latency p99 {:8.2} µs",
        med(&jit),
        med(&wake)
    );
    println!(
        "  cyclictest 1 kHz (FIFO 80, CPU 0) wake latency p99 {:8.2} µs; plant jitter / cyclictest p99 {:.2}",
        med(&cyc99),
        med(&|r| jit(r) / cyc99(r))
    );
    println!(
        "  lockstep throughput: {:.0} steps/s at dt = 0.1 ms, {:.0} steps/s at dt = 1 ms (target 200000)",
        med(&num("lockstep_steps_per_s_dt_0_1ms")),
        med(&num("lockstep_steps_per_s_dt_1ms"))
    );
    let report = serde_json::json!({
        "rounds": rounds,
        "median": {
            "ratio_p50_paced": med(&ratio(paced_k, "p50")),
            "ratio_p99_9_paced": med(&ratio(paced_k, "p99_9")),
            "ratio_p50_back_to_back": med(&ratio(free_k, "p50")),
            "ratio_p99_9_back_to_back": med(&ratio(free_k, "p99_9")),
            "plant_jitter_p99_us": med(&jit),
            "plant_wake_p99_us": med(&wake),
            "cyclictest_p99_us": med(&cyc99),
            "lockstep_steps_per_s_dt_0_1ms": med(&num("lockstep_steps_per_s_dt_0_1ms")),
            "lockstep_steps_per_s_dt_1ms": med(&num("lockstep_steps_per_s_dt_1ms")),
        },
    });
    std::fs::write(dir.join("report.json"), serde_json::to_string_pretty(&report).unwrap())
        .unwrap();
}
