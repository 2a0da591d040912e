//! Faults of the processes themselves: a rogue controller, a killed plant, SIGKILL of all, a
//! schema mismatch.

use crate::common::rig::{
    cert, instance_of, monitor, pdc_controller, read_csv, rig_processes, scenario, spawn_monitor,
    summary,
};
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
    let iu = h.iter().position(|x| x == "I_m").unwrap();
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
    let mon = spawn_monitor(&sc, &out);
    // Until the recording holds 600 samples (its writer flushes every second), however long a
    // loaded machine takes to start the run: a fixed sleep made this a timing test.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    let recorded =
        || std::fs::read_to_string(out.join("samples.csv")).map_or(0, |t| t.lines().count());
    while recorded() < 601 && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    // The monitor's own plant: its child that runs plant-proc.
    let st = Command::new("pkill")
        .args(["-KILL", "-P", &mon.id().to_string(), "-f", "plant-proc run-config"])
        .status()
        .unwrap();
    assert!(st.success(), "pkill found no plant");
    let o = mon.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("the plant was ended by a signal"),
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
    let mut mon = spawn_monitor(&sc, &d.join("first"));
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let pids = rig_processes(&instance);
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

/// A monitor killed with SIGKILL in the middle of a real-time run takes its plant and its
/// controller with it: none is left behind to run on as an orphan.
#[test]
fn a_killed_monitor_leaves_no_rig_process_behind() {
    let d = scratch("rig_monitor_killed");
    let sc = scenario(&d, "monkilled", "realtime", 30.0, "sine:2:2", &pdc_controller());
    let instance = instance_of(&sc);
    let mut mon = spawn_monitor(&sc, &d.join("run"));
    let t0 = std::time::Instant::now();
    while rig_processes(&instance).len() < 2 && t0.elapsed().as_secs() < 30 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert_eq!(rig_processes(&instance).len(), 2, "plant and controller never both started");
    let _ = mon.kill();
    let _ = mon.wait();
    // The kernel kills them as the monitor dies; give a loaded machine time to schedule it.
    let t1 = std::time::Instant::now();
    while !rig_processes(&instance).is_empty() && t1.elapsed().as_secs() < 10 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let left = rig_processes(&instance);
    for pid in &left {
        let _ = Command::new("kill").args(["-KILL", pid]).status();
    }
    assert!(left.is_empty(), "left running after the monitor's SIGKILL: {left:?}");
}

/// A run folder that holds an earlier run is refused (exit 2, naming --force), so no file of
/// that run passes for this one's; --force clears it first.
#[test]
fn a_run_folder_holding_an_earlier_run_is_refused_unless_forced() {
    let d = scratch("rig_fresh_folder");
    let sc = scenario(&d, "fresh", "lockstep", 0.2, "sine:2:2", &pdc_controller());
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::write(out.join("junit.xml"), "<testsuites/>").unwrap();
    let o = monitor(&sc, &out);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("holds an earlier run") && e.contains("--force") && e.lines().count() == 1,
        "{e}"
    );
    let o = run(
        "monitor",
        &["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap(), "--force"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let junit = std::fs::read_to_string(out.join("junit.xml")).unwrap();
    assert!(
        junit.contains("name=\"run\""),
        "the earlier run's junit.xml survived --force: {junit}"
    );
    assert_eq!(summary(&out)["samples"], 201);

    // --force removes only what a run writes: a folder that also holds the user's own file,
    // or the scenario being run, is refused with both left in place.
    let forced = |sc: &std::path::Path| {
        let (sc, out) = (sc.to_str().unwrap(), out.to_str().unwrap());
        run("monitor", &["run", "--scenario", sc, "--out", out, "--force"])
    };
    let mine = out.join("notes.txt");
    std::fs::write(&mine, "mine").unwrap();
    let o = forced(&sc);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("'notes.txt'"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&mine).unwrap(), "mine");
    assert!(out.join("summary.json").exists(), "the earlier run was removed before the refusal");
    std::fs::remove_file(&mine).unwrap();
    let inside = out.join("scenario.toml");
    std::fs::copy(&sc, &inside).unwrap();
    let o = forced(&inside);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("'scenario.toml'") && inside.exists(), "{}", stderr(&o));
}

/// A run folder on a full disk (a 64 KiB tmpfs this test mounts, as root) fails the run (exit
/// 1), and no verdict on disk says otherwise: a summary.json or junit.xml that could be
/// written records the failure, none is left half-written.
#[test]
fn a_full_disk_fails_the_run_and_no_verdict_says_otherwise() {
    let d = scratch("rig_full_disk");
    let small = d.join("small");
    std::fs::create_dir_all(&small).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs", small.to_str().unwrap()])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        eprintln!("a_full_disk_fails_the_run: SKIPPED, cannot mount a tmpfs here (needs root)");
        return;
    }
    let sc = scenario(&d, "fulldisk", "lockstep", 2.0, "sine:2:2", &pdc_controller());
    let out = small.join("run");
    let o = monitor(&sc, &out);
    let names: Vec<String> = std::fs::read_dir(&out)
        .map(|r| r.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default();
    let summary_text = std::fs::read_to_string(out.join("summary.json")).ok();
    let junit = std::fs::read_to_string(out.join("junit.xml")).ok();
    let _ = Command::new("umount").arg(&small).status();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!names.iter().any(|n| n.ends_with(".tmp")), "half-written files left: {names:?}");
    if let Some(t) = summary_text {
        let s: serde_json::Value = serde_json::from_str(&t).expect("summary.json is whole");
        assert!(!s["failures"].as_array().unwrap().is_empty(), "summary.json says the run passed");
    }
    if let Some(x) = junit {
        assert!(!x.contains("failures=\"0\""), "junit.xml is green: {x}");
    }
}

/// A start on an instance whose loop is alive (here a plant started by hand, as an orphan
/// would be) is refused with exit 2 naming it, instead of recording that loop's samples as its
/// own.
#[test]
fn a_start_on_a_live_instance_is_refused_naming_its_processes() {
    let d = scratch("rig_live_instance");
    let sc = scenario(&d, "liveinst", "lockstep", 0.5, "sine:2:2", &pdc_controller());
    let instance = instance_of(&sc);
    let mut plant = Command::new(bin("plant-proc"))
        .args(["run", "--instance", &instance, "--duration", "1", "--td", "sine:2:2"])
        .args(["--mode", "lockstep", "--connect-timeout", "60"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // The plant is up once it has published the rig info (it then waits for a controller).
    let probe = shm_schema::Rig::new(&instance, "probe").unwrap();
    probe.wait_info(std::time::Duration::from_secs(30)).expect("the plant never came up");
    // Its signals are announced before its info: the EPS's, in the order of the protocol.
    let signals = probe.wait_signals(std::time::Duration::from_secs(1)).unwrap();
    assert_eq!(signals, shm_schema::Signals::eps());
    let names: Vec<&str> = signals.outputs.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names[8..], ["T_sen", "T_d", "v", "tau"]);
    assert_eq!((signals.inputs[0].name.as_str(), signals.inputs[0].unit.as_str()), ("I_m", "A"));
    drop(probe);
    let o = monitor(&sc, &d.join("run"));
    let _ = plant.kill();
    let _ = plant.wait();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("is running already (plant alive)") && e.lines().count() == 1, "{e}");
}

/// A run that cannot start (here a squatter holds the one subscriber slot of monitor/swap)
/// still leaves its verdict: summary.json says it did not complete and why, junit.xml's run
/// case fails with it, and `monitor check` fails it whatever the checks find.
#[test]
fn a_failed_start_leaves_a_failing_verdict() {
    let d = scratch("rig_failed_start");
    let sc = scenario(&d, "failstart", "lockstep", 0.5, "sine:2:2", &pdc_controller());
    let squatter = shm_schema::Rig::new(&instance_of(&sc), "squatter").unwrap();
    let _held = squatter.swaps().unwrap().subscriber_builder().create().unwrap();
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert_ne!(o.status.code(), Some(0), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["completed"], false, "{s}");
    let why = s["failures"][0].as_str().unwrap();
    assert!(why.contains("did not start") && why.contains("monitor/swap"), "{why}");
    let junit = std::fs::read_to_string(out.join("junit.xml")).unwrap();
    assert!(junit.contains("failures=\"1\"") && junit.contains("did not start"), "{junit}");
    let o = run("monitor", &["check", out.to_str().unwrap(), "--check", "sample_gaps == 0"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
}

/// Ctrl-C at a terminal (SIGINT to the monitor's whole process group) ends a real-time run
/// with its final sample collected: the rig's processes are out of that group, the monitor
/// asks the plant to stop, and the run folder holds a whole record of an interrupted run.
#[test]
fn ctrl_c_collects_the_final_sample() {
    use std::os::unix::process::CommandExt as _;
    let d = scratch("rig_ctrl_c");
    let sc = scenario(&d, "ctrlc", "realtime", 30.0, "sine:2:2", &pdc_controller());
    let instance = instance_of(&sc);
    let out = d.join("run");
    let mut group = Command::new(bin("monitor"));
    group.process_group(0);
    let mut mon = crate::common::rig::spawn_monitor_with(group, &sc, &out);
    let t0 = std::time::Instant::now();
    let rows = || std::fs::read_to_string(out.join("samples.csv")).map_or(0, |t| t.lines().count());
    while (rig_processes(&instance).len() < 2 || rows() < 200) && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert!(rows() >= 200, "the run never got going");
    let pgid = format!("-{}", mon.id());
    assert!(Command::new("kill").args(["-INT", "--", &pgid]).status().unwrap().success());
    let status = mon.wait().unwrap();
    assert_eq!(status.code(), Some(1));
    let s = summary(&out);
    assert_eq!((&s["interrupted"], &s["completed"]), (&true.into(), &true.into()), "{s}");
    assert_eq!(s["failures"], serde_json::json!(["interrupted (Ctrl-C or SIGTERM)"]), "{s}");
    assert_eq!((s["plant_exit"].as_i64(), s["controller_exit"].as_i64()), (Some(0), Some(0)));
    assert_eq!(s["sample_gaps"], 0, "{s}");
    let (_, samples) = read_csv(&out.join("samples.csv"));
    assert_eq!(samples.len() as u64, s["samples"].as_u64().unwrap());
}

/// A lockstep monitor that is not scheduled for a while (here SIGSTOPped for half a second,
/// hundreds of thousands of periods of an unheld loop) loses nothing: the plant holds its
/// loop while the monitor is half its buffer behind, so every sample and command is recorded.
#[test]
fn a_stalled_monitor_loses_no_record_in_lockstep() {
    let d = scratch("rig_stalled_monitor");
    let sc = scenario(&d, "stalled", "lockstep", 120.0, "sine:2:2", &pdc_controller());
    let out = d.join("run");
    let mut mon = spawn_monitor(&sc, &out);
    let t0 = std::time::Instant::now();
    let rows = || std::fs::read_to_string(out.join("samples.csv")).map_or(0, |t| t.lines().count());
    while rows() < 2000 && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let pid = mon.id().to_string();
    for _ in 0..2 {
        assert!(Command::new("kill").args(["-STOP", &pid]).status().unwrap().success());
        std::thread::sleep(std::time::Duration::from_millis(500));
        assert!(Command::new("kill").args(["-CONT", &pid]).status().unwrap().success());
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let status = mon.wait().unwrap();
    let s = summary(&out);
    assert!(status.success(), "{s}");
    assert_eq!(s["samples"], 120_001, "{s}");
    let counts = (&s["sample_gaps"], &s["unrecorded_commands"], &s["command_gaps"]);
    assert_eq!(counts, (&0.into(), &0.into(), &0.into()), "{s}");
}

/// A plant that fails gives its own reason in the run's verdict: here a controller that never
/// joins, which the plant gives up on after its connect timeout; summary.json's failures and
/// junit.xml say what the plant said, not only its exit code.
#[test]
fn a_failed_plant_gives_its_reason_in_the_verdict() {
    let d = scratch("plant_reason");
    let sc = d.join("nojoin.toml");
    std::fs::write(
        &sc,
        "name = \"nojoin\"\nmode = \"lockstep\"\nduration = 0.1\ntd = \"sine:2:2\"\n\n\
         [plant]\nconnect_timeout = 1.0\n\n[controller]\ncommand = [\"/bin/sleep\", \"3\"]\n",
    )
    .unwrap();
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let s = summary(&out);
    let first = s["failures"][0].as_str().unwrap();
    assert!(
        first.starts_with("the plant exited with 1: rig '")
            && first.contains("did not start within 1.0 s")
            && first.contains("has not subscribed to plant/sample"),
        "{s}"
    );
    let junit = std::fs::read_to_string(out.join("junit.xml")).unwrap();
    assert!(junit.contains("did not start within 1.0 s"), "{junit}");
    assert!(stderr(&o).contains("plant-proc: error: rig '"), "the plant's own line still shows");
}
