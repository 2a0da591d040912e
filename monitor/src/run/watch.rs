//! Watching the loop: every sample and command the rig publishes goes through the tally (so
//! that counts and latency figures cover all of them); every Nth is kept for the run folder.

use crate::record::events::{self, Event, Level};
use crate::record::Recorder;
use crate::tally::Tally;
use rig_vocab::DelayEvent;
use shm_schema::origin::{Origins, Pid};
use shm_schema::wire::{delay_of, fault_of};
use shm_schema::{control, flags, refusal, ControlReply, CtrlCommand, PlantSample};
use std::time::Instant;

type Ipc = iceoryx2::prelude::ipc::Service;
pub type Subscriber<T> = iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>;
pub type Service<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>;

/// The most samples the analysis copy holds: beyond, it is thinned (every other one dropped,
/// and half as many kept from then on), so that the monitor's memory stays flat however long
/// the run; 2^18 samples and their commands are about 164 MB (536 and 88 bytes each).
pub const MAX_ANALYSED: usize = 1 << 18;

pub struct Watch {
    pub tally: Tally,
    /// The analysis copy (verdict, delay check, swap handovers, plots): every
    /// `every * thin`-th sample (and the final one) and command.
    pub samples: Vec<PlantSample>,
    pub commands: Vec<CtrlCommand>,
    every: u64,
    /// 1, then 2, 4, ... once the copy reached MAX_ANALYSED.
    pub thin: u64,
    /// When the plant's final sample arrived.
    pub done_at: Option<Instant>,
    /// When the first command arrived (a swap plan's clock starts there).
    pub first_cmd_at: Option<Instant>,
    /// The final sample's number, and the newest sample a run's command answered: once
    /// they meet, nothing of the run is still on its way (a worker's next cell may start).
    pub final_seq: Option<u64>,
    pub newest_answered: Option<u64>,
    /// Whose commands are the run's: the controllers this monitor started, as the plant
    /// judges them (docs/protocol.md, "Handshake"). Others are counted, not recorded.
    pub origins: Origins,
    pub foreign_commands: u64,
    /// The processes those came from.
    pub foreign_pids: Vec<Pid>,
    /// Live controls the plant answered during the run, and the delay changes among them
    /// that it applied (they join the schedule the delay check compares against).
    pub live_controls: Vec<LiveControl>,
    pub live_delays: Vec<DelayEvent>,
    /// The recording the kept samples and commands, and the events, stream to (none for a
    /// campaign cell).
    pub rec: Option<Recorder>,
    scheduled: events::Scheduled,
    /// The loop delay of every period against the controller's certificate, when it has a
    /// delay bound (summary.json `certificate`).
    pub coverage: Option<crate::coverage::Coverage>,
    /// The counters' rises, gathered into one event per burst.
    pub bursts: events::Bursts,
    /// The plant's output names, in order: what a fault's channel number stands for.
    pub outputs: Vec<String>,
}

/// One live control as the plant answered it.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct LiveControl {
    /// Simulated time from which it applies (s).
    pub t: f64,
    /// What was asked, e.g. "set-delay command const:0.0005".
    pub control: String,
    pub accepted: bool,
    /// The plant's reason when refused.
    pub reason: String,
}

/// What one drain saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Drained {
    pub samples: usize,
    pub commands: usize,
}

impl Drained {
    pub fn idle(self) -> bool {
        self.samples == 0 && self.commands == 0
    }
}

impl Watch {
    /// `expected` samples at most are kept, of which every `every`-th; `scheduled` are the
    /// scenario's delay changes, events once the samples reach them.
    pub fn new(
        tally: Tally,
        expected: usize,
        every: u64,
        origins: Origins,
        rec: Option<Recorder>,
        scheduled: Vec<DelayEvent>,
    ) -> Self {
        // Reserved up to the cap: a run may stop early, and the copy never holds more.
        let keep = (expected / every as usize + 2).min(MAX_ANALYSED + 1);
        Self {
            tally,
            samples: Vec::with_capacity(keep),
            commands: Vec::with_capacity(keep),
            every,
            thin: 1,
            done_at: None,
            first_cmd_at: None,
            final_seq: None,
            newest_answered: None,
            origins,
            foreign_commands: 0,
            foreign_pids: Vec::new(),
            live_controls: Vec::new(),
            live_delays: Vec::new(),
            rec,
            scheduled: events::Scheduled::new(scheduled),
            coverage: None,
            bursts: events::Bursts::default(),
            outputs: Vec::new(),
        }
    }

    /// An event for the recording, if there is one.
    pub fn event(&self, e: Event) {
        if let Some(r) = &self.rec {
            r.event(e);
        }
    }

    /// The simulated time of the last sample seen.
    pub fn t(&self) -> f64 {
        self.tally.last.as_ref().map_or(0.0, |s| s.t)
    }

    /// The running figures to the recording (throttled unless `now`).
    pub fn publish_figures(&mut self, now: bool) {
        let t = self.t();
        if let Some(r) = &mut self.rec {
            r.figures(t, &self.tally, now);
        }
    }

    /// Takes everything both subscribers hold; `on_command` sees each command (the swaps
    /// note a successor's first answer).
    pub fn drain(
        &mut self,
        samples: &Subscriber<PlantSample>,
        commands: &Subscriber<CtrlCommand>,
        own: &super::Own,
        mut on_command: impl FnMut(&CtrlCommand),
    ) -> Drained {
        let command_service = &own.command_service;
        let mut d = Drained::default();
        while let Ok(Some(s)) = samples.receive() {
            d.samples += 1;
            self.sample(*s);
        }

        self.origins.learn(command_service);
        while let Ok(Some(c)) = commands.receive() {
            d.commands += 1;
            if let Err(pid) = self.origins.judge(command_service, c.header().publisher_id()) {
                self.foreign_commands += 1;
                let pid = pid.unwrap_or(-1);
                if !self.foreign_pids.contains(&pid) {
                    self.foreign_pids.push(pid);
                }
                continue;
            }
            let c: CtrlCommand = *c;
            self.command(c);
            on_command(&c);
        }
        while let Ok(Some(b)) = own.bridge_stamps.receive() {
            self.tally.beyond.stamp(&b);
        }
        d
    }

    fn sample(&mut self, s: PlantSample) {
        let last = s.flags & flags::FINAL != 0;
        if last && self.done_at.is_none() {
            self.done_at = Some(Instant::now());
            self.final_seq = Some(s.seq);
        }
        if let Some(r) = &self.rec {
            events::changes(self.tally.last.as_ref(), &s).into_iter().for_each(|e| r.event(e));
            self.bursts.feed(self.tally.last.as_ref(), &s).into_iter().for_each(|e| r.event(e));
            self.scheduled.reached(s.t).for_each(|e| r.event(e));
        }
        // Fed whether or not the run records (a campaign cell reports it too).
        let outside = self.coverage.as_mut().and_then(|c| c.feed(&s));
        if let (Some(r), Some(e)) = (&self.rec, outside) {
            r.event(e);
        }
        self.tally.sample(&s);
        if s.seq.is_multiple_of(self.every) || last {
            if let Some(r) = &self.rec {
                r.sample(&s);
            }
            if self.samples.len() >= MAX_ANALYSED {
                self.thin_out();
            }
            if (s.seq / self.every).is_multiple_of(self.thin) || last {
                self.samples.push(s);
            }
        }
    }

    fn command(&mut self, c: CtrlCommand) {
        self.tally.command(&c);
        self.newest_answered = self.newest_answered.max(Some(c.answers_seq));
        if c.answers_seq.is_multiple_of(self.every) {
            if let Some(r) = &self.rec {
                r.command(&c);
            }
            if (c.answers_seq / self.every).is_multiple_of(self.thin) {
                self.commands.push(c);
            }
        }
        self.first_cmd_at.get_or_insert_with(Instant::now);
    }

    /// Halves the analysis copy: what it keeps is every `2 * thin`-th recorded sample.
    fn thin_out(&mut self) {
        let (every, keep) = (self.every, 2 * self.thin);
        self.samples.retain(|s| (s.seq / every).is_multiple_of(keep));
        self.commands.retain(|c| (c.answers_seq / every).is_multiple_of(keep));
        self.thin = keep;
    }

    /// Notes the plant's answer to a live control.
    pub fn live_control(&mut self, r: ControlReply) {
        let c = &r.control;
        let delay = (c.command == control::SET_DELAY).then(|| delay_of(c)).flatten();
        let what = match (c.command, delay) {
            (control::SET_DELAY, Some((p, d))) => format!("set-delay {} {d}", p.name()),
            (control::SET_FAULT, _) => match fault_of(c, r.t) {
                Some(f) => {
                    let on = match f.channel {
                        rig_vocab::Channel::ALL => "all",
                        ch => self.outputs.get(ch.0 as usize).map_or("?", String::as_str),
                    };
                    format!("fault {} on {on} ({})", f.kind.name(), f.value)
                }
                None => "fault (malformed)".into(),
            },
            (control::CLEAR_FAULTS, _) => "clear faults".into(),
            (control::STOP, _) => "stop".into(),
            (control::HAND_OVER, _) => format!("hand over to pid {}", c.a),
            (code, _) => format!("control {code}"),
        };
        if let (Some((placement, profile)), 1) = (delay, r.accepted) {
            self.live_delays.push(DelayEvent { t: r.t, placement, profile });
        }
        let reason = if r.accepted == 1 { String::new() } else { refusal::text(r.reason).into() };
        self.event(if r.accepted == 1 {
            Event::new(r.t, Level::Info, "monitor", format!("live control: {what}"))
        } else {
            Event::new(
                r.t,
                Level::Warning,
                "monitor",
                format!("live control refused: {what}: {reason}"),
            )
        });
        self.live_controls.push(LiveControl {
            t: r.t,
            control: what,
            accepted: r.accepted == 1,
            reason,
        });
    }

    pub fn done(&self) -> bool {
        self.done_at.is_some()
    }

    /// Whether the final sample is in and its answer too.
    pub fn final_answered(&self) -> bool {
        self.final_seq.is_some_and(|f| self.newest_answered >= Some(f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rig_vocab::Mode;

    #[test]
    fn the_analysis_copy_is_thinned_at_its_cap_and_keeps_the_final_sample() {
        let mut w = Watch::new(
            Tally::new(1_000_000, Mode::Lockstep),
            10,
            1,
            Origins::new(None),
            None,
            vec![],
        );
        let n = 3 * MAX_ANALYSED as u64;
        for seq in 0..=n {
            let flags = if seq == n { flags::FINAL } else { 0 };
            w.sample(PlantSample { seq, t: seq as f64 * 1e-3, flags, ..Default::default() });
        }
        assert_eq!(w.thin, 4, "thinned twice");
        assert!(w.samples.len() <= MAX_ANALYSED + 1, "{}", w.samples.len());
        assert!(w.samples.iter().all(|s| s.seq % 4 == 0));
        assert_eq!(w.samples.last().map(|s| s.seq), Some(n), "the final sample stays");
        assert_eq!(w.tally.samples, n + 1, "the tally still sees every sample");
        let gaps = w.samples.windows(2).filter(|p| p[1].seq - p[0].seq != 4).count();
        assert_eq!(gaps, 0, "evenly spaced");
    }
}
