//! The timing layout of a real-time run, chosen from what the machine allows when the
//! scenario does not set one (docs/performance.md, "Timing").
//!
//! On two cores the rig times best with the controller alone on one CPU and the plant, at
//! SCHED_FIFO and spinning the last half of each period, on the other beside the monitor
//! (which sleeps most of the time). `layout = "auto"`, the default, takes that layout where
//! the machine allows it, and leaves everything unpinned where it would hurt: one CPU, a busy
//! machine (what runs there now would lose a core to the spinning plant; measured over 100 ms
//! before the start, as a load average would still count the rigs that just ended), another rig already holding the
//! pinned layout (one rig at a time: a lock file, released by the kernel when the monitor
//! ends, however it ends). SCHED_FIFO and mlockall are asked for only where permitted. A
//! scenario that sets any of `monitor_cpu`, `timer`, `plant.cpu`, `plant.fifo`, `plant.mlock`
//! has its own layout, which wins; `layout = "none"` leaves everything unpinned.

use rig_vocab::Mode;
use serde::{Deserialize, Serialize};
use shm_schema::os::Timer;

/// A scenario's `layout` key.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Given {
    #[default]
    Auto,
    None,
}

/// What the machine allows, as [`Facts::probe`] finds it.
#[derive(Debug, Clone, PartialEq)]
pub struct Facts {
    /// The CPUs the monitor may run on.
    pub cpus: Vec<usize>,
    /// SCHED_FIFO at 80 and mlockall are permitted (root, or RLIMIT_RTPRIO >= 80).
    pub realtime_permitted: bool,
    /// CPUs' worth of work running on the machine now (from /proc/stat over 100 ms).
    pub busy: f64,
    /// This run holds the pinned layout's lock (no other rig has it).
    pub lock_held: bool,
}

/// The layout a run takes, and why: summary.json `layout`.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Chosen {
    /// `auto`, `explicit` (the scenario's own), `none`, or `lockstep` (no clock to keep).
    pub layout: String,
    pub monitor_cpu: Option<usize>,
    pub plant_cpu: Option<usize>,
    pub controller_cpu: Option<usize>,
    pub plant_fifo: Option<i32>,
    pub plant_mlock: bool,
    /// The plant's timer, as `timer` spells it (null: the scenario's or the default).
    pub timer: Option<String>,
    /// Each decision, in words.
    pub why: Vec<String>,
}

/// What the scenario says that bears on the layout.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Plan {
    /// It sets a layout of its own.
    pub explicit: bool,
    /// It plans controller swaps (`[swap]` or `swap_to`).
    pub swaps: bool,
    /// Its controller runs on another host, through rig-bridge (`controller.host`).
    pub remote: bool,
}

/// SCHED_FIFO priority of the plant in the pinned layout.
const FIFO: i32 = 80;

/// The layout for a run in `mode` at `rate_hz`: pure, so that every rule is unit-tested.
pub fn choose(given: Given, plan: Plan, mode: Mode, rate_hz: f64, f: &Facts) -> Chosen {
    let mut c = Chosen { layout: "auto".into(), ..Default::default() };
    let mut why = |s: String| c.why.push(s);
    if plan.explicit {
        why("the scenario sets its own layout (monitor_cpu, timer or plant.cpu/fifo/mlock)".into());
        return Chosen { layout: "explicit".into(), ..c };
    }
    if given == Given::None {
        why("layout = \"none\": everything unpinned".into());
        return Chosen { layout: "none".into(), ..c };
    }
    if mode == Mode::Lockstep {
        why("lockstep: the loop keeps no clock, nothing to pin".into());
        return Chosen { layout: "lockstep".into(), ..c };
    }
    let cores = f.cpus.len();
    let unpinned = if plan.remote {
        Some(
            "the controller runs on another host: rig-bridge and its network threads in its \
             place are not measured pinned"
                .to_string(),
        )
    } else if plan.swaps {
        Some(
            "the scenario plans swaps: pinned, a successor took 1.2 s to take over against 0.29 s \
             unpinned (docs/performance.md)"
                .to_string(),
        )
    } else if cores < 2 {
        Some(format!("{cores} CPU allowed: no core to give the controller alone"))
    } else if f.busy > 0.5 {
        Some(format!(
            "the machine is busy ({:.2} CPUs of work running on {cores}): a spinning plant would take a core from it",
            f.busy
        ))
    } else if !f.lock_held {
        Some("another rig holds the pinned layout: this one runs unpinned beside it".into())
    } else {
        None
    };
    if let Some(reason) = unpinned {
        why(format!("unpinned: {reason}"));
        return c;
    }
    let (a, b) = (f.cpus[0], f.cpus[1]);
    why(format!(
        "{cores} CPUs, {:.2} busy: controller alone on CPU {b}, plant and monitor on CPU {a}",
        f.busy
    ));
    let spin_us = (0.5e6 / rate_hz).round() as u64;
    why(format!("plant timer hybrid:{spin_us}: it spins the last half of each period"));
    if f.realtime_permitted {
        why(format!("plant at SCHED_FIFO {FIFO} with mlockall (permitted)"));
    } else {
        why("no SCHED_FIFO or mlockall: not permitted (root or RLIMIT_RTPRIO needed)".into());
    }
    Chosen {
        monitor_cpu: Some(a),
        plant_cpu: Some(a),
        controller_cpu: Some(b),
        plant_fifo: f.realtime_permitted.then_some(FIFO),
        plant_mlock: f.realtime_permitted,
        timer: Some(Timer::Hybrid { spin_ns: spin_us * 1000 }.to_string()),
        ..c
    }
}

/// The lock of the pinned layout: held for as long as the run's monitor lives.
pub struct Lock(#[allow(dead_code)] std::fs::File);

impl Lock {
    /// The machine's lock, unless another process holds it.
    pub fn take() -> Option<Self> {
        let dir = std::env::var_os("XDG_RUNTIME_DIR").map_or_else(std::env::temp_dir, Into::into);
        Self::take_at(&dir.join("eps-hil-pinned-layout.lock"))
    }

    /// The lock at `path`, unless another holds it.
    pub fn take_at(path: &std::path::Path) -> Option<Self> {
        use std::os::unix::io::AsRawFd;
        let file =
            std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(path).ok()?;
        // SAFETY: flock on a descriptor we own; non-blocking.
        let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        (r == 0).then_some(Self(file))
    }
}

impl Facts {
    /// The machine now; `lock_held` says whether `lock` was taken.
    pub fn probe(lock: &Option<Lock>) -> Self {
        Self {
            cpus: shm_schema::os::own_cpus(),
            realtime_permitted: realtime_permitted(),
            busy: busy_cpus(std::time::Duration::from_millis(100)).unwrap_or(f64::INFINITY),
            lock_held: lock.is_some(),
        }
    }
}

/// CPUs' worth of work done on the machine over `window` (/proc/stat's first line: everything
/// but idle and iowait, over all of it), or None where it cannot be read.
fn busy_cpus(window: std::time::Duration) -> Option<f64> {
    let read = || -> Option<(f64, f64)> {
        let text = std::fs::read_to_string("/proc/stat").ok()?;
        let f: Vec<f64> = text
            .lines()
            .next()?
            .split_whitespace()
            .skip(1)
            .filter_map(|v| v.parse().ok())
            .collect();
        let idle = f.get(3)? + f.get(4).copied().unwrap_or(0.0);
        Some((f.iter().take(8).sum(), idle))
    };
    let (t0, i0) = read()?;
    std::thread::sleep(window);
    let (t1, i1) = read()?;
    // SAFETY: sysconf has no preconditions.
    let online = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) }.max(1) as f64;
    let total = t1 - t0;
    (total > 0.0).then(|| (1.0 - (i1 - i0) / total) * online)
}

fn realtime_permitted() -> bool {
    // SAFETY: geteuid and getrlimit have no preconditions; the struct is ours.
    unsafe {
        if libc::geteuid() == 0 {
            return true;
        }
        let mut r: libc::rlimit = std::mem::zeroed();
        libc::getrlimit(libc::RLIMIT_RTPRIO, &mut r) == 0 && r.rlim_cur >= FIFO as libc::rlim_t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facts(cpus: &[usize], busy: f64, lock: bool, rt: bool) -> Facts {
        Facts { cpus: cpus.to_vec(), realtime_permitted: rt, busy, lock_held: lock }
    }

    #[test]
    fn the_pinned_layout_where_the_machine_allows_it_and_none_where_it_would_hurt() {
        let rt = Mode::Realtime;
        let none = Plan::default();
        let c = choose(Given::Auto, none, rt, 1000.0, &facts(&[0, 1], 0.2, true, true));
        assert_eq!((c.monitor_cpu, c.plant_cpu, c.controller_cpu), (Some(0), Some(0), Some(1)));
        assert_eq!((c.plant_fifo, c.plant_mlock), (Some(80), true));
        assert_eq!(c.timer.as_deref(), Some("hybrid:500"));
        let c = choose(Given::Auto, none, rt, 10_000.0, &facts(&[2, 3], 0.2, true, false));
        assert_eq!((c.plant_cpu, c.controller_cpu, c.plant_fifo), (Some(2), Some(3), None));
        assert_eq!(c.timer.as_deref(), Some("hybrid:50"));
        assert!(c.why.iter().any(|w| w.contains("not permitted")), "{:?}", c.why);
        for (f, word) in [
            (facts(&[0], 0.0, true, true), "1 CPU allowed"),
            (facts(&[0, 1], 1.5, true, true), "busy (1.50 CPUs of work running on 2)"),
            (facts(&[0, 1], 0.1, false, true), "another rig holds"),
        ] {
            let c = choose(Given::Auto, none, rt, 1000.0, &f);
            assert_eq!((c.layout.as_str(), c.plant_cpu, c.timer.as_deref()), ("auto", None, None));
            assert!(c.why[0].contains(word), "{:?}", c.why);
        }
        let ok = facts(&[0, 1], 0.0, true, true);
        let explicit = Plan { explicit: true, ..none };
        assert_eq!(choose(Given::Auto, explicit, rt, 1000.0, &ok).layout, "explicit");
        assert_eq!(choose(Given::None, none, rt, 1000.0, &ok).layout, "none");
        let swaps = Plan { swaps: true, ..none };
        let c = choose(Given::Auto, swaps, rt, 1000.0, &ok);
        assert!(c.plant_cpu.is_none() && c.why[0].contains("plans swaps"), "{:?}", c.why);
        let remote = Plan { remote: true, ..none };
        let c = choose(Given::Auto, remote, rt, 1000.0, &ok);
        assert!(c.plant_cpu.is_none() && c.why[0].contains("another host"), "{:?}", c.why);
        let c = choose(Given::Auto, none, Mode::Lockstep, 1000.0, &ok);
        assert_eq!((c.layout.as_str(), c.plant_cpu), ("lockstep", None));
    }

    #[test]
    fn the_machine_s_work_is_read_in_cpus() {
        let busy = busy_cpus(std::time::Duration::from_millis(20)).expect("/proc/stat");
        // SAFETY: sysconf has no preconditions.
        let online = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) } as f64;
        assert!((0.0..=online + 1e-9).contains(&busy), "{busy} of {online}");
    }

    #[test]
    fn one_rig_at_a_time_holds_the_lock() {
        let path = std::env::temp_dir().join(format!("eps_hil_lock_test_{}", std::process::id()));
        let first = Lock::take_at(&path);
        assert!(first.is_some());
        // flock is per open file description: a second open in this process is refused too.
        assert!(Lock::take_at(&path).is_none());
        drop(first);
        assert!(Lock::take_at(&path).is_some());
        let _ = std::fs::remove_file(&path);
    }
}
