//! Live control of a running plant: a delay change and a stop.

use crate::common::rig::{
    instance_of, live, pdc_controller, read_csv, scenario, summary, with_lines,
};
use crate::common::{bin, run, scratch, stderr};
use std::process::Command;

/// `monitor set-delay` reaches a running real-time plant and reports the plant's acceptance (a
/// delay beyond reach is refused: exit 1 with the reason); the live changes join the schedule
/// the delay check compares against; `monitor stop` ends the run early and cleanly.
#[test]
fn live_delay_change_and_stop_reach_a_running_plant() {
    let d = scratch("rig_live");
    let sc = scenario(&d, "live", "realtime", 30.0, "sine:2:2", &pdc_controller());
    with_lines(&sc, "max_delay = 0.001");
    let instance = instance_of(&sc);
    let out = d.join("run");
    let mut mon = Command::new(bin("monitor"))
        .args(["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let o = live(&["set-delay", "--instance", &instance, "--delay", "const:0.00001"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o =
        live(&["set-delay", "--instance", &instance, "--at", "command", "--delay", "const:0.0005"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("accepted: applied from t = "));
    let o = run("monitor", &["set-delay", "--instance", &instance, "--delay", "const:0.5"]);
    assert_eq!(o.status.code(), Some(1), "beyond the 1 ms reach: {}", stderr(&o));
    assert!(stderr(&o).contains("refused the request: beyond the rig's reach"), "{}", stderr(&o));
    // A live offset of 2 N·m on the measured T_sen for 0.2 s.
    let o = live(&["fault", "--instance", &instance, "--spec", "offset:T_sen:2+0.2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run("monitor", &["fault", "--instance", &instance, "--spec", "offset:T_sen:2@1"]);
    assert_eq!(o.status.code(), Some(2), "a live fault has no start time");
    // The fault lasts 0.2 s of simulated time; 1 s of wall time covers it on a loaded machine
    // (stalls of up to 1 s seen in CI).
    std::thread::sleep(std::time::Duration::from_millis(1000));
    // Tools holding publishers on rig/control (three took every spare slot before) leave
    // room for `monitor stop`.
    let tools = shm_schema::Rig::new(&instance, "tools").unwrap();
    let control = tools.control().unwrap();
    let held: Vec<_> = (0..3).map(|_| control.publisher_builder().create().unwrap()).collect();
    let o = live(&["stop", "--instance", &instance]);
    assert!(o.status.success(), "{}", stderr(&o));
    drop(held);
    let status = mon.wait().unwrap();
    assert!(status.success(), "monitor exit {status:?}");
    let s = summary(&out);
    let n = s["samples"].as_u64().unwrap();
    assert!(n > 500 && n < 20_000, "the stop must end the 30 s run early ({n} samples)");
    assert_eq!(s["sample_gaps"], 0);
    assert_eq!(s["delay_check"]["mismatches"], 0, "{}", s["delay_check"]);
    let live: Vec<(bool, &str)> = s["live_controls"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c["accepted"].as_bool().unwrap(), c["control"].as_str().unwrap()))
        .collect();
    assert_eq!(
        live,
        [
            (true, "set-delay plant const:0.00001"),
            (true, "set-delay command const:0.0005"),
            (false, "set-delay plant const:0.5"),
            (true, "fault offset on T_sen (2)"),
            (true, "stop"),
        ]
    );
    let (h, rows) = read_csv(&out.join("samples.csv"));
    let itau = h.iter().position(|x| x == "tau_true").unwrap();
    assert_eq!(rows[0][itau], 0.0);
    assert_eq!(rows.last().unwrap()[itau], 1e-5, "the live delay change must show in the samples");
    let icmd = h.iter().position(|x| x == "tau_cmd").unwrap();
    assert_eq!(rows.last().unwrap()[icmd], 5e-4, "the command-path delay, live");
    // 200 periods of the offset, give or take the period the plant saw the message in.
    let (its, itrue, ifl) = (
        h.iter().position(|x| x == "T_sen").unwrap(),
        h.iter().position(|x| x == "T_sen_true").unwrap(),
        h.iter().position(|x| x == "faults").unwrap(),
    );
    let faulted = rows.iter().filter(|r| r[ifl] == 4.0).count();
    assert!((199..=201).contains(&faulted), "{faulted} periods with the offset fault");
    let r = rows.iter().find(|r| r[ifl] == 4.0).unwrap();
    assert!((r[its] - r[itrue] - 2.0).abs() < 1e-9, "measured = true + 2 N·m");
}
