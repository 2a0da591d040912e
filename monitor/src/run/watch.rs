//! Watching the loop: every sample and command the rig publishes goes through the tally (so
//! that counts and latency figures cover all of them); every Nth is kept for the run folder.

use crate::tally::Tally;
use shm_schema::origin::{Origins, Pid};
use shm_schema::{flags, CurrentCommand, PlantSample};
use std::time::Instant;

type Ipc = iceoryx2::prelude::ipc::Service;
pub type Subscriber<T> = iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>;
pub type Service<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>;

pub struct Watch {
    pub tally: Tally,
    /// Every `every`-th sample (and the final one) and command.
    pub samples: Vec<PlantSample>,
    pub commands: Vec<CurrentCommand>,
    every: u64,
    /// When the plant's final sample arrived.
    pub done_at: Option<Instant>,
    /// When the first command arrived (a swap plan's clock starts there).
    pub first_cmd_at: Option<Instant>,
    /// Whose commands are the run's: the controllers this monitor started, as the plant
    /// judges them (docs/protocol.md, "Handshake"). Others are counted, not recorded.
    pub origins: Origins,
    pub foreign_commands: u64,
    /// The processes those came from.
    pub foreign_pids: Vec<Pid>,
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
    /// `expected` samples at most are kept, of which every `every`-th.
    pub fn new(tally: Tally, expected: usize, every: u64, origins: Origins) -> Self {
        // Reserved up to a million: the rest grows as it comes (a run may stop early).
        let keep = (expected / every as usize + 2).min(1 << 20);
        Self {
            tally,
            samples: Vec::with_capacity(keep),
            commands: Vec::with_capacity(keep),
            every,
            done_at: None,
            first_cmd_at: None,
            origins,
            foreign_commands: 0,
            foreign_pids: Vec::new(),
        }
    }

    /// Takes everything both subscribers hold; `on_command` sees each command (the swaps
    /// note a successor's first answer).
    pub fn drain(
        &mut self,
        samples: &Subscriber<PlantSample>,
        commands: &Subscriber<CurrentCommand>,
        command_service: &Service<CurrentCommand>,
        mut on_command: impl FnMut(&CurrentCommand),
    ) -> Drained {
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
            let c: CurrentCommand = *c;
            self.command(c);
            on_command(&c);
        }
        d
    }

    fn sample(&mut self, s: PlantSample) {
        let last = s.flags & flags::FINAL != 0;
        if last && self.done_at.is_none() {
            self.done_at = Some(Instant::now());
        }
        self.tally.sample(&s);
        if s.seq.is_multiple_of(self.every) || last {
            self.samples.push(s);
        }
    }

    fn command(&mut self, c: CurrentCommand) {
        self.tally.command(&c);
        if c.answers_seq.is_multiple_of(self.every) {
            self.commands.push(c);
        }
        self.first_cmd_at.get_or_insert_with(Instant::now);
    }

    pub fn done(&self) -> bool {
        self.done_at.is_some()
    }
}
