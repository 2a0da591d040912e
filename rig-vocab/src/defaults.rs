//! Defaults that more than one process relies on, named once.

/// The motor-current limit (A): the plant clamps commands beyond it, the laws saturate at it
/// and the LMI design scales its input by it. 80 A is a typical column-EPS motor's peak.
pub const CURRENT_LIMIT_A: f64 = 80.0;

/// The watchdog's fallback: ramp the last current to zero at 200 A/s (0.4 s from the limit),
/// so that a lost controller does not drop the assist in one period.
pub const FALLBACK: &str = "ramp:200";

/// Periods without a fresh command before the fallback engages.
pub const WATCHDOG_PERIODS: u64 = 3;

/// The largest delay a run may switch to when it names none (s): it sizes the delay lines.
pub const MAX_DELAY_S: f64 = 0.05;

/// The largest `max_delay` a run may ask for (s): the delay lines are allocated for it at start.
pub const MAX_DELAY_LIMIT_S: f64 = 10.0;

/// Fraction of the period the real-time plant watches for the answer to its sample.
pub const ANSWER_WINDOW: f64 = 0.5;

/// Lockstep: how many empty polls a loop end (the plant waiting for its answer, ctrl-proc
/// waiting for its sample) spins before it yields the CPU, about 50-100 µs. A running partner
/// answers within microseconds; one that has not by then lacks a core (campaign cells side by
/// side outnumber the cores), and a spin would keep it off for a whole time slice per step.
pub const LOCKSTEP_SPIN_POLLS: u32 = 100;

/// Lockstep: the empty polls a loop end spins before it yields, given how many CPUs it may
/// run on. Held to one CPU (a campaign worker's rig shares one core, plant, controller and
/// all), its partner runs only when it yields, so it yields from the first empty poll: a spin
/// there only delays the step it waits for.
pub fn lockstep_spin_polls(own_cpus: usize) -> u32 {
    if own_cpus <= 1 {
        0
    } else {
        LOCKSTEP_SPIN_POLLS
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_loop_end_held_to_one_cpu_yields_at_once_and_spins_first_otherwise() {
        assert_eq!(lockstep_spin_polls(1), 0);
        assert_eq!(lockstep_spin_polls(2), LOCKSTEP_SPIN_POLLS);
        assert_eq!(lockstep_spin_polls(64), LOCKSTEP_SPIN_POLLS);
    }
}
