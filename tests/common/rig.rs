//! Helpers of the rig tests: a scenario builder (`scenario`, `with_lines`), the run-folder
//! reader (`summary`, `read_csv`), and the offline runs the rig is compared with.

use super::{bin, root, run, stderr};
use std::path::{Path, PathBuf};

pub fn cert() -> PathBuf {
    root().join("scenarios/cert_realistic_io.json")
}

pub fn scenario(
    dir: &Path,
    name: &str,
    mode: &str,
    duration: f64,
    td: &str,
    controller: &[String],
) -> PathBuf {
    let cmd: Vec<String> = controller.iter().map(|a| format!("{a:?}")).collect();
    let text = format!(
        "name = \"{name}\"\ninstance = \"t-{name}-{pid}\"\npreset = \"realistic\"\nmode = \"{mode}\"\nrate_hz = 1000\nduration = {duration}\ntd = \"{td}\"\n\n[controller]\ncommand = [{}]\n",
        cmd.join(", "),
        pid = std::process::id()
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

pub fn pdc_controller() -> Vec<String> {
    vec![
        bin("ctrl-proc").display().to_string(),
        "run".into(),
        "--cert".into(),
        cert().display().to_string(),
    ]
}

pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows =
        lines.map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect()).collect();
    (head, rows)
}

pub fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

pub fn monitor(scenario: &Path, out: &Path) -> std::process::Output {
    run(
        "monitor",
        &["run", "--scenario", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()],
    )
}

pub type Table = (Vec<String>, Vec<Vec<f64>>);

/// Runs `ctrl-proc simulate` of the PDC scenario (`sine:2:2`) for `duration` s with `extra`
/// flags into the CSV `offline`.
pub fn simulate_offline(offline: &Path, duration: &str, extra: &[&str]) {
    let cert = cert();
    let mut args = vec!["simulate", "--preset", "realistic", "--cert", cert.to_str().unwrap()];
    args.extend(["--td", "sine:2:2", "--duration", duration, "--out", offline.to_str().unwrap()]);
    args.extend(extra);
    let o = run("ctrl-proc", &args);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Runs the offline simulation of the 3 s PDC scenario with `extra` flags into `offline` and
/// returns both tables and the largest difference of the states and T_sen between the rig's
/// samples (columns NAME + `suffix`) and the offline rows.
pub fn against_offline(
    run_dir: &Path,
    offline: &Path,
    extra: &[&str],
    suffix: &str,
) -> (Table, Table, f64) {
    simulate_offline(offline, "3", extra);
    let (ha, ra): Table = read_csv(&run_dir.join("samples.csv"));
    let (hb, rb): Table = read_csv(offline);
    assert_eq!(ra.len(), rb.len());
    let col = |h: &[String], n: &str| h.iter().position(|x| x == n).unwrap();
    let mut worst: f64 = 0.0;
    for name in ["theta_c", "omega_c", "theta_m", "omega_m", "x_r", "v_r", "beta", "gamma", "T_sen"]
    {
        let (ia, ib) = (col(&ha, &format!("{name}{suffix}")), col(&hb, name));
        for (a, b) in ra.iter().zip(&rb) {
            worst = worst.max((a[ia] - b[ib]).abs());
        }
    }
    ((ha, ra), (hb, rb), worst)
}

pub fn with_lines(path: &Path, extra: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    let (head, ctrl) = text.split_once("\n[controller]").unwrap();
    std::fs::write(path, format!("{head}\n{extra}\n[controller]{ctrl}")).unwrap();
}

/// `monitor ARGS` (a live control), retried for up to 10 s until it succeeds: the rig it
/// names may still be starting.
pub fn live(args: &[&str]) -> std::process::Output {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    loop {
        let o = run("monitor", args);
        if o.status.success() || std::time::Instant::now() > deadline {
            return o;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

pub fn instance_of(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let line = text.lines().find(|l| l.starts_with("instance")).unwrap();
    line.split('"').nth(1).unwrap().to_string()
}

/// The processes of rig `instance` (by pid): the plant names the instance on its command
/// line, every process the monitor starts has it in its environment.
pub fn rig_processes(instance: &str) -> Vec<String> {
    let env = format!("EPS_HIL_INSTANCE={instance}");
    processes_where(|cmdline, environ| {
        let hit = |b: &[u8]| {
            b.split(|&c| c == 0).any(|a| a == instance.as_bytes() || a == env.as_bytes())
        };
        hit(cmdline) || hit(environ)
    })
}

/// The running processes (by pid, zombies left out, this one too) whose command line and
/// environment (NUL-separated, as /proc holds them) satisfy `keep`.
pub fn processes_where(keep: impl Fn(&[u8], &[u8]) -> bool) -> Vec<String> {
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let pid = entry.file_name().to_string_lossy().into_owned();
        if pid.parse::<u32>().is_err() || pid == std::process::id().to_string() {
            continue;
        }
        let read = |f: &str| std::fs::read(entry.path().join(f)).unwrap_or_default();
        // A zombie (ended, not yet reaped) is not running.
        let state =
            String::from_utf8_lossy(&read("stat")).split(") ").nth(1).unwrap_or("").to_string();
        if state.starts_with('Z') {
            continue;
        }
        if keep(&read("cmdline"), &read("environ")) {
            pids.push(pid);
        }
    }
    pids
}

/// `monitor run` of `scenario` into `out`, started in the background (stdout dropped, stderr
/// kept for the test to read).
pub fn spawn_monitor(scenario: &Path, out: &Path) -> std::process::Child {
    spawn_monitor_with(std::process::Command::new(bin("monitor")), scenario, out)
}

/// `spawn_monitor` with `monitor`, the command that starts the monitor (in a network
/// namespace, say).
pub fn spawn_monitor_with(
    mut monitor: std::process::Command,
    scenario: &Path,
    out: &Path,
) -> std::process::Child {
    monitor
        .args(["run", "--scenario", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}
