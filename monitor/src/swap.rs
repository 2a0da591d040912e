//! Hot swap of the rig's controller: stop the running one (SIGTERM, or SIGKILL), start
//! another in its place; the plant's watchdog holds the loop meanwhile. Each swap is recorded
//! and, after the run, measured from the samples: the periods without a fresh command, the
//! fallback periods, and the step in the applied current at the handover.

use serde::{Deserialize, Serialize};
use shm_schema::{flags, now_ns, CurrentCommand, PlantSample};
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

#[derive(Debug, Clone, Serialize)]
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
    /// Its last answer, and the successor's first (sequence numbers of the samples answered).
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
pub fn measure(swaps: &mut [SwapRecord], ss: &[PlantSample], cs: &[CurrentCommand]) {
    let first_seq = ss.first().map_or(0, |s| s.seq);
    let at = |seq: u64| ss.get(seq.checked_sub(first_seq)? as usize).filter(|s| s.seq == seq);
    for w in swaps.iter_mut() {
        let last_old = cs.iter().rev().find(|c| c.t_pub_ns < w.t_stop_ns);
        let first_new = cs.iter().find(|c| c.t_pub_ns > w.t_spawn_ns);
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
                    w.handover_step_a = (after.u_applied - before.u_applied).abs();
                }
            }
            w.handover_ms = b.t_pub_ns.saturating_sub(w.t_stop_ns) as f64 / 1e6;
        }
    }
}
