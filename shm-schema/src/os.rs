//! Operating-system knobs shared by the rig processes: CPU pinning, SCHED_FIFO, mlockall,
//! and absolute-deadline sleeping. Each either works or prints one warning and carries on.

/// Pins the calling thread to `cpu`; warns when that core does not exist. Returns whether
/// the thread is pinned.
/// A command that only prints ends quietly when its reader goes away (`| head`), as command
/// line tools do, instead of panicking on the closed pipe: SIGPIPE back to its default. Not
/// for the rig's own processes, which must write their verdict whatever their stdout does.
pub fn end_quietly_on_closed_stdout() {
    // SAFETY: restores the default disposition of one signal; no handler of ours runs.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

pub fn pin(cpu: Option<usize>, who: &str) -> bool {
    let Some(cpu) = cpu else { return false };
    let ids = core_affinity::get_core_ids().unwrap_or_default();
    match ids.into_iter().find(|c| c.id == cpu) {
        Some(id) if core_affinity::set_for_current(id) => true,
        _ => {
            eprintln!("{who}: warning: cannot pin to CPU {cpu}; running unpinned");
            false
        }
    }
}

/// The CPUs the calling thread may run on, in ascending order (none where unreadable).
pub fn own_cpus() -> Vec<usize> {
    core_affinity::get_core_ids().unwrap_or_default().into_iter().map(|c| c.id).collect()
}

/// A thread's CPU set, kept before [`pin`] so that the processes it starts later get the
/// set it had, not its pinned one (a child inherits the parent thread's set).
#[derive(Clone, Copy)]
pub struct CpuSet(libc::cpu_set_t);

impl CpuSet {
    /// The calling thread's set, or None where it cannot be read.
    pub fn current() -> Option<Self> {
        // SAFETY: cpu_set_t is plain data; sched_getaffinity writes at most its size.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            (libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) == 0)
                .then_some(Self(set))
        }
    }

    /// The set of `cpu` alone.
    pub fn only(cpu: usize) -> Self {
        // SAFETY: cpu_set_t is plain data; CPU_SET bounds-checks against its size.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            Self(set)
        }
    }

    /// Gives the calling thread this set: one system call, safe between fork and exec.
    pub fn apply(&self) -> std::io::Result<()> {
        // SAFETY: passes a set we own with its exact size.
        match unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &self.0) }
        {
            0 => Ok(()),
            _ => Err(std::io::Error::last_os_error()),
        }
    }
}

/// Switches to SCHED_FIFO at `prio` and locks memory, as asked; warns and runs normally where
/// the system does not permit it.
pub fn realtime(fifo: Option<i32>, mlock: bool, who: &str) {
    if let Some(prio) = fifo {
        let param = libc::sched_param { sched_priority: prio };
        // SAFETY: plain syscall on the calling thread with a valid parameter struct.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
            eprintln!(
                "{who}: warning: SCHED_FIFO {prio} not permitted ({}); running SCHED_OTHER",
                std::io::Error::last_os_error()
            );
        }
    }
    // SAFETY: mlockall has no memory-safety preconditions.
    if mlock && unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        eprintln!(
            "{who}: warning: mlockall not permitted ({}); memory may page",
            std::io::Error::last_os_error()
        );
    }
}

use rig_vocab::SpecError;

/// How the plant waits for its next deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Timer {
    /// clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME).
    Nanosleep,
    /// clock_nanosleep to `spin_ns` before the deadline, then spin on the clock.
    Hybrid { spin_ns: u64 },
}

impl Timer {
    /// `nanosleep`, `hybrid` (spin the last 50 µs), `hybrid:US` (spin the last US µs) or `spin`
    /// (never sleep: a core busy, but no wake-up from idle, which costs a virtual machine the
    /// most).
    pub fn parse(spec: &str) -> Result<Self, SpecError> {
        spec.parse()
    }
}

impl std::str::FromStr for Timer {
    type Err = SpecError;

    fn from_str(spec: &str) -> Result<Self, SpecError> {
        let bad = || SpecError::new("timer", spec, "expected nanosleep, hybrid, hybrid:US or spin");
        match spec {
            "nanosleep" => Ok(Self::Nanosleep),
            "hybrid" => Ok(Self::default()),
            "spin" => Ok(Self::Hybrid { spin_ns: u64::MAX }),
            _ => match spec.strip_prefix("hybrid:").map(str::parse::<u64>) {
                Some(Ok(us)) if us > 0 => Ok(Self::Hybrid { spin_ns: us.saturating_mul(1000) }),
                _ => Err(bad()),
            },
        }
    }
}

/// `hybrid`: sleep, then spin the last 50 µs.
impl Default for Timer {
    fn default() -> Self {
        Self::Hybrid { spin_ns: 50_000 }
    }
}

/// The syntax `parse` reads.
impl std::fmt::Display for Timer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Self::Nanosleep => f.write_str("nanosleep"),
            Self::Hybrid { spin_ns: u64::MAX } => f.write_str("spin"),
            Self::Hybrid { spin_ns } => write!(f, "hybrid:{}", spin_ns / 1000),
        }
    }
}

rig_vocab::serde_as_text!(Timer);

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns`.
#[inline]
pub fn sleep_until(deadline_ns: u64, timer: Timer) {
    let abs = |ns: u64| {
        let ts = libc::timespec {
            tv_sec: (ns / 1_000_000_000) as _,
            tv_nsec: (ns % 1_000_000_000) as _,
        };
        // SAFETY: absolute sleep on a timespec we own; EINTR just returns early.
        unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
    };
    match timer {
        Timer::Nanosleep => {
            while crate::now_ns() < deadline_ns {
                abs(deadline_ns);
            }
        }
        Timer::Hybrid { spin_ns } => {
            if deadline_ns > spin_ns && crate::now_ns() < deadline_ns - spin_ns {
                abs(deadline_ns - spin_ns);
            }
            while crate::now_ns() < deadline_ns {
                std::hint::spin_loop();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Timer;

    #[test]
    fn timer_specs_parse_and_bad_ones_say_what_is_allowed() {
        assert_eq!(Timer::parse("nanosleep"), Ok(Timer::Nanosleep));
        assert_eq!(Timer::parse("hybrid"), Ok(Timer::Hybrid { spin_ns: 50_000 }));
        assert_eq!(Timer::parse("hybrid:500"), Ok(Timer::Hybrid { spin_ns: 500_000 }));
        assert_eq!(Timer::parse("spin"), Ok(Timer::Hybrid { spin_ns: u64::MAX }));
        for bad in ["hybrid:0", "hybrid:x", "hybrid:", "sleep"] {
            let e = Timer::parse(bad).unwrap_err();
            assert_eq!((e.what, e.spec.as_str()), ("timer", bad), "{e}");
        }
    }

    /// `spin` (which never sleeps) still waits until the deadline.
    #[test]
    fn spin_timer_waits_until_the_deadline() {
        let t0 = crate::now_ns();
        super::sleep_until(t0 + 200_000, Timer::parse("spin").unwrap());
        assert!(crate::now_ns() >= t0 + 200_000);
    }
}
