//! The Python PDC of examples/python_controller joins a rig through the iceoryx2 package from
//! PyPI. `bash .ci/setup` makes its virtual environment.

mod common;
use common::{root, run, scratch, stderr};
use ctrl_proc::law::{ControlLaw, Measurement, Pdc};
use eps_design::cert::Certificate;
use plant_proc::model::State;

/// Commands of the Python and the Rust PDC on the same samples agree within this (A).
const TOLERANCE_A: f64 = 1e-9;

fn venv_python() -> std::path::PathBuf {
    let python = root().join("target/py-venv/bin/python");
    assert!(
        python.is_file(),
        "{} is missing: run `bash .ci/setup` (the README's test command does)",
        python.display()
    );
    python
}

#[test]
fn the_python_pdc_runs_the_rig_and_agrees_with_ctrl_proc() {
    venv_python();
    let d = scratch("python_controller");
    let out = d.join("run");
    let sc = root().join("scenarios/python_pdc_lockstep.toml");
    let o = run(
        "monitor",
        &["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    agrees_with_ctrl_proc(&out, "cert_realistic_io.json");
}

/// With a delay-dependent certificate the Python PDC runs that certificate's law, boost
/// included (u = k_b T_sen - F x): its commands equal the Rust law's on the same samples.
#[test]
fn the_python_pdc_runs_a_delay_dependent_law_with_its_boost() {
    venv_python();
    let d = scratch("python_controller_dd");
    let scenarios = root().join("scenarios");
    let text = std::fs::read_to_string(scenarios.join("python_pdc_lockstep.toml")).unwrap();
    let dd = text.replace("cert_realistic_io.json", "cert_realistic_io_dd_2ms.json");
    assert_ne!(dd, text);
    let sc = d.join("python_pdc_dd.toml");
    std::fs::write(&sc, dd.replace("{scenario}", scenarios.to_str().unwrap())).unwrap();
    let out = d.join("run");
    let o = run(
        "monitor",
        &["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    agrees_with_ctrl_proc(&out, "cert_realistic_io_dd_2ms.json");
}

/// The same scenario with the Python controller on another host: an agent in a second
/// network namespace, allowed to start the venv's python, runs it against this host's plant
/// through the bridge, and its commands are still the Rust law's on the same samples.
#[test]
fn the_python_pdc_runs_on_another_host_through_the_bridge() {
    let Some(net) = common::bridge::net("the_python_pdc_runs_on_another_host_through_the_bridge")
    else {
        return;
    };
    venv_python();
    let d = scratch("python_controller_bridged");
    let scenarios = root().join("scenarios");
    let python = scenarios.join("../target/py-venv/bin/python");
    let _agent = common::bridge::Agent::start_with(&net, &["--allow", python.to_str().unwrap()]);
    let text = std::fs::read_to_string(scenarios.join("python_pdc_lockstep.toml")).unwrap();
    let text = text.replace("{scenario}", scenarios.to_str().unwrap());
    let sc = d.join("python_pdc_bridged.toml");
    let instance = format!("t-pybridge-{}", std::process::id());
    let host = net.endpoint(7447);
    std::fs::write(&sc, format!("instance = \"{instance}\"\n{text}host = \"{host}\"\n")).unwrap();
    let out = d.join("run");
    let o = net
        .command(&net.plant_ns, &common::bin("monitor"))
        .args(["run", "--scenario", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("runs on the controller host as pid"), "{}", stderr(&o));
    agrees_with_ctrl_proc(&out, "cert_realistic_io.json");
}

/// The run in `out` went through with the Python PDC, whose every command equals the Rust
/// PDC's on the same sample (to [`TOLERANCE_A`]).
fn agrees_with_ctrl_proc(out: &std::path::Path, cert: &str) {
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["samples"], 3001);
    assert_eq!(s["commands"], 3001);
    assert_eq!(s["sample_gaps"], 0);
    assert_eq!(s["controllers"][0], "python-pdc");
    assert_eq!(s["verdict"]["bounded"], true);

    // The Rust law on the very samples the Python one answered.
    let cert_path = root().join("scenarios").join(cert);
    let cert = Certificate::load(&cert_path).unwrap();
    let mut pdc = Pdc::from_certificate(&cert, "cert").unwrap();
    let mut samples = csv::Reader::from_path(out.join("samples.csv")).unwrap();
    let h = samples.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let names = rig_vocab::STATE_NAMES;
    let idx: Vec<usize> = names.iter().map(|n| col(n)).collect();
    let (it, its, iv) = (col("t"), col("T_sen"), col("seq"));
    let mut commands = csv::Reader::from_path(out.join("commands.csv")).unwrap();
    let hc = commands.headers().unwrap().clone();
    let (ia, iu) = (
        hc.iter().position(|x| x == "answers_seq").unwrap(),
        hc.iter().position(|x| x == "I_m").unwrap(),
    );
    let cmds: Vec<(u64, f64)> = commands
        .records()
        .map(|r| {
            let r = r.unwrap();
            (r[ia].parse().unwrap(), r[iu].parse().unwrap())
        })
        .collect();
    let mut worst: f64 = 0.0;
    let mut peak: f64 = 0.0;
    for (r, (seq, u_py)) in samples.records().map(|r| r.unwrap()).zip(&cmds) {
        assert_eq!(r[iv].parse::<u64>().unwrap(), *seq, "commands answer the samples in order");
        let x = State::from_iterator(idx.iter().map(|&i| r[i].parse::<f64>().unwrap()));
        let m =
            Measurement { t: r[it].parse().unwrap(), x, t_sen: r[its].parse().unwrap(), v: 0.0 };
        let u_rs = pdc.update(&m, 1e-3);
        worst = worst.max((u_rs - u_py).abs());
        peak = peak.max(u_rs.abs());
    }
    assert!(peak > 0.5, "the run must use the motor ({peak} A)");
    eprintln!("python vs rust PDC: worst difference {worst:e} A, peak current {peak:.3} A");
    assert!(worst <= TOLERANCE_A, "Python and Rust PDC differ by {worst:e} A");
}

/// The Python controllers open every service with the QoS the Rust processes create it with:
/// iceoryx2 takes an opener's settings as minimums, so a Python process that creates a service
/// first with fewer slots would stop the plant (it did: rig/info with 16 subscribers against
/// the plant's 64, when the controller started first).
#[test]
fn the_python_controllers_open_the_services_as_the_rig_creates_them() {
    let text = std::fs::read_to_string(root().join("examples/python_controller/rig.py")).unwrap();
    let rig = shm_schema::Rig::new(&format!("pyqos-{}", std::process::id()), "probe").unwrap();
    let mut seen = 0;
    for line in text.lines().filter(|l| l.contains("= service(node, instance, \"")) {
        let args: Vec<&str> =
            line.split_once("service(").unwrap().1.trim_end_matches(')').split(", ").collect();
        let leaf = args[2].trim_matches('"');
        let n = |i: usize| -> usize {
            args[i]
                .replace("BUFFER", &shm_schema::services::MONITOR_BUFFER.to_string())
                .parse()
                .unwrap()
        };
        let got = (n(4), n(5), n(6), n(7));
        use shm_schema::services::qos;
        let want = match leaf {
            "rig/info" => qos(&rig.info().unwrap()),
            "rig/signals" => qos(&rig.signals().unwrap()),
            "plant/sample" => qos(&rig.samples().unwrap()),
            "ctrl/command" => qos(&rig.commands().unwrap()),
            other => panic!("rig.py opens {other}, which this test does not know"),
        };
        assert_eq!(got, want, "{leaf}: (publishers, subscribers, history, buffer)");
        seen += 1;
    }
    assert_eq!(seen, 4, "rig.py opens rig/info, rig/signals, plant/sample, ctrl/command");
}
