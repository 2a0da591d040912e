//! The rig as separate processes over iceoryx2 (issue 4, section 7). Every test starts the
//! real binaries; each uses its own rig instance so that tests running at once never meet.

mod common;
use common::{bin, root, run, scratch, stderr};
use std::path::{Path, PathBuf};
use std::process::Command;

fn cert() -> PathBuf {
    root().join("scenarios/cert_realistic_io.json")
}

fn scenario(
    dir: &Path,
    name: &str,
    mode: &str,
    duration: f64,
    td: &str,
    controller: &[String],
) -> PathBuf {
    let cmd: Vec<String> = controller.iter().map(|a| format!("{a:?}")).collect();
    let text = format!(
        "name = \"{name}\"\ninstance = \"t-{name}-{pid}\"\npreset = \"realistic\"\nmode = \"{mode}\"\nrate_hz = 1000\nduration = {duration}\ntd = \"{td}\"\n\n[controller]\ncommand = [{}]\n",
        cmd.join(", "),
        pid = std::process::id()
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn pdc_controller() -> Vec<String> {
    vec![
        bin("ctrl-proc").display().to_string(),
        "run".into(),
        "--cert".into(),
        cert().display().to_string(),
    ]
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows =
        lines.map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect()).collect();
    (head, rows)
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

fn monitor(scenario: &Path, out: &Path) -> std::process::Output {
    run(
        "monitor",
        &["run", "--scenario", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()],
    )
}

type Table = (Vec<String>, Vec<Vec<f64>>);

/// Runs `ctrl-proc simulate` of the PDC scenario (`sine:2:2`) for `duration` s with `extra`
/// flags into the CSV `offline`.
fn simulate_offline(offline: &Path, duration: &str, extra: &[&str]) {
    let cert = cert();
    let mut args = vec!["simulate", "--preset", "realistic", "--cert", cert.to_str().unwrap()];
    args.extend(["--td", "sine:2:2", "--duration", duration, "--out", offline.to_str().unwrap()]);
    args.extend(extra);
    let o = run("ctrl-proc", &args);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Runs the offline simulation of the 3 s PDC scenario with `extra` flags into `offline` and
/// returns both tables and the largest difference of the states and T_sen between the rig's
/// samples (columns NAME + `suffix`) and the offline rows.
fn against_offline(
    run_dir: &Path,
    offline: &Path,
    extra: &[&str],
    suffix: &str,
) -> (Table, Table, f64) {
    simulate_offline(offline, "3", extra);
    let (ha, ra): Table = read_csv(&run_dir.join("samples.csv"));
    let (hb, rb): Table = read_csv(offline);
    assert_eq!(ra.len(), rb.len());
    let col = |h: &[String], n: &str| h.iter().position(|x| x == n).unwrap();
    let mut worst: f64 = 0.0;
    for name in ["theta_c", "omega_c", "theta_m", "omega_m", "x_r", "v_r", "beta", "gamma", "T_sen"]
    {
        let (ia, ib) = (col(&ha, &format!("{name}{suffix}")), col(&hb, name));
        for (a, b) in ra.iter().zip(&rb) {
            worst = worst.max((a[ia] - b[ib]).abs());
        }
    }
    ((ha, ra), (hb, rb), worst)
}

/// A lockstep run through three processes equals the offline simulation of the same
/// scenario, sample for sample, to within 1e-9 (here: exactly).
#[test]
fn lockstep_run_equals_the_offline_simulation() {
    let d = scratch("rig_lockstep");
    let sc = scenario(&d, "lockstep", "lockstep", 3.0, "sine:2:2", &pdc_controller());
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["sample_gaps"], 0);
    assert_eq!(s["command_gaps"], 0);
    assert_eq!(s["samples"], 3001);
    // The folder says what ran: the scenario file, both command lines, the schema version.
    assert_eq!(std::fs::read(out.join("scenario.toml")).unwrap(), std::fs::read(&sc).unwrap());
    assert_eq!(s["controller_command"], serde_json::json!(pdc_controller()));
    let plant = s["plant_command"].as_array().unwrap();
    assert!(plant[0].as_str().unwrap().ends_with("plant-proc") && plant.len() > 4, "{plant:?}");
    assert_eq!(s["schema_version"], shm_schema::SCHEMA_VERSION);

    let offline = d.join("offline.csv");
    let ((ha, ra), (hb, rb), mut worst) = against_offline(&out, &offline, &[], "");
    let col = |h: &[String], n: &str| h.iter().position(|x| x == n).unwrap();
    // The command applied over period k (rig: in sample k+1) is the offline u of row k.
    let (iu_a, iu_b) = (col(&ha, "u"), col(&hb, "u"));
    for k in 0..ra.len() - 1 {
        worst = worst.max((ra[k + 1][iu_a] - rb[k][iu_b]).abs());
    }
    assert!(worst <= 1e-9, "lockstep differs from offline by {worst:e}");
    let moved = ra.iter().map(|r| r[col(&ha, "T_sen")].abs()).fold(0.0, f64::max);
    assert!(moved > 1.0, "the run must steer ({moved})");

    // The MCAP file holds every sample and command, with schemas, readable back.
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let (mut n_s, mut n_c) = (0, 0);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().expect("every channel has a schema");
        assert_eq!(schema.encoding, "jsonschema");
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel.topic.as_str() {
            "/plant/sample" => {
                assert_eq!(v["seq"], n_s);
                n_s += 1;
            }
            "/ctrl/command" => n_c += 1,
            t => panic!("unexpected topic {t}"),
        }
    }
    assert_eq!((n_s, n_c), (3001, 3001));
}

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

/// A controller meeting a plant of another schema version says so, naming both versions.
#[test]
fn schema_version_mismatch_is_reported() {
    let instance = format!("t-schema-{}", std::process::id());
    let mut plant = Command::new(bin("plant-proc"))
        .args([
            "run",
            "--instance",
            &instance,
            "--td",
            "sine:1:1",
            "--duration",
            "1",
            "--mode",
            "lockstep",
            "--announce-schema",
            "99",
            "--connect-timeout",
            "5",
        ])
        .spawn()
        .unwrap();
    let o = run(
        "ctrl-proc",
        &[
            "run",
            "--instance",
            &instance,
            "--cert",
            cert().to_str().unwrap(),
            "--idle-timeout",
            "5",
        ],
    );
    let _ = plant.kill();
    let _ = plant.wait();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("version 99") && e.contains(&format!("version {}", shm_schema::SCHEMA_VERSION)),
        "{e}"
    );
}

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
    ] {
        std::fs::write(&p, format!("{base}{extra}\n[controller]\ncommand = [\"x\"]\n")).unwrap();
        let o = monitor(&p, &d.join("run"));
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra}: {e}");
        assert!(e.contains("bad.toml") && e.contains(field) && e.contains(needle), "{extra}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
}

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
    assert!(junit.contains("tests=\"2\" failures=\"0\""), "{junit}");

    let args = |extra: &str| {
        let (sc, out) = (sc.to_str().unwrap().to_string(), out.to_str().unwrap().to_string());
        run("monitor", &["run", "--scenario", &sc, "--out", &out, "--check", extra])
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
    assert_eq!(e.lines().count(), 1, "{e}");

    // `monitor check` judges the finished run again, without running it.
    let (run_dir, junit) = (out.to_str().unwrap(), d.join("again.xml"));
    let o = run(
        "monitor",
        &["check", run_dir, "--check", "sample_gaps == 0", "--junit", junit.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&junit).unwrap().contains("tests=\"1\" failures=\"0\""));
    let o = run("monitor", &["check", run_dir, "--check", "controller_exec_ns.max < 1"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let o = run("monitor", &["check", "/nonexistent/run", "--check", "sample_gaps == 0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("/nonexistent/run: cannot read"), "{}", stderr(&o));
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

/// `monitor compare`: a controller build against another on one lockstep scenario. The same
/// build twice is identical; the PID in place of the PDC is caught by --tol on u; the rig run
/// equals `ctrl-proc simulate` to 0 in every signal, u included (one period apart by
/// definition); a --tol on a signal that is not there is a usage error.
#[test]
fn compare_tells_a_controller_build_from_another() {
    let d = scratch("rig_compare");
    let gains = root().join("scenarios/pid_ref.toml");
    let pid = vec![
        bin("ctrl-proc").display().to_string(),
        "run".into(),
        "--gains".into(),
        gains.display().to_string(),
    ];
    let mut dirs = Vec::new();
    for (name, ctrl) in [("pdc_a", pdc_controller()), ("pdc_b", pdc_controller()), ("pid", pid)] {
        let sc = scenario(&d, name, "lockstep", 1.0, "sine:2:2", &ctrl);
        let out = d.join(name);
        let o = monitor(&sc, &out);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        dirs.push(out.display().to_string());
    }
    let cmp = |a: &str, b: &str, tol: &str| run("monitor", &["compare", a, b, "--tol", tol]);
    let o = cmp(&dirs[0], &dirs[1], "u=0");
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("1001 common samples"), "{text}");
    let o = cmp(&dirs[0], &dirs[2], "u=1e-3");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("beyond --tol: u by"), "{}", stderr(&o));
    let offline = d.join("offline.csv");
    simulate_offline(&offline, "1", &[]);
    let mut args = vec!["compare".to_string(), dirs[0].clone(), offline.display().to_string()];
    for c in ["u", "T_sen", "theta_c", "omega_m", "x_r"] {
        args.extend(["--tol".into(), format!("{c}=0")]);
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = run("monitor", &args);
    assert!(o.status.success(), "{}\n{}", String::from_utf8_lossy(&o.stdout), stderr(&o));
    let o = cmp(&dirs[0], &dirs[1], "wheel=1");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--tol wheel: not a signal of both"), "{}", stderr(&o));
}

/// Simulated time does not depend on wall time, only on which command each period got. So a
/// real-time run is the lockstep trajectory up to its first held period (if any: a late
/// command on a loaded machine), bit for bit, and `held_periods` counts those periods; and the
/// whole run, held periods and fallback included, is the offline plant (`plant-proc simulate
/// --u csv:`) driven by the currents the run applied.
#[test]
fn a_realtime_run_is_the_model_driven_by_the_currents_it_applied() {
    let d = scratch("rig_rt_vs_lockstep");
    let mut runs = Vec::new();
    for mode in ["lockstep", "realtime"] {
        let sc = scenario(&d, mode, mode, 2.0, "sine:2:2", &pdc_controller());
        let out = d.join(mode);
        let o = monitor(&sc, &out);
        assert!(o.status.success(), "{mode}: {}", stderr(&o));
        runs.push((summary(&out), read_csv(&out.join("samples.csv"))));
    }
    let [(s_ls, (h, ls)), (s_rt, (h_rt, rt))] = <[_; 2]>::try_from(runs).unwrap();
    assert_eq!(h, h_rt);
    assert_eq!(s_ls["held_periods"], 0, "lockstep runs every period on its answer");
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let (iseq, iuseq) = (col("seq"), col("u_seq"));
    let held: Vec<usize> = (1..rt.len()).filter(|&k| rt[k][iuseq] != rt[k][iseq] - 1.0).collect();
    assert_eq!(s_rt["held_periods"], held.len() as u64, "{}", s_rt);
    let until = held.first().copied().unwrap_or(rt.len());
    assert_eq!((ls.len(), rt.len()), (2001, 2001));
    let mut signals = plant_proc::model::STATE_NAMES.to_vec();
    signals.extend(["T_sen", "u"]);
    for name in signals {
        let i = col(name);
        for k in 0..until {
            assert_eq!(rt[k][i].to_bits(), ls[k][i].to_bits(), "{name} at sample {k}");
        }
    }
    eprintln!("real time = lockstep over {until} of 2001 samples ({} held)", held.len());

    // The applied currents as a sample-and-hold input: u of sample k+1 is what ran over
    // [t_k, t_k+1).
    let (it, iu) = (col("t"), col("u"));
    let currents: String = rt.windows(2).map(|w| format!("{},{}\n", w[0][it], w[1][iu])).collect();
    let (u_csv, replay) = (d.join("applied.csv"), d.join("replay.csv"));
    std::fs::write(&u_csv, format!("t,u\n{currents}")).unwrap();
    let o = run(
        "plant-proc",
        &[
            "simulate",
            "--preset",
            "realistic",
            "--td",
            "sine:2:2",
            "--duration",
            "2",
            "--u",
            &format!("csv:{}", u_csv.display()),
            "--out",
            replay.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (hr, rows) = read_csv(&replay);
    assert_eq!(rows.len(), rt.len());
    for name in plant_proc::model::STATE_NAMES.iter().chain(&["T_sen"]) {
        let (i, j) = (col(name), hr.iter().position(|x| x == name).unwrap());
        for (k, (a, b)) in rt.iter().zip(&rows).enumerate() {
            assert_eq!(a[i].to_bits(), b[j].to_bits(), "{name} at sample {k}: run vs replay");
        }
    }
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

fn with_lines(path: &Path, extra: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    let (head, ctrl) = text.split_once("\n[controller]").unwrap();
    std::fs::write(path, format!("{head}\n{extra}\n[controller]{ctrl}")).unwrap();
}

fn instance_of(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let line = text.lines().find(|l| l.starts_with("instance")).unwrap();
    line.split('"').nth(1).unwrap().to_string()
}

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
        (h.iter().position(|x| x == "t").unwrap(), h.iter().position(|x| x == "tau").unwrap());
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

/// `monitor set-delay` reaches a running real-time plant, and `monitor stop` ends the run early
/// and cleanly.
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
    let send = |args: &[&str]| {
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        loop {
            let o = run("monitor", args);
            if o.status.success() || std::time::Instant::now() > deadline {
                return o;
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
    };
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let o = send(&["set-delay", "--instance", &instance, "--delay", "const:0.00001"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o =
        send(&["set-delay", "--instance", &instance, "--at", "command", "--delay", "const:0.0005"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A live offset of 2 N·m on the measured T_sen for 0.2 s.
    let o = send(&["fault", "--instance", &instance, "--spec", "offset:T_sen:2+0.2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run("monitor", &["fault", "--instance", &instance, "--spec", "offset:T_sen:2@1"]);
    assert_eq!(o.status.code(), Some(2), "a live fault has no start time");
    // The fault lasts 0.2 s of simulated time; 1 s of wall time covers it on a loaded machine
    // (stalls of up to 1 s seen in CI).
    std::thread::sleep(std::time::Duration::from_millis(1000));
    let o = send(&["stop", "--instance", &instance]);
    assert!(o.status.success(), "{}", stderr(&o));
    let status = mon.wait().unwrap();
    assert!(status.success(), "monitor exit {status:?}");
    let s = summary(&out);
    let n = s["samples"].as_u64().unwrap();
    assert!(n > 500 && n < 20_000, "the stop must end the 30 s run early ({n} samples)");
    assert_eq!(s["sample_gaps"], 0);
    let (h, rows) = read_csv(&out.join("samples.csv"));
    let itau = h.iter().position(|x| x == "tau").unwrap();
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

/// A rogue controller (NaN, ±inf, 1e12 A, stale and repeated answers): every bad command is
/// rejected or clamped and counted, the watchdog covers the gaps, and the plant runs on with a
/// finite current within its limit. In lockstep, so that every sample gets its rogue answer
/// (in real time a loaded machine makes the controller skip samples, and the counts vary;
/// the plant's checks are the same code in both modes).
#[test]
fn a_rogue_controller_cannot_corrupt_the_plant() {
    let d = scratch("rig_rogue");
    let mut ctrl = pdc_controller();
    ctrl.push("--rogue".into());
    let sc = scenario(&d, "rogue", "lockstep", 2.0, "sine:2:2", &ctrl);
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["samples"], 2001, "{s}");
    // Per 6 samples: NaN, +inf, -inf rejected; 1e12 clamped; a repeat rejected; an answer to a
    // sample 3 periods old counted late. The final sample's counters cover samples 0..2000.
    let rejected = (0..2000u64).filter(|k| k % 6 != 0).count();
    let late = (0..2000u64).filter(|k| k % 6 == 5).count();
    assert_eq!(
        (s["rejected_commands"].as_u64(), s["late_commands"].as_u64()),
        (Some(rejected as u64), Some(late as u64)),
        "{s}"
    );
    // NaN and ±inf leave samples 1-3 of each 6 without a fresh command: the watchdog engages
    // at the third.
    let watchdog = (0..2000u64).filter(|k| k % 6 == 3).count();
    assert_eq!(s["watchdog_events"].as_u64(), Some(watchdog as u64), "{s}");
    let (h, rows) = read_csv(&out.join("samples.csv"));
    let iu = h.iter().position(|x| x == "u").unwrap();
    let ix: Vec<usize> = (1..=8).collect();
    for r in &rows {
        assert!(r[iu].is_finite() && r[iu].abs() <= 80.0, "applied current {}", r[iu]);
        assert!(ix.iter().all(|&i| r[i].is_finite()));
    }
}

/// The plant killed mid-run: the monitor says so, exits 1, and still writes what it has.
#[test]
fn a_killed_plant_fails_the_run_but_the_monitor_keeps_its_data() {
    let d = scratch("rig_killed");
    let sc = scenario(&d, "killed", "realtime", 30.0, "sine:2:2", &pdc_controller());
    let out = d.join("run");
    let mon = Command::new(bin("monitor"))
        .args(["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let instance = instance_of(&sc);
    let st = Command::new("pkill")
        .args(["-KILL", "-f", &format!("plant-proc run --instance {instance}")])
        .status()
        .unwrap();
    assert!(st.success(), "pkill found no plant");
    let o = mon.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("plant exit"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s = summary(&out);
    assert!(s["samples"].as_u64().unwrap() > 500, "{s}");
    assert!(out.join("samples.csv").exists());
}

/// All three processes killed by SIGKILL, then a new run on the same instance starts normally.
/// (iceoryx2 0.10 already reclaims a dead node's ports when a service is opened again; the rig
/// also calls try_cleanup_dead_nodes at start. The test checks the outcome, not which does it.)
#[test]
fn a_new_run_after_sigkill_of_every_process_starts_normally() {
    let d = scratch("rig_sigkill");
    let sc = scenario(&d, "sigkill", "realtime", 30.0, "sine:2:2", &pdc_controller());
    let instance = instance_of(&sc);
    let mut mon = Command::new(bin("monitor"))
        .args([
            "run",
            "--scenario",
            sc.to_str().unwrap(),
            "--out",
            d.join("first").to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    // Every process of this rig: the plant names the instance on its command line, the
    // controller has it in its environment; the monitor is our child.
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let pid = entry.file_name().to_string_lossy().into_owned();
        if pid.parse::<u32>().is_err() || pid == std::process::id().to_string() {
            continue;
        }
        let read = |f: &str| std::fs::read(entry.path().join(f)).unwrap_or_default();
        let env = format!("EPS_HIL_INSTANCE={instance}");
        let hit = |b: Vec<u8>| {
            b.split(|&c| c == 0).any(|a| a == instance.as_bytes() || a == env.as_bytes())
        };
        if hit(read("cmdline")) || hit(read("environ")) {
            pids.push(pid);
        }
    }
    assert!(pids.len() >= 2, "plant and controller expected, found {pids:?}");
    let _ = mon.kill();
    for pid in &pids {
        let _ = Command::new("kill").args(["-KILL", pid]).status();
    }
    let _ = mon.wait();
    std::thread::sleep(std::time::Duration::from_millis(200));
    // The same instance again, in lockstep so that the check is about cleanup, not timing.
    let text = std::fs::read_to_string(&sc)
        .unwrap()
        .replace("mode = \"realtime\"", "mode = \"lockstep\"")
        .replace("duration = 30", "duration = 1");
    std::fs::write(&sc, text).unwrap();
    let out = d.join("second");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!((s["samples"].as_u64(), s["sample_gaps"].as_u64()), (Some(1001), Some(0)), "{s}");
}

/// Delays on the measurement and command paths and sensor faults of every kind, in lockstep:
/// the true trajectory equals the offline loop with the same injector, the controller saw
/// what the faults made of it, and every reported delay matches the declared profile.
#[test]
fn lockstep_with_path_delays_and_sensor_faults_equals_offline() {
    let d = scratch("rig_inject");
    let sc = scenario(&d, "inject", "lockstep", 3.0, "sine:2:2", &pdc_controller());
    let faults = [
        "offset:T_sen:0.5@0.5+0.3",
        "noise:omega_c:0.05@1+0.5",
        "stuck:all@1.7+0.1",
        "dropout@2.2+0.002",
        "gain:theta_m:1.1@2.5+0.2",
    ];
    let list: Vec<String> = faults.iter().map(|f| format!("{f:?}")).collect();
    with_lines(
        &sc,
        &format!(
            "delay_meas = \"saw:0.01:0.5\"\ndelay_cmd = \"random:0.005:0.3:3\"\nmax_delay = 0.02\nfaults = [{}]",
            list.join(", ")
        ),
    );
    let out = d.join("run");
    let o = monitor(&sc, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["delay_check"]["mismatches"], 0, "{}", s["delay_check"]);
    assert!(s["delay_check"]["checked"].as_u64().unwrap() > 9000);
    assert_eq!(s["dropout_periods"], 2);
    assert!(s["fault_periods"].as_u64().unwrap() > 1000);

    let offline = d.join("offline.csv");
    let mut extra = vec!["--delay-meas", "saw:0.01:0.5", "--delay-cmd", "random:0.005:0.3:3"];
    for f in faults {
        extra.extend(["--fault", f]);
    }
    let ((ha, ra), _, worst) = against_offline(&out, &offline, &extra, "_true");
    let col = |h: &[String], n: &str| h.iter().position(|x| x == n).unwrap();
    assert!(worst <= 1e-9, "lockstep with injection differs from offline by {worst:e}");
    // What the controller saw: offset on T_sen at t = 0.61, NaN during the dropout.
    let t = col(&ha, "t");
    let at = |time: f64| ra.iter().find(|r| (r[t] - time).abs() < 1e-9).unwrap();
    let (its, itt) = (col(&ha, "T_sen"), col(&ha, "T_sen_true"));
    let r = at(0.61);
    let tau_meas = r[col(&ha, "tau_meas")];
    assert!(tau_meas > 0.0 && tau_meas <= 0.01);
    assert!(at(2.2)[its].is_nan() && at(2.201)[its].is_nan() && at(2.202)[its].is_finite());
    // The offset is on the delayed signal: measured minus 0.5 lies within the true signal's
    // range over the last 10 ms.
    let k = ra.iter().position(|r| (r[t] - 0.61).abs() < 1e-9).unwrap();
    let window: Vec<f64> = ra[k - 11..=k].iter().map(|r| r[itt]).collect();
    let (lo, hi) = window.iter().fold((f64::MAX, f64::MIN), |a, v| (a.0.min(*v), a.1.max(*v)));
    assert!((lo..=hi).contains(&(r[its] - 0.5)), "{} not in [{lo}, {hi}]", r[its] - 0.5);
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
        (h.iter().position(|x| x == "u").unwrap(), h.iter().position(|x| x == "t").unwrap());
    let clamped = rows.iter().filter(|r| r[iu].abs() == 80.0).count();
    assert_eq!(clamped, 10, "the 1e6 A commands are applied clamped to the 80 A limit");
    // Frozen: the applied current stays constant over the freeze.
    let frozen: Vec<f64> =
        rows.iter().filter(|r| r[it] > 1.702 && r[it] < 1.8).map(|r| r[iu]).collect();
    assert!(frozen.windows(2).all(|w| w[0] == w[1]), "applied current moved during the freeze");
}

/// Issue 6, section 1: 100 kill-and-restart swaps in one real-time run. The rig stays up (no
/// sample lost, the run ends normally), every swap is recorded with its successor's first
/// answer, the step at each handover stays within the run's largest current (the fallback
/// ramps toward zero and the PDC is static, so the step is at most |u| of the new law), and
/// no iceoryx2 node or service is left over.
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
    let iu = h.iter().position(|x| x == "u").unwrap();
    let peak = rows.iter().map(|r| r[iu].abs()).fold(0.0, f64::max);
    for w in swaps {
        assert!(w["first_new_seq"].is_u64(), "a successor never answered: {w}");
        assert_eq!(w["fallback"], "ramp:200", "the plant's default fallback is recorded");
        // The watchdog (3 periods) put the plant on its fallback until the successor answered.
        let (gap, fb) =
            (w["gap_periods"].as_u64().unwrap(), w["fallback_periods"].as_u64().unwrap());
        assert!(fb > 0 && gap <= fb + 3, "{w}");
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
    let instance = instance_of(&sc);
    let out = d.join("run");
    let child = Command::new(bin("monitor"))
        .args(["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let gains = root().join("scenarios/pid_ref.toml");
    let o = run(
        "monitor",
        &[
            "swap",
            "--instance",
            &instance,
            "--to",
            bin("ctrl-proc").to_str().unwrap(),
            "run",
            "--gains",
            gains.to_str().unwrap(),
            "--name",
            "pid-successor",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    let w = &s["swaps"][0];
    assert_eq!((w["live"].as_bool(), w["kill"].as_bool()), (Some(true), Some(false)));
    assert_eq!(w["old_exit"], 0, "SIGTERM is a graceful stop");
    let names: Vec<&str> =
        s["controllers"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(names, ["ctrl-proc", "pid-successor"]);
    // Without a monitor on the instance, `monitor swap` says so.
    let o = run("monitor", &["swap", "--instance", "nobody-here"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no monitor runs rig 'nobody-here'"), "{}", stderr(&o));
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

/// Issue 6, section 3: a controller too slow for the rate (3 ms per answer at 1 kHz). Its
/// answers come too late to use and are counted; the watchdog engages and the fallback is
/// applied; the plant runs on to the end.
#[test]
fn a_controller_too_slow_for_the_rate_brings_the_fallback() {
    let out = slow_controller_run("slow", 3000, 2.0);
    let s = summary(&out);
    assert_eq!(s["samples"], 2001);
    assert!(s["late_commands"].as_u64().unwrap() > 300, "{}", s["late_commands"]);
    assert!(s["watchdog_events"].as_u64().unwrap() >= 1);
    assert!(s["fallback_periods"].as_u64().unwrap() > 1000, "{}", s["fallback_periods"]);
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
