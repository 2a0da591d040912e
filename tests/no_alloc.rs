//! The plant's real-time path allocates nothing: a counting global allocator watches 1000
//! control periods, with delay, noise and road disturbance on.

use plant_proc::discrete::{DelayProfile, Plant, PlantConfig};
use plant_proc::signals::{DisturbanceSwitch, DriverTorque};
use plant_proc::{Params, Preset};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn plant_step_allocates_nothing() {
    let p = Params::preset(Preset::Realistic);
    let mut cfg = PlantConfig::new(&p);
    cfg.delay = DelayProfile::Sine { max: 3e-5, freq: 2.0 };
    cfg.disturbances = DisturbanceSwitch { noise: true, road: true };
    let mut plant =
        Plant::new(&p, &cfg, DriverTorque::Chirp { amp: 2.0, f0: 0.5, f1: 4.0, t_end: 1.0 })
            .unwrap();
    plant.step(1.0);
    let before = ALLOCS.load(Ordering::Relaxed);
    let mut acc = 0.0;
    for k in 0..1000 {
        plant.step(if k % 2 == 0 { 3.0 } else { -3.0 });
        acc += plant.sample().t_sen;
    }
    let after = ALLOCS.load(Ordering::Relaxed);
    assert!(acc.is_finite());
    assert_eq!(after - before, 0, "the plant step allocated {} times", after - before);
}
