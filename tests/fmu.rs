//! FMUs as plants, with FMUs the project did not write: a DC motor driving a spring-damper
//! load (tests/fmu/dc_motor_model.py), built in the test as an FMI 2.0 FMU by pythonfmu and as
//! an FMI 3.0 FMU by pythonfmu3 (both PyPI), stepped through the plant interface by plant-fmu
//! and by FMPy (PyPI, an independent FMI master) under the same input sequence; and the
//! refusals of a bad FMU or mapping.
//!
//! A pythonfmu FMU calls the Python C API of its host process: a Rust host must have
//! libpython loaded with global symbols before the FMU (../shared notes, and docs/plants.md).
//! The test therefore runs its FMU part in a child of itself started with LD_PRELOAD.

mod common;

use common::{root, scratch};
use plant_fmu::{FmuError, FmuMapping, FmuPlant};
use plant_model::system::PlantSystem;
use std::path::{Path, PathBuf};
use std::process::Command;

fn venv_python() -> PathBuf {
    let python = root().join("target/py-venv/bin/python");
    assert!(python.exists(), "run `bash .ci/setup` first: {} is missing", python.display());
    python
}

/// The libpython of the venv's interpreter, which the FMU's Python runs on.
fn libpython(python: &Path) -> String {
    let code = "import sysconfig as s; print(s.get_config_var('LIBDIR') + '/' + s.get_config_var('LDLIBRARY'))";
    let o = Command::new(python).args(["-c", code]).output().unwrap();
    String::from_utf8_lossy(&o.stdout).trim().to_string()
}

/// The FMI versions the test FMUs are built in: the builder (a PyPI package), its script, and
/// the FMU it makes.
const VERSIONS: [(&str, &str, &str); 2] =
    [("pythonfmu", "dc_motor.py", "DCMotor.fmu"), ("pythonfmu3", "dc_motor3.py", "DCMotor3.fmu")];

/// The DC motor FMU of FMI version `v` (0: 2.0, 1: 3.0), built into `dir`.
fn dc_motor(dir: &Path, python: &Path, v: usize) -> PathBuf {
    let (builder, script, fmu) = VERSIONS[v];
    let src = root().join("tests/fmu").join(script);
    let model = root().join("tests/fmu/dc_motor_model.py");
    let o = Command::new(python)
        .args(["-m", builder, "build", "-f", src.to_str().unwrap(), model.to_str().unwrap()])
        .args(["-d", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{builder} build: {}", String::from_utf8_lossy(&o.stderr));
    dir.join(fmu)
}

/// The input of period k: a 2 Hz sine of 12 V with a 3 V kick every 7th period (as
/// tests/fmu/fmpy_reference.py's).
fn input_at(k: u64, dt: f64) -> f64 {
    12.0 * (2.0 * std::f64::consts::PI * 2.0 * k as f64 * dt).sin()
        + if k.is_multiple_of(7) { 3.0 } else { 0.0 }
}

const DT: f64 = 1e-3;
const PERIODS: u64 = 500;

/// FMPy's run of `fmu` under the test's inputs with the spring at k = 0.4: its CSV rows.
fn fmpy_rows(python: &Path, fmu: &Path) -> Vec<u8> {
    fmpy_rows_with(python, fmu, &[])
}

/// As [`fmpy_rows`], with more arguments for fmpy_reference.py (parameters, --substeps).
fn fmpy_rows_with(python: &Path, fmu: &Path, extra: &[&str]) -> Vec<u8> {
    let o = Command::new(python)
        .arg(root().join("tests/fmu/fmpy_reference.py"))
        .args([fmu.to_str().unwrap(), &DT.to_string(), &PERIODS.to_string()])
        .args(["V", "i,omega,theta", "k=0.4"])
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "fmpy: {}", String::from_utf8_lossy(&o.stderr));
    o.stdout
}

/// Runs `name` in a child of this test binary with libpython preloaded, the FMU's path in
/// EPS_HIL_TEST_FMU; returns whether it passed, with its output.
fn in_child(name: &str, fmu: &Path, python: &Path) -> (bool, String) {
    let o = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", name, "--nocapture", "--include-ignored"])
        .env("LD_PRELOAD", libpython(python))
        .env("EPS_HIL_TEST_FMU", fmu)
        .output()
        .unwrap();
    let text =
        format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    (o.status.success() && text.contains("1 passed"), text)
}

/// The DC motor through the plant interface equals FMPy's run of the same FMU under the same
/// inputs, every output at every period, to the last digit, as an FMI 2.0 and as an FMI 3.0
/// FMU; its parameters and the mapping's start value are what the interface reports; reset
/// goes back to t = 0.
#[test]
fn a_third_party_fmu_through_the_plant_interface_equals_fmpy() {
    let python = venv_python();
    for (v, (_, _, name)) in VERSIONS.iter().enumerate() {
        let d = scratch(&format!("fmu_dc_motor_{v}"));
        let fmu = dc_motor(&d, &python, v);
        std::fs::write(d.join("fmpy.csv"), fmpy_rows(&python, &fmu)).unwrap();
        let (ok, text) = in_child("fmu_child_steps_the_dc_motor", &fmu, &python);
        assert!(ok, "{name}: {text}");
    }
}

/// The child of the test above: steps the FMU and compares with FMPy's rows.
#[test]
#[ignore = "run by a_third_party_fmu_through_the_plant_interface_equals_fmpy, with libpython preloaded"]
fn fmu_child_steps_the_dc_motor() {
    let fmu = PathBuf::from(std::env::var_os("EPS_HIL_TEST_FMU").expect("started by its parent"));
    let rows = csv_rows(&std::fs::read(fmu.parent().unwrap().join("fmpy.csv")).unwrap());
    assert_eq!(rows.len() as u64, PERIODS + 1);
    let mapping = FmuMapping {
        inputs: vec!["V".into()],
        outputs: vec!["i".into(), "omega".into(), "theta".into()],
        set: vec![("k".into(), 0.4)],
    };
    let mut sys = FmuPlant::load(&fmu, &mapping, DT).unwrap();
    let name = fmu.file_name().unwrap();
    assert_eq!(sys.fmi_version().starts_with("3."), name != "DCMotor.fmu", "{}", sys.fmi_version());
    let me = name == "DCMotorME.fmu";
    let interface =
        if me { plant_fmu::Interface::ModelExchange } else { plant_fmu::Interface::CoSimulation };
    assert_eq!(sys.interface(), interface);
    if me {
        sys = sys.with_max_substep(ME_SUBSTEP);
    }
    assert_eq!(sys.inputs()[0].name, "V");
    assert_eq!(
        sys.outputs().iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
        ["i", "omega", "theta"]
    );
    assert!(sys.parameters().iter().any(|(s, v)| s.name == "k" && *v == 0.4));
    assert!(sys.parameters().iter().any(|(s, v)| s.name == "R" && *v == 1.0));
    let mut runs = Vec::new();
    for pass in 0..2 {
        let mut y = vec![0.0; 3];
        let mut worst: f64 = 0.0;
        let mut kmax = 0.0f64;
        sys.read(&mut y);
        for (k, row) in rows.iter().enumerate() {
            if k > 0 {
                sys.step(&[input_at(k as u64 - 1, DT)]).unwrap();
                sys.read(&mut y);
            }
            for (a, b) in y.iter().zip(row) {
                worst = worst.max((a - b).abs());
                kmax = kmax.max(b.abs());
            }
        }
        assert!(kmax > 0.1, "the motor must move ({kmax})");
        assert_eq!(sys.time(), PERIODS as f64 * DT);
        runs.push(worst);
        if pass == 0 {
            sys.reset();
            assert_eq!(sys.time(), 0.0);
        }
    }
    // Two masters, one FMU, the same calls: the same numbers (reset included).
    assert_eq!(runs, [0.0, 0.0], "largest difference from FMPy per pass");
}

/// fmpy_reference.py's rows, parsed.
fn csv_rows(stdout: &[u8]) -> Vec<Vec<f64>> {
    let text = String::from_utf8_lossy(stdout);
    text.lines().map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect()
}

/// The shipped PID scenario of the DC motor FMU, and its controller command with the venv's
/// `python` in place of `python3` (for `--set controller.command=...`).
fn shipped_pid(python: &Path) -> (PathBuf, String) {
    let shipped = root().join("examples/fmu_plant/dc_motor_pid.toml");
    let text = std::fs::read_to_string(&shipped).unwrap();
    let command = text.lines().find_map(|l| l.strip_prefix("command = ")).unwrap();
    let command =
        command.replacen("\"python3\"", &format!("{:?}", python.display().to_string()), 1);
    (shipped, command)
}

/// The sub-step the Model Exchange test integrates with: 1 ms / 50 µs, 20 per period.
const ME_SUBSTEP: f64 = 50e-6;

/// A Model Exchange FMU (FMI 3.0, the DC motor of dc_motor_model.py built by pythonfmu3 as
/// derivatives only, tests/fmu/dc_motor_me.py) is integrated by the rig's RK4 over its
/// sub-steps: through the plant interface it equals, bit for bit, FMPy driving the same FMU
/// through the same RK4 (fmpy_reference.py, every stage an FMI call), and both equal the
/// Co-Simulation FMU of the same model integrating itself with the same 20 sub-steps. The
/// shipped PID scenario runs with it as its plant, as with the Co-Simulation FMU, bit for bit.
#[test]
fn a_model_exchange_fmu_is_integrated_by_the_rig_as_by_fmpy() {
    use common::rig::read_csv;
    let python = venv_python();
    let d = scratch("fmu_me");
    let src = root().join("tests/fmu/dc_motor_me.py");
    let model = root().join("tests/fmu/dc_motor_model.py");
    let o = Command::new(&python)
        .args(["-m", "pythonfmu3", "build", "-f", src.to_str().unwrap(), model.to_str().unwrap()])
        .args(["-d", d.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "pythonfmu3 build: {}", String::from_utf8_lossy(&o.stderr));
    let fmu = d.join("DCMotorME.fmu");
    let info = Command::new(common::bin("plant-proc")).arg("fmu-info").arg(&fmu).output().unwrap();
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(info["interface"], "model-exchange");
    let me_rows = fmpy_rows_with(&python, &fmu, &["--substeps=20"]);
    let cs = dc_motor(&d, &python, 1);
    let cs_rows = fmpy_rows_with(&python, &cs, &["substeps=20"]);
    assert_eq!(me_rows, cs_rows, "FMPy: the ME FMU under RK4 is the CS FMU integrating itself");
    std::fs::write(d.join("fmpy.csv"), me_rows).unwrap();
    let (ok, text) = in_child("fmu_child_steps_the_dc_motor", &fmu, &python);
    assert!(ok, "{text}");

    // The shipped PID scenario with each FMU as its plant, 10 sub-steps (the CS FMU's own).
    let (shipped, command) = shipped_pid(&python);
    for (plant, out) in [(&fmu, "me"), (&cs, "cs")] {
        let o = Command::new(common::bin("monitor"))
            .args(["run", "--scenario", shipped.to_str().unwrap(), "--out"])
            .arg(d.join(out))
            .args(["--set", &format!("fmu.file={:?}", plant.display().to_string())])
            .args(["--set", &format!("controller.command={command}"), "--set", "substep=1e-4"])
            .env("LD_PRELOAD", libpython(&python))
            .output()
            .unwrap();
        assert!(o.status.success(), "{out}: {}", common::stderr(&o));
    }
    let (h, me) = read_csv(&d.join("me/samples.csv"));
    let (_, cs) = read_csv(&d.join("cs/samples.csv"));
    assert_eq!((me.len(), cs.len()), (501, 501));
    for name in ["i", "omega", "theta", "V"] {
        let c = h.iter().position(|x| x == name).unwrap();
        for (k, (a, b)) in me.iter().zip(&cs).enumerate() {
            assert_eq!(a[c].to_bits(), b[c].to_bits(), "{name} at sample {k}");
        }
    }
    let theta = me.last().unwrap()[h.iter().position(|x| x == "theta").unwrap()];
    assert!(theta > 0.5 && theta < 1.5, "the PID holds theta near 1 rad: {theta}");
}

/// Bad FMUs and mappings are refused at load, each naming the file and what is wrong.
#[test]
fn bad_fmus_and_mappings_are_refused_naming_the_file() {
    let d = scratch("fmu_bad");
    let not_zip = d.join("motor.fmu");
    std::fs::write(&not_zip, "not a zip").unwrap();
    let m = FmuMapping::default();
    let e = FmuPlant::load(&not_zip, &m, DT).err().unwrap();
    assert!(matches!(e, FmuError::Archive { .. }), "{e}");
    assert!(
        e.to_string().starts_with(&format!("{}: not an FMU archive", not_zip.display())),
        "{e}"
    );
    let e = FmuPlant::load(&d.join("missing.fmu"), &m, DT).err().unwrap();
    assert!(e.to_string().contains("missing.fmu: not an FMU archive"), "{e}");

    // A real FMU: a Windows-only copy has no binary here; wrong names and causalities.
    let python = venv_python();
    let fmu = dc_motor(&d, &python, 0);
    let win = d.join("win_only.fmu");
    let z = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "cp {} {} && zip -q -d {} 'binaries/linux64/*'",
            fmu.display(),
            win.display(),
            win.display()
        ))
        .status();
    if z.is_ok_and(|s| s.success()) {
        let e = FmuPlant::load(&win, &m, DT).err().unwrap();
        assert!(
            e.to_string().contains("no binary for this platform (binaries/linux64/DCMotor.so"),
            "{e}"
        );
    }
    for fmu in [fmu, dc_motor(&d, &python, 1)] {
        let (ok, text) = in_child("fmu_child_refuses_bad_mappings", &fmu, &python);
        assert!(ok, "{}: {text}", fmu.display());
    }
}

#[test]
#[ignore = "run by bad_fmus_and_mappings_are_refused_naming_the_file, with libpython preloaded"]
fn fmu_child_refuses_bad_mappings() {
    let fmu = PathBuf::from(std::env::var_os("EPS_HIL_TEST_FMU").expect("started by its parent"));
    let map = |inputs: &[&str], outputs: &[&str], set: &[(&str, f64)]| FmuMapping {
        inputs: inputs.iter().map(|s| s.to_string()).collect(),
        outputs: outputs.iter().map(|s| s.to_string()).collect(),
        set: set.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
    };
    for (m, needle) in [
        (map(&["U"], &[], &[]), "the input 'U' is not a variable of the FMU (its inputs: V)"),
        (
            map(&["i"], &[], &[]),
            "'i' cannot be mapped as an input: it is a {ty} of causality output",
        ),
        (
            map(&[], &["V"], &[]),
            "'V' cannot be mapped as an output: it is a {ty} of causality input",
        ),
        (
            map(&[], &["torque"], &[]),
            "the output 'torque' is not a variable of the FMU (its outputs: i, omega, theta)",
        ),
        (map(&[], &[], &[("omega", 1.0)]), "'omega' cannot be mapped as a parameter"),
    ] {
        // A real variable is a Real in FMI 2.0, a Float64 in FMI 3.0.
        let ty = if fmu.file_name().unwrap() == "DCMotor3.fmu" { "Float64" } else { "Real" };
        let needle = needle.replace("{ty}", ty);
        let e = FmuPlant::load(&fmu, &m, DT).err().unwrap().to_string();
        assert!(e.starts_with(&fmu.display().to_string()) && e.contains(&needle), "{e}");
    }
}

/// `plant-proc fmu-info` and `fmu-simulate` on the FMI 3.0 DC motor: the info names its real
/// inputs, outputs and parameters with their start values; the simulation, driven by a CSV of
/// the test's input sequence, writes FMPy's outputs to the last digit, row for row; a wrong
/// output name is a one-line exit 2 naming the file. (plant-proc is its own process: it gets
/// libpython preloaded directly.)
#[test]
fn plant_proc_describes_and_simulates_an_fmu_as_fmpy_does() {
    let python = venv_python();
    let d = scratch("fmu_plant_proc");
    let fmu = dc_motor(&d, &python, 1);
    let plant_proc = |args: &[&str]| {
        Command::new(common::bin("plant-proc"))
            .args(args)
            .env("LD_PRELOAD", libpython(&python))
            .output()
            .unwrap()
    };
    let o = plant_proc(&["fmu-info", fmu.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(info["fmi_version"].as_str().unwrap().starts_with("3."), "{info}");
    assert_eq!(info["inputs"][0]["name"], "V", "{info}");
    let outs: Vec<&str> =
        info["outputs"].as_array().unwrap().iter().map(|o| o["name"].as_str().unwrap()).collect();
    assert_eq!(outs, ["i", "omega", "theta"]);
    let k = info["parameters"].as_array().unwrap().iter().find(|p| p["name"] == "k").unwrap();
    assert_eq!(k["start"], 0.5, "{info}");

    let input = d.join("V.csv");
    let rows: String =
        (0..PERIODS).map(|k| format!("{},{}\n", k as f64 * DT, input_at(k, DT))).collect();
    std::fs::write(&input, format!("t,V\n{rows}")).unwrap();
    let reference = fmpy_rows(&python, &fmu);
    let out = d.join("motor.csv");
    let duration = (PERIODS as f64 * DT).to_string();
    let u = format!("V=csv:{}", input.display());
    let o = plant_proc(&[
        "fmu-simulate",
        fmu.to_str().unwrap(),
        "--u",
        &u,
        "--set",
        "k=0.4",
        "--duration",
        &duration,
        "--dt",
        &DT.to_string(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(&out).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,i,omega,theta,V"));
    let fmpy: Vec<&str> = std::str::from_utf8(&reference).unwrap().lines().collect();
    let ours: Vec<&str> = lines.collect();
    assert_eq!(ours.len(), fmpy.len());
    for (k, (a, b)) in ours.iter().zip(&fmpy).enumerate() {
        let a: Vec<f64> = a.split(',').map(|v| v.parse().unwrap()).collect();
        let b: Vec<f64> = b.split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(a[1..4], b[..], "period {k}");
    }
    let o = plant_proc(&[
        "fmu-simulate",
        fmu.to_str().unwrap(),
        "--output",
        "torque",
        "--duration",
        "0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains(fmu.to_str().unwrap())
            && e.contains("'torque' is not a variable")
            && e.lines().count() == 1,
        "{e}"
    );
}

/// The shipped scenario examples/fmu_plant/dc_motor_pid.toml, which names the DC motor FMU as
/// its plant, driven by the Python PID of examples/python_controller (a controller binary
/// bound to the plant's signals by name), in lockstep through the rig (the FMU and the Python
/// given with --set): the run passes, announces the FMU's signals, and its recorded
/// outputs equal FMPy's run of the same FMU under the inputs the plant applied, every output
/// at every period to the last digit, as an FMI 2.0 and as an FMI 3.0 FMU; the FMI 2.0 FMU's
/// log message is one of the run's events; in real time the same run samples every period. A
/// mapped name the FMU lacks is refused before anything starts (exit 2, one line naming the
/// file).
#[test]
fn an_fmu_plant_runs_the_rig_with_a_python_pid_and_equals_fmpy() {
    use common::rig::{read_csv, summary};
    let python = venv_python();
    for (v, (_, _, name)) in VERSIONS.iter().enumerate() {
        let d = scratch(&format!("fmu_rig_{v}"));
        let fmu = dc_motor(&d, &python, v);
        let (shipped, command) = shipped_pid(&python);
        let run = |extra: &[String], out: &str| {
            Command::new(common::bin("monitor"))
                .args(["run", "--scenario", shipped.to_str().unwrap(), "--out"])
                .arg(d.join(out))
                .args(["--set", &format!("fmu.file={:?}", fmu.display().to_string())])
                .args(["--set", &format!("controller.command={command}")])
                .args(extra.iter().flat_map(|e| ["--set", e.as_str()]))
                .env("LD_PRELOAD", libpython(&python))
                .output()
                .unwrap()
        };
        let o = run(&[], "run");
        assert!(o.status.success(), "{name}: {}", common::stderr(&o));
        let s = summary(&d.join("run"));
        let names = |k: &str| -> Vec<String> {
            s["signals"][k].as_array().unwrap().iter().map(|x| x["name"].to_string()).collect()
        };
        assert_eq!(names("outputs"), ["\"i\"", "\"omega\"", "\"theta\""], "{name}");
        assert_eq!(names("inputs"), ["\"V\""], "{name}");
        assert_eq!((s["samples"].as_u64(), s["commands"].as_u64()), (Some(501), Some(501)));
        assert!(s.get("verdict").is_none(), "the EPS's verdict is not given for another plant");
        assert_eq!(s["delay_check"]["mismatches"], 0);

        // What the plant applied over [t_k, t_k+1) is the V of sample k+1: FMPy gets it.
        let (h, rows) = read_csv(&d.join("run/samples.csv"));
        let col = |n: &str| h.iter().position(|x| x == n).unwrap();
        let applied: String = rows[1..].iter().map(|r| format!("{:?}\n", r[col("V")])).collect();
        let v_file = d.join("applied_V.txt");
        std::fs::write(&v_file, applied).unwrap();
        let (hc, cmds) = read_csv(&d.join("run/commands.csv"));
        let iv = hc.iter().position(|x| x == "V").unwrap();
        for k in 0..rows.len() - 1 {
            assert_eq!(rows[k + 1][col("V")], cmds[k][iv], "{name}: lockstep applies answer {k}");
        }
        let o = Command::new(&python)
            .arg(root().join("tests/fmu/fmpy_reference.py"))
            .args([fmu.to_str().unwrap(), "0.001", "500"])
            .arg(format!("V={}", v_file.display()))
            .args(["i,omega,theta", "k=0.4"])
            .output()
            .unwrap();
        assert!(o.status.success(), "fmpy: {}", String::from_utf8_lossy(&o.stderr));
        let fmpy = csv_rows(&o.stdout);
        assert_eq!(fmpy.len(), rows.len());
        for (k, (r, f)) in rows.iter().zip(&fmpy).enumerate() {
            for (j, out) in ["i", "omega", "theta"].iter().enumerate() {
                assert_eq!(
                    r[col(&format!("{out}_true"))].to_bits(),
                    f[j].to_bits(),
                    "{name}: {out} at {k}"
                );
                assert_eq!(r[col(out)].to_bits(), f[j].to_bits(), "{name}: measured {out} at {k}");
            }
        }
        if v == 0 {
            // The pythonfmu FMU logs once at initialisation: the plant forwards it, and it is
            // an event of the run's recording.
            let bytes = std::fs::read(d.join("run/run.mcap")).unwrap();
            let logged = mcap::MessageStream::new(&bytes).unwrap().any(|m| {
                let m = m.unwrap();
                m.channel.topic == "/rig/events"
                    && String::from_utf8_lossy(&m.data).contains("DC motor ready: spring k = 0.4")
            });
            assert!(logged, "{name}: the FMU's log message is not among the run's events");
        }
        let theta = rows.last().unwrap()[col("theta_true")];
        assert!(theta > 0.5 && theta < 1.5, "{name}: the PID holds theta near 1 rad: {theta}");

        // The same plant paced by the clock: it runs, every period sampled, its signals those
        // of the FMU (what the timing did is the timing's: no equality is asserted here).
        let o = run(&["mode=\"realtime\"".to_string()], "realtime");
        assert!(o.status.success(), "{name} real time: {}", common::stderr(&o));
        let s = summary(&d.join("realtime"));
        assert_eq!((s["samples"].as_u64(), s["sample_gaps"].as_u64()), (Some(501), Some(0)));
        assert_eq!(s["signals"]["inputs"][0]["name"], "V");

        // A sensor fault on one of the FMU's outputs, named as the FMU names it: the measured
        // theta is off by 0.25 rad over [0.2, 0.3) s, the true one and the other outputs not.
        let o = run(&[r#"faults=["offset:theta:0.25@0.2+0.1"]"#.to_string()], "fault");
        assert!(o.status.success(), "{name} fault: {}", common::stderr(&o));
        let (h, rows) = read_csv(&d.join("fault/samples.csv"));
        let col = |n: &str| h.iter().position(|x| x == n).unwrap();
        let mut faulted = 0;
        for r in &rows {
            // The plant's own record of the fault: its bit in `faults` (the window's edges are
            // the plant's clock, which the CSV's rounded t need not show).
            let on = r[col("faults")] != 0.0;
            let off = if on { 0.25 } else { 0.0 };
            assert_eq!(r[col("theta")], r[col("theta_true")] + off, "{name} at t = {}", r[1]);
            for out in ["i", "omega"] {
                assert_eq!(r[col(out)].to_bits(), r[col(&format!("{out}_true"))].to_bits());
            }
            faulted += usize::from(on);
        }
        assert!((99..=101).contains(&faulted), "{name}: {faulted} samples under the fault");
        let first = rows.iter().find(|r| r[col("faults")] != 0.0).map(|r| r[col("t")]);
        assert!(first.is_some_and(|t| (t - 0.2).abs() < 1.5e-3), "{name}: from {first:?}");
        let o = run(&[r#"faults=["offset:T_sen:1@0.2"]"#.to_string()], "bad_fault");
        let e = common::stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert!(e.contains("faults") && e.contains("are i, omega, theta, or all"), "{e}");
        assert!(e.lines().count() == 1 && !d.join("bad_fault/summary.json").exists(), "{e}");

        let o = run(&[r#"fmu.outputs=["i", "torque"]"#.to_string()], "bad");
        let e = common::stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {e}");
        assert!(e.contains(name) && e.contains("'torque'") && e.lines().count() == 1, "{e}");
        assert!(!d.join("bad/summary.json").exists(), "nothing started: {e}");
    }
}

/// An FMU that fails a step mid-run (the FMI 2.0 DC motor with `fail_at` set: from then on
/// its doStep returns fmi2Discard or fmi2Error, with an error in its log) fails the run with
/// exit 1 and the reason in summary.json and junit.xml; the samples before it are recorded and
/// the FMU's own message is among the run's events.
#[test]
fn an_fmu_that_fails_a_step_fails_the_run_with_its_reason_and_keeps_the_data() {
    use common::rig::{read_csv, summary};
    let python = venv_python();
    let d = scratch("fmu_fails");
    let fmu = dc_motor(&d, &python, 0);
    let (shipped, command) = shipped_pid(&python);
    let out = d.join("run");
    let o = Command::new(common::bin("monitor"))
        .args(["run", "--scenario", shipped.to_str().unwrap(), "--out"])
        .arg(&out)
        .args(["--set", &format!("fmu.file={:?}", fmu.display().to_string())])
        .args(["--set", &format!("controller.command={command}")])
        .args(["--set", "fmu.set={k = 0.4, fail_at = 0.2}"])
        .env("LD_PRELOAD", libpython(&python))
        .output()
        .unwrap();
    let e = common::stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    let s = summary(&out);
    let first = s["failures"][0].as_str().unwrap();
    assert!(
        first.starts_with("the plant exited with 1: ")
            && first.contains("fmi2DoStep")
            && first.contains("t = 0.2"),
        "{s}"
    );
    let junit = std::fs::read_to_string(out.join("junit.xml")).unwrap();
    assert!(junit.contains("fmi2DoStep"), "{junit}");
    let (_, rows) = read_csv(&out.join("samples.csv"));
    assert!((190..=202).contains(&rows.len()), "the samples up to the failure: {}", rows.len());
    assert!(e.contains("winding burnt out at t = 0.2"), "the FMU's message is relayed: {e}");
}

/// A controller given as an FMU the project did not build a tool for: the EPS's boost assist
/// as a pythonfmu FMI 2.0 FMU (tests/fmu/boost_assist.py), hosted by `ctrl-proc run --fmu`,
/// its input bound to the sample's T_sen and its output to the plant's I_m, its boost set by
/// name. In lockstep every command is the FMU's law of the sample it answers, exactly; in real
/// time it is hot-swapped in for the native PDC and the PDC back in for it (`monitor swap`),
/// both swaps recorded, each controller's commands under its name.
#[test]
fn an_fmu_controller_runs_the_eps_and_swaps_with_the_native_pdc() {
    use common::rig::{instance_of, live, pdc_controller, read_csv, scenario, summary, with_lines};
    let python = venv_python();
    let d = scratch("fmu_controller");
    let src = root().join("tests/fmu/boost_assist.py");
    let o = Command::new(&python)
        .args(["-m", "pythonfmu", "build", "-f", src.to_str().unwrap(), "-d"])
        .arg(&d)
        .output()
        .unwrap();
    assert!(o.status.success(), "pythonfmu build: {}", String::from_utf8_lossy(&o.stderr));
    let fmu = d.join("BoostAssist.fmu");
    let ctrl = [
        common::bin("ctrl-proc").display().to_string(),
        "run".into(),
        "--fmu".into(),
        fmu.display().to_string(),
        "--fmu-input".into(),
        "T_sen=T_sen".into(),
        "--fmu-output".into(),
        "I_m=I_m".into(),
        "--fmu-set".into(),
        "kb=2.5".into(),
        "--name".into(),
        "fmu-boost".into(),
    ];
    let monitor = |sc: &Path, out: &Path| {
        let mut c = Command::new(common::bin("monitor"));
        c.args(["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .env("LD_PRELOAD", libpython(&python));
        c
    };
    let sc = scenario(&d, "fmuctrl", "lockstep", 1.0, "sine:2:2", &ctrl);
    let o = monitor(&sc, &d.join("lockstep")).output().unwrap();
    assert!(o.status.success(), "{}", common::stderr(&o));
    let (hs, samples) = read_csv(&d.join("lockstep/samples.csv"));
    let (hc, cmds) = read_csv(&d.join("lockstep/commands.csv"));
    let (its, iseq, ii) = (
        hs.iter().position(|x| x == "T_sen").unwrap(),
        hc.iter().position(|x| x == "answers_seq").unwrap(),
        hc.iter().position(|x| x == "I_m").unwrap(),
    );
    assert_eq!(cmds.len(), 1001);
    for c in &cmds {
        let t_sen = samples[c[iseq] as usize][its];
        assert_eq!(c[ii], (2.5 * t_sen).clamp(-80.0, 80.0), "answer to {}", c[iseq]);
    }
    assert!(cmds.iter().any(|c| c[ii].abs() > 0.5), "the FMU assists");
    // Its log warning is an event of the run, named by the process that hosts it.
    let bytes = std::fs::read(d.join("lockstep/run.mcap")).unwrap();
    let logged = mcap::MessageStream::new(&bytes).unwrap().any(|m| {
        let m = m.unwrap();
        m.channel.topic == "/rig/events"
            && String::from_utf8_lossy(&m.data)
                .contains("ctrl-proc: controller: boost assist ready: kb = 2.5")
    });
    assert!(logged, "the controller FMU's log message is not among the run's events");

    // Real time: the PDC, the FMU in its place, the PDC back.
    let sc = scenario(&d, "fmuswap", "realtime", 4.0, "sine:2:2", &pdc_controller());
    with_lines(&sc, &format!("swap_to = [{:?}, {:?}]", ctrl, pdc_controller()));
    let instance = instance_of(&sc);
    let out = d.join("swaps");
    let child = monitor(&sc, &out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1200));
    for to in [ctrl.to_vec(), pdc_controller()] {
        let mut args = vec!["swap", "--instance", &instance, "--to"];
        args.extend(to.iter().map(String::as_str));
        let o = live(&args);
        assert!(o.status.success(), "{}", common::stderr(&o));
        std::thread::sleep(std::time::Duration::from_millis(1000));
    }
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", common::stderr(&o));
    let s = summary(&out);
    assert_eq!(s["swaps"].as_array().unwrap().len(), 2, "{}", s["swaps"]);
    let names: Vec<&str> =
        s["controllers"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert!(names.contains(&"fmu-boost") && names.contains(&"ctrl-proc"), "{names:?}");
    // The controller's name is the CSV's last column.
    let text = std::fs::read_to_string(out.join("commands.csv")).unwrap();
    let fmu_rows = text.lines().filter(|l| l.ends_with(",fmu-boost")).count();
    assert!(fmu_rows > 100, "the FMU answered for a second: {fmu_rows} rows");
    let last = text.lines().last().unwrap();
    assert!(last.ends_with(",ctrl-proc"), "the PDC is back at the end: {last}");
}

/// The EPS outputs the exported FMU shares with the native plant's simulate CSV, in its order.
const EPS_SIM_OUTPUTS: &str = "theta_c,omega_c,theta_m,omega_m,x_r,v_r,beta,gamma,T_sen,T_d";

/// The realistic preset, as the FMU's parameters (its start values are the paper's).
const REALISTIC: [&str; 2] = ["J_c=0.04", "delta_f_rack=1"];

/// The native EPS exported as an FMU (`plant-proc export-fmu`) is a valid FMI 3.0 FMU to FMPy
/// (an FMI master the project did not write), FMPy's run of it under an input sequence equals
/// the native offline simulation under the same sequence, and as the plant of a lockstep rig
/// driven by the native PDC it gives the native plant's run bit for bit: every output,
/// measured and true, every command. The export refuses to replace a file without --force.
#[test]
fn the_eps_exported_as_an_fmu_is_valid_and_equals_the_native_plant() {
    use common::rig::{pdc_controller, read_csv, scenario};
    let python = venv_python();
    let d = scratch("eps_fmu");
    let fmu = d.join("eps.fmu");
    let export =
        || Command::new(common::bin("plant-proc")).args(["export-fmu", "--out"]).arg(&fmu).output();
    let o = export().unwrap();
    assert!(o.status.success(), "{}", common::stderr(&o));
    let written = std::fs::read(&fmu).unwrap();
    let o = export().unwrap();
    let e = common::stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("--out") && e.contains("--force") && e.lines().count() == 1, "{e}");
    assert_eq!(std::fs::read(&fmu).unwrap(), written, "the existing file is left as it was");

    let check = "import sys\nfrom fmpy.validation import validate_fmu\np = validate_fmu(sys.argv[1])\nprint(p)\nsys.exit(len(p))";
    let o = Command::new(&python).args(["-c", check]).arg(&fmu).output().unwrap();
    assert!(o.status.success(), "FMPy's validation: {}", String::from_utf8_lossy(&o.stdout));
    let info = Command::new(common::bin("plant-proc")).arg("fmu-info").arg(&fmu).output().unwrap();
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(info["fmi_version"], "3.0");
    assert_eq!(
        (&info["inputs"][0]["name"], &info["inputs"][0]["unit"]),
        (&"I_m".into(), &"A".into())
    );
    assert_eq!(info["outputs"][8]["unit"], "N·m", "T_sen's unit");

    // One input sequence for FMPy (a value per period) and the native simulation (t, value).
    let n = 500;
    let u =
        |k: u64| 3.0 * (2.0 * std::f64::consts::PI * 1.5 * k as f64 * DT).sin() + (k % 7) as f64;
    let per_period: String = (0..n).map(|k| format!("{:?}\n", u(k))).collect();
    let table: String = (0..=n).map(|k| format!("{:?},{:?}\n", k as f64 * DT, u(k))).collect();
    std::fs::write(d.join("u.txt"), per_period).unwrap();
    std::fs::write(d.join("u.csv"), table).unwrap();
    let o = Command::new(&python)
        .arg(root().join("tests/fmu/fmpy_reference.py"))
        .args([fmu.to_str().unwrap(), &DT.to_string(), &n.to_string()])
        .arg(format!("I_m={}", d.join("u.txt").display()))
        .arg(EPS_SIM_OUTPUTS)
        .args(REALISTIC)
        .output()
        .unwrap();
    assert!(o.status.success(), "fmpy: {}", String::from_utf8_lossy(&o.stderr));
    let fmpy = csv_rows(&o.stdout);
    let native = d.join("native.csv");
    let o = Command::new(common::bin("plant-proc"))
        .args(["simulate", "--preset", "realistic", "--td", "sine:2:2", "--duration", "0.5"])
        .arg(format!("--u=csv:{}", d.join("u.csv").display()))
        .arg("--out")
        .arg(&native)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", common::stderr(&o));
    let (h, rows) = read_csv(&native);
    assert_eq!((rows.len(), fmpy.len()), (n as usize + 1, n as usize + 1));
    for (k, (r, f)) in rows.iter().zip(&fmpy).enumerate() {
        for (j, name) in EPS_SIM_OUTPUTS.split(',').enumerate() {
            let native = r[h.iter().position(|x| x == name).unwrap()];
            assert_eq!(
                native.to_bits(),
                f[j].to_bits(),
                "{name} at period {k}: {native} vs FMPy {}",
                f[j]
            );
        }
    }

    // The rig, lockstep, with the native PDC: the native plant, then the FMU as the plant.
    let sc_native = scenario(&d, "eps_native", "lockstep", 0.5, "sine:2:2", &pdc_controller());
    let text = std::fs::read_to_string(&sc_native).unwrap();
    let head = "name = \"eps_native\"\n";
    let sets: Vec<String> = REALISTIC.iter().map(|s| s.replace('=', " = ")).collect();
    let fmu_table = format!(
        "[fmu]\nfile = \"eps.fmu\"\ninputs = [\"I_m\"]\noutputs = [{}]\nset = {{ {} }}\n\n",
        rig_vocab::state::EPS_OUTPUTS.map(|(n, _)| format!("{n:?}")).join(", "),
        sets.join(", ")
    );
    let fmu_text = text
        .replace(head, "name = \"eps_fmu\"\n")
        .replace("preset = \"realistic\"\n", "")
        .replace("td = \"sine:2:2\"\n", "")
        .replace("[controller]", &format!("{fmu_table}[controller]"));
    let sc_fmu = d.join("eps_fmu.toml");
    std::fs::write(&sc_fmu, fmu_text).unwrap();
    for (sc, out) in [(&sc_native, "native"), (&sc_fmu, "fmu")] {
        let o = common::rig::monitor(sc, &d.join(out));
        let e = common::stderr(&o);
        assert!(o.status.success(), "{out}: {e}");
        // The FMU logs its initialisation, not every period (I/O on the real-time path).
        let logged = e.lines().filter(|l| l.contains("plant-proc: fmu ")).count();
        assert!(logged <= 3 && !e.contains("do_step"), "{out}: {logged} FMU log lines: {e}");
    }
    // The units the FMU declares are the columns' units, as the native plant's.
    let units = |run: &str| std::fs::read_to_string(d.join(run).join("columns.csv")).unwrap();
    assert_eq!(units("fmu"), units("native"));
    assert!(units("fmu").contains("samples.csv,T_sen_true,N·m\n"), "{}", units("fmu"));
    assert!(units("fmu").contains("commands.csv,I_m,A\n"), "{}", units("fmu"));
    let (hn, native) = read_csv(&d.join("native/samples.csv"));
    let (hf, fmu_rows) = read_csv(&d.join("fmu/samples.csv"));
    assert_eq!((native.len(), fmu_rows.len()), (501, 501));
    let mut compared = 0;
    for (name, _) in rig_vocab::state::EPS_OUTPUTS {
        for col in [name.to_string(), format!("{name}_true")] {
            let (a, b) = (hn.iter().position(|x| *x == col), hf.iter().position(|x| *x == col));
            let (a, b) = (a.unwrap(), b.expect(&col));
            for (k, (rn, rf)) in native.iter().zip(&fmu_rows).enumerate() {
                assert_eq!(rn[a].to_bits(), rf[b].to_bits(), "{col} at sample {k}");
            }
            compared += 1;
        }
    }
    assert_eq!(compared, 24);
    let (hc, cn) = read_csv(&d.join("native/commands.csv"));
    let (_, cf) = read_csv(&d.join("fmu/commands.csv"));
    let i = hc.iter().position(|x| x == "I_m").unwrap();
    assert_eq!(cn.len(), cf.len());
    assert!(cn.iter().zip(&cf).all(|(a, b)| a[i].to_bits() == b[i].to_bits()), "the same commands");
    assert!(cn.iter().any(|c| c[i].abs() > 0.1), "the PDC assists: the comparison is not of zeros");
    let s = common::rig::summary(&d.join("fmu"));
    assert_eq!(s["signals"]["outputs"][0]["unit"], "rad", "the FMU's units reach the run");
}
