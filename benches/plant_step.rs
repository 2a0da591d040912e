//! Cost of the plant's real-time path: one 1 ms control period, and 10 s
//! of simulated time at 1 kHz. The baseline in the same run is one evaluation of the
//! right-hand side; a period at the default 50 µs sub-step makes 80 of them.
//!
//! The EPS as an FMU (`plant-proc export-fmu`) against the same plant natively, both through
//! the plant interface the plant process drives: `period_1ms_system_native` and
//! `period_1ms_system_eps_fmu` (docs/performance.md, "The EPS as an FMU").
//!
//! cargo bench --bench plant_step

use criterion::{criterion_group, criterion_main, Criterion};
use plant_proc::discrete::{Plant, PlantConfig};
use plant_proc::model::{lagged, EpsModel, Inputs, State};
use plant_proc::signals::{DisturbanceSwitch, DriverTorque};
use plant_proc::system::{Eps, PlantSystem};
use plant_proc::{Params, Preset};
use rig_vocab::DelayProfile;
use std::hint::black_box;

fn plant(delay: DelayProfile, noise: bool) -> Plant {
    let p = Params::preset(Preset::Realistic);
    let mut cfg = PlantConfig::new(&p);
    cfg.delay = delay;
    cfg.disturbances = DisturbanceSwitch { noise, road: noise };
    Plant::new(&p, &cfg, DriverTorque::Sine { amp: 2.0, freq: 2.0 }).unwrap()
}

/// The realistic EPS at 1 kHz as a plant system, natively and as the exported FMU (written
/// into target/bench-fmu/).
fn native_and_fmu() -> (Eps, plant_fmu::FmuPlant) {
    let p = Params::preset(Preset::Realistic);
    let native = Eps::new(plant(DelayProfile::Constant(p.tau), false), &p);
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-fmu");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("eps.fmu");
    let exe = std::env::current_exe().unwrap();
    let lib = plant_proc::export::library_beside(&exe).unwrap();
    plant_proc::export::write_eps_fmu(&file, &lib, true).unwrap();
    let mapping = plant_fmu::FmuMapping {
        inputs: vec!["I_m".into()],
        outputs: rig_vocab::state::EPS_OUTPUTS.iter().map(|(n, _)| n.to_string()).collect(),
        set: vec![("J_c".into(), p.J_c), ("delta_f_rack".into(), p.delta_f_rack)],
    };
    let fmu = plant_fmu::FmuPlant::load(&file, &mapping, 1e-3).unwrap();
    (native, fmu)
}

fn benches(c: &mut Criterion) {
    let p = Params::preset(Preset::Realistic);
    let m = EpsModel::new(&p);
    let x = State::from([0.01, 0.2, 0.16, 3.3, 7e-5, 1.4e-3, 1e-3, 1e-2]);
    let inp = Inputs { i_m: 5.0, t_d: 1.0, f_road: 0.0 };
    c.bench_function("rhs_eval (baseline)", |b| {
        b.iter(|| m.rhs(black_box(&x), black_box(&lagged(&x)), black_box(&inp)))
    });
    let mut pl = plant(DelayProfile::Constant(0.0), false);
    c.bench_function("period_1ms", |b| b.iter(|| pl.step(black_box(5.0))));
    let mut pl = plant(DelayProfile::Sine { max: 2e-5, freq: 1.0 }, true);
    c.bench_function("period_1ms_delay_noise_road", |b| b.iter(|| pl.step(black_box(5.0))));
    // A period as the plant process takes it: step with the command held, then read the
    // outputs it publishes.
    let (mut native, mut fmu) = native_and_fmu();
    let mut y = [0.0; rig_vocab::state::EPS_OUTPUTS.len()];
    c.bench_function("period_1ms_system_native", |b| {
        b.iter(|| {
            native.step(black_box(&[5.0])).unwrap();
            native.read(&mut y);
            black_box(y[0])
        })
    });
    c.bench_function("period_1ms_system_eps_fmu", |b| {
        b.iter(|| {
            fmu.step(black_box(&[5.0])).unwrap();
            fmu.read(&mut y);
            black_box(y[0])
        })
    });
    let mut g = c.benchmark_group("simulate");
    g.sample_size(20);
    g.bench_function("10s_at_1kHz", |b| {
        b.iter(|| {
            let mut pl = plant(DelayProfile::Constant(0.0), false);
            for _ in 0..10_000 {
                pl.step(5.0);
            }
            black_box(pl.sample())
        })
    });
    g.finish();
}

criterion_group!(plant_benches, benches);
criterion_main!(plant_benches);
