//! Faults of the processes themselves: a rogue controller, a killed plant, SIGKILL of all, a
//! schema mismatch.

use crate::common::rig::{cert, instance_of, monitor, pdc_controller, read_csv, scenario, summary};
use crate::common::{bin, run, scratch, stderr};
use std::process::Command;

/// A controller meeting a plant of another schema version says so, naming both versions.
#[test]
fn schema_version_mismatch_is_reported() {
    let instance = format!("t-schema-{}", std::process::id());
    let mut plant = Command::new(bin("plant-proc"))
        .args([
            "run",
            "--instance",
            &instance,
            "--td",
            "sine:1:1",
            "--duration",
            "1",
            "--mode",
            "lockstep",
            "--announce-schema",
            "99",
            "--connect-timeout",
            "5",
        ])
        .spawn()
        .unwrap();
    let o = run(
        "ctrl-proc",
        &[
            "run",
            "--instance",
            &instance,
            "--cert",
            cert().to_str().unwrap(),
            "--idle-timeout",
            "5",
        ],
    );
    let _ = plant.kill();
    let _ = plant.wait();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("version 99") && e.contains(&format!("version {}", shm_schema::SCHEMA_VERSION)),
        "{e}"
    );
}

/// A rogue controller (NaN, ±inf, 1e12 A, stale and repeated answers): every bad command is
/// rejected or clamped and counted, the watchdog covers the gaps, and the plant runs on with a
/// finite current within its limit. In lockstep, so that every sample gets its rogue answer
/// (in real time a loaded machine makes the controller skip samples, and the counts vary;
/// the plant's checks are the same code in both modes).
#[test]
fn a_rogue_controller_cannot_corrupt_the_plant() {
    let d = scratch("rig_rogue");
    let mut ctrl = pdc_controller();
    ctrl.push("--rogue".into());
    let sc = scenario(&d, "rogue", "lockstep", 2.0, "sine:2:2", &ctrl);
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["samples"], 2001, "{s}");
    // Per 6 samples: NaN, +inf, -inf rejected; 1e12 clamped; a repeat rejected; an answer to a
    // sample 3 periods old counted late. The final sample's counters cover samples 0..2000.
    let rejected = (0..2000u64).filter(|k| k % 6 != 0).count();
    let late = (0..2000u64).filter(|k| k % 6 == 5).count();
    assert_eq!(
        (s["rejected_commands"].as_u64(), s["late_commands"].as_u64()),
        (Some(rejected as u64), Some(late as u64)),
        "{s}"
    );
    // NaN and ±inf leave samples 1-3 of each 6 without a fresh command: the watchdog engages
    // at the third.
    let watchdog = (0..2000u64).filter(|k| k % 6 == 3).count();
    assert_eq!(s["watchdog_events"].as_u64(), Some(watchdog as u64), "{s}");
    let (h, rows) = read_csv(&out.join("samples.csv"));
    let iu = h.iter().position(|x| x == "u").unwrap();
    let ix: Vec<usize> = (1..=8).collect();
    for r in &rows {
        assert!(r[iu].is_finite() && r[iu].abs() <= 80.0, "applied current {}", r[iu]);
        assert!(ix.iter().all(|&i| r[i].is_finite()));
    }
}

/// The plant killed mid-run: the monitor says so, exits 1, and still writes what it has.
#[test]
fn a_killed_plant_fails_the_run_but_the_monitor_keeps_its_data() {
    let d = scratch("rig_killed");
    let sc = scenario(&d, "killed", "realtime", 30.0, "sine:2:2", &pdc_controller());
    let out = d.join("run");
    let mon = Command::new(bin("monitor"))
        .args(["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let instance = instance_of(&sc);
    let st = Command::new("pkill")
        .args(["-KILL", "-f", &format!("plant-proc run --instance {instance}")])
        .status()
        .unwrap();
    assert!(st.success(), "pkill found no plant");
    let o = mon.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("plant exit"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s = summary(&out);
    assert!(s["samples"].as_u64().unwrap() > 500, "{s}");
    assert!(out.join("samples.csv").exists());
}

/// All three processes killed by SIGKILL, then a new run on the same instance starts normally.
/// (iceoryx2 0.10 already reclaims a dead node's ports when a service is opened again; the rig
/// also calls try_cleanup_dead_nodes at start. The test checks the outcome, not which does it.)
#[test]
fn a_new_run_after_sigkill_of_every_process_starts_normally() {
    let d = scratch("rig_sigkill");
    let sc = scenario(&d, "sigkill", "realtime", 30.0, "sine:2:2", &pdc_controller());
    let instance = instance_of(&sc);
    let mut mon = Command::new(bin("monitor"))
        .args([
            "run",
            "--scenario",
            sc.to_str().unwrap(),
            "--out",
            d.join("first").to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    // Every process of this rig: the plant names the instance on its command line, the
    // controller has it in its environment; the monitor is our child.
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let pid = entry.file_name().to_string_lossy().into_owned();
        if pid.parse::<u32>().is_err() || pid == std::process::id().to_string() {
            continue;
        }
        let read = |f: &str| std::fs::read(entry.path().join(f)).unwrap_or_default();
        let env = format!("EPS_HIL_INSTANCE={instance}");
        let hit = |b: Vec<u8>| {
            b.split(|&c| c == 0).any(|a| a == instance.as_bytes() || a == env.as_bytes())
        };
        if hit(read("cmdline")) || hit(read("environ")) {
            pids.push(pid);
        }
    }
    assert!(pids.len() >= 2, "plant and controller expected, found {pids:?}");
    let _ = mon.kill();
    for pid in &pids {
        let _ = Command::new("kill").args(["-KILL", pid]).status();
    }
    let _ = mon.wait();
    std::thread::sleep(std::time::Duration::from_millis(200));
    // The same instance again, in lockstep so that the check is about cleanup, not timing.
    let text = std::fs::read_to_string(&sc)
        .unwrap()
        .replace("mode = \"realtime\"", "mode = \"lockstep\"")
        .replace("duration = 30", "duration = 1");
    std::fs::write(&sc, text).unwrap();
    let out = d.join("second");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!((s["samples"].as_u64(), s["sample_gaps"].as_u64()), (Some(1001), Some(0)), "{s}");
}
