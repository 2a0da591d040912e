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
    assert!(e.contains("/nonexistent/controller") && e.contains("controller.command"), "{e}");
    assert!(e.contains("No such file") && e.lines().count() == 1, "{e}");
    assert!(!d.join("run").exists(), "refused before the run folder is made");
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
    assert!(stderr(&o).contains("did you mean `duration`?"), "{}", stderr(&o));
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
        // The plant's own options, typed in the [plant] table.
        ("[plant]\nwatchdog = \"x\"", "watchdog", "invalid type"),
        ("[plant]\nfallback = \"ramp:-3\"", "fallback", "expected hold, zero"),
        ("[plant]\nbogus = 1", "bogus", "unknown field"),
        ("[plant]\nwatchdog = 0", "plant.watchdog", "at least 1"),
        ("[plant]\nlimit = -1", "plant.limit", "must be positive"),
        ("plant_args = [\"--watchdog\", \"3\"]", "plant_args", "the [plant] table"),
        ("rate_hz = 5", "duration", "a run needs at least 10"),
        ("set = [\"J_m=1e-8\"]", "set", "RK4's stability limit"),
        (
            "instance = \"i23456789012345678901234567890123456789012345678901234567890123456\"",
            "instance",
            "1 to 64",
        ),
    ] {
        std::fs::write(&p, format!("{base}{extra}\n[controller]\ncommand = [\"true\"]\n")).unwrap();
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
        (
            "duration = 1.0\ntd = \"sine:1:1\"\n[controller]\ncommand = [\"/no/such/ctrl\"]\n",
            "controller.command",
            "/no/such/ctrl",
        ),
        (
            "duration = 2.0\ntd = \"sine:1:1\"\n[swap]\nfirst = 0.5\nto = [\"/no/such/ctrl\"]\n",
            "swap.to",
            "/no/such/ctrl",
        ),
    ] {
        let mode = if body.contains("[swap]") { "realtime" } else { "lockstep" };
        let controller =
            if body.contains("[controller]") { "" } else { "[controller]\ncommand = [\"true\"]\n" };
        let text = format!("name = \"x\"\nmode = \"{mode}\"\n{body}{controller}");
        std::fs::write(&p, text).unwrap();
        let o = monitor(&p, &d.join("run"));
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{body}: {e}");
        assert!(e.contains(&format!("field '{field}'")) && e.contains(needle), "{body}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(!d.join("run").exists(), "{body}: a folder was made before the refusal");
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
    with_lines(&sc, "[plant]\nconnect_timeout = 2");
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

/// An iceoryx2 root that another user could have prepared is refused before anything starts
/// (exit 2, one line naming it and why): one writable by others (mode 0777), one that is a
/// symbolic link, and one whose `nodes` folder is writable by others.
#[test]
fn a_root_another_user_could_have_prepared_is_refused() {
    use std::os::unix::fs::PermissionsExt as _;
    let d = scratch("rig_unsafe_root");
    let built_in = std::fs::read_to_string(root().join("config/iceoryx2.toml")).unwrap();
    let with_root = |name: &str| {
        let cfg = d.join(format!("{name}.toml"));
        let own = built_in.replace(
            "root-path = \"/tmp/iceoryx2/\"",
            &format!("root-path = \"{}/\"", d.join(name).display()),
        );
        std::fs::write(&cfg, own).unwrap();
        cfg
    };
    let open = d.join("open");
    std::fs::create_dir_all(&open).unwrap();
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
    std::os::unix::fs::symlink(&open, d.join("link")).unwrap();
    let inner = d.join("inner");
    std::fs::create_dir_all(inner.join("nodes")).unwrap();
    std::fs::set_permissions(&inner, std::fs::Permissions::from_mode(0o750)).unwrap();
    std::fs::set_permissions(inner.join("nodes"), std::fs::Permissions::from_mode(0o777)).unwrap();
    for (name, why) in [
        ("open", "writable by group or others"),
        ("link", "is a symbolic link"),
        ("inner", "writable by group or others"),
    ] {
        let o = Command::new(bin("monitor"))
            .arg("list")
            .env("EPS_HIL_ICEORYX2_CONFIG", with_root(name))
            .output()
            .unwrap();
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert!(e.contains(why) && e.contains(name) && e.lines().count() == 1, "{name}: {e}");
    }
}

/// Two Unix users on one machine: each user's rigs live under their own iceoryx2 root
/// (`/tmp/eps-hil-<uid>/`), so root's runs never lock a second user out; a root the user
/// cannot enter is a one-line error naming the directory and its owner (exit 2). The second
/// user is created by the test (it needs root, as CI is; otherwise it says so and passes).
#[test]
fn a_second_user_runs_a_rig_beside_roots_and_is_told_whose_root_blocks_it() {
    let id = |args: &[&str]| {
        let o = Command::new("id").args(args).output().unwrap();
        String::from_utf8_lossy(&o.stdout).trim().to_string()
    };
    if id(&["-u"]) != "0" {
        eprintln!("skipped: creating a second Unix user needs root");
        return;
    }
    if Command::new("setpriv").arg("--version").output().is_err() {
        eprintln!("skipped: no setpriv (util-linux) to run a process as the second user");
        return;
    }
    let user = "ehil-second";
    let exists = Command::new("id").arg(user).output().is_ok_and(|o| o.status.success());
    if !exists {
        let o = Command::new("useradd")
            .args(["--no-create-home", "--shell", "/bin/false", user])
            .output();
        if !o.as_ref().is_ok_and(|o| o.status.success()) {
            eprintln!("skipped: useradd {user} failed: {o:?}");
            return;
        }
    }
    let uid: u32 = id(&["-u", user]).parse().unwrap();
    // A folder the second user may write; the repository's binaries and cert are readable.
    // Under /tmp itself: every user may enter it, whatever TMPDIR says.
    let d = std::path::PathBuf::from(format!("/tmp/ehil-second-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o777)).unwrap();
    // The binaries and the certificate copied there too: the checkout may sit under a folder
    // the second user cannot enter (root's home, say).
    let b = d.join("bin");
    std::fs::create_dir_all(&b).unwrap();
    for f in ["monitor", "plant-proc", "ctrl-proc"] {
        std::fs::copy(bin(f), b.join(f)).unwrap();
    }
    std::fs::copy(cert(), d.join("cert.json")).unwrap();
    for p in [&d, &b] {
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o777)).unwrap();
    }
    std::fs::set_permissions(d.join("cert.json"), std::fs::Permissions::from_mode(0o644)).unwrap();
    let ctrl = [
        b.join("ctrl-proc").display().to_string(),
        "run".into(),
        "--cert".into(),
        d.join("cert.json").display().to_string(),
    ];
    let sc = scenario(&d, "second", "lockstep", 0.2, "sine:2:2", &ctrl);
    std::fs::set_permissions(&sc, std::fs::Permissions::from_mode(0o644)).unwrap();
    let run_as = |out: &str| {
        Command::new("setpriv")
            .args(["--reuid", &uid.to_string(), "--regid", &uid.to_string(), "--clear-groups"])
            .arg(b.join("monitor"))
            .args(["run", "--scenario", sc.to_str().unwrap(), "--out"])
            .arg(d.join(out))
            .env_remove("EPS_HIL_ICEORYX2_CONFIG")
            .output()
            .unwrap()
    };
    // Root has run rigs (this suite does); the second user's run is not locked out.
    let o = run_as("run");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(&d.join("run"))["samples"], 201);
    let root_dir = std::path::PathBuf::from(format!("/tmp/eps-hil-{uid}"));
    use std::os::unix::fs::MetadataExt as _;
    assert_eq!(std::fs::metadata(&root_dir).unwrap().uid(), uid, "the user's own root");
    // Their root taken over by root (mode 0700): a one-line error naming it and its owner.
    let chown = |owner: u32, mode: u32| {
        std::os::unix::fs::chown(&root_dir, Some(owner), None).unwrap();
        std::fs::set_permissions(&root_dir, std::fs::Permissions::from_mode(mode)).unwrap();
    };
    let meta = std::fs::metadata(&root_dir).unwrap();
    chown(0, 0o700);
    let o = run_as("blocked");
    chown(uid, meta.mode() & 0o7777);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    let want =
        format!("iceoryx2 root /tmp/eps-hil-{uid}/ belongs to uid 0 and is closed to uid {uid}");
    assert!(e.contains(&want) && e.lines().count() == 1, "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// The run folder's CSVs are written with the csv crate: a controller named "pdc,v2" stays one
/// field of commands.csv, which a CSV reader gets back whole.
#[test]
fn a_comma_in_a_controller_name_keeps_commands_csv_readable() {
    let d = scratch("rig_csv_quoting");
    let mut ctrl = pdc_controller();
    ctrl.extend(["--name".to_string(), "pdc,v2".to_string()]);
    let sc = scenario(&d, "csvq", "lockstep", 0.1, "sine:2:2", &ctrl);
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut r = csv::Reader::from_path(out.join("commands.csv")).unwrap();
    let names: Vec<String> = r.records().map(|x| x.unwrap()[5].to_string()).collect();
    assert_eq!(names.len(), 101);
    assert!(names.iter().all(|n| n == "pdc,v2"), "{:?}", &names[..3]);
}

/// `monitor run --duration S` and `--set KEY=VALUE` override scenario keys, are checked like
/// the file's own values, and the run folder's scenario.toml is the scenario as it ran.
#[test]
fn scenario_keys_can_be_overridden_on_the_command_line() {
    let d = scratch("rig_overrides");
    let sc = scenario(&d, "over", "lockstep", 5.0, "sine:2:2", &pdc_controller());
    let out = d.join("run");
    let o = crate::common::run(
        "monitor",
        &["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()]
            .into_iter()
            .chain(["--duration", "0.2", "--set", "td=sine:1:1", "--set", "seed=7"])
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(&out)["samples"], 201);
    let ran = std::fs::read_to_string(out.join("scenario.toml")).unwrap();
    assert!(ran.contains("duration = 0.2") && ran.contains("td = \"sine:1:1\""), "{ran}");
    assert!(ran.contains("seed = 7"), "{ran}");
    for (set, needle) in [
        ("duration=-1", "field 'duration'"),
        ("nope=1", "unknown field `nope`"),
        ("rate_hz", "expected KEY=VALUE"),
    ] {
        let o = crate::common::run(
            "monitor",
            &["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()]
                .into_iter()
                .chain(["--force", "--set", set])
                .collect::<Vec<_>>(),
        );
        assert_eq!(o.status.code(), Some(2), "{set}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(needle) && stderr(&o).lines().count() == 1,
            "{set}: {}",
            stderr(&o)
        );
    }
}
