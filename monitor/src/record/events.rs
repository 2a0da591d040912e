//! The run's events, as an engineer looks for them on a timeline: faults that begin and end,
//! delay changes, swaps, overruns, watchdog entries, rejected commands, live controls and, at
//! the end, each check. The sample-to-sample part is a pure function of two samples.

use rig_vocab::{DelayEvent, FaultKind};
use shm_schema::{flags, PlantSample};

/// Foxglove `Log` levels the recording uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info,
    Warning,
    Error,
}

/// One event at simulated time `t` (s).
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub t: f64,
    pub level: Level,
    /// Who it is about: "plant", "monitor", "swap", "check".
    pub source: &'static str,
    pub text: String,
}

impl Event {
    pub fn new(t: f64, level: Level, source: &'static str, text: impl Into<String>) -> Self {
        Self { t, level, source, text: text.into() }
    }
}

fn fault_names(bits: u32) -> String {
    (0..32)
        .filter(|k| bits & (1 << k) != 0)
        .map(|k| FaultKind::from_code(k).map_or("?", FaultKind::name))
        .collect::<Vec<_>>()
        .join(", ")
}

/// What sample `s` shows against the one before it: a counter that rose (an overrun, a
/// watchdog entry, a rejected or late command), faults that began or ended, the final sample.
pub fn changes(prev: Option<&PlantSample>, s: &PlantSample) -> Vec<Event> {
    let p = prev.copied().unwrap_or_default();
    let mut out = Vec::new();
    let mut rose = |now: u64, before: u64, level, what: &str| {
        if now > before {
            out.push(Event::new(s.t, level, "plant", format!("{what} ({now} in the run)")));
        }
    };
    rose(s.overruns, p.overruns, Level::Warning, "overrun: the period ran late");
    rose(
        s.watchdog_events,
        p.watchdog_events,
        Level::Warning,
        "watchdog: no command in time, fallback current",
    );
    rose(s.rejected_commands, p.rejected_commands, Level::Warning, "command rejected");
    rose(s.late_commands, p.late_commands, Level::Info, "command late");
    rose(s.foreign_commands, p.foreign_commands, Level::Error, "command from a foreign process");
    let faults =
        [(s.faults & !p.faults, Level::Warning, "on"), (p.faults & !s.faults, Level::Info, "over")];
    for (bits, level, what) in faults.into_iter().filter(|f| f.0 != 0) {
        let text = format!("fault {what}: {}", fault_names(bits));
        out.push(Event::new(s.t, level, "plant", text));
    }
    if s.flags & flags::FINAL != 0 {
        out.push(Event::new(s.t, Level::Info, "plant", "final sample"));
    }
    out
}

/// The scenario's scheduled delay changes, each given once the samples reach its time.
#[derive(Debug, Default)]
pub struct Scheduled {
    due: Vec<DelayEvent>,
    next: usize,
}

impl Scheduled {
    pub fn new(mut due: Vec<DelayEvent>) -> Self {
        due.sort_by(|a, b| a.t.total_cmp(&b.t));
        Self { due, next: 0 }
    }

    /// The changes that take effect by simulated time `t`, not given before.
    pub fn reached(&mut self, t: f64) -> impl Iterator<Item = Event> + '_ {
        let start = self.next;
        while self.due.get(self.next).is_some_and(|e| e.t <= t) {
            self.next += 1;
        }
        self.due[start..self.next].iter().map(|e| {
            let what = format!("delay on the {} path: {}", e.placement.name(), e.profile);
            Event::new(e.t, Level::Info, "plant", what)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rig_vocab::{DelayProfile, Placement};

    #[test]
    fn a_counter_that_rose_and_a_fault_that_began_are_events() {
        let a = PlantSample { t: 1.0, overruns: 2, ..Default::default() };
        let b = PlantSample {
            t: 1.001,
            overruns: 3,
            watchdog_events: 1,
            faults: 1 << FaultKind::Dropout as u32,
            ..a
        };
        let e = changes(Some(&a), &b);
        let texts: Vec<&str> = e.iter().map(|e| e.text.as_str()).collect();
        assert_eq!(e.len(), 3, "{texts:?}");
        assert!(texts[0].starts_with("overrun") && texts[0].contains("(3 in the run)"));
        assert!(texts[1].starts_with("watchdog"));
        assert_eq!(texts[2], "fault on: dropout");
        assert!(e.iter().all(|e| e.t == 1.001 && e.level == Level::Warning));
        // The same sample again shows nothing new; the fault's end is an event.
        assert!(changes(Some(&b), &b).is_empty());
        let c = PlantSample { faults: 0, ..b };
        assert_eq!(changes(Some(&b), &c)[0].text, "fault over: dropout");
    }

    #[test]
    fn the_final_sample_is_an_event() {
        let s = PlantSample { flags: flags::FINAL, t: 8.0, ..Default::default() };
        assert_eq!(changes(None, &s), vec![Event::new(8.0, Level::Info, "plant", "final sample")]);
    }

    #[test]
    fn a_scheduled_delay_change_is_given_once_when_reached() {
        let ev = |t| DelayEvent {
            t,
            placement: Placement::Command,
            profile: DelayProfile::Constant(0.002),
        };
        let mut s = Scheduled::new(vec![ev(2.0), ev(1.0)]);
        assert_eq!(s.reached(0.5).count(), 0);
        let first: Vec<Event> = s.reached(1.0).collect();
        assert_eq!(first.len(), 1);
        assert_eq!(first[0].t, 1.0);
        assert!(first[0].text.starts_with("delay on the command path"), "{}", first[0].text);
        assert_eq!(s.reached(1.5).count(), 0, "given once");
        assert_eq!(s.reached(9.0).count(), 1);
    }
}
