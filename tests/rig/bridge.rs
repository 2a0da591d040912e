//! A controller on another host: the rig's loop through `rig-bridge` between two network
//! namespaces joined by a veth pair (the plant and the monitor in one, the agent and the
//! unchanged ctrl-proc in the other). Needs root to make the namespaces; without it each
//! test says so and passes nothing off as run.

use crate::common::bridge::{net, Agent};
use crate::common::netns::NetPair;
use crate::common::rig::{
    cert, live, processes_where, read_csv, rig_processes, scenario, spawn_monitor_with, summary,
    with_lines,
};
use crate::common::{bin, scratch, stderr};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The PDC, as the agent starts it on its host (`{bin}`: the agent's rig binaries).
fn remote_pdc() -> Vec<String> {
    vec!["{bin}/ctrl-proc".into(), "run".into(), "--cert".into(), cert().display().to_string()]
}

/// A scenario whose controller runs at the agent of `net`.
fn bridged(d: &Path, name: &str, mode: &str, duration: f64, net: &NetPair) -> PathBuf {
    let sc = scenario(d, name, mode, duration, "sine:2:2", &remote_pdc());
    let text = std::fs::read_to_string(&sc).unwrap();
    std::fs::write(&sc, format!("{text}host = \"{}\"\n", net.endpoint(7447))).unwrap();
    sc
}

/// `monitor run` in the plant's namespace.
fn monitor_in(net: &NetPair) -> Command {
    net.command(&net.plant_ns, &bin("monitor"))
}

fn run_in(net: &NetPair, sc: &Path, out: &Path) -> std::process::Output {
    monitor_in(net)
        .args(["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap()
}

/// Columns that are times on a clock, not the loop's results.
const CLOCKS: [&str; 6] =
    ["t_pub_ns", "wake_latency_ns", "round_trip_ns", "t_recv_ns", "exec_ns", "overruns"];

fn same_columns(a: &Path, b: &Path, file: &str) -> usize {
    let ((ha, ra), (hb, rb)) = (read_csv(&a.join(file)), read_csv(&b.join(file)));
    assert_eq!(ha, hb, "{file}");
    assert_eq!(ra.len(), rb.len(), "{file}: rows");
    let mut compared = 0;
    for (i, name) in ha.iter().enumerate() {
        if CLOCKS.iter().any(|c| name.contains(c)) {
            continue;
        }
        for (k, (x, y)) in ra.iter().zip(&rb).enumerate() {
            let same = x[i].to_bits() == y[i].to_bits() || (x[i].is_nan() && y[i].is_nan());
            assert!(same, "{file}: {name} row {k}: {} here, {} through the bridge", x[i], y[i]);
        }
        compared += 1;
    }
    compared
}

/// A lockstep run through the bridge equals the local lockstep run bit for bit, in every
/// column that is not a clock; its summary splits the round trip beyond this host.
#[test]
fn a_lockstep_run_through_the_bridge_equals_the_local_run() {
    let Some(net) = net("a_lockstep_run_through_the_bridge_equals_the_local_run") else { return };
    let d = scratch("rig_bridge_lockstep");
    let _agent = Agent::start(&net);
    let here =
        scenario(&d, "br_here", "lockstep", 1.0, "sine:2:2", &crate::common::rig::pdc_controller());
    let far = bridged(&d, "br_far", "lockstep", 1.0, &net);
    let (a, b) = (d.join("here"), d.join("far"));
    let o = crate::common::rig::monitor(&here, &a);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run_in(&net, &far, &b);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(same_columns(&a, &b, "samples.csv") > 20);
    assert!(same_columns(&a, &b, "commands.csv") >= 2);
    let s = summary(&b);
    assert_eq!((s["samples"].as_u64(), s["sample_gaps"].as_u64()), (Some(1001), Some(0)), "{s}");
    let beyond = &s["beyond_host"];
    let answered = s["round_trip_ns"]["count"].as_u64().unwrap();
    assert_eq!(beyond["network_ns"]["count"].as_u64(), Some(answered + 1), "{s}");
    assert!(beyond["network_ns"]["p50"].as_u64().unwrap() > 0, "{s}");
    assert!(summary(&a)["beyond_host"].is_null());
    assert!(stderr(&o).contains("runs on the controller host as pid"), "{}", stderr(&o));
}

/// A 1 kHz real-time run through the bridge completes with its figures: every sample, the
/// round trip split into this host's hops and what lay beyond it.
#[test]
fn a_real_time_run_through_the_bridge_completes_with_its_figures() {
    let Some(net) = net("a_real_time_run_through_the_bridge_completes_with_its_figures") else {
        return;
    };
    let d = scratch("rig_bridge_realtime");
    let _agent = Agent::start(&net);
    let sc = bridged(&d, "br_rt", "realtime", 2.0, &net);
    let out = d.join("run");
    let o = run_in(&net, &sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!((s["samples"].as_u64(), s["sample_gaps"].as_u64()), (Some(2001), Some(0)), "{s}");
    assert_eq!(s["completed"], true);
    let answered = s["round_trip_ns"]["count"].as_u64().unwrap();
    assert!(answered > 0, "{s}");
    for part in ["network_ns", "remote_hops_ns", "remote_exec_ns"] {
        let f = &s["beyond_host"][part];
        assert!(f["count"].as_u64().unwrap() >= answered, "{part}: {s}");
        assert!(f["p50"].as_u64().unwrap() > 0, "{part}: {s}");
    }
    // The controller's turn as this host sees it holds the network and the remote host.
    let turn = s["controller_exec_ns"]["p50"].as_u64().unwrap();
    assert!(turn >= s["beyond_host"]["remote_exec_ns"]["p50"].as_u64().unwrap(), "{s}");
    for f in ["samples.csv", "commands.csv", "tsen.png", "run.mcap"] {
        assert!(out.join(f).exists(), "{f}");
    }
}

/// Live control of a bridged run: it goes to the plant, which is on this host whatever
/// runs the controller. A command-path delay change is accepted and shows in the samples, and
/// a stop ends the 30 s run early and cleanly.
#[test]
fn live_control_reaches_the_plant_of_a_bridged_run() {
    let Some(net) = net("live_control_reaches_the_plant_of_a_bridged_run") else { return };
    let d = scratch("rig_bridge_live");
    let _agent = Agent::start(&net);
    let sc = bridged(&d, "br_live", "realtime", 30.0, &net);
    with_lines(&sc, "max_delay = 0.001");
    let instance = crate::common::rig::instance_of(&sc);
    let out = d.join("run");
    let mon = spawn_monitor_with(monitor_in(&net), &sc, &out);
    let o =
        live(&["set-delay", "--instance", &instance, "--at", "command", "--delay", "const:0.0005"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Half a second of the loop with the new delay, then the stop.
    std::thread::sleep(Duration::from_millis(500));
    let o = live(&["stop", "--instance", &instance]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = mon.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    let n = s["samples"].as_u64().unwrap();
    assert!(n > 100 && n < 30_000, "the stop must end the 30 s run early ({n} samples)");
    assert_eq!(s["sample_gaps"], 0, "{s}");
    let controls: Vec<&str> = s["live_controls"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|c| c["control"].as_str())
        .collect();
    assert_eq!(controls, ["set-delay command const:0.0005", "stop"], "{s}");
    let (h, rows) = read_csv(&out.join("samples.csv"));
    let icmd = h.iter().position(|x| x == "tau_cmd").unwrap();
    assert_eq!(rows.last().unwrap()[icmd], 5e-4, "the command-path delay, live");
}

/// The bridge killed mid-run: the plant's watchdog takes over with its fallback to the run's
/// end, the monitor records it all, reports the controller ended by a signal and fails the
/// run, and the agent ends the remote controller (no process of its rig is left).
#[test]
fn a_killed_bridge_trips_the_watchdog_and_fails_the_run() {
    let Some(net) = net("a_killed_bridge_trips_the_watchdog_and_fails_the_run") else { return };
    let d = scratch("rig_bridge_killed");
    let _agent = Agent::start(&net);
    let sc = bridged(&d, "br_kill", "realtime", 6.0, &net);
    let out = d.join("run");
    let instance = crate::common::rig::instance_of(&sc);
    let mon = spawn_monitor_with(monitor_in(&net), &sc, &out);
    // The local bridge, once its controller runs on the other side.
    let env = format!("EPS_HIL_INSTANCE={instance}");
    let bridge = wait_for(Duration::from_secs(20), || {
        let pid = processes_where(|cmd, environ| {
            String::from_utf8_lossy(cmd).contains("rig-bridge")
                && environ.split(|&c| c == 0).any(|v| v == env.as_bytes())
        })
        .into_iter()
        .next()?;
        (!rig_processes(&remote_instance(&instance, &pid)).is_empty()).then_some(pid)
    })
    .expect("the bridge never started its controller");
    std::thread::sleep(Duration::from_millis(1500));
    assert!(Command::new("kill").args(["-KILL", &bridge]).status().unwrap().success());
    let o = mon.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["controller_exit"], -1, "{s}");
    let failures = s["failures"].to_string();
    assert!(failures.contains("the controller was ended by a signal"), "{failures}");
    // The plant ran on to its end on the watchdog's fallback (flag bit 0), and the monitor
    // watched it to the final sample.
    let (head, rows) = read_csv(&out.join("samples.csv"));
    assert_eq!(rows.len(), 6001, "{s}");
    let flags = head.iter().position(|h| h == "flags").unwrap();
    let tail = &rows[rows.len() - 1000..];
    assert!(
        tail.iter().all(|r| r[flags] as u32 & 1 == 1),
        "the last periods ran without the fallback"
    );
    assert!(s["watchdog_events"].as_u64().unwrap() >= 1, "{s}");
    let left =
        wait_for(Duration::from_secs(10), || remote_rigs(&instance).is_empty().then_some(()));
    assert!(left.is_some(), "the remote controller outlived its bridge");
}

/// The agent's rig for the session of bridge `bridge_pid` (`rig_bridge::remote::remote_instance`:
/// short instances are kept whole).
fn remote_instance(instance: &str, bridge_pid: &str) -> String {
    format!("r-{instance}-{bridge_pid}")
}

fn wait_for<T>(limit: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let start = Instant::now();
    while start.elapsed() < limit {
        if let Some(v) = f() {
            return Some(v);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

/// Swaps across the bridge: each successor gets a bridge and a controller of its own on the
/// other host, takes over with its first answer, and its predecessor's remote controller is
/// ended with it; the run completes without a lost sample.
#[test]
fn swaps_across_the_bridge_hand_over_and_leave_nothing_behind() {
    let Some(net) = net("swaps_across_the_bridge_hand_over_and_leave_nothing_behind") else {
        return;
    };
    let d = scratch("rig_bridge_swaps");
    let _agent = Agent::start(&net);
    let sc = bridged(&d, "br_swap", "realtime", 3.0, &net);
    let text = std::fs::read_to_string(&sc).unwrap();
    std::fs::write(&sc, text + "\n[swap]\nfirst = 0.8\nevery = 0.8\ncount = 2\nkill = true\n")
        .unwrap();
    let out = d.join("run");
    let o = run_in(&net, &sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!((s["samples"].as_u64(), s["sample_gaps"].as_u64()), (Some(3001), Some(0)), "{s}");
    let swaps = s["swaps"].as_array().unwrap();
    assert_eq!(swaps.len(), 2, "{s}");
    for w in swaps {
        assert!(w["first_new_seq"].is_u64(), "a successor never answered: {w}");
    }
    assert_eq!(s["unrecorded_commands"], 0, "{s}");
    let instance = crate::common::rig::instance_of(&sc);
    let left =
        wait_for(Duration::from_secs(10), || remote_rigs(&instance).is_empty().then_some(()));
    assert!(left.is_some(), "remote controllers left: {:?}", remote_rigs(&instance));
}

/// Every process of any of the agent's rigs for `instance`'s sessions.
fn remote_rigs(instance: &str) -> Vec<String> {
    let prefix = format!("EPS_HIL_INSTANCE=r-{instance}-");
    processes_where(|_, env| env.split(|&c| c == 0).any(|v| v.starts_with(prefix.as_bytes())))
}
