//! The `plant-proc` command line: outputs and the one-line errors with their exit codes.

mod common;
use common::{run, scratch, stderr};

#[test]
fn params_prints_every_parameter_with_unit() {
    let o = run("plant-proc", &["params", "--preset", "realistic", "--set", "K_t=40000"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = v["params"].as_array().unwrap();
    let get = |n: &str| rows.iter().find(|r| r["name"] == n).unwrap_or_else(|| panic!("{n}"));
    assert_eq!(get("J_c")["value"], 0.04);
    assert_eq!(get("K_t")["value"], 40000.0);
    assert_eq!(get("K_c")["unit"], "N·m/rad");
    for name in ["C_f", "G_sc", "B_c", "B_m", "B_r", "d_cc", "d_cm", "d_cr", "tau", "eps", "V"] {
        assert!(get(name)["unit"].is_string());
    }
}

#[test]
fn linearize_prints_the_corrected_matrices() {
    let o = run("plant-proc", &["linearize", "--preset", "paper", "--omega-c", "1.5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let a1 = &v["A1"];
    assert_eq!(a1[0][1], 1.0, "theta_c' = omega_c: the 1 sits in column 2");
    assert_eq!(a1[0][0], 0.0);
    let (k_c, r_p) = (114.6, 0.007);
    assert!((v["C"][0][4].as_f64().unwrap() + k_c / r_p).abs() < 1e-9);
    assert_eq!(v["A2"][3][2], -125.0 / 0.0005);
    assert_eq!(v["B1"].as_array().unwrap().len(), 8);
}

#[test]
fn simulate_writes_the_documented_csv() {
    let d = scratch("plant_cli_sim");
    let out = d.join("s.csv");
    let o = run(
        "plant-proc",
        &[
            "simulate",
            "--preset",
            "realistic",
            "--td",
            "sine:2:4",
            "--duration",
            "0.5",
            "--dt",
            "0.0005",
            "--u",
            "-3",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,theta_c,omega_c,theta_m,omega_m,x_r,v_r,beta,gamma,T_sen,T_d,I_m"
    );
    let rows: Vec<Vec<f64>> =
        lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 1001);
    assert!((rows[1000][0] - 0.5).abs() < 1e-12);
    assert!(rows.iter().all(|r| r.len() == 12 && r[11] == -3.0));
    // T_d at t = 1/16 s is the sine's peak.
    assert!((rows[125][10] - 2.0).abs() < 1e-9);
}

#[test]
fn csv_inputs_are_read_and_checked() {
    let d = scratch("plant_cli_csv");
    let td = d.join("td.csv");
    std::fs::write(&td, "t,T_d\n0,0\n0.1,1\n1,1\n").unwrap();
    let out = d.join("o.csv");
    let arg = format!("csv:{}", td.display());
    let o = run(
        "plant-proc",
        &["simulate", "--td", &arg, "--duration", "0.2", "--out", out.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    let row50: Vec<f64> =
        text.lines().nth(51).unwrap().split(',').map(|x| x.parse().unwrap()).collect();
    assert!((row50[10] - 0.5).abs() < 1e-9, "linear interpolation at t = 0.05");

    std::fs::write(&td, "t,T_d\n0,0\n0.1,x\n").unwrap();
    let o = run(
        "plant-proc",
        &["simulate", "--td", &arg, "--duration", "0.2", "--out", out.to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("td.csv:3") && e.lines().count() == 1, "{e}");
}

/// Every kind of bad input: exit code 2, one line on stderr naming the culprit, no panic.
#[test]
fn bad_input_is_a_one_line_usage_error() {
    let d = scratch("plant_cli_bad");
    let out = d.join("o.csv");
    let out = out.to_str().unwrap();
    let bad_toml = d.join("bad.toml");
    std::fs::write(&bad_toml, "J_c = [1,\n").unwrap();
    let unknown_toml = d.join("unknown.toml");
    std::fs::write(&unknown_toml, "J_z = 1.0\n").unwrap();
    let not_config = d.join("plant.json");
    std::fs::write(&not_config, "{\"model\": {}}").unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["run-config", not_config.to_str().unwrap()],
            "plant.json: not a plant run configuration",
        ),
        (vec!["run-config", "/nonexistent/plant.json"], "/nonexistent/plant.json"),
        (
            vec![
                "run",
                "--instance",
                "x",
                "--td",
                "sine:2:2",
                "--duration",
                "1",
                "--fault",
                "wobble@1",
            ],
            "--fault",
        ),
        (vec!["run", "--td", "sine:2:2"], "--duration"),
        (vec!["params", "--preset", "nope"], "nope"),
        (vec!["params", "--set", "Q_x=1"], "Q_x"),
        (vec!["params", "--set", "J_c=NaN"], "J_c"),
        (vec!["params", "--set", "M_r=0"], "M_r"),
        (vec!["params", "--set", "J_m=-1"], "J_m"),
        (vec!["params", "--set", "eps=1"], "eps"),
        (vec!["params", "--config", bad_toml.to_str().unwrap()], "bad.toml"),
        (vec!["params", "--config", unknown_toml.to_str().unwrap()], "J_z"),
        (vec!["params", "--config", "/nonexistent/p.toml"], "p.toml"),
        (vec!["simulate", "--td", "sine:2", "--duration", "1", "--out", out], "--td"),
        (vec!["simulate", "--td", "sine:2:2", "--duration", "-1", "--out", out], "--duration"),
        (
            vec!["simulate", "--td", "sine:2:2", "--duration", "1", "--u", "lots", "--out", out],
            "--u",
        ),
        (
            vec![
                "simulate",
                "--td",
                "sine:2:2",
                "--duration",
                "1",
                "--delay",
                "const:-1",
                "--out",
                out,
            ],
            "--delay",
        ),
        (
            vec!["simulate", "--td", "sine:2:2", "--duration", "1", "--dt", "0", "--out", out],
            "--dt",
        ),
        (
            vec![
                "simulate",
                "--td",
                "sine:2:2",
                "--duration",
                "1",
                "--substep",
                "0.001",
                "--out",
                out,
            ],
            "stability limit",
        ),
        (
            vec!["simulate", "--td", "sine:2:2", "--duration", "1", "--out", "/nonexistent/x.csv"],
            "--out",
        ),
    ];
    for (args, needle) in cases {
        let o = run("plant-proc", &args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains(needle), "{args:?}: '{e}' should name {needle}");
        assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: one line, got '{e}'");
        assert!(!e.contains("panicked"), "{args:?}: {e}");
    }
}

/// A command whose reader goes away (`monitor compare A B | head`, `plant-proc params | head`)
/// ends quietly, as command-line tools do: no panic, no backtrace, not exit 101.
#[test]
fn a_closed_stdout_ends_a_printing_command_quietly() {
    let d = common::scratch("closed_stdout");
    let rows: String = (0..2000).map(|k| format!("{k},{},{}\n", k as f64 * 1e-3, k % 7)).collect();
    let (a, b) = (d.join("a.csv"), d.join("b.csv"));
    std::fs::write(&a, format!("seq,t,u\n{rows}")).unwrap();
    std::fs::write(&b, format!("seq,t,u\n{rows}")).unwrap();
    let cases: [(&str, Vec<&str>); 2] = [
        ("monitor", vec!["compare", a.to_str().unwrap(), b.to_str().unwrap()]),
        ("plant-proc", vec!["params"]),
    ];
    for (bin, args) in cases {
        let mut c = std::process::Command::new(common::bin(bin))
            .args(&args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(c.stdout.take());
        let o = c.wait_with_output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            !e.contains("panicked") && o.status.code() != Some(101),
            "{bin}: {:?} {e}",
            o.status
        );
    }
}

/// Every binary prints its shell completions and its man page, made from its clap definition:
/// a bash script that bash reads and that completes the binary's subcommands, and a roff page
/// that names them.
#[test]
fn every_binary_prints_its_completions_and_man_page() {
    let d = scratch("completions");
    for (bin, subcommands) in [
        ("monitor", ["run", "campaign", "compare"]),
        ("plant-proc", ["simulate", "run", "run-config"]),
        ("ctrl-proc", ["synth", "check", "simulate"]),
        ("rig-bridge", ["local", "serve", "ping"]),
    ] {
        let o = run(bin, &["completions", "bash"]);
        assert!(o.status.success(), "{bin}: {}", stderr(&o));
        let script = String::from_utf8_lossy(&o.stdout).to_string();
        let fname = format!("_{}", bin.replace('-', "__"));
        assert!(script.contains(&format!("complete -F {fname}")), "{bin}: {script:.200}");
        for s in subcommands {
            assert!(script.contains(s), "{bin}: completions lack {s}");
        }
        let path = d.join(format!("{bin}.bash"));
        std::fs::write(&path, &script).unwrap();
        let syntax = std::process::Command::new("bash").arg("-n").arg(&path).output().unwrap();
        assert!(syntax.status.success(), "{bin}: {}", String::from_utf8_lossy(&syntax.stderr));
        for shell in ["zsh", "fish"] {
            let o = run(bin, &["completions", shell]);
            assert!(o.status.success() && o.stdout.len() > 200, "{bin} {shell}");
        }
        let o = run(bin, &["man"]);
        assert!(o.status.success(), "{bin}: {}", stderr(&o));
        let page = String::from_utf8_lossy(&o.stdout);
        assert!(
            page.starts_with(".ie") && page.contains(&format!(".TH {bin} 1")),
            "{bin}: {page:.200}"
        );
        for s in subcommands {
            // roff writes a hyphen as \-.
            assert!(page.contains(&s.replace('-', "\\-")), "{bin}: the man page lacks {s}");
        }
        let o = run(bin, &["completions", "tcsh"]);
        assert_eq!(o.status.code(), Some(2), "{bin}: an unknown shell is a usage error");
        assert!(stderr(&o).contains("tcsh") && stderr(&o).lines().count() == 1, "{}", stderr(&o));
    }
}
