//! The start of a run (docs/protocol.md, "Handshake"): sample 0 goes out once the
//! controller has joined (it subscribes to `plant/sample` and publishes on `ctrl/command`)
//! and, when the run has a monitor, once the monitor subscribes to both. Joining is judged by
//! process, never by a count of subscribers, so any number of observers may come and go.

use shm_schema::origin::Pid;

/// Who is on the loop's two services, by process.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Presence {
    pub sample_subscribers: Vec<Pid>,
    pub command_publishers: Vec<Pid>,
    pub command_subscribers: Vec<Pid>,
}

/// The controller once the run may start, else None. `controller` is the one the run names
/// (`--controller-pid`): that process, or one it started (`of(pid, controller)`: a wrapper
/// that does not exec its controller), on both ends of the loop; without a name, the first
/// process that is.
pub fn joined(
    controller: Option<Pid>,
    monitor: Option<Pid>,
    p: &Presence,
    of: impl Fn(Pid, Pid) -> bool,
) -> Option<Pid> {
    let on_both =
        |pid: &Pid| p.sample_subscribers.contains(pid) && p.command_publishers.contains(pid);
    let c = match controller {
        Some(c) => *p.command_publishers.iter().find(|pid| on_both(pid) && of(**pid, c))?,
        None => *p.command_publishers.iter().find(|pid| on_both(pid))?,
    };
    let watched = |m: Pid| p.sample_subscribers.contains(&m) && p.command_subscribers.contains(&m);
    monitor.is_none_or(watched).then_some(c)
}

/// What is still missing, for the error when the start times out.
pub fn missing(controller: Option<Pid>, monitor: Option<Pid>, p: &Presence) -> String {
    let mut m = Vec::new();
    match controller {
        Some(c) if !p.sample_subscribers.contains(&c) => {
            m.push(format!("the controller (pid {c}) has not subscribed to plant/sample"))
        }
        Some(c) if !p.command_publishers.contains(&c) => {
            m.push(format!("the controller (pid {c}) publishes nothing on ctrl/command"))
        }
        Some(_) => {}
        None if joined(None, None, p, |a, b| a == b).is_none() => {
            m.push("no process subscribes to plant/sample and publishes on ctrl/command".into())
        }
        None => {}
    }
    if let Some(w) = monitor {
        if !(p.sample_subscribers.contains(&w) && p.command_subscribers.contains(&w)) {
            m.push(format!("the monitor (pid {w}) has not subscribed to both services"));
        }
    }
    format!(
        "{} (plant/sample subscribers: pids {:?}; ctrl/command publishers: pids {:?})",
        m.join("; "),
        p.sample_subscribers,
        p.command_publishers
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same(a: Pid, b: Pid) -> bool {
        a == b
    }

    fn on(samples: &[Pid], cmd_pubs: &[Pid], cmd_subs: &[Pid]) -> Presence {
        Presence {
            sample_subscribers: samples.to_vec(),
            command_publishers: cmd_pubs.to_vec(),
            command_subscribers: cmd_subs.to_vec(),
        }
    }

    #[test]
    fn observers_never_start_the_run() {
        // Two observers (7, 8) on plant/sample; the controller (5) and monitor (9) not yet.
        let p = on(&[7, 8], &[], &[1]);
        assert_eq!(joined(Some(5), Some(9), &p, same), None);
        assert_eq!(joined(None, None, &p, same), None, "no one is on both ends");
        let p = on(&[7, 8, 5], &[5], &[1]);
        assert_eq!(joined(Some(5), Some(9), &p, same), None, "the monitor is not there yet");
        let p = on(&[7, 8, 5, 9], &[5], &[1, 9]);
        assert_eq!(joined(Some(5), Some(9), &p, same), Some(5));
    }

    #[test]
    fn the_named_controller_and_no_other() {
        // 6 publishes and subscribes like a controller, but the run names 5.
        let p = on(&[6], &[6], &[]);
        assert_eq!(joined(Some(5), None, &p, same), None);
        assert_eq!(joined(None, None, &p, same), Some(6), "without a name, the first to join");
        assert!(missing(Some(5), None, &p).contains("pid 5"));
    }

    /// A controller behind a wrapper that does not exec it (5 started 15) joins through its
    /// child; a stranger (16) with the same ports does not.
    #[test]
    fn the_named_controllers_child_joins_for_it() {
        let p = on(&[15, 16, 9], &[15, 16], &[9]);
        let family = |a: Pid, b: Pid| a == b || (a, b) == (15, 5);
        assert_eq!(joined(Some(5), Some(9), &p, family), Some(15));
        assert_eq!(joined(Some(5), Some(9), &p, same), None);
    }

    #[test]
    fn a_publisher_that_does_not_subscribe_has_not_joined() {
        let p = on(&[], &[5], &[]);
        assert_eq!(joined(Some(5), None, &p, same), None);
        assert!(missing(Some(5), None, &p).contains("not subscribed to plant/sample"));
        let p = on(&[5], &[5], &[9]);
        assert!(missing(Some(5), Some(9), &p).contains("monitor (pid 9)"));
    }
}
