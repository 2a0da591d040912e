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

/// The running loop checked against its certificate. With the delay-dependent PDC (h = 2 ms)
/// and a 0.5 ms measurement delay, each period's input is 1.5 ms old (the 1 ms hold and the
/// path); a 2 ms command delay over [0.2, 0.3) s makes it 3.5 ms for those 100 periods, which
/// `certificate` in summary.json counts as one excursion outside h (coverage 0.8, a failed
/// check `certificate.coverage == 1`, an event in run.mcap). What the plant reports as applied
/// is the answer the command path let through: every sample's I_m is the command that
/// answered its u_seq. A controller without a delay-dependent certificate has no
/// `certificate`, so a check on it fails rather than passes.
#[test]
fn the_running_loop_is_checked_against_its_certificate() {
    let d = scratch("rig_coverage");
    let dd = crate::common::root().join("scenarios/cert_realistic_io_dd_2ms.json");
    let ctrl = [
        crate::common::bin("ctrl-proc").display().to_string(),
        "run".into(),
        "--cert".into(),
        dd.display().to_string(),
    ];
    let sc = scenario(&d, "coverage", "lockstep", 0.5, "sine:2:2", &ctrl);
    with_lines(
        &sc,
        "delay_meas = \"const:0.0005\"\n\
         delay_events = [\"0.2=command:const:0.002\", \"0.3=command:const:0\"]\n\
         checks = [\"certificate.coverage == 1\"]",
    );
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert_eq!(o.status.code(), Some(1), "the check fails: {}", stderr(&o));
    let c = &summary(&out)["certificate"];
    assert_eq!(c["h_s"], 0.002);
    assert_eq!((c["checked"].as_u64(), c["within"].as_u64()), (Some(500), Some(400)), "{c}");
    assert_eq!((c["coverage"].as_f64(), c["excursions"].as_u64()), (Some(0.8), Some(1)));
    let x = &c["worst_excursions"][0];
    assert_eq!((x["start_t"].as_f64(), x["end_t"].as_f64()), (Some(0.201), Some(0.3)), "{c}");
    assert!((c["worst_delay_s"].as_f64().unwrap() - 3.5e-3).abs() < 1e-12, "{c}");
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let events: Vec<String> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/rig/events")
        .map(|m| String::from_utf8_lossy(&m.data).into_owned())
        .filter(|e| e.contains("outside the certificate's h = 2.000 ms"))
        .collect();
    assert_eq!(events.len(), 1, "{events:?}");

    let (hs, samples) = read_csv(&out.join("samples.csv"));
    let (hc, cmds) = read_csv(&out.join("commands.csv"));
    let col = |h: &[String], n: &str| h.iter().position(|x| x == n).unwrap();
    let (iu, iseq) = (col(&hs, "u_seq"), col(&hs, "I_m"));
    let (ia, ic) = (col(&hc, "answers_seq"), col(&hc, "I_m"));
    for s in &samples[1..] {
        let answer = cmds.iter().find(|c| c[ia] == s[iu]).expect("the answer applied was sent");
        assert_eq!(answer[ic].to_bits(), s[iseq].to_bits(), "sample {}", s[0]);
        // The hold, and two periods more while the command path delays by 2 ms.
        let behind = if (201.0..=300.0).contains(&s[0]) { 3.0 } else { 1.0 };
        assert_eq!(s[iu], s[0] - behind, "the answer applied at sample {}", s[0]);
    }

    let sc = scenario(&d, "no_cert", "lockstep", 0.2, "sine:2:2", &pdc_controller());
    with_lines(&sc, "checks = [\"certificate.coverage == 1\"]");
    let o = monitor(&sc, &d.join("no_cert"));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(summary(&d.join("no_cert")).get("certificate").is_none());
}
