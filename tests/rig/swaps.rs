//! Hot swaps of the controller: planned, live, graceful, and a hundred kills in one run.

use crate::common::rig::{
    instance_of, monitor, pdc_controller, read_csv, scenario, summary, with_lines,
};
use crate::common::{bin, root, run, scratch, stderr};
use std::process::Command;

/// 100 kill-and-restart swaps in one real-time run. The rig stays up (no
/// sample lost, the run ends normally), every swap is recorded with its successor's first
/// answer, the watchdog's fallback covers every gap and is still on when the successor first
/// answers, the step at each handover stays within the run's largest current (the fallback
/// ramps toward zero and the PDC is static, so the step is at most |u| of the new law), and no
/// iceoryx2 node or service is left over.
#[test]
fn a_hundred_kill_and_restart_swaps_keep_the_rig_up_and_leak_nothing() {
    let d = scratch("rig_swap100");
    let sc = scenario(&d, "swap100", "realtime", 11.5, "sine:2:2", &pdc_controller());
    std::fs::write(
        &sc,
        std::fs::read_to_string(&sc).unwrap()
            + "\n[swap]\nfirst = 0.5\nevery = 0.1\ncount = 100\nkill = true\n",
    )
    .unwrap();
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    let swaps = s["swaps"].as_array().unwrap();
    assert_eq!(swaps.len(), 100);
    assert_eq!(s["sample_gaps"], 0);
    assert_eq!(s["census_start"], s["census_end"], "iceoryx2 resources leaked");
    assert_eq!(s["census_end"]["dead_nodes"], 0);
    let (h, rows) = read_csv(&out.join("samples.csv"));
    let col = |name: &str| h.iter().position(|x| x == name).unwrap();
    let (iu, iseq, iflags) = (col("I_m"), col("seq"), col("flags"));
    let peak = rows.iter().map(|r| r[iu].abs()).fold(0.0, f64::max);
    let first_seq = rows[0][iseq] as u64;
    let on_fallback =
        |k: u64| rows[(k - first_seq) as usize][iflags] as u32 & shm_schema::flags::FALLBACK != 0;
    for w in swaps {
        assert!(w["first_new_seq"].is_u64(), "a successor never answered: {w}");
        assert_eq!(w["fallback"], "ramp:200", "the plant's default fallback is recorded");
        // Samples a+1..=b, from the old controller's last answer to the successor's first: the
        // watchdog engaged in between, and the plant was still on its fallback at sample b,
        // as no command came between. (How many periods it took is the watchdog's unit
        // tests' to say: here a late last answer, on a loaded machine, shifts it.)
        let (a, b) = (w["last_old_seq"].as_u64().unwrap(), w["first_new_seq"].as_u64().unwrap());
        let fb = w["fallback_periods"].as_u64().unwrap();
        assert!(fb > 0 && on_fallback(b), "the watchdog did not cover the gap: {w}");
        assert_eq!(fb, (a + 1..=b).filter(|&k| on_fallback(k)).count() as u64, "{w}");
        assert_eq!(w["gap_periods"].as_u64(), Some(b - a - 1), "{w}");
        let step = w["handover_step_a"].as_f64().unwrap();
        assert!(step <= peak + 1e-9, "handover step {step} A above the run's peak {peak} A");
    }
    assert!(s["watchdog_events"].as_u64().unwrap() >= 90, "the watchdog covers the gaps");
}

/// A successor slower to start than the plan's interval (here 250 ms against 100 ms): each
/// planned swap waits for the last successor's first answer, so all of them are whole
/// handovers, and the later ones catch up with the plan.
#[test]
fn planned_swaps_wait_for_a_slow_successor_to_answer() {
    let d = scratch("rig_swap_slow");
    let sc = scenario(&d, "swapslow", "realtime", 3.0, "sine:2:2", &pdc_controller());
    let slow = format!("sleep 0.25; exec {}", pdc_controller().join(" "));
    with_lines(
        &sc,
        &format!(
            "\n[swap]\nfirst = 0.3\nevery = 0.1\ncount = 4\nkill = true\nto = [\"sh\", \"-c\", {slow:?}]"
        ),
    );
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    let swaps = s["swaps"].as_array().unwrap();
    assert_eq!(swaps.len(), 4, "{}", s["swaps"]);
    assert_eq!(s["sample_gaps"], 0);
    for w in swaps {
        assert!(w["first_new_seq"].is_u64(), "a successor was stopped before it answered: {w}");
        assert!(w["handover_ms"].as_f64().unwrap() >= 250.0, "{w}");
    }
}

/// `monitor swap` on a running rig: a graceful stop (SIGTERM, the old controller exits 0) and a
/// different controller binary takes over; both names show in the run.
#[test]
fn a_live_graceful_swap_hands_over_to_another_controller() {
    let d = scratch("rig_swap_live");
    let sc = scenario(&d, "swaplive", "realtime", 4.0, "sine:2:2", &pdc_controller());
    let gains = root().join("scenarios/pid_ref.toml");
    let successor = [
        bin("ctrl-proc").display().to_string(),
        "run".into(),
        "--gains".into(),
        gains.display().to_string(),
        "--name".into(),
        "pid-successor".into(),
    ];
    with_lines(&sc, &format!("swap_to = [{:?}]", successor));
    let instance = instance_of(&sc);
    let out = d.join("run");
    let child = Command::new(bin("monitor"))
        .args(["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    // A command line the scenario does not name is refused: the monitor runs nothing for it.
    let o = run("monitor", &["swap", "--instance", &instance, "--to", "id"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("'id' is not a controller the scenario names"), "{}", stderr(&o));
    let mut args = vec!["swap", "--instance", &instance, "--to"];
    args.extend(successor.iter().map(String::as_str));
    let o = run("monitor", &args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("the successor runs as pid"));
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    let w = &s["swaps"][0];
    assert_eq!(s["swaps"].as_array().unwrap().len(), 1, "the refused request swapped nothing");
    assert_eq!((w["live"].as_bool(), w["kill"].as_bool()), (Some(true), Some(false)));
    assert_eq!(w["old_exit"], 0, "SIGTERM is a graceful stop");
    let names: Vec<&str> =
        s["controllers"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(names, ["ctrl-proc", "pid-successor"]);
    // Without a monitor on the instance, `monitor swap` says so and points to `monitor list`
    // (exit 2: nothing was run); so does `monitor stop` without a plant.
    let o = run("monitor", &["swap", "--instance", "nobody-here"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("no monitor listens on rig 'nobody-here'") && e.contains("monitor list"),
        "{e}"
    );
    let o = run("monitor", &["stop", "--instance", "nobody-here"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no plant listens on rig 'nobody-here'"), "{}", stderr(&o));
}

/// `monitor run --allow-any-swap` lets a live swap start any command line; a successor that
/// never answers (here `sleep`) leaves the rest of the run without a command, and its record
/// says so: no first answer, every period from the last old answer on, on the fallback.
#[test]
fn a_successor_that_never_answers_is_recorded_as_such() {
    let d = scratch("rig_swap_silent");
    let sc = scenario(&d, "swapsilent", "realtime", 3.0, "sine:2:2", &pdc_controller());
    let instance = instance_of(&sc);
    let out = d.join("run");
    let child = Command::new(bin("monitor"))
        .args(["run", "--allow-any-swap", "--scenario", sc.to_str().unwrap()])
        .args(["--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // A second of the old controller, then the swap, asked until the rig takes it (a loaded
    // machine starts the rig later).
    std::thread::sleep(std::time::Duration::from_millis(1000));
    let o = crate::common::rig::live(&["swap", "--instance", &instance, "--to", "sleep", "30"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = child.wait_with_output().unwrap();
    // `sleep` outlives the run and is killed at the end: the run fails, and says why.
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let s = summary(&out);
    let w = &s["swaps"][0];
    assert_eq!(w["first_new_seq"], serde_json::Value::Null);
    let (n, last_old) = (s["samples"].as_u64().unwrap(), w["last_old_seq"].as_u64().unwrap());
    assert_eq!(w["gap_periods"].as_u64().unwrap(), n - 1 - last_old, "to the final sample");
    assert!(w["fallback_periods"].as_u64().unwrap() + 20 >= n - 1 - last_old, "{w}");
    let failures = s["failures"].to_string();
    assert!(failures.contains("the controller did not end and was killed"), "{failures}");
}
