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

/// Lockstep: the empty polls a loop end spins before it yields. When the loop's two ends
/// share one core (a campaign worker's rig, EPS_HIL_SHARED_CORE=1), the partner runs only when
/// this end yields, so it yields from the first empty poll: a spin there only delays the step
/// it waits for. Not so for an end merely pinned alone: its core may hold other busy threads
/// (the monitor's writer), to which a yield would hand a time slice per step.
pub fn lockstep_spin_polls(shared_core: bool) -> u32 {
    if shared_core {
        0
    } else {
        LOCKSTEP_SPIN_POLLS
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_loop_end_sharing_its_core_with_its_partner_yields_at_once() {
        assert_eq!(lockstep_spin_polls(true), 0);
        assert_eq!(lockstep_spin_polls(false), LOCKSTEP_SPIN_POLLS);
    }
}
