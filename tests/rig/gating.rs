//! Pass criteria: a run judged on its figures, and the controller-build gate scenario.

use crate::common::rig::{monitor, pdc_controller, scenario, summary, with_lines};
use crate::common::{root, run, scratch, stderr};

/// Pass criteria: the scenario's `checks` and `--check` are judged on summary.json after the
/// run; one failing makes the run fail (exit 1) and shows in summary.json and junit.xml; a
/// misspelt figure on the command line is refused before anything starts (exit 2); `monitor
/// check` judges the finished run again.
#[test]
fn pass_criteria_gate_the_run() {
    let d = scratch("rig_checks");
    let sc = scenario(&d, "checks", "lockstep", 0.5, "sine:2:2", &pdc_controller());
    with_lines(&sc, "checks = [\"sample_gaps == 0\", \"verdict.bounded == true\"]");
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["checks"].as_array().unwrap().len(), 2);
    assert!(s["checks"].as_array().unwrap().iter().all(|c| c["pass"] == true), "{}", s["checks"]);
    let junit = std::fs::read_to_string(out.join("junit.xml")).unwrap();
    assert!(junit.contains("tests=\"3\"") && junit.contains("failures=\"0\""), "{junit}");

    let args = |extra: &str| {
        let (sc, out) = (sc.to_str().unwrap().to_string(), out.to_str().unwrap().to_string());
        run("monitor", &["run", "--scenario", &sc, "--out", &out, "--force", "--check", extra])
    };
    let o = args("controller_exec_ns.max < 1");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("1 of 3 checks failed"), "{}", stderr(&o));
    let s = summary(&out);
    let c = &s["checks"][2];
    assert_eq!((&c["check"], &c["pass"]), (&"controller_exec_ns.max < 1".into(), &false.into()));
    assert_eq!(c["value"], s["controller_exec_ns"]["max"]);
    assert!(std::fs::read_to_string(out.join("junit.xml")).unwrap().contains("failures=\"1\""));

    let o = args("round_trip_ns.p42 < 1");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("--check") && e.contains("round_trip_ns has no 'p42'"), "{e}");
    let o = args("round_trip_ns.p99_99x < 1");
    assert!(stderr(&o).contains("did you mean 'p99_99'?"), "{}", stderr(&o));
    assert_eq!(e.lines().count(), 1, "{e}");

    // `monitor check` judges the finished run again, without running it.
    let (run_dir, junit) = (out.to_str().unwrap(), d.join("again.xml"));
    let o = run(
        "monitor",
        &["check", run_dir, "--check", "sample_gaps == 0", "--junit", junit.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let x = std::fs::read_to_string(&junit).unwrap();
    assert!(x.contains("tests=\"2\"") && x.contains("failures=\"0\""), "{x}");
    let o = run("monitor", &["check", run_dir, "--check", "controller_exec_ns.max < 1"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let o = run("monitor", &["check", "/nonexistent/run", "--check", "sample_gaps == 0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("/nonexistent/run: cannot read"), "{}", stderr(&o));

    // A run that failed fails `monitor check` whatever its checks find: the exit code follows
    // the run's `failures`, and a summary.json without them is a failure too.
    let passing = summary(&out);
    for (case, failures) in
        [("failed", Some(serde_json::json!(["controller exited 1"]))), ("bare", None)]
    {
        let mut s = passing.clone();
        match failures {
            Some(f) => s["failures"] = f,
            None => drop(s.as_object_mut().unwrap().remove("failures")),
        }
        let p = d.join(format!("{case}.json"));
        std::fs::write(&p, serde_json::to_string(&s).unwrap()).unwrap();
        let xml = d.join(format!("{case}.xml"));
        let (p, x) = (p.to_str().unwrap(), xml.to_str().unwrap());
        let o = run("monitor", &["check", p, "--check", "sample_gaps == 0", "--junit", x]);
        assert_eq!(o.status.code(), Some(1), "{case}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains("the run failed"), "{case}: {e}");
        assert!(std::fs::read_to_string(&xml).unwrap().contains("failures=\"2\""), "{case}");
    }
}

/// The shipped gate scenario (10 ms of measurement delay, lockstep) passes the certified PDC
/// and fails the reference PID on its verdict: the pass criteria tell one controller build from
/// another the way a CI job would use them.
#[test]
fn the_gate_scenario_passes_the_pdc_and_fails_the_pid() {
    let d = scratch("rig_gate");
    let shipped = root().join("scenarios/gate_delay_10ms_lockstep.toml");
    let o = monitor(&shipped, &d.join("pdc"));
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&shipped).unwrap();
    let pid = text
        .replace(
            r#""--cert", "{scenario}/cert_realistic_io.json""#,
            r#""--gains", "{scenario}/pid_ref.toml""#,
        )
        .replace("{scenario}", root().join("scenarios").to_str().unwrap());
    assert_ne!(pid, text);
    let sc = d.join("gate_pid.toml");
    std::fs::write(&sc, pid).unwrap();
    let out = d.join("pid");
    let o = monitor(&sc, &out);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let s = summary(&out);
    let failed: Vec<&str> = s["checks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["pass"] == false)
        .map(|c| c["check"].as_str().unwrap())
        .collect();
    assert_eq!(failed, ["verdict.class == stable", "verdict.settle_time < 1.5"], "{}", s["checks"]);
    assert_eq!(s["verdict"]["class"], "limit-cycle");
}
