//! summary.json: every figure of a finished run (docs/run-folder.md lists them all).

use super::swaps::Swaps;
use super::watch::Watch;
use crate::checks::CheckResult;
use crate::scenario::Scenario;
use crate::stats::Percentiles;
use crate::swap::SwapRecord;
use rig_analysis::verdict::{verdict, Verdict};
use rig_vocab::{Mode, Placement};
use serde::Serialize;
use shm_schema::services::Census;
use shm_schema::PlantSample;

#[derive(Debug, Clone, Default, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub instance: String,
    /// What ran: the plant's command line and the run configuration it was handed, the first
    /// controller's command line, the wire schema version, the monitor's version, and the
    /// wall-clock start (s since 1970, UTC).
    pub plant_command: Vec<String>,
    pub plant_config: Option<plant_proc::config::RunConfig>,
    /// The run's signals (the plant's outputs and inputs, names and units, in the order of
    /// the samples and commands: docs/protocol.md, "Signals").
    pub signals: Option<shm_schema::Signals>,
    pub controller_command: Vec<String>,
    pub schema_version: u32,
    pub monitor_version: String,
    pub started_unix_s: f64,
    pub mode: Mode,
    pub rate_hz: f64,
    pub samples: u64,
    pub commands: u64,
    /// The run folder's CSV, MCAP, plots and verdict hold every Nth sample and command; the
    /// counts and latency figures here cover all of them.
    pub recorded_every: u64,
    /// The verdict, delay check and swap figures saw every Nth recorded sample: 1 unless the
    /// run outgrew the monitor's analysis copy (run::watch::MAX_ANALYSED), then 2, 4, ...
    pub analysed_every: u64,
    pub sample_gaps: u64,
    pub command_gaps: u64,
    pub overruns: u64,
    pub watchdog_events: u64,
    pub rejected_commands: u64,
    pub late_commands: u64,
    /// Commands from processes other than the run's controllers: refused by the plant (its
    /// count), and the processes the monitor saw sending them.
    pub foreign_commands: u64,
    pub foreign_pids: Vec<i32>,
    /// Commands the plant applied that the monitor never saw (a gap in its record; any
    /// fails the run) ...
    pub unrecorded_commands: u64,
    /// Times the recording's writer was a full queue behind and the watch waited for it
    /// (crate::record::QUEUE): the recording slowed the run instead of growing in memory.
    pub recording_stalls: u64,
    /// A recording encoded after the loop ([`crate::record::spool`]): how long that took
    /// (s); null when it streamed.
    pub recording_encoded_after_s: Option<f64>,
    /// ... but for those of a controller SIGKILLed in a swap, which may die after delivering
    /// its last command to the plant and before delivering it to the monitor (iceoryx2
    /// delivers to one subscriber after the other): counted here, not a failure.
    pub killed_in_flight: u64,
    pub fallback_periods: u64,
    /// Periods (after the first) not run on the answer to the sample before them: a command
    /// that came late or not at all was held, or the fallback ran. With none, a real-time run
    /// follows the lockstep trajectory exactly.
    pub held_periods: u64,
    /// |actual - ideal| period between consecutive sample publishes (ns).
    pub period_jitter_ns: Percentiles,
    /// Wake-up latency of the plant's period timer (ns).
    pub wake_latency_ns: Percentiles,
    /// Sample publish to command arrival at the plant (ns).
    pub round_trip_ns: Percentiles,
    /// The round trip's parts (docs/protocol.md, "Where the round trip goes"): sample publish
    /// to the controller's receipt, the controller's turn (receipt to publish, its own
    /// execution time), its publish to arrival at the plant (ns).
    pub measurement_hop_ns: Percentiles,
    pub controller_exec_ns: Percentiles,
    pub command_hop_ns: Percentiles,
    /// A controller on another host (scenario `controller.host`): the hops above are this
    /// host's, up to and from the bridge, and the turn is the bridge's residence, which this
    /// splits into the network and the controller's host (none for a local controller).
    pub beyond_host: Option<BeyondHost>,
    pub controllers: Vec<String>,
    /// Samples with a fault active, and those of them that were dropouts.
    pub fault_periods: u64,
    pub dropout_periods: u64,
    /// The delays every sample reports against the scenario's declared schedule and the live
    /// delay changes the plant applied.
    pub delay_check: DelayCheck,
    /// The running loop against the controller's certificate: the loop delay of every
    /// period against the bound h a delay-dependent certificate (`--cert`) proves
    /// (docs/delay-dependent.md, "The running loop against its certificate"); absent for a
    /// controller without one, so that a check on it fails.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub certificate: Option<crate::coverage::CertCoverage>,
    /// The timing layout the run took and why (crate::layout; `monitor run` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layout: Option<crate::layout::Chosen>,
    /// Every live control the plant answered during the run (`monitor set-delay`, `fault`,
    /// `stop`, the monitor's handovers).
    pub live_controls: Vec<super::watch::LiveControl>,
    /// docs/stability.md, from the true states: the EPS's only (absent for another plant, so
    /// that a check on it fails rather than passes).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verdict: Option<Verdict>,
    /// Every controller swap of the run.
    pub swaps: Vec<SwapRecord>,
    /// The rig's iceoryx2 nodes and services before the first swap and 0.5 s after the last.
    pub census_start: Option<Census>,
    pub census_end: Option<Census>,
    /// A successor that could not be started.
    pub swap_error: Option<String>,
    pub plant_exit: Option<i32>,
    pub controller_exit: Option<i32>,
    pub interrupted: bool,
    /// The plant's final sample arrived: the run went to its end (or to a requested stop).
    pub completed: bool,
    /// Wall-clock length of the run (s), from starting the processes to the end of the watch.
    pub wall_s: f64,
    /// Why the run itself failed; empty: it ran to its end, every process exited with 0 and
    /// the run folder was written. Any entry fails the run (exit 1, a failing "run" case in
    /// junit.xml), whatever the checks say.
    pub failures: Vec<String>,
    /// The scenario's pass criteria, judged on the figures above (crate::checks).
    pub checks: Vec<CheckResult>,
}

/// The round trip beyond this host (`hops::Beyond`), in ns.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BeyondHost {
    /// Both ways over the network, through Zenoh and both bridges.
    pub network_ns: Percentiles,
    /// The controller host's two hops, its agent to the controller and back.
    pub remote_hops_ns: Percentiles,
    /// The remote controller's own turn.
    pub remote_exec_ns: Percentiles,
}

impl BeyondHost {
    fn of(b: &crate::hops::Beyond) -> Option<Self> {
        let network_ns = b.network.percentiles();
        (network_ns.count > 0).then(|| Self {
            network_ns,
            remote_hops_ns: b.remote_hops.percentiles(),
            remote_exec_ns: b.remote_turn.percentiles(),
        })
    }
}

impl Summary {
    /// The form of summary.json with every optional part present and one swap: what a
    /// check's path is checked against before a run.
    pub fn shape() -> serde_json::Value {
        let s = Summary {
            census_start: Some(Census::default()),
            census_end: Some(Census::default()),
            swaps: vec![SwapRecord::default()],
            live_controls: vec![Default::default()],
            beyond_host: Some(BeyondHost::default()),
            verdict: Some(Verdict::default()),
            certificate: Some(Default::default()),
            layout: Some(Default::default()),
            ..Default::default()
        };
        serde_json::to_value(s).unwrap_or_default()
    }
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct DelayCheck {
    /// Sample and placement pairs compared.
    pub checked: u64,
    /// Of those, the ones off the schedule by more than 1e-9 s (a live change shows here).
    pub mismatches: u64,
    pub worst_error_s: f64,
    pub first_mismatch_t: Option<f64>,
}

fn check_delays(
    sc: &Scenario,
    p: &plant_proc::Params,
    live: &[rig_vocab::DelayEvent],
    ss: &[PlantSample],
    eps: bool,
) -> DelayCheck {
    let declared = sc.schedule(p);
    let events = declared.events.iter().chain(live).copied().collect();
    let sched = plant_proc::inject::DelaySchedule::new(declared.initial, events);
    let dt = 1.0 / sc.rate_hz;
    let mut c = DelayCheck::default();
    for s in ss {
        // Only the EPS has a delay of its own (its output tau).
        let plant = eps.then(|| (Placement::Plant, s.y_true[rig_vocab::state::TAU]));
        let paths = [(Placement::Measurement, s.tau_meas), (Placement::Command, s.tau_cmd)];
        for (pl, got) in plant.into_iter().chain(paths) {
            let err = (got - sched.expected(pl, s.t, dt)).abs();
            c.checked += 1;
            if err.is_nan() || err > 1e-9 {
                c.mismatches += 1;
                c.worst_error_s =
                    c.worst_error_s.max(if err.is_nan() { f64::INFINITY } else { err });
                c.first_mismatch_t.get_or_insert(s.t);
            }
        }
    }
    c
}

/// Why a run failed, from how it ended (pure, so that every way is unit-tested).
pub fn run_failures(
    plant_exit: Option<i32>,
    controller_exit: Option<i32>,
    interrupted: bool,
    swap_error: Option<&str>,
    samples: u64,
    completed: bool,
) -> Vec<String> {
    let mut f = Vec::new();
    let exit = |who: &str, e: Option<i32>| match e {
        Some(0) => None,
        Some(-1) => Some(format!("the {who} was ended by a signal")),
        Some(c) => Some(format!("the {who} exited with {c}")),
        None => Some(format!("the {who} did not end and was killed")),
    };
    f.extend(exit("plant", plant_exit));
    f.extend(exit("controller", controller_exit));
    if interrupted {
        f.push("interrupted (Ctrl-C or SIGTERM)".into());
    }
    if let Some(e) = swap_error {
        f.push(format!("swap: {e}"));
    }
    if samples == 0 {
        f.push("no sample arrived".into());
    } else if !completed {
        f.push("the plant's final sample never arrived".into());
    }
    f
}

/// Whether the answer to sample `k` falls in a SIGKILL swap's handover, after the killed
/// controller's last answer the monitor saw and before its successor's first.
pub fn killed_in_flight(k: u64, swaps: &[SwapRecord]) -> bool {
    swaps.iter().any(|w| {
        w.kill && w.last_old_seq.is_some_and(|a| k > a) && w.first_new_seq.is_none_or(|b| k < b)
    })
}

/// An incomplete record of commands fails the run: its figures would not be the loop's.
pub fn record_failure(unrecorded: u64, recorded: u64) -> Option<String> {
    (unrecorded > 0).then(|| {
        format!(
            "the monitor's record of commands is incomplete: {unrecorded} commands the plant \
             applied were never seen ({recorded} recorded)"
        )
    })
}

/// How the plant and the controller in charge ended their part of the run: an exit code
/// (-1: by a signal), or None when still running and killed. A campaign worker's process that
/// serves on after a cell's final sample ended that cell well: 0.
#[derive(Debug, Clone)]
pub struct Exits {
    pub plant: Option<i32>,
    pub controller: Option<i32>,
    /// The plant's own last error line, when it wrote one (an FMU's failed step, a refused
    /// configuration): the reason its exit gives.
    pub plant_error: Option<String>,
}

/// The failures with the plant's own reason after its non-zero exit.
fn with_plant_reason(mut failures: Vec<String>, reason: Option<&str>) -> Vec<String> {
    if let Some(why) = reason {
        for f in failures.iter_mut().filter(|f| f.starts_with("the plant exited with")) {
            f.push_str(": ");
            f.push_str(why);
        }
    }
    failures
}

/// What ran, known before the run starts.
pub struct Provenance {
    pub instance: String,
    pub plant: super::children::PlantStart,
    pub controller_command: Vec<String>,
    pub signals: shm_schema::Signals,
    pub started_unix_s: f64,
    /// When the processes were started.
    pub started: std::time::Instant,
}

/// Why the run failed: how its processes ended (the plant's own reason with its exit), and
/// the commands it applied that the record lacks.
fn failures_of(
    w: &Watch,
    sw: &Swaps,
    exits: &Exits,
    interrupted: bool,
    unrecorded_commands: u64,
) -> Vec<String> {
    let failures = run_failures(
        exits.plant,
        exits.controller,
        interrupted,
        sw.error.as_deref(),
        w.tally.samples,
        w.done(),
    );
    with_plant_reason(failures, exits.plant_error.as_deref())
        .into_iter()
        .chain(record_failure(unrecorded_commands, w.tally.commands))
        .collect()
}

/// The summary of a finished run, its checks not judged yet.
pub fn build(
    sc: &Scenario,
    params: &plant_proc::Params,
    what: Provenance,
    w: &mut Watch,
    sw: Swaps,
    exits: Exits,
    interrupted: bool,
) -> Summary {
    let ss = &w.samples;
    let tally = &w.tally;
    let unrecorded = tally.unrecorded();
    let in_flight = unrecorded.iter().filter(|k| killed_in_flight(**k, &sw.records)).count() as u64;
    let last = tally.last.as_ref();
    let unrecorded_commands = unrecorded.len() as u64 - in_flight;
    let failures = failures_of(w, &sw, &exits, interrupted, unrecorded_commands);
    let eps = what.signals == shm_schema::Signals::eps();
    Summary {
        scenario: sc.name.clone(),
        instance: what.instance,
        plant_command: what.plant.command,
        plant_config: Some(what.plant.config),
        signals: Some(what.signals),
        controller_command: what.controller_command,
        schema_version: shm_schema::SCHEMA_VERSION,
        monitor_version: env!("CARGO_PKG_VERSION").to_string(),
        started_unix_s: what.started_unix_s,
        mode: sc.mode,
        rate_hz: sc.rate_hz,
        samples: tally.samples,
        commands: tally.commands,
        recorded_every: sc.record_every.max(1) as u64,
        analysed_every: w.thin,
        sample_gaps: tally.sample_gaps,
        command_gaps: tally.command_gaps,
        overruns: last.map_or(0, |s| s.overruns),
        watchdog_events: last.map_or(0, |s| s.watchdog_events),
        rejected_commands: last.map_or(0, |s| s.rejected_commands),
        late_commands: last.map_or(0, |s| s.late_commands),
        foreign_commands: last.map_or(0, |s| s.foreign_commands),
        foreign_pids: w.foreign_pids.clone(),
        unrecorded_commands,
        recording_stalls: 0,
        recording_encoded_after_s: None,
        killed_in_flight: in_flight,
        fallback_periods: tally.fallback_periods,
        held_periods: tally.held_periods,
        period_jitter_ns: tally.jitter.percentiles(),
        wake_latency_ns: tally.wake.percentiles(),
        round_trip_ns: tally.rtt.percentiles(),
        measurement_hop_ns: tally.hops.measurement.percentiles(),
        controller_exec_ns: tally.exec.percentiles(),
        command_hop_ns: tally.hops.command.percentiles(),
        beyond_host: BeyondHost::of(&tally.beyond),
        controllers: tally.controllers.clone(),
        fault_periods: tally.fault_periods,
        dropout_periods: tally.dropout_periods,
        delay_check: check_delays(sc, params, &w.live_delays, ss, eps),
        certificate: w.coverage.take().map(crate::coverage::Coverage::finish),
        layout: None,
        live_controls: w.live_controls.clone(),
        verdict: eps.then(|| run_verdict(sc, params, ss)),
        swaps: sw.records,
        census_start: sw.census_start,
        census_end: sw.census_end,
        swap_error: sw.error.clone(),
        plant_exit: exits.plant,
        controller_exit: exits.controller,
        interrupted,
        completed: w.done(),
        wall_s: what.started.elapsed().as_secs_f64(),
        failures,
        checks: Vec::new(),
    }
}

/// The stability verdict (docs/stability.md) from the recorded samples' true states.
fn run_verdict(sc: &Scenario, params: &plant_proc::Params, ss: &[PlantSample]) -> Verdict {
    let t: Vec<f64> = ss.iter().map(|s| s.t).collect();
    let x: Vec<plant_proc::model::State> =
        ss.iter().map(|s| plant_proc::model::State::from_column_slice(&s.y_true[..8])).collect();
    let ts: Vec<f64> = ss.iter().map(|s| s.y_true[rig_vocab::state::T_SEN]).collect();
    let t_off = sc.excitation_end.unwrap_or(sc.duration);
    verdict(
        params,
        &t,
        &x,
        &ts,
        sc.excitation_end,
        sc.excitation_freq(),
        sc.ripple_from.unwrap_or(t_off / 2.0),
    )
}

#[cfg(test)]
mod tests {
    use super::{killed_in_flight, run_failures};
    use crate::swap::SwapRecord;

    #[test]
    fn only_a_killed_controllers_last_answer_may_be_missing() {
        let w = |kill| SwapRecord {
            kill,
            last_old_seq: Some(10),
            first_new_seq: Some(20),
            ..Default::default()
        };
        assert!(killed_in_flight(11, &[w(true)]));
        assert!(!killed_in_flight(11, &[w(false)]), "a graceful stop sends whole");
        assert!(!killed_in_flight(10, &[w(true)]) && !killed_in_flight(20, &[w(true)]));
        assert!(!killed_in_flight(11, &[]));
    }

    #[test]
    fn a_whole_run_has_no_failures() {
        assert!(run_failures(Some(0), Some(0), false, None, 501, true).is_empty());
        let failed = run_failures(Some(1), Some(0), false, None, 9, true);
        let why = Some("the plant's step at t = 0.2 s: fmi2DoStep: error");
        assert_eq!(
            super::with_plant_reason(failed.clone(), why),
            ["the plant exited with 1: the plant's step at t = 0.2 s: fmi2DoStep: error"]
        );
        assert_eq!(super::with_plant_reason(failed.clone(), None), failed);
    }

    #[test]
    fn every_way_a_run_can_fail_is_named() {
        let f = |p, c, i, s, n, done| run_failures(p, c, i, s, n, done).join("; ");
        assert_eq!(f(Some(1), Some(0), false, None, 9, true), "the plant exited with 1");
        assert_eq!(
            f(Some(0), Some(-1), false, None, 9, true),
            "the controller was ended by a signal"
        );
        assert_eq!(f(None, Some(0), false, None, 9, true), "the plant did not end and was killed");
        assert_eq!(f(Some(0), Some(0), true, None, 9, true), "interrupted (Ctrl-C or SIGTERM)");
        assert_eq!(
            f(Some(0), Some(0), false, Some("x: cannot start"), 9, true),
            "swap: x: cannot start"
        );
        assert_eq!(f(Some(0), Some(0), false, None, 0, false), "no sample arrived");
        assert_eq!(
            f(Some(0), Some(0), false, None, 9, false),
            "the plant's final sample never arrived"
        );
    }
}
