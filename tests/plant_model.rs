//! Verification of the plant model and its integrator.

use nalgebra::SVector;
use plant_proc::discrete::history::Knot;
use plant_proc::discrete::{History, Plant, PlantConfig};
use plant_proc::model::eps::{LAG_THETA_C, LAG_THETA_M, LAG_X_R, THETA_C, THETA_M, X_R};
use plant_proc::model::{lagged, linearize, operating_point, EpsModel, Inputs, Lagged, State};
use plant_proc::offline;
use plant_proc::signals::{CommandInput, DriverTorque};
use plant_proc::{Params, Preset};
use rig_vocab::DelayProfile;

/// Typical magnitudes of the states in a 2 N·m steering manoeuvre, to compare states of
/// different units on one scale.
const SCALE: [f64; 8] = [0.05, 0.5, 0.8, 8.0, 3e-4, 3e-3, 2e-3, 2e-2];

fn trajectory(p: &Params, cfg: &PlantConfig, td: &str, u: &str, duration: f64) -> Vec<State> {
    let mut plant = Plant::new(p, cfg, DriverTorque::parse(td, duration).unwrap()).unwrap();
    let u = CommandInput::parse(u).unwrap();
    let mut xs = Vec::new();
    offline::run(&mut plant, &u, offline::periods(duration, cfg.dt).unwrap(), |s, _| xs.push(s.x));
    xs
}

fn max_scaled_diff(a: &[State], b: &[State]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| (0..8).map(move |i| ((x[i] - y[i]) / SCALE[i]).abs()))
        .fold(0.0, f64::max)
}

/// Halving the integrator step changes the trajectory by less than 1e-6 of the typical state
/// magnitude without delay and 1e-5 with one (an estimate of the global error of the
/// default 50 µs step).
#[test]
fn halving_the_step_changes_little() {
    // Delays on the stiff motor-rack coupling destabilise the plant within tens of µs
    // (docs/model.md), so the multi-step delay runs with a soft coupling (K_m = 1 N·m/rad).
    let cases = [
        (Preset::Paper, 125.0, DelayProfile::Constant(0.0)),
        (Preset::Realistic, 125.0, DelayProfile::Constant(0.0)),
        (Preset::Realistic, 125.0, DelayProfile::Sine { max: 20e-6, freq: 3.0 }),
        (Preset::Realistic, 1.0, DelayProfile::Sine { max: 2e-3, freq: 3.0 }),
    ];
    for (preset, k_m, delay) in cases {
        let mut p = Params::preset(preset);
        p.K_m = k_m;
        let mut cfg = PlantConfig::new(&p);
        cfg.delay = delay;
        cfg.max_substep = 50e-6;
        let coarse = trajectory(&p, &cfg, "sine:2:2", "5", 2.0);
        cfg.max_substep = 25e-6;
        let fine = trajectory(&p, &cfg, "sine:2:2", "5", 2.0);
        let d = max_scaled_diff(&coarse, &fine);
        eprintln!("{preset:?} K_m={k_m} {delay:?}: halving changed the trajectory by {d:.2e}");
        // With a delay the error also carries the history interpolation (cubic Hermite) and
        // the sharper sensitivity of the delayed stiff coupling.
        let tol = if delay.max() > 0.0 { 1e-5 } else { 1e-6 };
        assert!(d < tol, "{preset:?} {delay:?}: step halving changed the trajectory by {d:e}");
        let motion = coarse.iter().map(|x| (x[1] / SCALE[1]).abs()).fold(0.0, f64::max);
        assert!(motion > 0.05, "the manoeuvre must actually move the column ({motion})");
    }
}

/// The analytic A1, A2, B1, B2, C equal central finite differences of the nonlinear model.
#[test]
fn linearisation_equals_finite_difference_jacobian() {
    for preset in [Preset::Paper, Preset::Realistic] {
        let p = Params::preset(preset);
        let m = EpsModel::new(&p);
        for omega_c in [0.0, 0.004, -0.3, 2.0] {
            let lin = linearize(&p, omega_c);
            let x0 = operating_point(&p, omega_c);
            let lag0 = lagged(&x0);
            let inp = Inputs::default();
            let f = |x: &State, lag: &Lagged, inp: &Inputs| m.rhs(x, lag, inp);
            let check = |name: &str, col: usize, fd: SVector<f64, 8>, exact: SVector<f64, 8>| {
                for r in 0..8 {
                    let tol = 1e-6 * exact[r].abs().max(1.0);
                    assert!(
                        (fd[r] - exact[r]).abs() <= tol,
                        "{preset:?} omega_c={omega_c}: {name}[{r},{col}] analytic {} fd {}",
                        exact[r],
                        fd[r]
                    );
                }
            };
            for j in 0..8 {
                let h = 1e-7 * SCALE[j];
                let mut xp = x0;
                let mut xm = x0;
                xp[j] += h;
                xm[j] -= h;
                let fd = (f(&xp, &lag0, &inp) - f(&xm, &lag0, &inp)) / (2.0 * h);
                check("A1", j, fd, lin.a1.column(j).into());
            }
            for (lj, sj) in [(LAG_THETA_C, THETA_C), (LAG_THETA_M, THETA_M), (LAG_X_R, X_R)] {
                let h = 1e-7 * SCALE[sj];
                let mut lp = lag0;
                let mut lm = lag0;
                lp[lj] += h;
                lm[lj] -= h;
                let fd = (f(&x0, &lp, &inp) - f(&x0, &lm, &inp)) / (2.0 * h);
                check("A2", sj, fd, lin.a2.column(sj).into());
                let c_fd = (m.t_sen(&lp) - m.t_sen(&lm)) / (2.0 * h);
                assert!((c_fd - lin.c[sj]).abs() <= 1e-6 * lin.c[sj].abs().max(1.0), "C[{sj}]");
            }
            let du = Inputs { i_m: 1.0, ..inp };
            check("B1", 0, f(&x0, &lag0, &du) - f(&x0, &lag0, &inp), lin.b1);
            let dt = Inputs { t_d: 1.0, ..inp };
            check("B2", 0, f(&x0, &lag0, &dt) - f(&x0, &lag0, &inp), lin.b2);
            // A2 holds nothing but the delayed coupling: every other column is zero.
            for j in [0, 1, 3, 5, 6, 7] {
                assert!(lin.a2.column(j).iter().all(|&v| v == 0.0));
            }
        }
    }
}

/// With u = 0 and T_d = 0 the free response from a perturbed state decays.
#[test]
fn free_response_decays() {
    for (preset, duration) in [(Preset::Realistic, 5.0), (Preset::Paper, 25.0)] {
        let p = Params::preset(preset);
        let mut cfg = PlantConfig::new(&p);
        cfg.x0 = State::from([0.05, 0.5, 0.8, 8.0, 3e-4, 3e-3, 2e-3, 2e-2]);
        let xs = trajectory(&p, &cfg, "step:0", "ZERO", duration);
        let norm = |x: &State| (0..8).map(|i| (x[i] / SCALE[i]).powi(2)).sum::<f64>().sqrt();
        let n0 = norm(&xs[0]);
        let n = xs.len();
        let late = xs[n * 9 / 10..].iter().map(norm).fold(0.0, f64::max);
        let mid = xs[n / 2..n / 2 + n / 10].iter().map(norm).fold(0.0, f64::max);
        assert!(late < 0.02 * n0, "{preset:?}: late norm {late} vs initial {n0}");
        assert!(late < mid, "{preset:?}: the norm must keep decaying ({mid} -> {late})");
    }
}

/// The delay line returns sin(t - tau(t)) for a stored sin(t), for delays shorter and longer
/// than one step, within the O(h⁴) error bound of cubic Hermite interpolation.
#[test]
fn delay_line_reproduces_analytic_delay() {
    let h = 50e-6;
    let w = 2.0 * std::f64::consts::PI * 20.0; // 20 Hz
    let sig = |t: f64| if t <= 0.0 { 0.0 } else { (w * t).sin() };
    let dsig = |t: f64| if t <= 0.0 { 0.0 } else { w * (w * t).cos() };
    let knot = |t: f64| Knot { pos: Lagged::repeat(sig(t)), rate: Lagged::repeat(dsig(t)) };
    let profile = DelayProfile::Sine { max: 3e-3, freq: 1.5 };
    let mut hist = History::new(profile.max() / h, h, Lagged::zeros());
    let mut worst: f64 = 0.0;
    for k in 1..40_000u64 {
        hist.push(k, knot(k as f64 * h));
        for c in [0.0, 0.5, 1.0] {
            let pos = k as f64 + c;
            let t = pos * h;
            let stage = knot(t);
            let tau = profile.at(t);
            let got = hist.at(pos - tau / h, pos, &stage)[0];
            worst = worst.max((got - sig(t - tau)).abs());
        }
    }
    // Cubic Hermite error bound: h⁴/384 · max|f''''| = h⁴ w⁴ / 384.
    let bound = h.powi(4) * w.powi(4) / 384.0;
    assert!(worst <= bound * 1.01, "worst error {worst:e} above bound {bound:e}");
    assert!(worst > 0.0);
}

/// End to end through the plant: with the motor decoupled (K_m = 0) the delay acts on the
/// sensor alone, so the delayed run's T_sen is the undelayed run's T_sen at t - tau(t).
#[test]
fn plant_sensor_output_is_the_delayed_torsion_torque() {
    let mut p = Params::preset(Preset::Realistic);
    p.K_m = 0.0;
    let mut cfg = PlantConfig::new(&p);
    cfg.dt = 1e-4;
    let run = |cfg: &PlantConfig| {
        let mut plant = Plant::new(&p, cfg, DriverTorque::parse("sine:2:2", 1.0).unwrap()).unwrap();
        let mut out = Vec::new();
        offline::run(&mut plant, &CommandInput::Zero, 10_000, |s, _| {
            out.push((s.t, s.t_sen, s.tau))
        });
        out
    };
    let plain = run(&cfg);
    cfg.delay = DelayProfile::Sine { max: 5e-3, freq: 2.0 };
    let delayed = run(&cfg);
    let peak = plain.iter().map(|r| r.1.abs()).fold(0.0, f64::max);
    let mut worst: f64 = 0.0;
    for &(t, t_sen, tau) in &delayed[100..] {
        let s = (t - tau) / cfg.dt;
        let i = s.floor() as usize;
        let w = s - i as f64;
        let next = plain[(i + 1).min(plain.len() - 1)].1;
        let expect = plain[i].1 * (1.0 - w) + next * w;
        worst = worst.max((t_sen - expect).abs());
    }
    assert!(peak > 0.1, "the manoeuvre must load the torsion bar ({peak})");
    assert!(worst < 1e-4 * peak, "delayed T_sen differs by {worst:e} (peak {peak})");
}

fn max_real_part(p: &Params, omega_c: f64) -> f64 {
    let l = linearize(p, omega_c);
    (l.a1 + l.a2).complex_eigenvalues().iter().map(|e| e.re).fold(f64::NEG_INFINITY, f64::max)
}

/// Why `delta_f_rack` exists: with the printed delta_f = theta_c / G_sc and J_c = 0.04 the
/// column-rack-tyre loop flutters (a circulatory coupling); with the wheels following the rack
/// it does not. Both presets are stable as shipped, in motion (friction slope ~0) and at rest.
#[test]
fn steer_angle_source_decides_flutter_of_the_light_column() {
    let mut flutter = Params::preset(Preset::Realistic);
    flutter.delta_f_rack = 0.0;
    assert!(max_real_part(&flutter, 1.0) > 1.0, "{}", max_real_part(&flutter, 1.0));
    for preset in [Preset::Paper, Preset::Realistic] {
        let p = Params::preset(preset);
        for w in [0.0, 1.0, 5.0] {
            let re = max_real_part(&p, w);
            assert!(re < -0.05, "{preset:?} at omega_c = {w}: max real part {re}");
        }
    }
}

/// The plant as a system, the controller design and the analysis know nothing of processes,
/// flags or shared memory: neither iceoryx2 nor clap is in their dependency trees.
#[test]
fn the_model_design_and_analysis_crates_link_no_process_or_flag_crate() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    for krate in ["plant-model", "plant-fmu", "eps-design", "rig-analysis"] {
        let o = std::process::Command::new(&cargo)
            .args(["tree", "--offline", "-e", "normal", "--prefix", "none", "-p", krate])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let tree = String::from_utf8_lossy(&o.stdout);
        assert!(tree.contains("nalgebra"), "{krate}: {tree}");
        for banned in ["iceoryx2", "clap", "plant-proc", "shm-schema"] {
            let hit = tree.lines().find(|l| l.split_whitespace().next() == Some(banned));
            assert!(hit.is_none(), "{krate} links {banned}: {hit:?}");
        }
    }
}
