//! The real-time paths allocate nothing: a counting global allocator watches 1000 plant
//! periods (delay, noise and road disturbance on; the model and the plant interface over it) and 1000 updates of each control law.

use plant_proc::discrete::{Plant, PlantConfig};
use plant_proc::signals::{DisturbanceSwitch, DriverTorque};
use plant_proc::system::{Eps, PlantSystem};
use plant_proc::{Params, Preset};
use rig_vocab::DelayProfile;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// Allocations made by this thread: the test harness's own threads (output capture, the
    /// slow-test timer) allocate too, and on a loaded machine they did so inside the window.
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

/// Allocations of the calling thread so far.
fn allocs() -> usize {
    ALLOCS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        // try_with: no count (rather than a panic) while the thread's locals are torn down.
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// One test; the counts are per thread, so nothing else running can add to them.
#[test]
fn real_time_paths_allocate_nothing() {
    plant_step_allocates_nothing();
    control_laws_allocate_nothing();
}

fn plant_step_allocates_nothing() {
    let p = Params::preset(Preset::Realistic);
    let mut cfg = PlantConfig::new(&p);
    cfg.delay = DelayProfile::Sine { max: 3e-5, freq: 2.0 };
    cfg.disturbances = DisturbanceSwitch { noise: true, road: true };
    let mut plant =
        Plant::new(&p, &cfg, DriverTorque::Chirp { amp: 2.0, f0: 0.5, f1: 4.0, t_end: 1.0 })
            .unwrap();
    plant.step(1.0);
    // The process's period drives the plant through the plant interface, reads its outputs
    // and passes them through the measurement path and the faults, with the buffers it makes
    // before the loop.
    let mut sys = Eps::new(plant.clone(), &p);
    let mut y = vec![0.0; sys.outputs().len()];
    let faults = ["noise:T_sen:0.1@0".parse().unwrap(), "stuck:omega_m@0.2".parse().unwrap()];
    let d = DelayProfile::Constant(2.5e-3);
    let mut inj = plant_proc::inject::Injector::new(1e-3, 5e-3, d, d, &faults, 1).unwrap();
    let before = allocs();
    let mut acc = 0.0;
    for k in 0..1000 {
        let u = if k % 2 == 0 { 3.0 } else { -3.0 };
        plant.step(u);
        acc += plant.sample().t_sen;
        let sent = plant_proc::inject::Command { u: [u, 0.0, 0.0, 0.0], seq: k, rtt: 0 };
        let applied = inj.command_path(k, sys.time(), sent);
        sys.step(&applied.u[..1]).unwrap();
        sys.read(&mut y);
        acc += inj.observe(k, sys.time(), &y).y[8];
    }
    let after = allocs();
    assert!(acc.is_finite());
    assert_eq!(after - before, 0, "the plant step allocated {} times", after - before);
}

fn control_laws_allocate_nothing() {
    use ctrl_proc::law::{Boost, ControlLaw, Measurement, Pdc, Pid, PidGains};
    use eps_design::fuzzy::{FuzzyModel, Membership};
    use nalgebra::SMatrix;
    let p = Params::preset(Preset::Realistic);
    let f = SMatrix::<f64, 1, 8>::from_row_slice(&[1.0, 0.1, 2.0, 0.01, 300.0, 1.0, 5.0, 0.5]);
    let mut pdc = Pdc::new([f, f * 0.5], FuzzyModel::new(&p), Membership::Sector, 80.0);
    let mut lsq = Pdc::new([f, f * 0.5], FuzzyModel::new(&p), Membership::Lsq, 80.0);
    let mut pid = Pid::new(&p, Boost::default(), PidGains::default(), 80.0);
    let mut x = plant_proc::model::State::zeros();
    let before = allocs();
    let mut acc = 0.0;
    for k in 0..1000 {
        x[1] = (k as f64 * 0.01).sin();
        let m = Measurement { t: k as f64 * 1e-3, x, t_sen: x[1], v: 13.9 };
        acc += pdc.update(&m, 1e-3) + lsq.update(&m, 1e-3) + pid.update(&m, 1e-3);
    }
    let after = allocs();
    assert!(acc.is_finite());
    assert_eq!(after - before, 0, "the control laws allocated {} times", after - before);
}
