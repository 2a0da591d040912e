//! The sensor-to-actuator round trip taken apart with the stamps the messages carry: the
//! measurement hop (the sample's publish to its receipt by the controller), the controller's
//! turn (receipt to publish, its `exec_ns`) and the command hop (the controller's publish to
//! arrival at the plant). Every process stamps CLOCK_MONOTONIC, one clock for the machine.
//!
//! A sample's publish stamp comes with the sample, the arrival of its answer with a later
//! sample (`u_seq`, `round_trip_ns`), the controller's stamps with the command, in whatever
//! order the monitor drains them: each part is kept by sequence number until all are there.

use crate::stats::Figure;
use shm_schema::{BridgeStamp, CtrlCommand, PlantSample};

/// Sequence numbers tracked: twice the subscriber buffer, so that a monitor as far behind as
/// it can be without losing samples still splits every answer.
const SLOTS: usize = 2 * shm_schema::services::MONITOR_BUFFER;

#[derive(Clone, Copy)]
struct Slot {
    seq: u64,
    /// 0 while unknown.
    t_pub: u64,
    arrival: u64,
    c_recv: u64,
    c_pub: u64,
}

const EMPTY: Slot = Slot { seq: u64::MAX, t_pub: 0, arrival: 0, c_recv: 0, c_pub: 0 };

pub struct Hops {
    slots: Vec<Slot>,
    /// Sample publish to the controller's receipt (ns).
    pub measurement: Figure,
    /// The controller's publish to arrival at the plant (ns).
    pub command: Figure,
}

impl Default for Hops {
    fn default() -> Self {
        Self {
            slots: vec![EMPTY; SLOTS],
            measurement: Figure::default(),
            command: Figure::default(),
        }
    }
}

fn at(seq: u64) -> usize {
    seq as usize % SLOTS
}

impl Hops {
    /// The slot of `seq`, emptied first if it held an older sequence number.
    fn slot(&mut self, seq: u64) -> &mut Slot {
        let s = &mut self.slots[at(seq)];
        if s.seq != seq {
            *s = Slot { seq, ..EMPTY };
        }
        s
    }

    pub fn sample(&mut self, s: &PlantSample) {
        self.slot(s.seq).t_pub = s.t_pub_ns;
        if s.round_trip_ns > 0 && s.u_seq != u64::MAX {
            let answered = &mut self.slots[at(s.u_seq)];
            if answered.seq == s.u_seq && answered.t_pub > 0 {
                answered.arrival = answered.t_pub + s.round_trip_ns;
                self.complete(s.u_seq);
            }
        }
    }

    pub fn command(&mut self, c: &CtrlCommand) {
        let s = self.slot(c.answers_seq);
        s.c_recv = c.t_recv_ns;
        s.c_pub = c.t_pub_ns;
        self.complete(c.answers_seq);
    }

    fn complete(&mut self, seq: u64) {
        let s = self.slots[at(seq)];
        if s.seq != seq || s.t_pub == 0 || s.arrival == 0 || s.c_recv == 0 || s.c_pub == 0 {
            return;
        }
        self.measurement.record(s.c_recv.saturating_sub(s.t_pub));
        self.command.record(s.arrival.saturating_sub(s.c_pub));
        self.slots[at(seq)] = EMPTY;
    }
}

/// The time a command spent beyond this host when its controller runs on another one, from
/// the bridge's [`BridgeStamp`]s (docs/protocol.md, "A controller on another host"): the
/// measurement and command hops above are then this host's, and the controller's turn as
/// this host sees it (the bridge's residence) splits into the network and the remote host.
#[derive(Default)]
pub struct Beyond {
    /// The bridge's residence minus the time on the controller's host: both ways over the
    /// network, through Zenoh and both bridges (ns).
    pub network: Figure,
    /// On the controller's host, its two hops (the agent to the controller and back) (ns).
    pub remote_hops: Figure,
    /// The remote controller's own turn (ns).
    pub remote_turn: Figure,
}

impl Beyond {
    pub fn stamp(&mut self, b: &BridgeStamp) {
        self.network.record(b.residence_ns.saturating_sub(b.remote_ns));
        self.remote_hops.record(b.remote_ns.saturating_sub(b.turn_ns));
        self.remote_turn.record(b.turn_ns);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seq: u64, t_pub: u64, answered: Option<(u64, u64)>) -> PlantSample {
        let (u_seq, rtt) = answered.unwrap_or((u64::MAX, 0));
        PlantSample { seq, t_pub_ns: t_pub, u_seq, round_trip_ns: rtt, ..Default::default() }
    }

    fn command(seq: u64, recv: u64, publ: u64) -> CtrlCommand {
        CtrlCommand { answers_seq: seq, t_recv_ns: recv, t_pub_ns: publ, ..Default::default() }
    }

    #[test]
    fn the_parts_add_up_to_the_round_trip_in_either_order() {
        // Sample 5 out at 1000, received at 1400, answered at 1600, arrived at 2500.
        for command_first in [false, true] {
            let mut h = Hops::default();
            h.sample(&sample(5, 1000, None));
            if command_first {
                h.command(&command(5, 1400, 1600));
                h.sample(&sample(6, 11_000, Some((5, 1500))));
            } else {
                h.sample(&sample(6, 11_000, Some((5, 1500))));
                h.command(&command(5, 1400, 1600));
            }
            let (m, c) = (h.measurement.percentiles(), h.command.percentiles());
            assert_eq!((m.count, c.count), (1, 1), "command first: {command_first}");
            assert_eq!((m.p50, c.p50), (400, 900));
        }
    }

    #[test]
    fn the_bridges_residence_splits_into_network_remote_hops_and_turn() {
        let mut b = Beyond::default();
        b.stamp(&BridgeStamp { answers_seq: 1, residence_ns: 300, remote_ns: 120, turn_ns: 20 });
        let p = |f: &Figure| f.percentiles().p50;
        assert_eq!((p(&b.network), p(&b.remote_hops), p(&b.remote_turn)), (180, 100, 20));
    }

    #[test]
    fn an_answer_without_its_sample_or_to_a_reused_slot_is_not_split() {
        let mut h = Hops::default();
        // The command for 7 arrives, but the slot is taken over by 7 + SLOTS before the sample.
        h.command(&command(7, 10, 20));
        h.sample(&sample(7 + SLOTS as u64, 5000, None));
        h.sample(&sample(8 + SLOTS as u64, 6000, Some((7, 30))));
        // A fallback period carries no answer.
        h.sample(&sample(9, 7000, Some((u64::MAX, 0))));
        assert_eq!(h.measurement.percentiles().count, 0);
        assert_eq!(h.command.percentiles().count, 0);
    }
}
