//! A rig run against the offline model: lockstep equals the offline simulation, a real-time
//! run equals the plant driven by the currents it applied, and `monitor compare` tells builds apart.

use crate::common::rig::{
    against_offline, monitor, pdc_controller, read_csv, scenario, simulate_offline, summary,
    with_lines,
};
use crate::common::{bin, root, run, scratch, stderr};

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
    assert!(plant[0].as_str().unwrap().ends_with("plant-proc"), "{plant:?}");
    assert_eq!(plant[1..], ["run-config", "-"]);
    assert_eq!(s["schema_version"], shm_schema::SCHEMA_VERSION);
    // The plant was handed a typed configuration, and it is the one `plant-proc run`'s flags
    // make of the same run: one definition for both.
    let handed = &s["plant_config"];
    let pid = |k: &str| handed[k].as_i64().unwrap().to_string();
    let instance = s["instance"].as_str().unwrap();
    let flags = [
        "run",
        "--dry-run",
        "--instance",
        instance,
        "--preset",
        "realistic",
        "--mode",
        "lockstep",
        "--td",
        "sine:2:2",
        "--duration",
        "3",
        "--dt",
        "0.001",
    ];
    let mut flags: Vec<String> = flags.iter().map(|f| f.to_string()).collect();
    flags.extend(["--controller-pid".into(), pid("controller_pid")]);
    flags.extend(["--monitor-pid".into(), pid("monitor_pid")]);
    let flags: Vec<&str> = flags.iter().map(String::as_str).collect();
    let o = run("plant-proc", &flags);
    assert!(o.status.success(), "{}", stderr(&o));
    let made: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(&made, handed);
    assert_eq!(handed["model"]["td"], "sine:2:2");
    assert_eq!(handed["inject"]["delay_meas"], "const:0");

    let offline = d.join("offline.csv");
    let ((ha, ra), (hb, rb), mut worst) = against_offline(&out, &offline, &[], "");
    let col = |h: &[String], n: &str| h.iter().position(|x| x == n).unwrap();
    // The command applied over period k (rig: in sample k+1) is the offline u of row k.
    let (iu_a, iu_b) = (col(&ha, "I_m"), col(&hb, "I_m"));
    for k in 0..ra.len() - 1 {
        worst = worst.max((ra[k + 1][iu_a] - rb[k][iu_b]).abs());
    }
    assert!(worst <= 1e-9, "lockstep differs from offline by {worst:e}");
    let moved = ra.iter().map(|r| r[col(&ha, "T_sen")].abs()).fold(0.0, f64::max);
    assert!(moved > 1.0, "the run must steer ({moved})");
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
    let o = cmp(&dirs[0], &dirs[1], "I_m=0");
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("1001 common samples"), "{text}");
    let o = cmp(&dirs[0], &dirs[2], "I_m=1e-3");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("beyond --tol: I_m by"), "{}", stderr(&o));
    // Two run folders: their latency percentiles side by side, their histograms overlaid.
    let png = d.join("latency.png");
    let o = run("monitor", &["compare", &dirs[0], &dirs[1], "--plot", png.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("round_trip") && text.contains("p99.9") && text.contains("B / A"),
        "{text}"
    );
    assert!(std::fs::metadata(&png).is_ok_and(|m| m.len() > 1000), "no overlay plot");
    let offline = d.join("offline.csv");
    simulate_offline(&offline, "1", &[]);
    let mut args = vec!["compare".to_string(), dirs[0].clone(), offline.display().to_string()];
    for c in ["I_m", "T_sen", "theta_c", "omega_m", "x_r"] {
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
    let mut signals = rig_vocab::STATE_NAMES.to_vec();
    signals.extend(["T_sen", "I_m"]);
    for name in signals {
        let i = col(name);
        for k in 0..until {
            assert_eq!(rt[k][i].to_bits(), ls[k][i].to_bits(), "{name} at sample {k}");
        }
    }
    eprintln!("real time = lockstep over {until} of 2001 samples ({} held)", held.len());

    // The applied currents as a sample-and-hold input: u of sample k+1 is what ran over
    // [t_k, t_k+1).
    let (it, iu) = (col("t"), col("I_m"));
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
    for name in rig_vocab::STATE_NAMES.iter().chain(&["T_sen"]) {
        let (i, j) = (col(name), hr.iter().position(|x| x == name).unwrap());
        for (k, (a, b)) in rt.iter().zip(&rows).enumerate() {
            assert_eq!(a[i].to_bits(), b[j].to_bits(), "{name} at sample {k}: run vs replay");
        }
    }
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
