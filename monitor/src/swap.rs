//! Hot swap of the rig's controller: stop the running one (SIGTERM, or SIGKILL), start
//! another in its place; the plant's watchdog holds the loop meanwhile. Each swap is recorded
//! and, after the run, measured from the samples: the periods without a fresh command, the
//! fallback periods, and the step in the applied current at the handover.

use serde::{Deserialize, Serialize};
use shm_schema::{flags, now_ns, CtrlCommand, PlantSample};
use std::process::Child;
use std::time::{Duration, Instant};

/// `[swap]` in a scenario: swaps at given wall-clock times of a real-time run.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwapPlan {
    /// Seconds after the first command of the run.
    pub first: f64,
    /// Seconds between swaps.
    #[serde(default = "one")]
    pub every: f64,
    #[serde(default = "one_u")]
    pub count: u32,
    /// SIGKILL the running controller (else SIGTERM: it finishes its answer and leaves).
    #[serde(default)]
    pub kill: bool,
    /// The successor's command line (as `controller.command`); default: the same controller.
    pub to: Option<Vec<String>>,
}

fn one() -> f64 {
    1.0
}
fn one_u() -> u32 {
    1
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct SwapRecord {
    pub n: u32,
    pub kill: bool,
    /// From `monitor swap` (live) rather than the scenario's plan.
    pub live: bool,
    pub old_pid: u32,
    pub new_pid: u32,
    /// How the old controller ended (None: by a signal).
    pub old_exit: Option<i32>,
    /// The plant's fallback while no controller answered (its --fallback).
    pub fallback: String,
    /// Its last answer, and the successor's first (sequence numbers of the samples answered;
    /// None: the successor never answered before the next swap or the end).
    pub last_old_seq: Option<u64>,
    pub first_new_seq: Option<u64>,
    /// Samples between them that got no answer.
    pub gap_periods: u64,
    /// Samples in between that carry the FALLBACK flag.
    pub fallback_periods: u64,
    /// |applied current after the handover - applied current before it| (A).
    pub handover_step_a: f64,
    /// From the stop signal to the successor's first command (ms).
    pub handover_ms: f64,
    #[serde(skip)]
    pub t_stop_ns: u64,
    #[serde(skip)]
    pub t_spawn_ns: u64,
}

/// Stops the controller: SIGTERM and up to 2 s for it to leave (then SIGKILL), or SIGKILL.
/// Returns its exit code (None when a signal ended it).
pub fn stop(c: &mut Child, kill: bool) -> Option<i32> {
    if kill {
        let _ = c.kill();
    } else {
        // SAFETY: sends a signal to our own child process.
        unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline {
            if let Ok(Some(st)) = c.try_wait() {
                return st.code();
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let _ = c.kill();
    }
    c.wait().ok().and_then(|s| s.code())
}

pub fn begin(n: u32, kill: bool, live: bool, old_pid: u32, fallback: &str) -> SwapRecord {
    SwapRecord {
        n,
        kill,
        live,
        old_pid,
        fallback: fallback.to_string(),
        new_pid: 0,
        old_exit: None,
        last_old_seq: None,
        first_new_seq: None,
        gap_periods: 0,
        fallback_periods: 0,
        handover_step_a: f64::NAN,
        handover_ms: f64::NAN,
        t_stop_ns: now_ns(),
        t_spawn_ns: 0,
    }
}

/// Fills in the figures of each swap from the run's samples and commands.
pub fn measure(swaps: &mut [SwapRecord], ss: &[PlantSample], cs: &[CtrlCommand]) {
    let first_seq = ss.first().map_or(0, |s| s.seq);
    let at = |seq: u64| ss.get(seq.checked_sub(first_seq)? as usize).filter(|s| s.seq == seq);
    let stops: Vec<u64> = swaps.iter().skip(1).map(|w| w.t_stop_ns).chain([u64::MAX]).collect();
    for (w, next_stop) in swaps.iter_mut().zip(stops) {
        let last_old = cs.iter().rev().find(|c| c.t_pub_ns < w.t_stop_ns);
        // The successor's first answer is one it sent before the next swap stopped it.
        let first_new = cs.iter().find(|c| c.t_pub_ns > w.t_spawn_ns && c.t_pub_ns < next_stop);
        w.last_old_seq = last_old.map(|c| c.answers_seq);
        w.first_new_seq = first_new.map(|c| c.answers_seq);
        if let (Some(a), Some(b)) = (w.last_old_seq, first_new) {
            w.gap_periods = b.answers_seq.saturating_sub(a + 1);
            w.fallback_periods = (a + 1..=b.answers_seq)
                .filter(|&k| at(k).is_some_and(|s| s.flags & flags::FALLBACK != 0))
                .count() as u64;
            // The handover: the first sample from the successor's first answer on that is no
            // longer on the fallback, against the sample before it.
            let k = b.answers_seq;
            let back =
                (k..k + 1000).find(|&j| at(j).is_some_and(|s| s.flags & flags::FALLBACK == 0));
            if let Some(j) = back.filter(|&j| j > 0) {
                if let (Some(before), Some(after)) = (at(j - 1), at(j)) {
                    let steps =
                        after.inputs().iter().zip(before.inputs()).map(|(a, b)| (a - b).abs());
                    w.handover_step_a = steps.fold(0.0, f64::max);
                }
            }
            w.handover_ms = b.t_pub_ns.saturating_sub(w.t_stop_ns) as f64 / 1e6;
        } else if let (Some(a), None) = (w.last_old_seq, first_new) {
            // A successor that never answered: no command came from the last old answer to
            // the next swap, or to the end of the run.
            let end = ss.iter().rev().find(|s| s.t_pub_ns < next_stop).map_or(a, |s| s.seq);
            w.gap_periods = end.saturating_sub(a);
            w.fallback_periods = (a + 1..=end)
                .filter(|&k| at(k).is_some_and(|s| s.flags & flags::FALLBACK != 0))
                .count() as u64;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seq: u64, fallback: bool) -> PlantSample {
        let flags = if fallback { flags::FALLBACK } else { 0 };
        PlantSample {
            seq,
            flags,
            t_pub_ns: 100 + 10 * seq,
            u_applied: [if fallback { 0.0 } else { 1.0 }, 0.0, 0.0, 0.0],
            n_u: 1,
            ..Default::default()
        }
    }
    fn command(answers_seq: u64, t_pub_ns: u64) -> CtrlCommand {
        CtrlCommand { answers_seq, t_pub_ns, ..Default::default() }
    }
    fn swap_at(n: u32, t_stop_ns: u64) -> SwapRecord {
        SwapRecord { t_stop_ns, t_spawn_ns: t_stop_ns + 1, ..begin(n, true, false, 1, "ramp:200") }
    }

    /// A successor stopped by the next swap before its first answer has none; the next
    /// successor's answer is not taken for it.
    #[test]
    fn a_successor_that_never_answered_has_no_first_answer() {
        let ss: Vec<PlantSample> = (0..40).map(|k| sample(k, (13..=30).contains(&k))).collect();
        // Answers up to sample 9 (t 100..190), swap 1 at 200, swap 2 at 250, the second
        // successor answers sample 30 at t 400.
        let mut cs: Vec<CtrlCommand> = (0..10).map(|k| command(k, 100 + 10 * k)).collect();
        cs.push(command(30, 400));
        let mut swaps = vec![swap_at(1, 200), swap_at(2, 250)];
        measure(&mut swaps, &ss, &cs);
        assert_eq!((swaps[0].last_old_seq, swaps[0].first_new_seq), (Some(9), None));
        // Samples 10..=14 were published before swap 2 stopped the silent successor.
        assert_eq!((swaps[0].gap_periods, swaps[0].fallback_periods), (5, 2));
        assert_eq!((swaps[1].last_old_seq, swaps[1].first_new_seq), (Some(9), Some(30)));
        assert_eq!((swaps[1].gap_periods, swaps[1].fallback_periods), (20, 18));
        assert_eq!(swaps[1].handover_step_a, 1.0);
    }

    /// The last successor never answers: every sample to the end of the run went without.
    #[test]
    fn a_last_successor_that_never_answered_leaves_the_rest_of_the_run_unanswered() {
        let ss: Vec<PlantSample> = (0..40).map(|k| sample(k, k >= 13)).collect();
        let cs: Vec<CtrlCommand> = (0..10).map(|k| command(k, 100 + 10 * k)).collect();
        let mut swaps = vec![swap_at(1, 200)];
        measure(&mut swaps, &ss, &cs);
        assert_eq!(swaps[0].first_new_seq, None);
        assert_eq!((swaps[0].gap_periods, swaps[0].fallback_periods), (30, 27));
    }
}
