//! The start of a run and who may command it (docs/protocol.md, "Handshake"): observers never
//! count as the controller, another process's commands are refused and reported, and the
//! monitor's record of commands is complete.

use crate::common::rig::{
    instance_of, pdc_controller, read_csv, scenario, spawn_monitor, summary, with_lines,
};
use crate::common::{bin, scratch};
use shm_schema::Rig;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Two observers subscribe to `plant/sample` before the rig starts: the plant still waits for
/// its controller, and sample 0 is answered. A second `ctrl-proc run` (a rogue one: NaN,
/// 1e12 A, stale answers) joins the live loop: the plant refuses every one of its commands
/// and counts them, the monitor names its process, and no per-command figure takes them in.
#[test]
fn observers_never_start_the_run_and_an_intruder_is_refused() {
    let d = scratch("rig_handshake");
    let sc = scenario(&d, "handshake", "realtime", 3.0, "sine:2:2", &pdc_controller());
    with_lines(&sc, "checks = [\"sample_gaps == 0\"]");
    let instance = instance_of(&sc);
    let observer = Rig::new(&instance, "observer").unwrap();
    let samples = observer.samples().unwrap();
    let early: Vec<_> = (0..2).map(|_| samples.subscriber_builder().create().unwrap()).collect();
    let out = d.join("run");
    let mut mon = spawn_monitor(&sc, &out);
    // The rig is running once the first sample is out.
    let t0 = Instant::now();
    let mut first = None;
    while first.is_none() && t0.elapsed() < Duration::from_secs(30) {
        first = early[0].receive().unwrap().map(|s| s.seq);
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(first, Some(0), "the observers see the run from sample 0");
    let mut intruder = Command::new(bin("ctrl-proc"))
        .args(["run", "--cert"])
        .arg(crate::common::rig::cert())
        .args(["--instance", &instance, "--name", "intruder", "--rogue", "--wait", "yield"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let status = mon.wait().unwrap();
    let _ = intruder.kill();
    let _ = intruder.wait();
    let s = summary(&out);
    assert!(status.success(), "monitor exit {status:?}: {}", s["failures"]);
    let (n, cmds, gaps) = (
        s["samples"].as_u64().unwrap(),
        s["commands"].as_u64().unwrap(),
        s["command_gaps"].as_u64().unwrap(),
    );
    assert_eq!(n, 3001);
    assert!(s["foreign_commands"].as_u64().unwrap() > 100, "{}", s["foreign_commands"]);
    assert_eq!(s["foreign_pids"], serde_json::json!([intruder.id()]));
    assert_eq!(s["rejected_commands"], 0, "no rogue command reached the plant's rules");
    assert_eq!(s["controllers"], serde_json::json!(["ctrl-proc"]));
    assert!(cmds + gaps <= n, "{cmds} commands and {gaps} gaps over {n} samples");
    assert_eq!(s["unrecorded_commands"], 0);
    // The applied current never saw the intruder's 1e12 A or NaN.
    let (h, rows) = read_csv(&out.join("samples.csv"));
    let iu = h.iter().position(|x| x == "I_m").unwrap();
    assert_eq!(rows[0][0], 0.0, "the record starts at sample 0");
    assert!(rows.iter().all(|r| r[iu].is_finite() && r[iu].abs() < 10.0));
    drop(early);
}

/// A hundred short lockstep runs: each one's record of commands is complete, as the plant's
/// counts say it must be (every period ran on the answer to the sample before it).
#[test]
fn the_record_of_commands_is_complete_in_a_hundred_short_runs() {
    let d = scratch("rig_record");
    let sc = scenario(&d, "record", "lockstep", 0.1, "sine:2:2", &pdc_controller());
    for i in 0..100 {
        let out = d.join(format!("run{i}"));
        let o = Command::new(bin("monitor"))
            .args(["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        let s = summary(&out);
        assert!(o.status.success(), "run {i}: {}", s["failures"]);
        assert_eq!(s["held_periods"], 0, "run {i}: the plant ran every period on its answer");
        assert_eq!(
            (s["samples"].as_u64(), s["commands"].as_u64(), s["unrecorded_commands"].as_u64()),
            (Some(101), Some(101), Some(0)),
            "run {i}"
        );
        std::fs::remove_dir_all(&out).unwrap();
    }
}

/// `monitor list` shows a running rig with its mode, rate and processes, and watching it
/// disturbs nothing (it reads the rig info as an observer).
#[test]
fn monitor_list_shows_a_running_rig() {
    let d = scratch("rig_list");
    let sc = scenario(&d, "listed", "realtime", 6.0, "sine:2:2", &pdc_controller());
    let instance = instance_of(&sc);
    let out = d.join("run");
    let mut mon = spawn_monitor(&sc, &out);
    let t0 = Instant::now();
    let mut line = None;
    while line.is_none() && t0.elapsed() < Duration::from_secs(30) {
        let o = crate::common::run("monitor", &["list"]);
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        line = text
            .lines()
            .find(|l| l.starts_with(&instance) && l.contains("plant") && l.contains("ctrl-"))
            .map(String::from);
        std::thread::sleep(Duration::from_millis(100));
    }
    let line = line.expect("the running rig never showed in monitor list");
    assert!(
        line.contains("realtime") && line.contains("1000 Hz") && line.contains("monitor"),
        "{line}"
    );
    let status = mon.wait().unwrap();
    assert!(status.success(), "{}", summary(&out)["failures"]);
    assert_eq!(summary(&out)["sample_gaps"], 0);
}

/// An impostor that has taken the controller's very pid, in a pid namespace of its own (which
/// any user may make), is not the controller: the rig knows a command's process from the
/// kernel (the holder of its node's liveness lock), not from the pid the node wrote of
/// itself, so the impostor's commands are refused and counted, and none reaches the plant.
#[test]
fn an_impostor_with_the_controllers_pid_in_another_namespace_is_refused() {
    let ns = ["--user", "--map-root-user", "--pid", "--fork", "--kill-child", "--mount-proc"];
    let can = Command::new("unshare").args(ns).arg("true").status().is_ok_and(|s| s.success());
    if !can {
        eprintln!("an_impostor_with_the_controllers_pid: SKIPPED, no user and pid namespaces here");
        return;
    }
    let d = scratch("rig_impostor");
    let sc = scenario(&d, "impostor", "realtime", 3.0, "sine:2:2", &pdc_controller());
    let instance = instance_of(&sc);
    let observer = Rig::new(&instance, "observer").unwrap();
    let early = observer.samples().unwrap().subscriber_builder().create().unwrap();
    let out = d.join("run");
    let mut mon = spawn_monitor(&sc, &out);
    let t0 = Instant::now();
    let mut first = None;
    while first.is_none() && t0.elapsed() < Duration::from_secs(30) {
        first = early.receive().unwrap().map(|s| s.seq);
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(first, Some(0), "the run never started");
    let cmdline = |pid: &str| std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    let ctrl = crate::common::rig::rig_processes(&instance)
        .into_iter()
        .find(|p| String::from_utf8_lossy(&cmdline(p)).contains("ctrl-proc"))
        .expect("the controller");
    let ctrl: i32 = ctrl.parse().unwrap();
    let taken = d.join("impostor.pid");
    let script = format!(
        "echo {} > /proc/sys/kernel/ns_last_pid && {{ {} run --cert {} --instance {instance} \
         --name impostor --rogue --wait yield & echo $! > {}; wait; }}",
        ctrl - 1,
        bin("ctrl-proc").display(),
        crate::common::rig::cert().display(),
        taken.display()
    );
    let mut impostor = Command::new("unshare")
        .args(ns)
        .args(["sh", "-c", &script])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let status = mon.wait().unwrap();
    let _ = impostor.kill();
    let _ = impostor.wait();
    let s = summary(&out);
    let inside: i32 = std::fs::read_to_string(&taken).unwrap().trim().parse().unwrap();
    assert_eq!(inside, ctrl, "the impostor did not get the controller's pid in its namespace");
    assert!(status.success(), "monitor exit {status:?}: {}", s["failures"]);
    assert!(s["foreign_commands"].as_u64().unwrap() > 100, "{}", s["foreign_commands"]);
    assert_eq!(s["rejected_commands"], 0, "no impostor command reached the plant's rules");
    let (h, rows) = read_csv(&out.join("samples.csv"));
    let iu = h.iter().position(|x| x == "I_m").unwrap();
    assert!(rows.iter().all(|r| r[iu].is_finite() && r[iu].abs() < 10.0));
}

/// A controller behind a wrapper that does not exec it (a shell that goes on after it, as
/// `timeout` or a script would) joins through its child: the run starts, its commands count,
/// and the record is whole.
#[test]
fn a_controller_behind_a_wrapper_that_does_not_exec_joins() {
    let d = scratch("rig_wrapper");
    let inner = pdc_controller().iter().map(|a| format!("'{a}'")).collect::<Vec<_>>().join(" ");
    let wrapper = vec!["sh".to_string(), "-c".into(), format!("{inner}; true")];
    let sc = scenario(&d, "wrapper", "lockstep", 0.5, "sine:2:2", &wrapper);
    let out = d.join("run");
    let o = crate::common::rig::monitor(&sc, &out);
    let s = summary(&out);
    assert!(o.status.success(), "{}: {}", String::from_utf8_lossy(&o.stderr), s["failures"]);
    assert_eq!((s["samples"].as_u64(), s["commands"].as_u64()), (Some(501), Some(501)), "{s}");
    assert_eq!((&s["foreign_commands"], &s["unrecorded_commands"]), (&0.into(), &0.into()));
}

/// Observers that took every subscriber slot of plant/sample but the loop's own leave the
/// run nothing: it is refused before anything starts (exit 2), naming the service, its slots
/// and the processes that hold them.
#[test]
fn observers_that_fill_a_service_are_named_before_the_start() {
    let d = scratch("rig_full_service");
    let sc = scenario(&d, "fullsvc", "lockstep", 0.2, "sine:2:2", &pdc_controller());
    let instance = instance_of(&sc);
    let observer = Rig::new(&instance, "observer").unwrap();
    let samples = observer.samples().unwrap();
    let held: Vec<_> = (0..15).map(|_| samples.subscriber_builder().create().unwrap()).collect();
    let o = crate::common::rig::monitor(&sc, &d.join("run"));
    let e = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{e}");
    let me = std::process::id();
    assert!(
        e.contains("plant/sample: 15 of its 16 subscriber slots") && e.contains(&me.to_string()),
        "{e}"
    );
    assert!(crate::common::rig::rig_processes(&instance).is_empty(), "a process was started");
    drop(held);
}
