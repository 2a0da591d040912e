//! Delays and faults scheduled in simulated time, and the plant's defences against command faults.

use crate::common::rig::{monitor, pdc_controller, read_csv, scenario, summary, with_lines};
use crate::common::{scratch, stderr};
use std::path::Path;

/// A delay event in the scenario switches the plant's delay at that simulated time, and the
/// lockstep run stays deterministic: two runs give identical samples.
#[test]
fn scheduled_delay_events_apply_in_simulated_time() {
    let d = scratch("rig_delay_events");
    let sc = scenario(&d, "events", "lockstep", 2.0, "sine:2:2", &pdc_controller());
    with_lines(&sc, "delay_events = [\"1.0=const:0.00002\"]\nmax_delay = 0.001");
    let (o1, o2) = (d.join("r1"), d.join("r2"));
    for out in [&o1, &o2] {
        let o = monitor(&sc, out);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let (h, rows) = read_csv(&o1.join("samples.csv"));
    let (it, itau) =
        (h.iter().position(|x| x == "t").unwrap(), h.iter().position(|x| x == "tau_true").unwrap());
    for r in &rows {
        let expect = if r[it] > 1.0 + 1e-9 { 2e-5 } else { 0.0 };
        assert_eq!(r[itau], expect, "tau at t = {}", r[it]);
    }
    let strip = |p: &Path| {
        let (h, rows) = read_csv(p);
        let skip: Vec<usize> = ["t_pub_ns", "wake_latency_ns", "round_trip_ns"]
            .iter()
            .map(|n| h.iter().position(|x| x == n).unwrap())
            .collect();
        rows.into_iter()
            .map(|r| {
                r.into_iter()
                    .enumerate()
                    .filter(|(i, _)| !skip.contains(i))
                    .map(|(_, v)| v.to_bits())
                    .collect::<Vec<_>>()
            })
            .collect::<Vec<_>>()
    };
    assert!(
        strip(&o1.join("samples.csv")) == strip(&o2.join("samples.csv")),
        "two lockstep runs differ"
    );
}

/// Command faults on a lockstep run: lost commands bring the watchdog and its fallback,
/// NaN is rejected, out-of-range is clamped, and the plant runs on to the end.
#[test]
fn command_faults_are_caught_by_the_plant() {
    let d = scratch("rig_cmd_faults");
    let sc = scenario(&d, "cmdfault", "lockstep", 2.0, "sine:2:2", &pdc_controller());
    with_lines(
        &sc,
        "faults = [\"cmd-drop@0.5+0.05\", \"cmd-nan@1+0.01\", \"cmd-range:1e6@1.5+0.01\", \"cmd-freeze@1.7+0.1\"]",
    );
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["samples"], 2001);
    assert!(s["watchdog_events"].as_u64().unwrap() >= 2, "drop and NaN starve the watchdog");
    assert!(s["fallback_periods"].as_u64().unwrap() >= 47, "{}", s["fallback_periods"]);
    // 10 NaN rejected, 10 clamped.
    assert_eq!(s["rejected_commands"], 20);
    let (h, rows) = read_csv(&out.join("samples.csv"));
    let (iu, it) =
        (h.iter().position(|x| x == "I_m").unwrap(), h.iter().position(|x| x == "t").unwrap());
    let clamped = rows.iter().filter(|r| r[iu].abs() == 80.0).count();
    assert_eq!(clamped, 10, "the 1e6 A commands are applied clamped to the 80 A limit");
    // Frozen: the applied current stays constant over the freeze.
    let frozen: Vec<f64> =
        rows.iter().filter(|r| r[it] > 1.702 && r[it] < 1.8).map(|r| r[iu]).collect();
    assert!(frozen.windows(2).all(|w| w[0] == w[1]), "applied current moved during the freeze");
}
