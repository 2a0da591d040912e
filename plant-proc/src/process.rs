//! The plant process: the same [`Plant`] as offline, paced by a clock (real time) or by the
//! controller's answers (lockstep), talking over the rig's iceoryx2 services.
//!
//! Each period k: take the newest valid command (or the watchdog's fallback), advance the
//! plant over [t_k, t_k+1), publish sample k+1, then watch for its answer until the answer
//! window closes (lockstep: until it arrives), which stamps the round trip. In real time the
//! plant thus computes each period one period ahead of the wall clock, and a command that
//! misses its window is applied one period late.

use crate::discrete::{DelayProfile, Plant, Sample};
use crate::error::RigError;
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::PortFactory as _;
use shm_schema::os::{sleep_until, Timer};
use shm_schema::{control, flags, now_ns, CurrentCommand, PlantSample, Rig, RigControl, RigInfo};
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
    /// Delay changes at given simulated times (s), sorted: deterministic in lockstep.
    pub delay_events: Vec<(f64, DelayProfile)>,
}

/// The delay profile of a RigControl message.
fn control_delay(c: &RigControl) -> Option<DelayProfile> {
    let ok = |v: f64| v.is_finite() && v >= 0.0;
    match c.delay_kind {
        control::DELAY_CONST if ok(c.delay_a) => Some(DelayProfile::Constant(c.delay_a)),
        control::DELAY_SINE if ok(c.delay_a) && ok(c.delay_b) => {
            Some(DelayProfile::Sine { max: c.delay_a, freq: c.delay_b })
        }
        _ => None,
    }
}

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

/// Runs the plant process to the end of the run.
pub fn run(plant: &mut Plant, v: f64, cfg: &ProcessConfig) -> Result<RunStats, RigError> {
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
    let mut next_event = 0;
    let mut stop_requested = false;

    let start = std::time::Instant::now();
    while samples.dynamic_config().number_of_subscribers() < cfg.wait_subscribers {
        if start.elapsed() > cfg.connect_timeout {
            return Err(RigError::run(format!(
                "plant-proc: {} of {} subscribers on rig '{}' after {:.1} s",
                samples.dynamic_config().number_of_subscribers(),
                cfg.wait_subscribers,
                cfg.instance,
                cfg.connect_timeout.as_secs_f64()
            )));
        }
        // Delivers the rig info (history) to subscribers that joined since.
        let _ = info.update_connections();
        std::thread::sleep(Duration::from_millis(1));
    }

    let mut stats = RunStats::default();
    let mut applied = Applied { u: 0.0, seq: u64::MAX, rtt: 0, fresh_at: 0, fallback: false };
    let mut last_answered: Option<u64> = None;
    let publish =
        |s: &Sample, flags_: u32, a: &Applied, st: &RunStats, wake: i64| -> Result<u64, RigError> {
            let msg = PlantSample {
                seq: s.k,
                flags: flags_,
                _pad: 0,
                t: s.t,
                t_pub_ns: 0,
                x: s.x.into(),
                t_sen: s.t_sen,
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
            };
            let sample = publisher
                .loan_uninit()
                .map_err(|e| RigError::run(format!("iceoryx2: loan: {e:?}")))?;
            let t_pub = now_ns();
            let sample = sample.write_payload(PlantSample { t_pub_ns: t_pub, ..msg });
            sample.send().map_err(|e| RigError::run(format!("iceoryx2: send: {e:?}")))?;
            Ok(t_pub)
        };
    let lock_flag = if cfg.lockstep { flags::LOCKSTEP } else { 0 };
    let mut t_pub = publish(&plant.sample(), lock_flag, &applied, &stats, 0)?;
    let mut deadline = now_ns() + period_ns;

    for k in 0..cfg.periods {
        // Watch for the answer to sample k.
        let window_end = if cfg.lockstep {
            u64::MAX
        } else {
            t_pub + (cfg.answer_window * period_ns as f64) as u64
        };
        let answer_timeout = now_ns() + cfg.connect_timeout.as_nanos() as u64;
        loop {
            let mut got = false;
            while let Some(c) = subscriber
                .receive()
                .map_err(|e| RigError::run(format!("iceoryx2: receive: {e:?}")))?
            {
                let c: CurrentCommand = *c;
                let arrival = now_ns();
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
                    rtt: arrival.saturating_sub(t_pub),
                    fresh_at: k,
                    fallback: false,
                };
                if c.answers_seq == k {
                    got = true;
                }
            }
            if got || now_ns() >= window_end {
                break;
            }
            if cfg.lockstep && now_ns() > answer_timeout {
                return Err(RigError::run(format!(
                    "plant-proc: no answer to sample {k} within {:.1} s (controller gone?)",
                    cfg.connect_timeout.as_secs_f64()
                )));
            }
            std::hint::spin_loop();
        }
        // The command for [t_k, t_k+1): fresh, held, or the fallback.
        if !cfg.lockstep
            && k.saturating_sub(applied.fresh_at) >= cfg.watchdog_periods
            && applied.seq != k
        {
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
                            "plant-proc: {} overruns at period {k}: stopping as configured",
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
        let t_now = plant.time();
        while next_event < cfg.delay_events.len() && cfg.delay_events[next_event].0 <= t_now + 1e-12
        {
            if plant.set_delay(cfg.delay_events[next_event].1).is_err() {
                stats.rejected_controls += 1;
            }
            next_event += 1;
        }
        while let Ok(Some(c)) = controls.receive() {
            match c.command {
                control::SET_DELAY => match control_delay(&c) {
                    Some(d) if plant.set_delay(d).is_ok() => stats.delay_changes += 1,
                    _ => stats.rejected_controls += 1,
                },
                control::STOP => stop_requested = true,
                _ => stats.rejected_controls += 1,
            }
        }
        plant.step(applied.u);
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
        t_pub = publish(&plant.sample(), fl, &applied, &stats, wake)?;
        stats.periods += 1;
        if last {
            break;
        }
        if k % 256 == 255 {
            // Late joiners (a monitor, a swapped-in controller) get the rig info too.
            let _ = info.update_connections();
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
    pub delay_changes: u64,
    pub rejected_controls: u64,
}
