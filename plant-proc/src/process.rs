//! The plant process: the same [`Plant`] as offline, paced by a clock (real time) or by the
//! controller's answers (lockstep), talking over the rig's iceoryx2 services.
//!
//! Each period k: take the newest valid command (or the watchdog's fallback), advance the
//! plant over [t_k, t_k+1), publish sample k+1, then watch for its answer until the answer
//! window closes (lockstep: until it arrives), which stamps the round trip. In real time the
//! plant thus computes each period one period ahead of the wall clock, and a command that
//! misses its window is applied one period late. The clock starts when sample 0 is answered.

use crate::discrete::{Plant, Sample};
use crate::error::RigError;
use crate::inject::injector::apply_due;
use crate::inject::wire::{delay_of, fault_of};
use crate::inject::{DelaySchedule, Injector, Observed, Placement};
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::PortFactory as _;
use shm_schema::os::{sleep_until, Timer};
use shm_schema::{control, flags, now_ns, CurrentCommand, PlantSample, Rig, RigInfo};
use std::time::Duration;

/// What to do when a period overruns its deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OverrunPolicy {
    /// Drop the missed wake-ups and resume on the next future deadline.
    Skip,
    /// Run the missed periods back to back until on time again.
    CatchUp,
    /// Fail the run after this many overruns.
    StopAfter(u64),
}

/// What the plant applies while no fresh command arrives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fallback {
    /// Keep the last applied current.
    Hold,
    /// Zero assist.
    Zero,
    /// Ramp the last current to zero at this rate (A/s).
    Ramp(f64),
}

#[derive(Debug, Clone)]
pub struct ProcessConfig {
    pub instance: String,
    pub lockstep: bool,
    pub periods: u64,
    pub timer: Timer,
    pub overrun: OverrunPolicy,
    /// Periods without a fresh command before the fallback engages.
    pub watchdog_periods: u64,
    pub fallback: Fallback,
    /// Commands beyond ±limit are clamped and counted (A).
    pub limit: f64,
    /// Fraction of the period the plant watches for the answer in real time.
    pub answer_window: f64,
    /// Subscribers to wait for on `plant/sample` before the first sample.
    pub wait_subscribers: usize,
    pub connect_timeout: Duration,
    /// The schema version announced on rig/info (SCHEMA_VERSION but in tests).
    pub schema_version: u32,
    /// Delay changes at given simulated times (s): deterministic in lockstep.
    pub schedule: DelaySchedule,
}

/// Periods between deliveries of the rig info to late subscribers.
const INFO_EVERY: u64 = 8;

/// Polls of the command subscriber between two reads of the clock while waiting for an answer.
const CLOCK_EVERY: u32 = 8;

/// Publish stamps kept, by sequence number, so that an answer arriving periods after its sample
/// gets its round trip from that sample's publish (the watchdog takes answers up to
/// `--watchdog` periods old; an older one's round trip is not stamped).
const STAMPS: usize = 64;

fn rig_err(e: String) -> RigError {
    RigError::run(e)
}

struct Applied {
    u: f64,
    seq: u64,
    rtt: u64,
    fresh_at: u64,
    fallback: bool,
}

/// Runs the plant process to the end of the run; `inj` sits between the plant and the
/// controller (measurement and command paths, faults).
pub fn run(
    plant: &mut Plant,
    inj: &mut Injector,
    v: f64,
    cfg: &ProcessConfig,
) -> Result<RunStats, RigError> {
    let rig = Rig::new(&cfg.instance, "plant").map_err(RigError::usage)?;
    rig.clean_stale();
    let dt = plant.dt();
    let period_ns = (dt * 1e9).round() as u64;
    let info = rig
        .publish_info(RigInfo {
            schema_version: cfg.schema_version,
            lockstep: cfg.lockstep as u32,
            rate_hz: 1.0 / dt,
        })
        .map_err(rig_err)?;
    let samples = rig.samples().map_err(rig_err)?;
    let publisher = samples
        .publisher_builder()
        .create()
        .map_err(|e| rig_err(format!("iceoryx2: publisher: {e:?}")))?;
    let commands = rig.commands().map_err(rig_err)?;
    let subscriber = commands
        .subscriber_builder()
        .create()
        .map_err(|e| rig_err(format!("iceoryx2: subscriber: {e:?}")))?;
    let controls = rig
        .control()
        .map_err(rig_err)?
        .subscriber_builder()
        .create()
        .map_err(|e| rig_err(format!("iceoryx2: control subscriber: {e:?}")))?;
    // Wakes controllers that sleep in a WaitSet (ctrl-proc --wait event). Whether anyone
    // listens is looked up with the rig info's delivery, not per sample: the polling
    // controllers then pay nothing for it in round trip.
    let ready_service = rig.sample_ready().map_err(rig_err)?;
    let ready = ready_service
        .notifier_builder()
        .create()
        .map_err(|e| rig_err(format!("iceoryx2: notifier: {e:?}")))?;
    let listened = std::cell::Cell::new(false);
    let look_for_listeners =
        || listened.set(ready_service.dynamic_config().number_of_listeners() > 0);
    let mut next_event = 0;
    let mut stop_requested = false;

    let start = std::time::Instant::now();
    while samples.dynamic_config().number_of_subscribers() < cfg.wait_subscribers {
        if start.elapsed() > cfg.connect_timeout {
            return Err(RigError::run(format!(
                "{} of {} subscribers on rig '{}' after {:.1} s",
                samples.dynamic_config().number_of_subscribers(),
                cfg.wait_subscribers,
                cfg.instance,
                cfg.connect_timeout.as_secs_f64()
            )));
        }
        // Delivers the rig info (history) to subscribers that joined since.
        let _ = info.update_connections();
        look_for_listeners();
        std::thread::sleep(Duration::from_millis(1));
    }

    look_for_listeners();
    let mut stats = RunStats::default();
    let mut applied = Applied { u: 0.0, seq: u64::MAX, rtt: 0, fresh_at: 0, fallback: false };
    let mut last_answered: Option<u64> = None;
    let publish = |s: &Sample,
                   o: &Observed,
                   inj: &Injector,
                   flags_: u32,
                   a: &Applied,
                   st: &RunStats,
                   wake: i64|
     -> Result<u64, RigError> {
        let flags_ = if o.dropout { flags_ | flags::DROPOUT } else { flags_ };
        let msg = PlantSample {
            seq: s.k,
            flags: flags_,
            faults: o.faults,
            t: s.t,
            t_pub_ns: 0,
            x: o.x.into(),
            t_sen: o.t_sen,
            t_d: s.t_d,
            v,
            tau: s.tau,
            u_applied: a.u,
            u_seq: a.seq,
            wake_latency_ns: wake,
            round_trip_ns: a.rtt,
            overruns: st.overruns,
            watchdog_events: st.watchdog_events,
            rejected_commands: st.rejected,
            tau_meas: inj.tau(Placement::Measurement, s.t),
            tau_cmd: inj.tau(Placement::Command, s.t),
            x_true: s.x.into(),
            t_sen_true: s.t_sen,
            late_commands: st.late,
        };
        let sample =
            publisher.loan_uninit().map_err(|e| RigError::run(format!("iceoryx2: loan: {e:?}")))?;
        let t_pub = now_ns();
        let sample = sample.write_payload(PlantSample { t_pub_ns: t_pub, ..msg });
        sample.send().map_err(|e| RigError::run(format!("iceoryx2: send: {e:?}")))?;
        if listened.get() {
            let _ = ready.notify();
        }
        Ok(t_pub)
    };
    let lock_flag = if cfg.lockstep { flags::LOCKSTEP } else { 0 };
    let s0 = plant.sample();
    let mut obs = inj.observe(s0.k, s0.t, &s0.x, s0.t_sen);
    let mut t_pub = publish(&s0, &obs, inj, lock_flag, &applied, &stats, 0)?;
    let mut stamps = [(u64::MAX, 0u64); STAMPS];
    stamps[s0.k as usize % STAMPS] = (s0.k, t_pub);
    let mut deadline = 0;

    for k in 0..cfg.periods {
        // Watch for the answer to sample k (none comes for a dropout).
        let t_k = plant.time();
        // The clock starts once sample 0 is answered: the first receive from a publisher maps
        // its memory (with --mlock, faults all of it in), which must not cost a deadline.
        let unpaced = cfg.lockstep || k == 0;
        let window_end = if obs.dropout {
            0
        } else if unpaced {
            u64::MAX
        } else {
            t_pub + (cfg.answer_window * period_ns as f64) as u64
        };
        let answer_timeout = now_ns() + cfg.connect_timeout.as_nanos() as u64;
        let mut polls = 0u32;
        loop {
            let mut got = false;
            while let Some(c) = subscriber
                .receive()
                .map_err(|e| RigError::run(format!("iceoryx2: receive: {e:?}")))?
            {
                let mut c: CurrentCommand = *c;
                let arrival = now_ns();
                if c.answers_seq == k {
                    // Answered, whatever the command path makes of it below.
                    got = true;
                }
                match inj.corrupt(t_k, c.i_m) {
                    Some(u) => c.i_m = u,
                    None => {
                        stats.lost += 1;
                        continue;
                    }
                }
                if c.answers_seq + cfg.watchdog_periods <= k {
                    // Valid but too old to act on: the controller cannot keep up.
                    stats.late += 1;
                    continue;
                }
                if !c.i_m.is_finite()
                    || last_answered.is_some_and(|l| c.answers_seq <= l)
                    || c.answers_seq > k
                {
                    stats.rejected += 1;
                    continue;
                }
                let mut u = c.i_m;
                if u.abs() > cfg.limit {
                    stats.rejected += 1;
                    u = u.clamp(-cfg.limit, cfg.limit);
                }
                last_answered = Some(c.answers_seq);
                applied = Applied {
                    u,
                    seq: c.answers_seq,
                    rtt: match stamps[c.answers_seq as usize % STAMPS] {
                        (seq, sent) if seq == c.answers_seq => arrival.saturating_sub(sent),
                        _ => 0,
                    },
                    fresh_at: k,
                    fallback: false,
                };
            }
            if got {
                break;
            }
            // The clock is read every few polls only: each read delays noticing the answer.
            polls = polls.wrapping_add(1);
            if !polls.is_multiple_of(CLOCK_EVERY) {
                std::hint::spin_loop();
                continue;
            }
            let now = now_ns();
            if now >= window_end {
                break;
            }
            if unpaced && now > answer_timeout {
                return Err(RigError::run(format!(
                    "no answer to sample {k} within {:.1} s (controller gone?)",
                    cfg.connect_timeout.as_secs_f64()
                )));
            }
            std::hint::spin_loop();
        }
        // The command for [t_k, t_k+1): fresh, held, or the fallback.
        if k.saturating_sub(applied.fresh_at) >= cfg.watchdog_periods && applied.seq != k {
            if !applied.fallback {
                stats.watchdog_events += 1;
            }
            applied.fallback = true;
            applied.seq = u64::MAX;
            applied.rtt = 0;
            applied.u = match cfg.fallback {
                Fallback::Hold => applied.u,
                Fallback::Zero => 0.0,
                Fallback::Ramp(rate) => {
                    let step = rate * dt;
                    if applied.u.abs() <= step {
                        0.0
                    } else {
                        applied.u - step * applied.u.signum()
                    }
                }
            };
        }
        let mut wake = 0i64;
        let mut overran = false;
        if k == 0 {
            deadline = now_ns() + period_ns;
        }
        if !cfg.lockstep {
            if now_ns() > deadline {
                overran = true;
                stats.overruns += 1;
                match cfg.overrun {
                    OverrunPolicy::Skip => {
                        while deadline < now_ns() {
                            deadline += period_ns;
                        }
                    }
                    OverrunPolicy::CatchUp => {}
                    OverrunPolicy::StopAfter(n) if stats.overruns >= n => {
                        return Err(RigError::run(format!(
                            "{} overruns at period {k}: stopping as configured",
                            stats.overruns
                        )));
                    }
                    OverrunPolicy::StopAfter(_) => {}
                }
            }
            sleep_until(deadline, cfg.timer);
            wake = now_ns() as i64 - deadline as i64;
            deadline += period_ns;
        }
        // Delay changes: scheduled ones in simulated time, then live ones as they arrive.
        stats.rejected_controls += apply_due(&cfg.schedule, &mut next_event, t_k, plant, inj);
        while let Ok(Some(c)) = controls.receive() {
            let ok = match c.command {
                control::SET_DELAY => match delay_of(&c) {
                    Some((Placement::Plant, d)) => plant.set_delay(d).is_ok(),
                    Some((p, d)) => inj.set_delay(p, d).is_ok(),
                    None => false,
                },
                control::SET_FAULT => fault_of(&c, t_k).is_some_and(|f| inj.add_fault(f).is_ok()),
                control::CLEAR_FAULTS => {
                    inj.clear_faults(t_k);
                    true
                }
                control::STOP => {
                    stop_requested = true;
                    true
                }
                _ => false,
            };
            if !ok {
                stats.rejected_controls += 1;
            } else if c.command != control::STOP {
                stats.live_controls += 1;
            }
        }
        let u = inj.command_path(k, t_k, applied.u);
        plant.step(u);
        let mut fl = lock_flag;
        if applied.fallback {
            fl |= flags::FALLBACK;
        }
        if overran {
            fl |= flags::OVERRUN;
        }
        let last = k + 1 == cfg.periods || stop_requested;
        if last {
            fl |= flags::FINAL;
        }
        let s = plant.sample();
        obs = inj.observe(s.k, s.t, &s.x, s.t_sen);
        t_pub = publish(&s, &obs, inj, fl, &Applied { u, ..applied }, &stats, wake)?;
        stamps[s.k as usize % STAMPS] = (s.k, t_pub);
        stats.periods += 1;
        if last {
            break;
        }
        if k % INFO_EVERY == INFO_EVERY - 1 {
            // Late joiners (a monitor, a swapped-in controller) get the rig info too; a
            // successor cannot answer before it has, so this bounds a hot swap's gap.
            let _ = info.update_connections();
            look_for_listeners();
        }
    }
    Ok(stats)
}

/// Counters of a finished run.
#[derive(Debug, Clone, Default)]
pub struct RunStats {
    pub periods: u64,
    pub overruns: u64,
    pub watchdog_events: u64,
    pub rejected: u64,
    /// Commands lost on the command path (a drop fault).
    pub lost: u64,
    /// Commands answering a sample `watchdog_periods` or more periods old.
    pub late: u64,
    /// Live delay changes and faults applied.
    pub live_controls: u64,
    pub rejected_controls: u64,
}
