//! Controller design end to end: certificates, their checks, the laws.

mod common;
use common::{root, run, scratch, stderr};
use ctrl_proc::law::{ControlLaw, Measurement, Pdc};
use ctrl_proc::lmi::analysis::analyze;
use ctrl_proc::sim::metrics::metrics;
use ctrl_proc::sim::{run as run_loop, LoopConfig};
use eps_design::fuzzy::{FuzzyModel, Membership};
use eps_design::lmi::delay_dependent::Saturation;
use eps_design::lmi::design::{Design, DesignPlacement};
use nalgebra::DMatrix;
use plant_proc::model::State;
use plant_proc::signals::DriverTorque;
use plant_proc::{Params, Preset};
use rig_vocab::DelayProfile;
use serde_json::Value;
use std::path::Path;

fn synth(dir: &Path, preset: &str, placement: &str) -> (std::process::Output, std::path::PathBuf) {
    let out = dir.join(format!("cert_{preset}_{placement}.json"));
    let o = run(
        "ctrl-proc",
        &["synth", "--preset", preset, "--placement", placement, "--out", out.to_str().unwrap()],
    );
    (o, out)
}

fn mat(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).unwrap();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

#[test]
fn synth_writes_a_complete_certificate_whose_gains_follow_from_y_and_x() {
    let d = scratch("ctrl_synth");
    let (o, path) = synth(&d, "realistic", "io");
    assert!(o.status.success(), "{}", stderr(&o));
    // What it prints says whether the result can be trusted, and what its figure is.
    let said = stderr(&o);
    assert!(said.contains("every inequality holds when recomputed"), "{said}");
    assert!(
        said.contains("not a current a run draws; the law clamps its command to ±80 A"),
        "{said}"
    );
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    for key in
        ["A1", "A2", "B1", "A1_scaled", "A2_scaled", "B1_scaled", "X", "Q", "Y", "F", "scaling"]
    {
        assert!(!v[key].is_null(), "missing {key}");
    }
    assert_eq!(v["A1"].as_array().unwrap().len(), 2);
    assert_eq!(v["Y"].as_array().unwrap().len(), 2);
    assert_eq!(v["placement"], "io");
    assert_eq!(v["success"], true);
    assert!(v["solver"]["iterations"].as_u64().unwrap() > 0);
    assert!(v["solver"]["solve_time_s"].as_f64().unwrap() > 0.0);
    let lmis = v["lmis"].as_array().unwrap();
    assert!(lmis.len() >= 6);
    for l in lmis {
        assert_eq!(l["satisfied"], true, "{l}");
        if l["sense"] == "negative_definite" {
            assert!(l["max_eig"].as_f64().unwrap() < 0.0, "{l}");
        }
    }
    // F_j = s_u Y_j X^-1 T^-1, recomputed here from the file alone.
    let x = mat(&v["X"]);
    let t_inv = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(
        v["scaling"].as_array().unwrap().iter().map(|s| 1.0 / s.as_f64().unwrap()).collect(),
    ));
    let s_u = v["input_scale"].as_f64().unwrap();
    for j in 0..2 {
        let f = mat(&v["Y"][j]) * x.clone().try_inverse().unwrap() * &t_inv * s_u;
        for k in 0..8 {
            let fk = v["F"][j][k].as_f64().unwrap();
            assert!((f[k] - fk).abs() <= 1e-6 * fk.abs().max(1.0), "F[{j}][{k}] {fk} vs {}", f[k]);
        }
    }
    // The checker agrees, and Theorem 1 passes on the gains.
    let o = run("ctrl-proc", &["check", "--cert", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("passes"));
}

#[test]
fn the_papers_placement_is_infeasible_at_80_a_with_exit_code_3_and_no_file() {
    let d = scratch("ctrl_synth_paper");
    let (o, path) = synth(&d, "realistic", "paper");
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("status"), "{}", stderr(&o));
    assert!(!path.exists(), "an infeasible design must not leave a certificate");
}

fn v_of(text: &str) -> Value {
    serde_json::from_str(text).unwrap()
}

/// In the io placement the plant's memberships come from omega_c(t), the controller's from
/// the delayed one: all four blocks N_ij are posed and recorded, and the certified ellipsoid
/// stays inside the premise range; the shipped certificate passes the same check.
#[test]
fn an_io_certificate_poses_every_block_and_the_premise_range() {
    let d = scratch("ctrl_blocks");
    let (o, path) = synth(&d, "realistic", "io");
    assert!(o.status.success(), "{}", stderr(&o));
    let v = v_of(&std::fs::read_to_string(&path).unwrap());
    let names: Vec<&str> =
        v["lmis"].as_array().unwrap().iter().map(|l| l["name"].as_str().unwrap()).collect();
    for n in ["N_11", "N_12", "N_21", "N_22", "premise range"] {
        assert!(names.iter().any(|x| x.starts_with(n)), "{n} not in {names:?}");
    }
    // The shipped certificate is the one synth writes now.
    let o = run(
        "ctrl-proc",
        &["check", "--cert", root().join("scenarios/cert_realistic_io.json").to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

/// The certificate `text` with `edit` applied is refused by `ctrl-proc check`: exit 2, one
/// line containing `needle`.
/// What `ctrl-proc check` prints of a certificate it accepts.
fn checked(cert: &Path) -> String {
    let o = run("ctrl-proc", &["check", "--cert", cert.to_str().unwrap()]);
    let said = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{said}{}", stderr(&o));
    said
}

fn refused_after_edit(
    d: &Path,
    text: &str,
    field: &str,
    edit: Box<dyn Fn(&mut Value)>,
    needle: &str,
) {
    let mut v = v_of(text);
    edit(&mut v);
    let bad = d.join(format!("bad_{field}.json"));
    std::fs::write(&bad, v.to_string()).unwrap();
    let o = run("ctrl-proc", &["check", "--cert", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{field}: {}", stderr(&o));
    assert!(stderr(&o).contains(needle), "{field}: {}", stderr(&o));
    assert_eq!(stderr(&o).lines().count(), 1, "{field}: {}", stderr(&o));
}

#[test]
fn a_tampered_certificate_is_refused_naming_the_field() {
    let d = scratch("ctrl_tamper");
    let (o, path) = synth(&d, "realistic", "io");
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&path).unwrap();
    let mut v: Value = serde_json::from_str(&text).unwrap();
    let f00 = v["F"][0][0].as_f64().unwrap();
    v["F"][0][0] = Value::from(f00 * 3.0 + 1.0);
    let bad = d.join("bad_f.json");
    std::fs::write(&bad, v.to_string()).unwrap();
    let o = run("ctrl-proc", &["check", "--cert", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("F[0][0]"), "{}", stderr(&o));

    let mut v: Value = serde_json::from_str(&text).unwrap();
    v["Q"][0][0] = Value::from(-1.0);
    let bad = d.join("bad_q.json");
    std::fs::write(&bad, v.to_string()).unwrap();
    let o = run("ctrl-proc", &["check", "--cert", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("does not hold"), "{}", stderr(&o));

    // Every stated field is verified against the matrices or derived from them.
    let x01 = v_of(&text)["X"][0][1].as_f64().unwrap();
    for (field, edit, needle) in [
        (
            "eps",
            Box::new(|v: &mut Value| v["eps"] = Value::from(10.0)) as Box<dyn Fn(&mut Value)>,
            "field 'eps' = 10",
        ),
        (
            "X",
            Box::new(move |v: &mut Value| v["X"][0][1] = Value::from(x01 * 1.5 + 1e-9)),
            "field 'X' is not symmetric",
        ),
        (
            "lmis",
            Box::new(|v: &mut Value| {
                v["lmis"].as_array_mut().unwrap().remove(2);
            }),
            "field 'lmis' lists",
        ),
        ("A1", Box::new(|v: &mut Value| v["A1"][0][3][3] = Value::from(1.0)), "field 'A1'"),
        (
            "Y",
            Box::new(|v: &mut Value| {
                let extra = v["Y"][0].clone();
                v["Y"].as_array_mut().unwrap().push(extra);
            }),
            "field 'Y' holds 3 rules",
        ),
        (
            "envelope",
            Box::new(|v: &mut Value| v["envelope"][1] = Value::from(1.0)),
            "field 'envelope'",
        ),
        // The preset label must be what the parameters are, but for the recorded overrides.
        (
            "preset",
            Box::new(|v: &mut Value| v["preset"] = Value::from("paper")),
            "contradicts the preset 'paper'",
        ),
        (
            "overrides",
            Box::new(|v: &mut Value| v["overrides"] = serde_json::json!({"J_z": 1.0})),
            "field 'overrides': J_z is not among the certificate's params",
        ),
    ] {
        refused_after_edit(&d, &text, field, edit, needle);
    }
    // A design of a parameter set that is not its preset's records what differs, and checks.
    let out = d.join("cert_set.json");
    let args =
        ["synth", "--preset", "realistic", "--set", "B_c=0.4", "--out", out.to_str().unwrap()];
    let o = run("ctrl-proc", &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let set = v_of(&std::fs::read_to_string(&out).unwrap());
    assert_eq!(set["overrides"], serde_json::json!({"B_c": 0.4}));
    let o = run("ctrl-proc", &["check", "--cert", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(v_of(&text).get("overrides").is_none(), "a preset's own design records none");

    let bad = d.join("bad_q.json");
    std::fs::write(&bad, "{\"schema\": 1").unwrap();
    let o = run("ctrl-proc", &["check", "--cert", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad_q.json"), "{}", stderr(&o));
}

#[test]
fn gains_files_are_checked_field_by_field() {
    let d = scratch("ctrl_gains");
    let out = d.join("o.csv");
    let cases = [
        ("law = \"pdc\"\nF1 = [1, 2]\nF2 = [0,0,0,0,0,0,0,0]\n", "F1"),
        ("law = \"pid\"\nkp = \"x\"\n", "kp"),
        ("law = \"lqr\"\n", "law"),
        ("law = \"pid\"\nkq = 1.0\n", "kq"),
        ("law = \"pid\"\nimax = -3\n", "imax"),
        // A key given twice is named with its line.
        ("law = \"pid\"\nkp = 0.5\nkp = 9.0\n", "line 3 (`kp = 9.0`): duplicate key"),
    ];
    for (text, needle) in cases {
        let g = d.join("g.toml");
        std::fs::write(&g, text).unwrap();
        let o = run(
            "ctrl-proc",
            &[
                "simulate",
                "--gains",
                g.to_str().unwrap(),
                "--td",
                "sine:2:1",
                "--duration",
                "0.1",
                "--out",
                out.to_str().unwrap(),
            ],
        );
        assert_eq!(o.status.code(), Some(2), "{text}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(needle) && stderr(&o).contains("g.toml"),
            "{text}: {}",
            stderr(&o)
        );
    }
    let g = d.join("g.toml");
    std::fs::write(&g, "law = \"pid\"\nkb = 1.0\n").unwrap();
    let o = run(
        "ctrl-proc",
        &[
            "simulate",
            "--preset",
            "realistic",
            "--gains",
            g.to_str().unwrap(),
            "--td",
            "sine:2:1",
            "--duration",
            "1",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&out).unwrap().lines().count(), 1002);
}

/// The PDC law is (21): -sum h_i F_i x with h from the fuzzy model, saturated.
#[test]
fn pdc_law_is_equation_21() {
    let p = Params::preset(Preset::Realistic);
    let f1 = nalgebra::SMatrix::<f64, 1, 8>::from_row_slice(&[
        3.0, -0.2, 1.0, 0.01, 500.0, 2.0, 40.0, 4.0,
    ]);
    let f2 = f1 * -0.5;
    let fm = FuzzyModel::new(&p);
    let mut pdc = Pdc::new([f1, f2], fm.clone(), Membership::Sector, 80.0);
    for k in 0..50 {
        let s = k as f64 * 0.37;
        let x = State::from([
            0.01 * s.sin(),
            3.0 * (1.3 * s).cos(),
            0.1,
            2.0,
            1e-4 * s,
            1e-3,
            1e-3,
            0.01,
        ]);
        let [h1, h2] = fm.membership(Membership::Sector, x[1]);
        let expect = -(h1 * (f1 * x)[0] + h2 * (f2 * x)[0]);
        let m = Measurement { t: 0.0, x, t_sen: 0.0, v: p.V };
        let got = pdc.update(&m, 1e-3);
        assert!((got - expect.clamp(-80.0, 80.0)).abs() < 1e-12, "{got} vs {expect}");
    }
}

/// Theorem 1 accepts the certified gains and rejects a high-gain assist on the io path.
#[test]
fn theorem_1_separates_certified_from_uncertified_gains() {
    let p = Params::preset(Preset::Realistic);
    let design = Design::new(&p, DesignPlacement::Io, Some(80.0), 3.0);
    let (cert, _) =
        ctrl_proc::sim::paper::design_pdc("realistic", &p, DesignPlacement::Io, 3.0, 80.0);
    assert!(cert.success);
    let f = [DMatrix::from_row_slice(1, 8, &cert.F[0]), DMatrix::from_row_slice(1, 8, &cert.F[1])];
    assert!(analyze(&design, &f).feasible);
    // u = k_b T_sen with k_b = 30 A/(N·m): F = -k_b C.
    let c = design.c.clone() * -30.0;
    assert!(!analyze(&design, &[c.clone(), c]).feasible);
}

/// The certified PDC keeps the loop bounded with a long measurement delay (50 ms), where the
/// uncertified reference assist does not stay calm.
#[test]
fn certified_pdc_is_bounded_under_a_long_io_delay() {
    let p = Params::preset(Preset::Realistic);
    let (cert, pdc) =
        ctrl_proc::sim::paper::design_pdc("realistic", &p, DesignPlacement::Io, 3.0, 80.0);
    assert!(cert.success);
    let mut pdc = pdc.unwrap();
    let mut lc = LoopConfig::new(DriverTorque::Sine { amp: 2.0, freq: 2.0 }, 4.0);
    lc.meas_delay = DelayProfile::Constant(50.0 / lc.rate_hz);
    let tr = run_loop(&p, &lc, &mut pdc).unwrap();
    let m = metrics(&p, &tr, 2.0, 2.0);
    assert!(m.bounded && m.ripple_rms < 0.5, "{m:?}");
}

/// docs/results.md's tables are paper-sim's own output: `paper-sim --doc` on a copy of the page
/// rewrites its generated tables and figures, and the copy must match the page line for line:
/// text exactly, each number to within one unit of its last printed digit (another machine's
/// BLAS may round the last digit the other way), solver iteration counts and solve times
/// aside: they are the solver's report of one run and vary with the BLAS's rounding (a
/// reduced-accuracy solve took 37 iterations on one machine, 40 on a fresh one), and so is
/// the last column of the designs table, the worst-case deviation of a design's solution,
/// which is compared to within 1 %: an AlmostSolved delay-dependent design gave 118.8 A on
/// one machine and 119.0 A on another (33 iterations against 34).
/// When this fails, regenerate the page as its head says.
#[test]
fn the_results_page_holds_what_paper_sim_prints() {
    let d = scratch("paper_sim_doc");
    let page = root().join("docs/results.md");
    let copy = d.join("results.md");
    std::fs::copy(&page, &copy).unwrap();
    let o = run(
        "ctrl-proc",
        &["paper-sim", "--out", d.join("out").to_str().unwrap(), "--doc", copy.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let was = std::fs::read_to_string(&page).unwrap();
    let now = std::fs::read_to_string(&copy).unwrap();
    assert_eq!(was.lines().count(), now.lines().count(), "the page's length changed");
    let mut time_col = None;
    for (n, (a, b)) in was.lines().zip(now.lines()).enumerate() {
        if a.starts_with('#') {
            time_col = None;
        }
        let (ca, cb): (Vec<&str>, Vec<&str>) = (a.split('|').collect(), b.split('|').collect());
        if let Some(i) = ca.iter().position(|c| c.trim() == "time (s)") {
            time_col = Some(i);
        }
        assert_eq!(ca.len(), cb.len(), "line {}: {a} vs {b}", n + 1);
        for (i, (x, y)) in ca.iter().zip(&cb).enumerate() {
            let iterations = ca.len() > 6 && i == 5 && time_col.is_some();
            let deviation = time_col.is_some_and(|t| i == t + 1);
            if time_col == Some(i) || iterations || cells_agree(x.trim(), y.trim()) {
                continue;
            }
            if deviation && within_relative(x.trim(), y.trim(), 1e-2) {
                continue;
            }
            panic!("docs/results.md line {} differs from paper-sim: {a} vs {b}", n + 1);
        }
    }
    // The figures it shows are written beside it.
    assert!(d.join("figures/tsen_realistic_2Hz_delay5.png").is_file());
}

/// Two table cells agree: the same text, or numbers within one unit of the last printed digit.
fn cells_agree(a: &str, b: &str) -> bool {
    if a == b {
        return true;
    }
    let num = |s: &str| s.trim_end_matches(" %").parse::<f64>().ok();
    let (Some(x), Some(y)) = (num(a), num(b)) else { return false };
    let decimals = a.split('.').nth(1).map_or(0, |f| f.trim_end_matches(" %").len());
    let unit = 10f64.powi(-(decimals as i32));
    (x - y).abs() <= unit * (1.0 + 1e-9)
}

/// Two numbers within a relative tolerance of each other.
fn within_relative(a: &str, b: &str, tol: f64) -> bool {
    match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(x), Ok(y)) => (x - y).abs() <= tol * x.abs().max(y.abs()),
        _ => false,
    }
}

/// `ctrl-proc simulate` prints its metrics on stdout as one JSON object, for a script to read.
#[test]
fn simulate_prints_its_metrics_as_json_on_stdout() {
    let d = scratch("ctrl_simulate_stdout");
    let cert = root().join("scenarios/cert_realistic_io.json");
    let out = d.join("o.csv");
    let o = run(
        "ctrl-proc",
        &["simulate", "--preset", "realistic", "--cert", cert.to_str().unwrap()]
            .into_iter()
            .chain(["--td", "sine:2:0.5", "--duration", "1", "--out", out.to_str().unwrap()])
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let m: Value = serde_json::from_slice(&o.stdout).expect("stdout is one JSON object");
    assert!(m["assist_ratio"].as_f64().unwrap() > 0.0 && m["bounded"] == true, "{m}");
}

/// The shipped delay-dependent certificate (`ctrl-proc synth --preset realistic --method
/// delay-dependent --h 0.002 --fast --boost 3 --saturation sector`): re-checked from its
/// matrices, every stated parameter and multiplier bound to them, and its law is the boost
/// plus the correction.
#[test]
fn a_delay_dependent_certificate_is_checked_from_its_matrices() {
    let shipped = root().join("scenarios/cert_realistic_io_dd_2ms.json");
    let o = run("ctrl-proc", &["check", "--cert", shipped.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("[0, 2.000 ms] (any rate)"));
    // The boost as it was asked for (synth --boost 3), and the gain it is.
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        said.contains("ratio 3.000 (assist torque at the pinion")
            && said.contains("k_b = 3.636 A per N·m"),
        "{said}"
    );
    let loaded = eps_design::cert::Certificate::load(&shipped).unwrap();
    assert_eq!((loaded.max_delay(), loaded.eps), (Some(2e-3), None));
    assert!(loaded.law_boost() > 3.6, "k_b = 3 / (G_g K_a) = 3.64 A/(N·m)");
    let text = std::fs::read_to_string(&shipped).unwrap();
    let v = v_of(&text);
    assert_eq!(v["method"], "delay-dependent");
    let names: Vec<&str> =
        v["lmis"].as_array().unwrap().iter().map(|l| l["name"].as_str().unwrap()).collect();
    for n in [
        "(DD1) Phi_11",
        "(DD1) Phi_12",
        "(DD1) Phi_21",
        "(DD1) Phi_22",
        "(DD2)",
        "(DD4)",
        "(DD5)",
        "(DD7)",
        "(DD8) sector multiplier",
        "(DD8) saturation region rule 1",
        "(DD8) saturation region rule 2",
    ] {
        assert!(names.iter().any(|x| x.starts_with(n)), "{n} not in {names:?}");
    }
    // The law may saturate: the linear current bound is not what this certificate claims.
    assert!(!names.iter().any(|x| x.starts_with("(DD6)")), "{names:?}");
    let d = scratch("ctrl_dd_tamper");
    let s01 = v["delay_dependent"]["S12"][0][1].as_f64().unwrap();
    for (field, edit, needle) in [
        (
            "h",
            Box::new(|v: &mut Value| v["delay_dependent"]["h_s"] = Value::from(0.02))
                as Box<dyn Fn(&mut Value)>,
            "does not hold",
        ),
        ("boost", Box::new(|v: &mut Value| v["kb"] = Value::from(6.0)), "does not hold"),
        (
            "lambda",
            Box::new(|v: &mut Value| v["delay_dependent"]["lambda"] = Value::from(-1.0)),
            "field 'delay_dependent.lambda'",
        ),
        (
            "S12",
            Box::new(move |v: &mut Value| {
                v["delay_dependent"]["S12"][0][1] = Value::from(s01 + 1e3)
            }),
            "does not hold",
        ),
        ("Q", Box::new(|v: &mut Value| v["Q"][0][0] = Value::from(1e-3)), "field 'Q' must be zero"),
        (
            "W",
            Box::new(|v: &mut Value| v["delay_dependent"]["sector"]["W"] = Value::from(-1.0)),
            "does not hold",
        ),
        (
            "Z",
            Box::new(|v: &mut Value| {
                v["delay_dependent"]["sector"]["Z"][0][0][1] = Value::from(1e3)
            }),
            "does not hold",
        ),
        (
            "sector",
            Box::new(|v: &mut Value| {
                v["delay_dependent"].as_object_mut().unwrap().remove("sector");
            }),
            "'(DD6) current limit rule 1' does not hold",
        ),
        (
            "method",
            Box::new(|v: &mut Value| v["method"] = Value::from("delay-independent")),
            "field 'eps' = null",
        ),
        (
            "part",
            Box::new(|v: &mut Value| {
                v.as_object_mut().unwrap().remove("delay_dependent");
            }),
            "field 'delay_dependent' must be present",
        ),
    ] {
        refused_after_edit(&d, &text, field, edit, needle);
    }

    // u = k_b T_sen - sum h_j F_j x, T_sen = C x.
    let cert = eps_design::cert::Certificate::load(&shipped).unwrap();
    let mut pdc = Pdc::from_certificate(&cert, "shipped").unwrap();
    let p = cert.parameters("shipped").unwrap();
    let fm = FuzzyModel::new(&p);
    let mut x = State::zeros();
    x[0] = 0.01;
    x[1] = 0.5;
    let [h1, h2] = fm.membership(Membership::Sector, x[1]);
    let f = cert.gains();
    let want = cert.kb * (fm.rules[0].c * x)[0] - (h1 * (f[0] * x)[0] + h2 * (f[1] * x)[0]);
    let m = Measurement { t: 0.0, x, t_sen: (fm.rules[0].c * x)[0], v: p.V };
    assert!((pdc.update(&m, 1e-3) - want.clamp(-80.0, 80.0)).abs() < 1e-12);
}

/// The certified law with its boost carries a production assist (an assist ratio of at least
/// 2.5 at 0.5 Hz, ten times Theorem 2's) and stays calm under a sawtooth and a
/// random measurement delay that, with the 1 kHz hold, reach its 2 ms bound.
#[test]
fn the_delay_dependent_law_assists_and_holds_its_delay_bound() {
    let shipped = root().join("scenarios/cert_realistic_io_dd_2ms.json");
    let cert = eps_design::cert::Certificate::load(&shipped).unwrap();
    let p = cert.parameters("shipped").unwrap();
    let mut pdc = Pdc::from_certificate(&cert, "shipped").unwrap();
    let mut lc = LoopConfig::new(DriverTorque::Sine { amp: 2.0, freq: 0.5 }, 8.0);
    lc.meas_delay = DelayProfile::Saw { max: 1e-3, eps: 0.9 };
    let tr = run_loop(&p, &lc, &mut pdc).unwrap();
    let m = metrics(&p, &tr, 0.5, 2.0);
    assert!(m.bounded && m.ripple_rms < 0.1, "{m:?}");
    assert!(m.assist_ratio >= 2.5, "{m:?}");
    // A random delay within the same bound, as fast as the sawtooth's rise.
    lc.meas_delay = DelayProfile::Random { max: 1e-3, eps: 0.9, seed: 7 };
    let m = metrics(&p, &run_loop(&p, &lc, &mut pdc).unwrap(), 0.5, 2.0);
    assert!(m.bounded && m.ripple_rms < 0.1 && m.assist_ratio >= 2.5, "{m:?}");
}

#[test]
fn delay_dependent_synthesis_flags_are_checked_and_infeasible_is_exit_3() {
    let d = scratch("ctrl_dd_flags");
    let out = d.join("c.json");
    let o = |args: &[&str]| {
        run(
            "ctrl-proc",
            &["synth", "--preset", "realistic", "--out", out.to_str().unwrap()]
                .into_iter()
                .chain(args.iter().copied())
                .collect::<Vec<_>>(),
        )
    };
    for (args, needle) in [
        (
            &["--h", "0.002"][..],
            "--h, --fast, --boost, --lambda, --saturation, --rcc and --param-box need --method",
        ),
        (
            &["--method", "delay-dependent", "--h", "0.002", "--boost", "1", "--param-box", "0.05"]
                [..],
            "--param-box needs --friction polytope --placement io",
        ),
        (
            &["--method", "delay-dependent", "--h", "0.002", "--boost", "1", "--param-box", "0.7"]
                [..],
            "--param-box must be in (0, 0.5), got 0.7",
        ),
        (
            &[
                "--method",
                "delay-dependent",
                "--h",
                "0.002",
                "--boost",
                "1",
                "--friction",
                "polytope",
                "--param-box",
                "0.05",
                "--param-box-set",
                "V=0.1",
            ][..],
            "--param-box-set: expected NAME=REL with NAME one of J_c, J_m",
        ),
        (
            &["--method", "delay-dependent", "--h", "0.002", "--boost", "1"]
                .into_iter()
                .chain(["--friction", "polytope", "--param-box", "0.05"])
                .chain(["--param-box-corners", "K_m,J_c"])
                .collect::<Vec<_>>()[..],
            "--param-box-corners: expected 'none' or names of [\"K_m\", \"M_r\", \"J_m\"], got 'J_c'",
        ),
        (
            &["--method", "delay-dependent", "--h", "0.002", "--boost", "1"]
                .into_iter()
                .chain(["--friction", "polytope", "--param-box", "0.05"])
                .chain(["--param-box-set", "M_r=0", "--param-box-corners", "M_r"])
                .collect::<Vec<_>>()[..],
            "--param-box-corners: M_r is not moved by the box (--param-box-set M_r=0)",
        ),
        (&["--saturation", "sector"][..], "need --method delay-dependent"),
        (&["--rcc", "full"][..], "need --method delay-dependent"),
        (
            &["--method", "delay-dependent", "--h", "0.002", "--boost", "1", "--rcc", "some"][..],
            "--rcc 'some': expected zero or full",
        ),
        (
            &["--method", "delay-dependent", "--h", "0.002", "--boost", "1", "--saturation", "x"][..],
            "--saturation 'x': expected excluded or sector",
        ),
        (
            &[
                "--method",
                "delay-dependent",
                "--h",
                "0.002",
                "--boost",
                "1",
                "--saturation",
                "sector",
                "--no-current-limit",
            ][..],
            "--saturation sector needs a current limit",
        ),
        (&["--method", "delay-dependent", "--boost", "2.5"][..], "needs --h SECONDS"),
        (&["--method", "delay-dependent", "--h", "0.002"][..], "needs --boost RATIO"),
        (&["--method", "delay-dependent", "--h", "0", "--boost", "1"][..], "--h must be"),
        (
            &["--method", "delay-dependent", "--h", "0.002", "--boost", "1", "--lambda", "0"][..],
            "--lambda must be positive",
        ),
        (&["--method", "sometimes"][..], "--method: expected"),
    ] {
        let r = o(args);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {}", stderr(&r));
        assert!(stderr(&r).contains(needle), "{args:?}: {}", stderr(&r));
    }
    let r = o(&[
        "--method",
        "delay-dependent",
        "--h",
        "0.2",
        "--fast",
        "--boost",
        "2.5",
        "--lambda",
        "0.1",
    ]);
    assert_eq!(r.status.code(), Some(3), "{}", stderr(&r));
    assert!(!out.exists());
}

/// docs/results.md's frontier tables are what `ctrl-proc frontier` finds, each checked on one
/// row (io, fast-varying; boost 2.5 with the current limit excluded, boost 3 with the law
/// saturating) by what the row claims rather than by rerunning its whole ladder (tens of
/// solves): the route certifies the row's h at the row's lambda and refuses its "refused at"
/// h at every lambda of the list, and the law
/// certified at h gives the row's assist, linear margin and stability losses (to one unit of
/// their last digit), rendered by the frontier's own table. The linear margin is also held
/// against an independent computation: the first delay of whole 0.2 ms steps at which the
/// same frozen-rule loop, sampled at 5 kHz with a zero-order hold, has an eigenvalue outside
/// the unit circle lies within a step and a half of it. `frontier --only` with a row the
/// grid does not have is a usage error.
///
/// One test per table, each minutes of solves (its refusal at all seven lambdas), named to
/// start with the binary's first tests rather than end it alone.
#[test]
fn a_frontier_row_of_the_excluded_table_holds_what_it_claims() {
    frontier_row_holds(Saturation::Excluded, 2.5);
    let d = scratch("frontier_row");
    let o = run("ctrl-proc", &["frontier", "--only", "io:fast:9", "--out", d.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--only io:fast:9: no such row"), "{}", stderr(&o));
}

#[test]
fn a_frontier_row_of_the_saturating_table_holds_what_it_claims() {
    frontier_row_holds(Saturation::Sector, 3.0);
}

fn frontier_row_holds(saturation: Saturation, boost: f64) {
    use ctrl_proc::sim::doc::{frontier_page, section};
    use ctrl_proc::sim::frontier::{certify, certify_from, measure, table, FrontierRow};
    let page = std::fs::read_to_string(root().join("docs/results.md")).unwrap();
    let p = Params::preset(Preset::Realistic);
    let key = format!("| io | any (fast) | {boost} |");
    let row_of = |text: &str| -> Vec<String> {
        let line = text.lines().find(|l| l.starts_with(&key)).expect("the row");
        line.split('|').map(|c| c.trim().to_string()).collect()
    };
    let heading = frontier_page(saturation).section[0].0;
    let was = row_of(section(&page, heading).expect("the frontier's section"));
    // Columns: placement, rate, boost, h, refused at, refused below, assist, linear
    // margin, the two losses, the calm windows, lambda.
    let ms = |s: &str| s.parse::<f64>().unwrap() * 1e-3;
    let (h, refused) = (ms(&was[4]), ms(&was[5]));
    let cell = (DesignPlacement::Io, None, boost);
    // The page's h at the page's lambda (the last column); the refusal at every lambda.
    let lambda: f64 = was[was.len() - 2].parse().unwrap();
    let cert = certify_from("realistic", &p, cell, saturation, (h, lambda)).expect("h passes");
    assert_eq!(cert.delay_dependent.as_ref().map(|d| d.lambda), Some(lambda));
    let again = certify("realistic", &p, cell, saturation, refused);
    assert!(again.is_none(), "{saturation:?}: {refused} s passes");
    let mut row = FrontierRow {
        saturation,
        placement: DesignPlacement::Io,
        eps: None,
        boost,
        h: Some(h),
        h_refused: Some(refused),
        refused_below: was[6].parse().unwrap(),
        lambda: cert.delay_dependent.as_ref().map(|d| d.lambda),
        assist: Vec::new(),
        linear_margin: None,
        losses_constant: Vec::new(),
        losses_saw: Vec::new(),
    };
    measure(&p, &cert, &mut row).unwrap();
    let now = row_of(&table(&[row]));
    assert_eq!(was.len(), now.len(), "{was:?} vs {now:?}");
    for (i, (a, b)) in was.iter().zip(&now).enumerate() {
        let agree = a.split(" / ").zip(b.split(" / ")).all(|(x, y)| cells_agree(x, y));
        assert!(agree, "{saturation:?}, column {i}: page {was:?} vs now {now:?}");
    }
    // "any": the sampled loop has no eigenvalue outside the unit circle at any whole step
    // to 40 ms either.
    let margin = if was[8] == "any" { f64::INFINITY } else { ms(&was[8]) };
    // At 5 kHz, not 10: the eigenvalues of 200 lifted loops rather than 400, a sixteenth of
    // the work (each costs the cube of its 8 + d states), for a margin to 0.3 ms.
    let step = 2e-4;
    let sampled = sampled_delay_margin(&p, &cert, step, 200);
    assert!(
        sampled == margin || (sampled - margin).abs() <= 1.5 * step,
        "{saturation:?}: the page's linear margin {margin} s, the sampled loop's {sampled} s"
    );
}

/// The first delay d·dt (d whole) at which the io loop of `cert`'s law, each rule frozen and
/// sampled every `dt` with a zero-order hold, x_{k+1} = Φ x_k + Γ u_{k-d}, u_k = -K x_k
/// (K = F_i - k_b C; a delay anywhere in a one-loop system gives it the same characteristic
/// polynomial), has an eigenvalue on or outside the unit circle; the smaller over the two
/// rules. The hold adds half a period of delay, so this is the continuous margin less about
/// dt/2, rounded up to a whole step: a computation that shares nothing with the frequency
/// sweep but the model.
fn sampled_delay_margin(
    p: &Params,
    cert: &eps_design::cert::Certificate,
    dt: f64,
    most: usize,
) -> f64 {
    let fuzzy = FuzzyModel::new(p);
    let gains = cert.gains();
    let mut worst = f64::INFINITY;
    for (r, f) in fuzzy.rules.iter().zip(gains) {
        // exp([[A, B], [0, 0]] dt) = [[Φ, Γ], [0, 1]].
        let mut m = DMatrix::<f64>::zeros(9, 9);
        m.view_mut((0, 0), (8, 8)).copy_from(&((r.a1 + r.a2) * dt));
        m.view_mut((0, 8), (8, 1)).copy_from(&(r.b1 * dt));
        let e = m.exp();
        let k = f - r.c * cert.law_boost();
        for d in 0..most {
            // The state [x_k, u_{k-1}, ..., u_{k-d}] (with d = 0: x_k alone).
            let n = 8 + d;
            let mut big = DMatrix::<f64>::zeros(n, n);
            big.view_mut((0, 0), (8, 8)).copy_from(&e.view((0, 0), (8, 8)));
            let gamma = e.view((0, 8), (8, 1)).into_owned();
            if d == 0 {
                let gk = &gamma * DMatrix::from_row_slice(1, 8, k.as_slice());
                let closed = big.view((0, 0), (8, 8)).into_owned() - gk;
                big.view_mut((0, 0), (8, 8)).copy_from(&closed);
            } else {
                big.view_mut((0, n - 1), (8, 1)).copy_from(&gamma);
                // u_k = -K x_k enters the line, which shifts by one each step.
                for c in 0..8 {
                    big[(8, c)] = -k[c];
                }
                for j in 1..d {
                    big[(8 + j, 8 + j - 1)] = 1.0;
                }
            }
            let rho = big.complex_eigenvalues().iter().map(|l| l.norm()).fold(0.0, f64::max);
            if rho >= 1.0 {
                worst = worst.min(d as f64 * dt);
                break;
            }
        }
    }
    worst
}

/// The plant as it is integrated, each Coulomb friction over its own speed, is not the chain
/// model the shipped delay-dependent certificate is of: re-checked for the friction polytope
/// (8 plant vertices, each with both gain rules), its recorded matrices fail blocks of (DD1)
/// (`ctrl-proc check --friction polytope`, exit 3, naming them). A design for the polytope
/// (the shipped scenarios/cert_realistic_io_dd_2ms_polytope.json) is feasible: its 16 (DD1)
/// blocks hold from its own matrices, `check` states what it proves, and the same matrices
/// stated for the chain model are refused.
#[test]
fn a_certificate_of_the_plant_with_its_own_frictions() {
    let shipped = root().join("scenarios/cert_realistic_io_dd_2ms.json");
    let o =
        run("ctrl-proc", &["check", "--cert", shipped.to_str().unwrap(), "--friction", "polytope"]);
    let said = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(o.status.code(), Some(3), "{said}{}", stderr(&o));
    // 14 of the 16 blocks (DD1) fail, as an independent audit found with exact arithmetic;
    // the largest eigenvalue of the worst is +2.8.
    let failing = said.lines().filter(|l| l.contains("fails: (DD1) Phi_")).count();
    assert_eq!(failing, 14, "{said}");
    assert!(said.contains("fails: (DD1) Phi_71 < 0 (eigenvalues -1.706e5..2.818e0)"), "{said}");
    assert!(said.contains("for the polytope friction model, 13 of 27 inequalities hold"), "{said}");
    // The shipped polytope certificate, which docs/controller.md's block (run by the docs
    // test: `synth --friction polytope`, the shipped certificate's h, boost, lambda and
    // saturation) writes, holds from its matrices and says what it proves.
    let out = root().join("scenarios/cert_realistic_io_dd_2ms_polytope.json");
    let o = run("ctrl-proc", &["check", "--cert", out.to_str().unwrap()]);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{said}{}", stderr(&o));
    assert!(said.contains("each friction over its own speed (8 vertices"), "{said}");
    let d = scratch("ctrl_polytope");
    let text = std::fs::read_to_string(&out).unwrap();
    let v = v_of(&text);
    assert_eq!(v["friction"], "polytope");
    assert_eq!(v["A1"].as_array().unwrap().len(), 8);
    let blocks = v["lmis"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| l["name"].as_str().unwrap().starts_with("(DD1) Phi_"))
        .count();
    assert_eq!(blocks, 16, "every plant vertex with every gain rule");
    let loaded = eps_design::cert::Certificate::load(&out).unwrap();
    assert!(loaded
        .recheck_for(eps_design::fuzzy::Friction::Polytope)
        .unwrap()
        .iter()
        .all(|l| l.satisfied));
    // The same file stated as of the chain: its matrices are not the chain's.
    let mut chain = v.clone();
    chain.as_object_mut().unwrap().remove("friction");
    let f = d.join("as_chain.json");
    std::fs::write(&f, serde_json::to_string(&chain).unwrap()).unwrap();
    let o = run("ctrl-proc", &["check", "--cert", f.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("field 'A1'"), "{}", stderr(&o));
}

/// The law certified under the driver's torque (`synth --td-max 5`, the shipped
/// scenarios/cert_realistic_io_dd_2ms_td5.json): its matrices hold (DD1) with the torque's
/// input and (DD9), so the region x'Px <= 1 is invariant under every |T_d(t)| <= 5 N·m; `check`
/// says so. The simulated loop under torques within the bound (sines of 5 N·m at 0.5, 2 and
/// 4 Hz, a 5 N·m step), with the rig's hold and delay line, stays inside the region at every
/// period, its level computed here from the states. The same matrices stated for 6 N·m, or as
/// of the hands-off loop, are refused: the claim is the recorded one and no wider.
#[test]
fn a_certificate_under_the_drivers_torque_holds_its_trajectories() {
    let cert = root().join("scenarios/cert_realistic_io_dd_2ms_td5.json");
    let said = checked(&cert);
    assert!(
        said.contains(
            "under every driver's torque |T_d(t)| <= 5 N·m the certified region stays invariant"
        ),
        "{said}"
    );
    let c = eps_design::cert::Certificate::load(&cert).unwrap();
    assert_eq!(c.td_max(), Some(5.0));
    assert!(c.lmis.iter().any(|l| l.name.starts_with("(DD9)") && l.satisfied));
    assert_eq!(c.lmis.iter().filter(|l| l.name.starts_with("(DD1) Phi_")).count(), 16);

    let d = scratch("ctrl_td5");
    let mut worst: f64 = 0.0;
    for td in ["sine:5:0.5", "sine:5:2", "sine:5:4", "step:5:0.5"] {
        let out = d.join("run.csv");
        let o = run(
            "ctrl-proc",
            &[
                "simulate",
                "--preset",
                "realistic",
                "--cert",
                cert.to_str().unwrap(),
                "--td",
                td,
                "--duration",
                "4",
                "--out",
                out.to_str().unwrap(),
            ],
        );
        assert!(o.status.success(), "{td}: {}", stderr(&o));
        let (h, rows) = common::rig::read_csv(&out);
        let cols: Vec<usize> = rig_vocab::state::STATE_NAMES
            .iter()
            .map(|n| h.iter().position(|c| c == n).unwrap())
            .collect();
        assert_eq!(rows.len(), 4001, "{td}");
        for r in &rows {
            let x: Vec<f64> = cols.iter().map(|&k| r[k]).collect();
            let level = c.level(&x).unwrap();
            assert!(level < 1.0, "{td}: level {level} at t = {}", r[0]);
            worst = worst.max(level);
        }
        assert!(stderr(&o).contains("largest level x'Px over the run"), "{}", stderr(&o));
    }
    // Measured: 0.0136 (the step); the region is large beside these runs.
    assert!(worst > 0.0 && worst < 0.02, "the largest level: {worst}");

    let text = std::fs::read_to_string(&cert).unwrap();
    refused_after_edit(
        &d,
        &text,
        "td_max",
        Box::new(|v| v["delay_dependent"]["disturbance"]["td_max"] = 6.0.into()),
        "inequality '(DD1) Phi_",
    );
    refused_after_edit(
        &d,
        &text,
        "disturbance",
        Box::new(|v| {
            v["delay_dependent"].as_object_mut().unwrap().remove("disturbance");
        }),
        "field 'lmis'",
    );
}

/// The law that keeps the static boost (docs/controller.md, "Keeping the static boost"):
/// the shipped 4 ms certificate of the plant with its own frictions holds from its matrices,
/// its correction cancels none of the boost's static current where the route's own design
/// cancelled 28 %, and its simulated assist at 0.5 Hz is the page's 2.71 (the route's own
/// design gives 1.95). `--keep-static-boost` itself, at a cheaper 2 ms on the chain model:
/// certified, and the check finds the cancelled fraction the synthesis reported.
#[test]
fn a_law_that_keeps_the_static_boost_is_certified_at_4_ms() {
    let cancelled = |said: &str| -> f64 {
        let line = said.lines().find(|l| l.starts_with("static boost:")).expect("the line");
        line.split_whitespace().nth(5).unwrap().parse().unwrap()
    };
    let cert = root().join("scenarios/cert_realistic_io_dd_4ms_static.json");
    let said = checked(&cert);
    assert!(said.contains("in [0, 4.000 ms] (any rate)"), "{said}");
    assert!(said.contains("each friction over its own speed (8 vertices"), "{said}");
    assert!(cancelled(&said).abs() < 1e-9, "{said}");
    let d = scratch("ctrl_static_boost");
    let out = d.join("run.csv");
    let o = run(
        "ctrl-proc",
        &["simulate", "--preset", "realistic", "--cert", cert.to_str().unwrap()]
            .into_iter()
            .chain(["--td", "sine:2:0.5", "--duration", "8", "--out", out.to_str().unwrap()])
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let m: Value = serde_json::from_slice(&o.stdout).unwrap();
    let assist = m["assist_ratio"].as_f64().unwrap();
    assert!((assist - 2.71).abs() <= 0.005 && m["bounded"] == true, "{m}");

    let small = d.join("static_2ms.json");
    let o = run(
        "ctrl-proc",
        &[
            "synth",
            "--preset",
            "realistic",
            "--method",
            "delay-dependent",
            "--h",
            "0.002",
            "--fast",
            "--boost",
            "3",
            "--saturation",
            "sector",
            "--lambda",
            "0.1",
            "--keep-static-boost",
            "--out",
            small.to_str().unwrap(),
        ],
    );
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("static boost: certified: the correction cancels"), "{err}");
    assert!(err.contains("the route's own design at lambda = 0.1 cancelled 0.05"), "{err}");
    let said = checked(&small);
    assert!(cancelled(&said).abs() < 1e-9, "{said}");
    // The flag is for the full-state law: with a law on measured signals it is a usage error.
    let o = run(
        "ctrl-proc",
        &["synth", "--preset", "realistic", "--method", "delay-dependent", "--h", "0.002"]
            .into_iter()
            .chain(["--boost", "3", "--keep-static-boost", "--output-feedback", "--out"])
            .chain([d.join("no.json").to_str().unwrap()])
            .collect::<Vec<_>>(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// A certificate over a box of parameters: `ctrl-proc check` re-checks it from the matrices
/// (the cover's LMIs on load, then every vertex of the box without the cover) and says what
/// the box holds. Plants drawn inside the box, and its corners, hold every inequality with the
/// recorded matrices; the same matrices stated for a wider box are refused. The claim is
/// [0, h] with the LMIs posed at 1.1 h.
#[test]
fn a_certificate_over_a_parameter_box_holds_inside_it() {
    use eps_design::lmi::robust::scaled;
    let cert = root().join("scenarios/cert_realistic_io_dd_2ms_box5.json");
    let said = checked(&cert);
    assert!(said.contains("in [0, 2.000 ms]"), "{said}");
    assert!(said.contains("J_c ±5%") && said.contains("as stated: K_m, M_r"), "{said}");
    assert!(said.contains("2048 vertices, 36864 blocks, 0 fail"), "{said}");
    assert!(said.contains("posed at 1.1 times"), "{said}");
    // The box under the driver's torque: the region invariant for every plant of the box, its
    // vertices checked with the torque's input.
    let td = checked(&root().join("scenarios/cert_realistic_io_dd_2ms_box5_td5.json"));
    assert!(td.contains("|T_d(t)| <= 5 N·m the certified region stays invariant"), "{td}");
    assert!(td.contains("2048 vertices, 36864 blocks, 0 fail"), "{td}");

    let c = eps_design::cert::Certificate::load(&cert).unwrap();
    assert_eq!(c.max_delay(), Some(0.002));
    let dd = c.delay_dependent.as_ref().unwrap();
    assert!((dd.h_s - 0.0022).abs() < 1e-15, "posed at 1.1 h: {}", dd.h_s);
    let b = dd.robust.as_ref().unwrap();
    let p = c.parameters("the certificate").unwrap();
    // Points inside the box (a fixed pseudo-random draw) and two opposite corners.
    let mut seed = 7u64;
    let mut uniform = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut points: Vec<Vec<f64>> =
        (0..12).map(|_| b.rel.values().map(|_| uniform()).collect()).collect();
    points.push(vec![1.0; b.rel.len()]);
    points.push(vec![-1.0; b.rel.len()]);
    for u in &points {
        let mut q = p.clone();
        for ((name, rel), x) in b.rel.iter().zip(u) {
            q = scaled(&q, name, 1.0 + rel * x);
        }
        let checks = c.recheck_at(&q).unwrap();
        let bad: Vec<_> = checks.iter().filter(|l| !l.satisfied).map(|l| &l.name).collect();
        assert!(bad.is_empty(), "at {u:?}: {bad:?}");
        assert_eq!(checks.iter().filter(|l| l.name.starts_with("(DD1) Phi_")).count(), 16);
    }

    let d = scratch("ctrl_box5");
    let text = std::fs::read_to_string(&cert).unwrap();
    refused_after_edit(
        &d,
        &text,
        "rel",
        Box::new(|v| v["delay_dependent"]["robust"]["rel"]["K_c"] = 0.3.into()),
        "field 'delay_dependent.robust.directions[4]' is not the cover's direction of K_c",
    );
    // Without the recorded cover (a file written before it was recorded), the wider box's
    // own cover is derived and the inequalities fail.
    refused_after_edit(
        &d,
        &text,
        "rel_no_cover",
        Box::new(|v| {
            v["delay_dependent"]["robust"]["rel"]["K_c"] = 0.3.into();
            v["delay_dependent"]["robust"]["directions"] = serde_json::json!([]);
        }),
        "inequality '(DD1) Phi_",
    );
    refused_after_edit(
        &d,
        &text,
        "multipliers",
        Box::new(|v| v["delay_dependent"]["robust"]["multipliers"][0] = 0.0.into()),
        "inequality '(DD",
    );
    refused_after_edit(
        &d,
        &text,
        "directions",
        Box::new(|v| v["delay_dependent"]["robust"]["directions"][0]["b"][0] = 7.0.into()),
        "field 'delay_dependent.robust.directions[0]' is not the cover's direction",
    );
}

/// A box over all 13 parameters at ±5 %, K_m, M_r and J_m with a functional per corner (eight
/// corners, the sector's W one for all as J_m moves B): `ctrl-proc check`
/// re-checks each corner's inequalities (on load) and every vertex of the 13-parameter box
/// with its corner's decisions, and plants drawn inside the box hold every inequality with
/// the corners' decisions interpolated to them. Edits that would widen or forge the claim
/// are refused, each naming its field.
#[test]
fn a_functional_per_corner_certifies_k_m_and_m_r() {
    use eps_design::lmi::robust::scaled;
    let cert = root().join("scenarios/cert_realistic_io_dd_1ms_box5_corners.json");
    let said = checked(&cert);
    assert!(said.contains("in [0, 1.000 ms]"), "{said}");
    assert!(said.contains("J_c ±5%") && !said.contains("as stated"), "{said}");
    let corners = "J_m ±5%, K_m ±5%, M_r ±5% (a functional at each of their 8 corners";
    assert!(said.contains(corners), "{said}");
    assert!(said.contains("8192 vertices, 147456 blocks, 0 fail"), "{said}");

    let c = eps_design::cert::Certificate::load(&cert).unwrap();
    let dd = c.delay_dependent.as_ref().unwrap();
    let mut rel = dd.robust.as_ref().unwrap().rel.clone();
    rel.extend(dd.corners.as_ref().unwrap().rel.clone());
    let p = c.parameters("the certificate").unwrap();
    let mut seed = 13u64;
    let mut uniform = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut points: Vec<Vec<f64>> =
        (0..8).map(|_| rel.values().map(|_| uniform()).collect()).collect();
    points.push(vec![1.0; rel.len()]);
    points.push(vec![-1.0; rel.len()]);
    for u in &points {
        let mut q = p.clone();
        for ((name, r), x) in rel.iter().zip(u) {
            q = scaled(&q, name, 1.0 + r * x);
        }
        let checks = c.recheck_at(&q).unwrap();
        let bad: Vec<_> = checks.iter().filter(|l| !l.satisfied).map(|l| &l.name).collect();
        assert!(bad.is_empty(), "at {u:?}: {bad:?}");
    }

    let d = scratch("ctrl_corners");
    let text = std::fs::read_to_string(&cert).unwrap();
    let corners = |v: &mut Value| v["delay_dependent"]["corners"]["corners"].clone();
    type Edit = Box<dyn Fn(&mut Value)>;
    let edits: [(&str, Edit, &str); 7] = [
        (
            "corner_p",
            Box::new(|v| {
                let p = &mut v["delay_dependent"]["corners"]["corners"][1]["P"][0][0];
                *p = (-p.as_f64().unwrap()).into();
            }),
            "at the corner K_m +5%, M_r -5%, J_m -5% for its recorded matrices",
        ),
        (
            "corner_params",
            Box::new(|v| {
                v["delay_dependent"]["corners"]["corners"][0]["params"]["K_m"] = 100.0.into()
            }),
            "field 'delay_dependent.corners.corners[0].params' is not the corner K_m -5%, M_r -5%, J_m -5%",
        ),
        (
            "corner_rel",
            Box::new(|v| v["delay_dependent"]["corners"]["rel"]["K_m"] = 0.1.into()),
            "field 'delay_dependent.corners.corners[0].params' is not the corner K_m -10%, M_r -5%, J_m -5%",
        ),
        (
            "three_corners",
            Box::new(move |v| {
                let mut c = corners(v);
                c.as_array_mut().unwrap().pop();
                v["delay_dependent"]["corners"]["corners"] = c;
            }),
            "field 'delay_dependent.corners.corners' holds 7 corners; 3 parameters have 8",
        ),
        (
            "w_per_corner",
            Box::new(|v| {
                let w = &mut v["delay_dependent"]["corners"]["corners"][1]["sector"]["W"];
                *w = (w.as_f64().unwrap() * 0.999).into();
            }),
            "field 'delay_dependent.corners.corners[1].sector.W' differs from corner 0's",
        ),
        (
            "not_interpolated",
            Box::new(|v| {
                // Far below what the inequalities' margins or the recorded checks would see.
                let rows = v["delay_dependent"]["P"].as_array().unwrap().clone();
                let big = rows
                    .iter()
                    .flat_map(|r| r.as_array().unwrap())
                    .fold(0.0, |m: f64, x| m.max(x.as_f64().unwrap().abs()));
                let p = &mut v["delay_dependent"]["P"][0][0];
                *p = (p.as_f64().unwrap() + 1e-8 * big).into();
            }),
            "are not the corners' interpolated at the stated parameters",
        ),
        (
            "in_the_cover_too",
            Box::new(|v| v["delay_dependent"]["robust"]["rel"]["K_m"] = 0.05.into()),
            "field 'delay_dependent.robust.rel.K_m': a corner parameter is not also in the cover",
        ),
    ];
    for (field, edit, needle) in edits {
        refused_after_edit(&d, &text, field, edit, needle);
    }
}

/// The currents `ctrl-proc simulate` commands with `cert`, a 2 N·m 0.5 Hz drive for 2 s,
/// and `faults`.
fn commanded(d: &Path, cert: &Path, faults: &[&str], name: &str) -> Vec<(f64, f64)> {
    let out = d.join(format!("{name}.csv"));
    let mut args = vec!["simulate", "--preset", "realistic", "--cert", cert.to_str().unwrap()];
    args.extend(["--td", "sine:2:0.5", "--duration", "2", "--out", out.to_str().unwrap()]);
    for f in faults {
        args.extend(["--fault", f]);
    }
    let o = run("ctrl-proc", &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut r = csv::Reader::from_path(&out).unwrap();
    let at = |h: &csv::StringRecord, n: &str| h.iter().position(|c| c == n).unwrap();
    let h = r.headers().unwrap().clone();
    let (t, i) = (at(&h, "t"), at(&h, "I_m"));
    r.records()
        .map(|row| row.unwrap())
        .map(|row| (row[t].parse().unwrap(), row[i].parse().unwrap()))
        .collect()
}

/// The law on measured signals (`synth --output-feedback`): re-checked from its matrices, it
/// reads only what an EPS measures (its F is zero on omega_c, v_r, beta and gamma), a
/// stated K its Y does not follow is refused, and a fault on the torque sensor reaches its
/// command, by k_b times the offset at the fault's first sample, where the full-state law's
/// commands stay bit-identical.
#[test]
fn a_law_on_measured_signals_is_certified_and_sensor_faults_reach_it() {
    use plant_proc::model::eps::{BETA, GAMMA, OMEGA_C, V_R};
    let cert = root().join("scenarios/cert_realistic_io_dd_measured.json");
    let said = checked(&cert);
    assert!(said.contains("in [0, 1.500 ms]"), "{said}");
    assert!(said.contains("law on measured signals: u = k_b T_sen - K y"), "{said}");
    let c = eps_design::cert::Certificate::load(&cert).unwrap();
    let k = c.output_feedback().expect("a law on measured signals");
    for f in &c.F {
        for s in [OMEGA_C, V_R, BETA, GAMMA] {
            assert_eq!(f[s], 0.0, "state {s}: {:?}", c.F);
        }
    }
    let d = scratch("ctrl_measured");
    let text = std::fs::read_to_string(&cert).unwrap();
    let other = k[0] + 10.0;
    refused_after_edit(
        &d,
        &text,
        "K",
        Box::new(move |v| v["delay_dependent"]["output_feedback"]["K"][0] = other.into()),
        "field 'Y[0]' is not (K C_y) X",
    );

    let fault = ["offset:T_sen:0.5@1+0.5"];
    let (clean, faulty) = (commanded(&d, &cert, &[], "clean"), commanded(&d, &cert, &fault, "f"));
    let first =
        clean.iter().zip(&faulty).position(|(a, b)| a.1 != b.1).expect("the fault reaches it");
    assert!((clean[first].0 - 1.0).abs() < 1e-9, "first change at t = {}", clean[first].0);
    let step = faulty[first].1 - clean[first].1;
    let expected = (c.kb - k[1]) * 0.5;
    assert!((step - expected).abs() < 1e-9 * expected.abs(), "{step} vs {expected}");

    let full = root().join("scenarios/cert_realistic_io_dd_2ms_polytope.json");
    let (a, b) = (commanded(&d, &full, &[], "full"), commanded(&d, &full, &fault, "full_f"));
    assert_eq!(a, b, "the full-state law reads T_sen = C x of the state");

    // A correction the user gives (here a motor-speed damping) is analysed as given.
    let given = d.join("damped.json");
    let args = |gain: &'static str, out: &Path| -> Vec<String> {
        let flags = "synth --preset realistic --method delay-dependent --h 0.001 --fast \
                     --boost 1 --saturation sector --lambda 0.1 --output-feedback --measured-gain";
        let mut a: Vec<String> = flags.split_whitespace().map(String::from).collect();
        a.extend([gain.into(), "--out".into(), out.to_str().unwrap().into()]);
        a
    };
    let run_args =
        |a: Vec<String>| run("ctrl-proc", &a.iter().map(String::as_str).collect::<Vec<_>>());
    let o = run_args(args("0,0,0,0.05", &given));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("certified: the correction given"), "{}", stderr(&o));
    assert_eq!(
        eps_design::cert::Certificate::load(&given).unwrap().output_feedback(),
        Some([0.0, 0.0, 0.0, 0.05])
    );
    checked(&given);
    let o = run_args(args("0,0,x,0", &d.join("bad.json")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--measured-gain: expected four comma-separated numbers"),
        "{}",
        stderr(&o)
    );
    assert!(!d.join("bad.json").exists());
}

/// `eps-design/exact/exact_check.py` on each of `certs` (or its `--self-test`), each in its own
/// process: (exit code, stdout and stderr).
fn exact_check(certs: &[std::path::PathBuf]) -> Vec<(Option<i32>, String)> {
    let python = root().join("target/py-venv/bin/python");
    let script = root().join("eps-design/exact/exact_check.py");
    let children: Vec<_> = certs
        .iter()
        .map(|c| {
            std::process::Command::new(&python)
                .arg(&script)
                .arg(c)
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("run .ci/setup: it makes target/py-venv")
        })
        .collect();
    children
        .into_iter()
        .map(|child| {
            let o = child.wait_with_output().unwrap();
            let said = String::from_utf8_lossy(&o.stdout).into_owned();
            (o.status.code(), said + &String::from_utf8_lossy(&o.stderr))
        })
        .collect()
}

/// Every shipped delay-dependent certificate holds every inequality in exact rational
/// arithmetic, rebuilt from its recorded matrices (the box's over the cover it records) by a
/// second implementation (Python, no floating point in the verdict), each strict one with a
/// relative margin of at least 1e-12 confirmed exactly (its definiteness from the signs of
/// the characteristic polynomial's coefficients, held to the leading minors by its
/// self-test), and every matrix it poses has the
/// extreme eigenvalues the rig recorded for it (the two implementations pose the same
/// inequalities). The same check refuses an edited file
/// whose (DD9) is short by 2^-40 (the kind of shortfall a tolerance on semidefinite
/// inequalities once let pass) and a box file without its cover.
#[test]
fn the_shipped_certificates_hold_in_exact_arithmetic() {
    let names = [
        "dd_2ms",
        "dd_2ms_polytope",
        "dd_2ms_td5",
        "dd_measured",
        "dd_2ms_box5",
        "dd_4ms_static",
        "dd_2ms_box5_td5",
        "dd_1ms_box5_corners",
    ];
    let certs: Vec<_> = names
        .iter()
        .map(|n| root().join(format!("scenarios/cert_realistic_io_{n}.json")))
        .collect();
    let d = scratch("exact_check");
    let text = std::fs::read_to_string(&certs[2]).unwrap();
    let mut v = v_of(&text);
    let a = v["delay_dependent"]["disturbance"]["alpha"].as_f64().unwrap()
        * v["delay_dependent"]["h_s"].as_f64().unwrap();
    let mu = a + 2f64.powi(-40);
    v["delay_dependent"]["disturbance"]["mu"] = mu.into();
    // Its recorded check edited to match, so that what fails is the inequality itself.
    for l in v["lmis"].as_array_mut().unwrap() {
        if l["name"].as_str().unwrap().starts_with("(DD9)") {
            l["max_eig"] = (a - mu).into();
            l["min_eig"] = (a - mu).into();
        }
    }
    let short = d.join("short_dd9.json");
    std::fs::write(&short, v.to_string()).unwrap();
    let mut v = v_of(&std::fs::read_to_string(&certs[4]).unwrap());
    v["delay_dependent"]["robust"]["directions"] = serde_json::json!([]);
    let boxed = d.join("box_without_directions.json");
    std::fs::write(&boxed, v.to_string()).unwrap();
    let mut all = certs.clone();
    all.extend([short, boxed]);
    let said = exact_check(&all);
    for (name, (code, out)) in names.iter().zip(&said) {
        assert_eq!(*code, Some(0), "{name}: {out}");
        let last = out.lines().last().unwrap_or("");
        assert!(last.contains("every inequality holds in exact arithmetic"), "{name}: {out}");
        let margin: f64 = last.rsplit(' ').next().unwrap().parse().unwrap();
        assert!(margin >= 1e-12, "{name}: {last}");
        assert!(!out.contains("FAILS"), "{name}: {out}");
        // It checked the rig's matrices, not matrices of its own.
        assert!(
            out.contains("matrices posed here have the extreme eigenvalues the rig recorded"),
            "{name}: {out}"
        );
    }
    let (code, out) = &said[names.len()];
    assert_eq!(*code, Some(1), "{out}");
    assert!(out.contains("(DD9) alpha - mu >= 0: FAILS exactly"), "{out}");
    let (code, out) = &said[names.len() + 1];
    assert_eq!(*code, Some(2), "{out}");
    assert!(out.contains("without its cover's directions: not covered"), "{out}");
    // Its two tests of definiteness (the characteristic polynomial's signs, which decided the
    // files above, and the leading minors) agree on matrices of known definiteness.
    let said = exact_check(&["--self-test".into()]);
    let (code, out) = &said[0];
    assert_eq!(*code, Some(0), "{out}");
    assert!(out.contains("15 matrices of known definiteness decided right by both"), "{out}");
}

/// The route of the realistic preset (polytope, io, sector, any rate, the LMIs at 1.1 h) over
/// the box of K_m and M_r at ±`rel_corner` and the other 11 at ±`rel_others`.
fn km_mr_route(
    rel_corner: f64,
    rel_others: f64,
    boost: f64,
    h: f64,
    lambda: f64,
) -> (Params, eps_design::lmi::delay_dependent::DelayDependent) {
    use eps_design::lmi::delay_dependent::{DelayDependent, Rcc};
    use eps_design::lmi::robust::{ParamBox, Robust};
    let p = Params::preset(Preset::Realistic);
    let friction = eps_design::fuzzy::Friction::Polytope;
    let kb = ctrl_proc::law::Boost::gain_for_ratio(&p, boost);
    let base = Design::with_friction(&p, DesignPlacement::Io, Some(80.0), kb, friction);
    let mut param_box = ParamBox::uniform(rel_others, 1.1);
    param_box.rel.insert("K_m".into(), rel_corner);
    param_box.rel.insert("M_r".into(), rel_corner);
    let robust = Some(Robust::new(&p, &base, param_box));
    let route = DelayDependent {
        base,
        h: 1.1 * h,
        eps: None,
        lambda,
        saturation: Saturation::Sector,
        rcc: Rcc::Zero,
        disturbance: None,
        robust,
        output: None,
        statics: None,
    };
    (p, route)
}

/// K_m and M_r, which one quadratic form over the box cannot follow (the motor-rack mode at
/// 749 Hz, damping ratio 1.3 %, moves with them): at ±5 % (the other 11 as stated; boost 1,
/// h 1 ms, λ 0.1) the solver finds no single functional (inequalities fail when recomputed)
/// and finds a functional per corner, keeping the bare boost (|F| < 0.01). Minutes of solves
/// in release, so not in the default run:
/// `cargo test --release --test ctrl_design -- --ignored a_functional_per_corner`.
#[test]
#[ignore = "minutes of solves in release; run with --release -- --ignored"]
fn a_functional_per_corner_of_k_m_and_m_r_holds_where_one_does_not() {
    use ctrl_proc::lmi::synth::{synthesize_corners, synthesize_dd};
    use eps_design::lmi::corners::Corners;
    let (p, route) = km_mr_route(0.05, 0.0, 1.0, 0.001, 0.1);
    let one = synthesize_dd(route.clone());
    assert!(one.checks.iter().any(|l| !l.satisfied), "one functional over K_m, M_r ±5 %");
    let (nominal, corners) = Corners::split(&p, &route, &["K_m", "M_r"]).unwrap().unwrap();
    let s = synthesize_corners(&nominal, corners);
    assert!(s.success(), "a functional per corner, K_m, M_r ±5 %");
    let f = s.nominal.decision.mean_correction().unwrap().norm();
    assert!(f < 0.01, "the correction {f}");
}
