//! The controller process: wait for a sample, compute the law, publish the command.

use crate::law::{ControlLaw, Measurement};
use iceoryx2::prelude::*;
use plant_proc::model::State;
use rig_vocab::{Inputs, RigError, N_STATES, STATE_NAMES};
use shm_schema::{flags, name16, now_ns, CtrlCommand, PlantSample, Rig};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

static TERM: AtomicBool = AtomicBool::new(false);

extern "C" fn on_term(_: libc::c_int) {
    TERM.store(true, Ordering::Relaxed);
}

/// How the controller waits for the next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitMode {
    /// Busy in real time; in lockstep busy for the first LOCKSTEP_SPIN_POLLS empty polls, then
    /// yielding (the default): a lockstep loop's two ends hand each step to each other, and
    /// when more processes poll than there are cores (campaign cells side by side) a spinning
    /// end keeps the core its partner needs for a whole time slice; sharing a core with the
    /// plant (`--shared-core`, a campaign worker's rig) it yields from the first
    /// (`lockstep_spin_polls`). The plant waits the same way.
    Auto,
    /// Spin on the subscriber (lowest latency, one core busy).
    Busy,
    /// Poll, yielding the CPU between polls.
    Yield,
    /// Sleep in an iceoryx2 WaitSet on the plant's `plant/sample-ready` event.
    Event,
}

impl std::str::FromStr for WaitMode {
    type Err = rig_vocab::SpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "auto" => Ok(Self::Auto),
            "busy" => Ok(Self::Busy),
            "yield" => Ok(Self::Yield),
            "event" => Ok(Self::Event),
            _ => Err(rig_vocab::SpecError::new(
                "wait mode",
                s,
                "expected auto, busy, yield or event",
            )),
        }
    }
}

impl WaitMode {
    /// The mode for a rig in lockstep or not: Auto is Busy in real time.
    pub fn resolve(self, lockstep: bool) -> Self {
        match (self, lockstep) {
            (Self::Auto, false) => Self::Busy,
            (m, _) => m,
        }
    }
}

#[derive(Debug, Clone)]
pub struct CtrlConfig {
    pub instance: String,
    pub wait: WaitMode,
    /// A plant silent for this long is taken as gone.
    pub idle_timeout: Duration,
    pub name: String,
    /// Test mode: corrupt commands on purpose (NaN, ±inf, 1e12 A, stale and repeated sequence
    /// numbers) to exercise the plant's command validation.
    pub rogue: bool,
    /// Test mode: spin this long per command, a controller too slow for the rate (ns).
    pub slow_ns: u64,
    /// Cells back to back: the final sample does not end the process; the next sample 0
    /// begins a new cell, with the law reset as at start.
    pub cells: bool,
    /// The plant shares this process's core: in lockstep, Auto yields at once.
    pub shared_core: bool,
}

#[derive(Debug, Clone, Default)]
pub struct CtrlStats {
    pub commands: u64,
    /// Samples passed over because a newer one was already waiting.
    pub skipped: u64,
    pub worst_exec_ns: u64,
}

/// Where the EPS laws find their inputs among the plant's outputs, and their current among
/// its inputs: bound by name from the run's signals (rig/signals) once, before the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Binding {
    x: [usize; N_STATES],
    t_sen: usize,
    v: usize,
    /// The index of I_m among the plant's inputs, and how many it has.
    i_m: usize,
    n_u: u32,
}

impl Binding {
    /// The binding of the EPS laws to a plant's signals, or a one-line error naming what the
    /// plant lacks.
    pub fn of(sig: &shm_schema::Signals) -> Result<Self, RigError> {
        let who = "ctrl-proc's EPS law";
        let names: [&str; N_STATES + 2] = std::array::from_fn(|i| {
            if i < N_STATES {
                STATE_NAMES[i]
            } else {
                ["T_sen", "v"][i - N_STATES]
            }
        });
        let at = sig.bind_outputs(names, who).map_err(|e| RigError::usage(e.0))?;
        let i_m = sig.input("I_m").ok_or_else(|| {
            RigError::usage(format!(
                "{who} drives the plant input I_m, which this plant does not have"
            ))
        })?;
        Ok(Self {
            x: std::array::from_fn(|i| at[i]),
            t_sen: at[N_STATES],
            v: at[N_STATES + 1],
            i_m,
            n_u: sig.inputs.len() as u32,
        })
    }
}

/// What answers a sample: the inputs the plant is to get for it. `answer` is the real-time
/// path: it allocates nothing, takes no lock and does no I/O.
pub trait Answer {
    /// Back to the state of the start (integrators, an FMU's state), before a run or a cell.
    fn reset(&mut self);
    /// The plant's inputs answering sample `s` (read in place), and how many the plant has;
    /// `first`: the first sample this controller answers (a swap's successor joins a running
    /// loop when its seq is not 0).
    fn answer(&mut self, s: &PlantSample, first: bool, dt: f64) -> Result<(Inputs, u32), RigError>;
}

/// One of ctrl-proc's EPS laws, bound to the plant's signals by name.
pub struct EpsLaw<'a> {
    pub law: &'a mut dyn ControlLaw,
    pub binding: Binding,
}

impl Answer for EpsLaw<'_> {
    fn reset(&mut self) {
        self.law.reset();
    }

    /// The law reads the state, T_sen and v where the binding found them, for the EPS two of
    /// the sample's cache lines (bytes 0-119); `u_applied` only when joining a running loop.
    /// Each line read is a transfer from the plant's core inside the round trip.
    #[inline]
    fn answer(&mut self, p: &PlantSample, first: bool, dt: f64) -> Result<(Inputs, u32), RigError> {
        let b = &self.binding;
        let x = State::from_fn(|i, _| p.y[b.x[i]]);
        let m = Measurement { t: p.t, x, t_sen: p.y[b.t_sen], v: p.y[b.v] };
        if first && p.seq > 0 {
            self.law.take_over(p.u_applied[b.i_m], &m, dt);
        }
        let mut u = Inputs::default();
        u[b.i_m] = self.law.update(&m, dt);
        Ok((u, b.n_u))
    }
}

/// A controller given as an FMU (FMI 2.0 or 3.0 Co-Simulation): each sample sets its inputs
/// from the sample's outputs, steps it one period (one doStep), and its outputs are the
/// command's inputs, each bound by name.
pub struct FmuController {
    fmu: plant_fmu::FmuPlant,
    /// For each FMU input, the sample output it reads; for each FMU output, the plant input
    /// it drives.
    from: Vec<usize>,
    to: Vec<usize>,
    n_u: u32,
    /// The FMU's inputs and outputs, made once.
    u: Vec<f64>,
    y: Vec<f64>,
}

/// An FMU controller's binding: FMU input = sample output, FMU output = plant input, by name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FmuBinding {
    pub file: std::path::PathBuf,
    pub inputs: Vec<(String, String)>,
    pub outputs: Vec<(String, String)>,
    pub set: Vec<(String, f64)>,
}

impl FmuController {
    /// Loads the FMU and binds it to the plant's `sig` (a one-line error names what is
    /// missing: a variable of the FMU's, or a signal of the plant's).
    pub fn load(b: &FmuBinding, sig: &shm_schema::Signals, dt: f64) -> Result<Self, RigError> {
        let usage = |e: String| RigError::usage(e);
        let mapping = plant_fmu::FmuMapping {
            inputs: b.inputs.iter().map(|(v, _)| v.clone()).collect(),
            outputs: b.outputs.iter().map(|(v, _)| v.clone()).collect(),
            set: b.set.clone(),
        };
        // Each bound signal's index among the plant's `list`, or the error naming what it has.
        let bind =
            |pairs: &[(String, String)], what: &str, list: &[shm_schema::signals::SignalName]| {
                pairs
                    .iter()
                    .map(|(_, name)| {
                        list.iter().position(|x| &x.name == name).ok_or_else(|| {
                            let have: Vec<&str> = list.iter().map(|x| x.name.as_str()).collect();
                            usage(format!(
                                "{}: the plant has no {what} '{name}' (it has {})",
                                b.file.display(),
                                have.join(", ")
                            ))
                        })
                    })
                    .collect::<Result<Vec<usize>, RigError>>()
            };
        let from = bind(&b.inputs, "output", &sig.outputs)?;
        let to = bind(&b.outputs, "input", &sig.inputs)?;
        let fmu = plant_fmu::FmuPlant::load_named(&b.file, &mapping, dt, "controller")
            .map_err(|e| usage(e.to_string()))?;
        let (u, y) = (vec![0.0; from.len()], vec![0.0; to.len()]);
        Ok(Self { fmu, from, to, n_u: sig.inputs.len() as u32, u, y })
    }
}

impl Answer for FmuController {
    fn reset(&mut self) {
        use plant_model::system::PlantSystem as _;
        self.fmu.reset();
    }

    #[inline]
    fn answer(
        &mut self,
        p: &PlantSample,
        _first: bool,
        _dt: f64,
    ) -> Result<(Inputs, u32), RigError> {
        use plant_model::system::PlantSystem as _;
        for (u, &i) in self.u.iter_mut().zip(&self.from) {
            *u = p.y[i];
        }
        self.fmu
            .step(&self.u)
            .map_err(|e| RigError::run(format!("the controller FMU at t = {} s: {e}", p.t)))?;
        self.fmu.read(&mut self.y);
        let mut out = Inputs::default();
        for (&y, &i) in self.y.iter().zip(&self.to) {
            out[i] = y;
        }
        Ok((out, self.n_u))
    }
}

/// What the controller keeps of a sample's header while it holds the sample in place.
#[derive(Clone, Copy)]
struct Seen {
    seq: u64,
    flags: u32,
    t_pub_ns: u64,
}

impl Seen {
    #[inline]
    fn of(p: &PlantSample) -> Self {
        Self { seq: p.seq, flags: p.flags, t_pub_ns: p.t_pub_ns }
    }
}

fn send_err(e: impl std::fmt::Debug) -> RigError {
    RigError::run(format!("iceoryx2: send: {e:?}"))
}

type Ipc = ipc::Service;
type Subscriber = iceoryx2::port::subscriber::Subscriber<Ipc, PlantSample, ()>;
type Publisher = iceoryx2::port::publisher::Publisher<Ipc, CtrlCommand, ()>;

/// Serves the rig with one of ctrl-proc's EPS laws until the plant's final sample, or fails
/// when the plant goes silent.
pub fn run(law: &mut dyn ControlLaw, cfg: &CtrlConfig) -> Result<CtrlStats, RigError> {
    run_with(cfg, |sig, _| Ok(Box::new(EpsLaw { law, binding: Binding::of(sig)? })))
}

/// Serves the rig with what `make` builds from the run's signals and period, until the
/// plant's final sample.
pub fn run_with<'a>(
    cfg: &CtrlConfig,
    make: impl FnOnce(&shm_schema::Signals, f64) -> Result<Box<dyn Answer + 'a>, RigError>,
) -> Result<CtrlStats, RigError> {
    let role = format!("ctrl-{}", std::process::id());
    let rig = Rig::new(&cfg.instance, &role)?;
    rig.clean_stale();
    let info = rig.wait_info(cfg.idle_timeout)?;
    let dt = 1.0 / info.rate_hz;
    let mut law = make(&rig.wait_signals(cfg.idle_timeout)?, dt)?;
    let wait = cfg.wait.resolve(info.lockstep != 0);
    // Event wake-up: a listener in a WaitSet, with a timeout so that a silent plant is noticed.
    // Made before the subscriber: the plant looks for listeners when a subscriber joins.
    // Only in that mode: a listener makes the plant's notify a system call per sample, which
    // the polling modes would pay in round trip for nothing.
    let listener = if wait == WaitMode::Event {
        let ready = rig.sample_ready()?;
        Some(
            ready
                .listener_builder()
                .create()
                .map_err(|e| RigError::run(format!("iceoryx2: listener: {e:?}")))?,
        )
    } else {
        None
    };
    let sub = rig
        .samples()?
        .subscriber_builder()
        .create()
        .map_err(|e| RigError::run(format!("iceoryx2: subscriber: {e:?}")))?;
    // Two loans: the next command's, held while waiting, and one for the rogue mode's extras.
    let publisher = rig
        .commands()?
        .publisher_builder()
        .max_loaned_samples(2)
        .create()
        .map_err(|e| RigError::run(format!("iceoryx2: publisher: {e:?}")))?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| RigError::run(format!("iceoryx2: waitset: {e:?}")))?;
    let _guard = match &listener {
        Some(l) => Some(
            waitset
                .attach_notification(l)
                .map_err(|e| RigError::run(format!("iceoryx2: waitset attach: {e:?}")))?,
        ),
        None => None,
    };
    law.reset();
    // SAFETY: installs an async-signal-safe handler that only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGTERM, on_term as *const () as libc::sighandler_t);
    }
    let idle = Idle {
        cfg,
        wait,
        waitset: &waitset,
        listener: listener.as_ref(),
        nap: cfg.idle_timeout.min(Duration::from_millis(100)),
        idle_ns: cfg.idle_timeout.as_nanos() as u64,
        polls: 0,
        empty: 0,
    };
    serve(law.as_mut(), cfg, dt, &sub, &publisher, idle)
}

/// Waiting between samples, as `--wait` asks, and noticing a plant gone silent.
struct Idle<'a> {
    cfg: &'a CtrlConfig,
    /// `cfg.wait` resolved for this rig's mode.
    wait: WaitMode,
    waitset: &'a WaitSet<Ipc>,
    listener: Option<&'a iceoryx2::port::listener::Listener<Ipc>>,
    nap: Duration,
    idle_ns: u64,
    polls: u32,
    /// Polls since the last sample (Auto spins, then yields).
    empty: u32,
}

impl Idle<'_> {
    /// One wait with no sample there; an error once the plant has been silent too long
    /// (since `last_ns`).
    fn wait(&mut self, last_ns: u64) -> Result<(), RigError> {
        // The clock is read every few thousand polls only (a read costs as much as a poll).
        self.polls = self.polls.wrapping_add(1);
        self.empty = self.empty.saturating_add(1);
        let cfg = self.cfg;
        let spinning = matches!(self.wait, WaitMode::Busy | WaitMode::Auto);
        if (!spinning || self.polls.is_multiple_of(4096))
            && now_ns().saturating_sub(last_ns) > self.idle_ns
        {
            return Err(RigError::run(format!(
                "no sample from the plant of rig '{}' for {:.1} s: the plant is gone",
                cfg.instance,
                cfg.idle_timeout.as_secs_f64()
            )));
        }
        match self.wait {
            WaitMode::Auto
                if self.empty > rig_vocab::defaults::lockstep_spin_polls(cfg.shared_core) =>
            {
                std::thread::yield_now()
            }
            WaitMode::Auto | WaitMode::Busy => std::hint::spin_loop(),
            WaitMode::Yield => std::thread::yield_now(),
            WaitMode::Event => {
                let _ = self.waitset.wait_and_process_once_with_timeout(
                    |_| CallbackProgression::Continue,
                    self.nap,
                );
                // Consume the notifications; the samples are read above.
                if let Some(l) = self.listener {
                    let _ = l.try_wait(|_| {});
                }
            }
        }
        Ok(())
    }
}

/// The rogue test mode: a command corrupted by the sample's number, or extra commands sent
/// before it (a stale answer, then the valid one twice: a repeat).
fn rogue(
    cmd: &mut CtrlCommand,
    send: impl Fn(CtrlCommand) -> Result<(), RigError>,
) -> Result<(), RigError> {
    match cmd.answers_seq % 6 {
        1 => cmd.u[0] = f64::NAN,
        2 => cmd.u[0] = f64::INFINITY,
        3 => cmd.u[0] = f64::NEG_INFINITY,
        4 => cmd.u[0] = 1e12,
        5 => {
            send(CtrlCommand { answers_seq: cmd.answers_seq.saturating_sub(3), ..*cmd })?;
            send(*cmd)?;
        }
        _ => {}
    }
    Ok(())
}

/// A received sample, held in place until its answer is out.
type Received = iceoryx2::sample::Sample<Ipc, PlantSample, ()>;

/// The controller's loop: receive, compute, publish, per sample.
///
/// The phases are functions, but their order is the measured one and must stay
/// (docs/performance.md): the next command's chunk is loaned and written while waiting, not
/// between receipt and publish; the sample is read in place and released only after the
/// command is out (the release writes to the plant's side); a newer sample is looked for only
/// when this one is stale.
fn serve(
    law: &mut dyn Answer,
    cfg: &CtrlConfig,
    dt: f64,
    sub: &Subscriber,
    publisher: &Publisher,
    mut idle: Idle,
) -> Result<CtrlStats, RigError> {
    let stale_ns = (0.5e9 * dt) as u64;
    let name = name16(&cfg.name);
    let mut stats = CtrlStats::default();
    let mut last_ns = now_ns();
    let mut first = true;
    let loan = || {
        publisher
            .loan_uninit()
            .map(|c| c.write_payload(CtrlCommand::default()))
            .map_err(|e| RigError::run(format!("iceoryx2: loan: {e:?}")))
    };
    // The next command's chunk is loaned, and written once, while waiting: a loan first takes
    // back the chunks every subscriber has returned (reads from the plant's and the monitor's
    // cores), which measured about 190 ns of the command hop at 10 kHz when done between receipt
    // and publish; the early write takes the chunk's line from the cores that last read it
    // (another 40-65 ns at 10 kHz, 140-200 ns at 1 kHz in 2 of 3 interleaved runs).
    let mut ahead = loan()?;
    loop {
        if TERM.load(Ordering::Relaxed) {
            // Asked to make way (a graceful swap): the last answer is out, leave.
            return Ok(stats);
        }
        // Receive.
        let received =
            sub.receive().map_err(|e| RigError::run(format!("iceoryx2: receive: {e:?}")))?;
        let Some(sample) = received else {
            idle.wait(last_ns)?;
            continue;
        };
        idle.empty = 0;
        let t_recv = now_ns();
        last_ns = t_recv;
        let (s, held, t_recv) = newest(sub, sample, t_recv, stale_ns, &mut stats.skipped);
        if !first && s.seq == 0 {
            // The next cell (cells back to back): as fresh as a new process.
            law.reset();
            first = true;
        }
        let last = s.flags & flags::FINAL != 0 && !cfg.cells;
        if s.flags & flags::DROPOUT != 0 {
            // No measurement this period (docs/protocol.md): do not answer.
            if last {
                return Ok(stats);
            }
            continue;
        }
        // Compute.
        let u = law.answer(&held, first, dt)?;
        first = false;
        let mut cmd = answer(&s, u, t_recv, cfg.slow_ns, name);
        stats.worst_exec_ns = stats.worst_exec_ns.max(cmd.exec_ns);
        // Publish, then release the sample, then loan the next chunk.
        if cfg.rogue {
            rogue(&mut cmd, |c| publisher.send_copy(c).map(drop).map_err(send_err))?;
        }
        let mut chunk = ahead;
        *chunk.payload_mut() = cmd;
        chunk.send().map_err(send_err)?;
        drop(held);
        ahead = loan()?;
        stats.commands += 1;
        if last {
            return Ok(stats);
        }
    }
}

/// The sample to answer and when it was received: this one, or, when it is stale (a slow
/// law, a busy core: the controller is behind), the newest one waiting, received now (the
/// others counted in `skipped`), so that the command's receipt stamp and the controller's
/// turn are those of the sample it answers.
#[inline]
fn newest(
    sub: &Subscriber,
    sample: Received,
    t_recv: u64,
    stale_ns: u64,
    skipped: &mut u64,
) -> (Seen, Received, u64) {
    let mut s = Seen::of(&sample);
    let mut held = sample;
    let mut t = t_recv;
    if t_recv.saturating_sub(s.t_pub_ns) > stale_ns {
        while let Ok(Some(newer)) = sub.receive() {
            t = now_ns();
            s = Seen::of(&newer);
            held = newer;
            *skipped += 1;
        }
    }
    (s, held, t)
}

/// The command answering `s` with the plant's `n_u` inputs `u`, stamped; `slow_ns` pads the
/// turn (tests).
#[inline]
fn answer(
    s: &Seen,
    (u, n_u): (Inputs, u32),
    t_recv: u64,
    slow_ns: u64,
    controller: [u8; 16],
) -> CtrlCommand {
    while slow_ns > 0 && now_ns() - t_recv < slow_ns {
        std::hint::spin_loop();
    }
    // The whole turn, receipt to publish: one clock read fewer than timing the law alone.
    let t_done = now_ns();
    CtrlCommand {
        answers_seq: s.seq,
        t_recv_ns: t_recv,
        t_pub_ns: t_done,
        exec_ns: t_done - t_recv,
        controller,
        n_u,
        _pad: 0,
        u,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_schema::Signals;

    /// The EPS law binds by name wherever the plant puts its signals, and refuses a plant
    /// without them in one line that names what is missing and what there is.
    #[test]
    fn the_eps_law_binds_by_name_and_names_what_a_plant_lacks() {
        let b = Binding::of(&Signals::eps()).unwrap();
        assert_eq!((b.x, b.t_sen, b.v, b.i_m, b.n_u), ([0, 1, 2, 3, 4, 5, 6, 7], 8, 10, 0, 1));
        let mut shuffled = Signals::eps();
        shuffled.outputs.reverse();
        shuffled
            .inputs
            .insert(0, shm_schema::signals::SignalName { name: "aux".into(), unit: "".into() });
        let b = Binding::of(&shuffled).unwrap();
        assert_eq!((b.x[0], b.t_sen, b.v, b.i_m, b.n_u), (11, 3, 1, 1, 2));
        let motor = Signals::new([("i", "A"), ("omega", "rad/s")], [("V", "V")]).unwrap();
        let e = Binding::of(&motor).unwrap_err().msg;
        assert!(e.starts_with("ctrl-proc's EPS law needs the plant outputs theta_c,"), "{e}");
        assert!(e.ends_with("(it has i, omega)") && !e.contains('\n'), "{e}");
        let mut no_current = Signals::eps();
        no_current.inputs[0].name = "V".into();
        let e = Binding::of(&no_current).unwrap_err().msg;
        assert_eq!(
            e,
            "ctrl-proc's EPS law drives the plant input I_m, which this plant does not have"
        );
    }
}
