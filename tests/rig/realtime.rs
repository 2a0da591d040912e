//! Real-time runs: no sequence gaps at 1 kHz, two rigs side by side, late and slow
//! controllers, event wake-ups.

use crate::common::rig::{monitor, pdc_controller, read_csv, scenario, summary};
use crate::common::{bin, scratch, stderr};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A 1 kHz real-time run of 5 s reaches the monitor without a single lost sample.
#[test]
fn realtime_run_at_1_khz_has_no_sequence_gaps() {
    let d = scratch("rig_realtime");
    let sc = scenario(&d, "realtime", "realtime", 5.0, "sine:2:2", &pdc_controller());
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["samples"], 5001, "{s}");
    assert_eq!(s["sample_gaps"], 0, "{s}");
    let rtt = &s["round_trip_ns"];
    // Every period after the first ran on a fresh answer, whose round trip is counted, or is
    // held (how many depends on the machine's load: 0 to 42 % seen, so no bound here).
    let answered = rtt["count"].as_u64().unwrap();
    let held = s["held_periods"].as_u64().unwrap();
    assert!(answered > 0 && answered + held >= 5000, "{s}");
    // Every answer is split into its hops; no part of a round trip exceeds the whole.
    for part in ["measurement_hop_ns", "command_hop_ns"] {
        let n = s[part]["count"].as_u64().unwrap();
        assert!(n + 2 >= answered && n <= answered, "{part}: {n} of {answered}");
        assert!(s[part]["p50"].as_u64().unwrap() > 0, "{part}");
        assert!(s[part]["max"].as_u64() <= rtt["max"].as_u64(), "{part}: {s}");
    }
    for f in ["samples.csv", "commands.csv", "tsen.png", "summary.json"] {
        assert!(out.join(f).exists(), "{f}");
    }
}

/// Two rigs with different instance names run at once and each sees only its own plant.
#[test]
fn two_rigs_run_at_once_without_crosstalk() {
    let d = scratch("rig_two");
    let a = scenario(&d, "rig-a", "lockstep", 2.0, "sine:1:2", &pdc_controller());
    let b = scenario(&d, "rig-b", "lockstep", 2.0, "sine:3:2", &pdc_controller());
    let spawn = |sc: &Path, out: &Path| {
        Command::new(bin("monitor"))
            .args(["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .output()
    };
    let (oa, ob) = (d.join("a"), d.join("b"));
    let ta = {
        let (a, oa) = (a.clone(), oa.clone());
        std::thread::spawn(move || spawn(&a, &oa).unwrap())
    };
    let rb = spawn(&b, &ob).unwrap();
    let ra = ta.join().unwrap();
    assert!(ra.status.success() && rb.status.success(), "{} {}", stderr(&ra), stderr(&rb));
    for (out, amp) in [(&oa, 1.0), (&ob, 3.0)] {
        let s = summary(out);
        assert_eq!(s["samples"], 2001, "{s}");
        assert_eq!(s["sample_gaps"], 0, "{s}");
        assert_eq!(s["commands"], 2001, "{s}");
        let (h, rows) = read_csv(&out.join("samples.csv"));
        let i = h.iter().position(|x| x == "T_d").unwrap();
        let peak = rows.iter().map(|r| r[i].abs()).fold(0.0, f64::max);
        assert!((peak - amp).abs() < 1e-6, "{}: T_d peak {peak}, expected {amp}", out.display());
    }
}

/// A successful 1 kHz real-time run whose controller spins `slow_us` per answer; its folder.
fn slow_controller_run(name: &str, slow_us: u32, duration: f64) -> PathBuf {
    let d = scratch(&format!("rig_{name}"));
    let mut ctrl = pdc_controller();
    ctrl.extend(["--slow-us".to_string(), slow_us.to_string()]);
    let sc = scenario(&d, name, "realtime", duration, "sine:2:2", &ctrl);
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    out
}

/// A controller too slow for the rate (3 ms per answer at 1 kHz). Its answers come too late
/// to use and are counted; the watchdog engages and the fallback is applied; the plant runs on
/// to the end. How many answers are late depends on how the machine schedules both processes,
/// so the test asserts what holds whatever the timing: late answers were counted, no more
/// commands were judged than sent, and the watchdog and the fallback ran.
#[test]
fn a_controller_too_slow_for_the_rate_brings_the_fallback() {
    let out = slow_controller_run("slow", 3000, 2.0);
    let s = summary(&out);
    assert_eq!(s["samples"], 2001);
    let (h, rows) = read_csv(&out.join("samples.csv"));
    let iu = h.iter().position(|x| x == "u_seq").unwrap();
    let mut applied: Vec<i64> = rows.iter().map(|r| r[iu] as i64).filter(|k| *k >= 0).collect();
    applied.dedup();
    let (late, commands) = (s["late_commands"].as_u64().unwrap(), s["commands"].as_u64().unwrap());
    // Each command the plant judged was applied (and then shows as a sample's u_seq, unless a
    // second one replaced it within the same period: a stalled plant) or counted late.
    let judged = late + applied.len() as u64;
    assert!(judged <= commands, "{judged} judged of {commands}: {s}");
    assert_eq!(
        (s["rejected_commands"].as_u64(), s["unrecorded_commands"].as_u64()),
        (Some(0), Some(0))
    );
    assert!(late >= 1 && s["watchdog_events"].as_u64().unwrap() >= 1, "{s}");
    assert!(s["fallback_periods"].as_u64().unwrap() >= 1, "{}", s["fallback_periods"]);
    assert!(s["controller_exec_ns"]["p50"].as_u64().unwrap() >= 3_000_000);
}

/// A controller that takes 1.5 ms per answer at 1 kHz answers each sample one or two periods
/// late, inside the watchdog's 3 periods, so its answers are applied: the round trip of each
/// is measured from its own sample's publish, so none can be shorter than the 1.5 ms the
/// controller spends on it (measured from the newest sample instead, they would be under 1 ms).
#[test]
fn a_late_answer_has_its_round_trip_from_its_own_sample() {
    let out = slow_controller_run("late", 1500, 1.0);
    let (h, rows) = read_csv(&out.join("samples.csv"));
    let i = h.iter().position(|x| x == "round_trip_ns").unwrap();
    let rtts: Vec<f64> = rows.iter().map(|r| r[i]).filter(|&v| v > 0.0).collect();
    assert!(rtts.len() > 100, "{} answers applied", rtts.len());
    let shortest = rtts.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(shortest >= 1.5e6, "a late answer's round trip of {shortest} ns");
}

/// ctrl-proc --wait event sleeps in an iceoryx2 WaitSet on the plant's sample-ready event:
/// a lockstep run answers every sample (the same trajectory as busy polling), a real-time run
/// loses nothing and is woken by the event: without it the controller would wake only on its
/// 100 ms timeout, some 10 answers in this second. How many of the 1001 it answers in real
/// time depends on the load (a late wake-up answers only the newest sample; 962 under the full
/// test suite on two cores): timing, so it is measured in benches/max_rate.sh, not here.
#[test]
fn an_event_woken_controller_serves_lockstep_and_real_time() {
    let d = scratch("rig_event");
    let mut ctrl = pdc_controller();
    ctrl.extend(["--wait".to_string(), "event".to_string()]);
    let busy = scenario(&d, "busy", "lockstep", 1.0, "sine:2:2", &pdc_controller());
    let o = monitor(&busy, &d.join("busy"));
    assert!(o.status.success(), "{}", stderr(&o));
    for mode in ["lockstep", "realtime"] {
        let sc = scenario(&d, &format!("event_{mode}"), mode, 1.0, "sine:2:2", &ctrl);
        let out = d.join(mode);
        let o = monitor(&sc, &out);
        assert!(o.status.success(), "{mode}: {}", stderr(&o));
        let s = summary(&out);
        assert_eq!(s["sample_gaps"], 0, "{mode}");
        let commands = s["commands"].as_u64().unwrap();
        // Real time: well above the ~10 a timeout-only wake-up would give, whatever the load.
        let least = if mode == "lockstep" { 1001 } else { 100 };
        assert!(commands >= least, "{mode}: {commands} commands for 1001 samples");
    }
    let (h, a) = read_csv(&d.join("busy/samples.csv"));
    let (_, b) = read_csv(&d.join("lockstep/samples.csv"));
    let it = h.iter().position(|x| x == "T_sen").unwrap();
    assert!(a.iter().zip(&b).all(|(x, y)| x[it] == y[it]), "event wake-up changed the trajectory");
}
