//! Cost of the control laws per step and of the LMI synthesis.
//! Baseline in the same run: one 1×8 by 8×1 product, the arithmetic core of a PDC rule; for
//! the delay-dependent route's one design point (one lambda, the frontier's), Theorem 2's
//! synthesis of the same preset and placement, and the same point with the reciprocally
//! convex slack.
//!
//! cargo bench --bench control

use criterion::{criterion_group, criterion_main, Criterion};
use ctrl_proc::law::{Boost, ControlLaw, Measurement, Pdc, Pid, PidGains};
use ctrl_proc::lmi::synth::{synthesize, synthesize_dd};
use ctrl_proc::sim::frontier::LAMBDA;
use eps_design::fuzzy::{FuzzyModel, Membership};
use eps_design::lmi::delay_dependent::{DelayDependent, Rcc, Saturation};
use eps_design::lmi::design::{Design, DesignPlacement};
use nalgebra::SMatrix;
use plant_proc::model::State;
use plant_proc::{Params, Preset};
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let p = Params::preset(Preset::Realistic);
    let f = SMatrix::<f64, 1, 8>::from_row_slice(&[
        -9.3, 0.16, -19.7, -0.019, 47166.0, -1.5, 83.3, 6.7,
    ]);
    let x = State::from([0.01, 0.2, 0.16, 3.3, 7e-5, 1.4e-3, 1e-3, 1e-2]);
    let m = Measurement { t: 0.0, x, t_sen: 0.5, v: 13.9 };
    c.bench_function("dot_1x8 (baseline)", |b| b.iter(|| (black_box(&f) * black_box(&x))[0]));
    let mut pdc = Pdc::new([f, f * 0.9], FuzzyModel::new(&p), Membership::Sector, 80.0);
    c.bench_function("pdc_update_sector", |b| b.iter(|| pdc.update(black_box(&m), 1e-3)));
    let mut lsq = Pdc::new([f, f * 0.9], FuzzyModel::new(&p), Membership::Lsq, 80.0);
    c.bench_function("pdc_update_lsq", |b| b.iter(|| lsq.update(black_box(&m), 1e-3)));
    let mut pid = Pid::new(&p, Boost::default(), PidGains::default(), 80.0);
    c.bench_function("pid_update", |b| b.iter(|| pid.update(black_box(&m), 1e-3)));
    let mut g = c.benchmark_group("synthesis");
    g.sample_size(10);
    for (name, preset) in [("realistic_io", Preset::Realistic), ("paper_io", Preset::Paper)] {
        let design = Design::new(&Params::preset(preset), DesignPlacement::Io, Some(80.0), 3.0);
        g.bench_function(name, |b| b.iter(|| black_box(synthesize(&design).success())));
    }
    // One design point of the delay-dependent route: the frontier's lambda, 2 ms fast-varying
    // with boost 1 (feasible on the realistic preset), without the reciprocally convex slack
    // (the default) and, as the baseline in the same run, with it.
    let realistic = Params::preset(Preset::Realistic);
    let kb = Boost::gain_for_ratio(&realistic, 1.0);
    let base = Design::new(&realistic, DesignPlacement::Io, Some(80.0), kb);
    for (name, rcc) in
        [("dd_realistic_io_h2ms_fast_boost1", Rcc::Zero), ("dd_same_full_rcc_slack", Rcc::Full)]
    {
        let route = DelayDependent {
            base: base.clone(),
            h: 2e-3,
            eps: None,
            lambda: LAMBDA,
            saturation: Saturation::Excluded,
            rcc,
            disturbance: None,
            robust: None,
            output: None,
            statics: None,
        };
        g.bench_function(name, |b| b.iter(|| black_box(synthesize_dd(route.clone()).success())));
    }
    g.finish();
}

criterion_group!(control_benches, benches);
criterion_main!(control_benches);
