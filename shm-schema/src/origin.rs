//! Who is on a service, by process: the handshake that starts a run and the rule that only
//! the controller in charge commands the plant (docs/protocol.md, "Handshake").
//!
//! iceoryx2 stamps every sample with its publisher's id, and every port with the node that
//! made it, whose id carries the process id. A process cannot publish under another's id, so
//! a command's process is known from the sample alone, without trusting anything it says.

use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::prelude::PortFactory as _;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

type Ipc = ipc::Service;

/// A process id.
pub type Pid = i32;

/// The processes with a publisher on `service`, one entry per publisher.
pub fn publisher_pids<T: std::fmt::Debug + ZeroCopySend>(
    service: &PortFactory<Ipc, T, ()>,
) -> Vec<Pid> {
    let mut pids = Vec::new();
    service.dynamic_config().list_publishers(|p| {
        if let Ok(pid) = p.node_id.pid::<Ipc>() {
            pids.push(pid.value());
        }
        CallbackProgression::Continue
    });
    pids
}

/// The processes with a subscriber on `service`, one entry per subscriber.
pub fn subscriber_pids<T: std::fmt::Debug + ZeroCopySend>(
    service: &PortFactory<Ipc, T, ()>,
) -> Vec<Pid> {
    let mut pids = Vec::new();
    service.dynamic_config().list_subscribers(|s| {
        if let Ok(pid) = s.node_id.pid::<Ipc>() {
            pids.push(pid.value());
        }
        CallbackProgression::Continue
    });
    pids
}

/// The process behind publisher `id` on `service` (None: it is gone). Allocates nothing.
pub fn pid_of<T: std::fmt::Debug + ZeroCopySend>(
    service: &PortFactory<Ipc, T, ()>,
    id: UniquePublisherId,
) -> Option<Pid> {
    let mut found = None;
    service.dynamic_config().list_publishers(|p| {
        if p.publisher_id == id {
            found = p.node_id.pid::<Ipc>().ok().map(|pid| pid.value());
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    });
    found
}

/// Publishers remembered with their verdict: a run sees a handful, each looked up once.
const SEEN: usize = 8;

/// Which publishers' commands count: those of the controller in charge and of the one it
/// replaced (whose last answers may still be on their way after a handover). Each publisher
/// is looked up once; after that a command costs a few comparisons and no allocation.
#[derive(Debug, Clone)]
pub struct Origins {
    controller: Option<Pid>,
    predecessor: Option<Pid>,
    seen: [Option<(UniquePublisherId, Pid, bool)>; SEEN],
    next: usize,
}

impl Origins {
    /// Commands from `controller` count (None: none yet, see [`Origins::hand_over`]).
    pub fn new(controller: Option<Pid>) -> Self {
        Self { controller, predecessor: None, seen: [None; SEEN], next: 0 }
    }

    /// The controller in charge.
    pub fn controller(&self) -> Option<Pid> {
        self.controller
    }

    /// `successor` takes charge; the controller it replaces still counts for what it sent.
    /// The publishers already known are judged again by their process, so that the
    /// predecessor's last commands, still waiting when it has ended, are known as its.
    pub fn hand_over(&mut self, successor: Pid) {
        if self.controller != Some(successor) {
            self.predecessor = self.controller;
            self.controller = Some(successor);
            let (c, p) = (self.controller, self.predecessor);
            for (_, pid, ok) in self.seen.iter_mut().flatten() {
                *ok = Some(*pid) == c || Some(*pid) == p;
            }
        }
    }

    /// Whether `pid` may command.
    pub fn counts(&self, pid: Pid) -> bool {
        Some(pid) == self.controller || Some(pid) == self.predecessor
    }

    /// Whether a command from publisher `id` (on `service`) counts: Ok with its process, or
    /// Err with the process it came from (None: a publisher already gone, which cannot be
    /// looked up and is not remembered, see [`Origins::learn`]).
    pub fn judge<T: std::fmt::Debug + ZeroCopySend>(
        &mut self,
        service: &PortFactory<Ipc, T, ()>,
        id: UniquePublisherId,
    ) -> Result<Pid, Option<Pid>> {
        let (pid, ok) = match self.verdict(id) {
            Some(v) => v,
            None => match pid_of(service, id) {
                Some(pid) => (pid, self.remember(id, pid)),
                None => return Err(None),
            },
        };
        if ok {
            Ok(pid)
        } else {
            Err(Some(pid))
        }
    }

    /// Looks up every publisher on `service` now, so that commands still waiting from one
    /// that has ended since are judged by who sent them (a lockstep run can be over before
    /// its observer drains). Allocates nothing.
    pub fn learn<T: std::fmt::Debug + ZeroCopySend>(&mut self, service: &PortFactory<Ipc, T, ()>) {
        service.dynamic_config().list_publishers(|p| {
            if self.verdict(p.publisher_id).is_none() {
                if let Ok(pid) = p.node_id.pid::<Ipc>() {
                    self.remember(p.publisher_id, pid.value());
                }
            }
            CallbackProgression::Continue
        });
    }

    fn verdict(&self, id: UniquePublisherId) -> Option<(Pid, bool)> {
        self.seen.iter().flatten().find(|(p, _, _)| *p == id).map(|(_, pid, ok)| (*pid, *ok))
    }

    fn remember(&mut self, id: UniquePublisherId, pid: Pid) -> bool {
        let ok = self.counts(pid);
        self.seen[self.next] = Some((id, pid, ok));
        self.next = (self.next + 1) % SEEN;
        ok
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_controller_and_its_predecessor_count_and_no_one_else() {
        let mut o = Origins::new(Some(10));
        assert!(o.counts(10) && !o.counts(11) && !o.counts(12));
        o.hand_over(11);
        assert_eq!(o.controller(), Some(11));
        assert!(o.counts(10) && o.counts(11) && !o.counts(12));
        o.hand_over(12);
        assert!(!o.counts(10) && o.counts(11) && o.counts(12));
        o.hand_over(12);
        assert!(o.counts(11), "a repeated handover keeps the predecessor");
        assert!(!Origins::new(None).counts(0));
    }
}
