//! Bad configuration: a wrong controller path, a malformed scenario or certificate, another
//! iceoryx2 configuration.

use crate::common::rig::{cert, monitor, pdc_controller, scenario, summary, with_lines};
use crate::common::{bin, root, scratch, stderr};
use std::process::Command;

/// A controller given as a path that does not exist is a clear error, and nothing is left running.
#[test]
fn a_wrong_controller_path_is_a_clear_error() {
    let d = scratch("rig_badpath");
    let sc = scenario(
        &d,
        "badpath",
        "lockstep",
        1.0,
        "sine:1:1",
        &["/nonexistent/controller".to_string()],
    );
    let o = monitor(&sc, &d.join("run"));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("/nonexistent/controller") && e.contains("cannot start"), "{e}");
}

/// A malformed scenario names the file and the field.
#[test]
fn a_malformed_scenario_names_the_field() {
    let d = scratch("rig_badscenario");
    let p = d.join("bad.toml");
    std::fs::write(&p, "name = \"x\"\nmode = \"fast\"\nduration = 1.0\ntd = \"sine:1:1\"\n[controller]\ncommand = [\"x\"]\n").unwrap();
    let o = monitor(&p, &d.join("run"));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.toml") && stderr(&o).contains("mode"), "{}", stderr(&o));
    std::fs::write(&p, "name = \"x\"\nmode = \"lockstep\"\nduraton = 1.0\n").unwrap();
    let o = monitor(&p, &d.join("run"));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.toml") && stderr(&o).contains("duraton"), "{}", stderr(&o));
    // Injection and swap fields are checked before anything starts, naming file and field.
    let base = "name = \"x\"\nmode = \"lockstep\"\nduration = 1.0\ntd = \"sine:1:1\"\n";
    for (extra, field, needle) in [
        ("faults = [\"offset:1.5@2\"]", "faults", "needs a channel"),
        ("delay_meas = \"saw:0.01:0\"", "delay_meas", "EPS must be positive"),
        ("delay_events = [\"1=wheel:const:0.01\"]", "delay_events", "expected const"),
        ("[swap]\nfirst = 0.5", "swap", "realtime"),
        ("checks = [\"round_trip.p99 < 5\"]", "checks", "has no 'round_trip'"),
        ("checks = [\"verdict.class < stable\"]", "checks", "only == or !="),
        ("max_delay = nan", "max_delay", "must lie in [0, 10] s"),
        ("max_delay = 1e9", "max_delay", "must lie in [0, 10] s"),
        ("ripple_from = nan", "ripple_from", "must lie inside"),
        ("delay_meas = \"const:0.2\"", "max_delay", "the measurement delay reaches 0.2 s"),
        ("timer = \"sleepy\"", "timer", "expected nanosleep"),
        (
            "instance = \"i23456789012345678901234567890123456789012345678901234567890123456\"",
            "instance",
            "1 to 64",
        ),
    ] {
        std::fs::write(&p, format!("{base}{extra}\n[controller]\ncommand = [\"x\"]\n")).unwrap();
        let o = monitor(&p, &d.join("run"));
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra}: {e}");
        assert!(e.contains("bad.toml") && e.contains(field) && e.contains(needle), "{extra}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
    // What memory cannot hold, and what the plant would refuse, is refused before it starts.
    for (body, field, needle) in [
        ("duration = 1e5\ntd = \"sine:1:1\"\n", "duration", "raise record_every"),
        ("duration = 1.0\ntd = \"sine:1\"\n", "td", "sine"),
    ] {
        let text =
            format!("name = \"x\"\nmode = \"lockstep\"\n{body}[controller]\ncommand = [\"x\"]\n");
        std::fs::write(&p, text).unwrap();
        let o = monitor(&p, &d.join("run"));
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{body}: {e}");
        assert!(e.contains(&format!("field '{field}'")) && e.contains(needle), "{body}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
}

/// `{scenario}` in a scenario started by its bare file name (from its own folder) is that
/// folder, ".", not "/".
#[test]
fn a_bare_scenario_file_name_expands_scenario_to_its_folder() {
    let d = scratch("rig_bare_name");
    std::fs::copy(cert(), d.join("cert.json")).unwrap();
    let ctrl = [
        bin("ctrl-proc").display().to_string(),
        "run".into(),
        "--cert".into(),
        "{scenario}/cert.json".into(),
    ];
    let sc = scenario(&d, "bare", "lockstep", 0.2, "sine:2:2", &ctrl);
    let name = sc.file_name().unwrap().to_str().unwrap();
    let o = Command::new(bin("monitor"))
        .args(["run", "--scenario", name, "--out", "run"])
        .current_dir(&d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&d.join("run"));
    assert_eq!(s["samples"], 201, "{s}");
    assert!(s["controller_command"][3].as_str().unwrap().starts_with("./cert.json"), "{s}");
}

/// A malformed certificate given to the controller fails the run (exit 1) and the
/// controller's one-line error names the file; the monitor still writes its folder.
#[test]
fn a_malformed_certificate_fails_the_run_naming_the_file() {
    let d = scratch("rig_badcert");
    let bad = d.join("broken_cert.json");
    std::fs::write(&bad, "{\"schema\": \"eps-hil/certificate/1\", \"F\": [1, 2").unwrap();
    let ctrl = vec![
        bin("ctrl-proc").display().to_string(),
        "run".into(),
        "--cert".into(),
        bad.display().to_string(),
    ];
    let sc = scenario(&d, "badcert", "lockstep", 1.0, "sine:2:2", &ctrl);
    with_lines(&sc, "plant_args = [\"--connect-timeout\", \"2\"]");
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("ctrl-proc: error:") && e.contains("broken_cert.json"), "{e}");
    assert_eq!(summary(&out)["controller_exit"], 2);
}

/// EPS_HIL_ICEORYX2_CONFIG gives all three processes another iceoryx2 configuration: with its
/// own root path, a lockstep run works and its node files live there (and not in the default
/// root); a malformed file is a one-line error naming it (exit 2).
#[test]
fn another_iceoryx2_config_is_used_by_every_process_and_a_bad_one_is_refused() {
    let d = scratch("rig_iox2_config");
    let root_path = d.join("iox2-root");
    let cfg = d.join("iceoryx2.toml");
    let built_in = std::fs::read_to_string(root().join("config/iceoryx2.toml")).unwrap();
    let own = built_in.replace(
        "root-path = \"/tmp/iceoryx2/\"",
        &format!("root-path = \"{}/\"", root_path.display()),
    );
    assert_ne!(own, built_in);
    std::fs::write(&cfg, own).unwrap();
    let sc = scenario(&d, "iox2cfg", "lockstep", 0.5, "sine:2:2", &pdc_controller());
    let out = d.join("run");
    let o = Command::new(bin("monitor"))
        .args(["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .env("EPS_HIL_ICEORYX2_CONFIG", &cfg)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(&out)["samples"], 501);
    // iceoryx2 made its folders under the configured root (the run's own files go when its
    // nodes end).
    assert!(root_path.join("nodes").is_dir(), "no iceoryx2 folders under {}", root_path.display());

    std::fs::write(&cfg, "[global]\nroot-path = 7\n").unwrap();
    let o = Command::new(bin("plant-proc"))
        .args(["run", "--instance", "t-badcfg", "--duration", "0.1", "--td", "sine:1:1"])
        .env("EPS_HIL_ICEORYX2_CONFIG", &cfg)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains(cfg.to_str().unwrap()) && e.lines().count() == 1, "{e}");
}
