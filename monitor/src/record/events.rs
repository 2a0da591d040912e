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

/// The counters of a sample that are events when they rise, with their level and words.
const COUNTERS: [(Level, &str); 5] = [
    (Level::Warning, "overrun: the period ran late"),
    (Level::Warning, "watchdog: no command in time, fallback current"),
    (Level::Warning, "command rejected"),
    (Level::Info, "command late"),
    (Level::Error, "command from a foreign process"),
];

fn counters(s: &PlantSample) -> [u64; 5] {
    [s.overruns, s.watchdog_events, s.rejected_commands, s.late_commands, s.foreign_commands]
}

/// Rises of a counter closer than this in simulated time (s) are one burst, one event.
pub const BURST_GAP_S: f64 = 0.1;

/// A run of rises of one counter.
#[derive(Debug, Clone, Copy)]
struct Burst {
    from: f64,
    to: f64,
    rises: u64,
    total: u64,
}

/// The counters' rises gathered into bursts: a loaded real-time run overruns in bursts of
/// hundreds of periods, which as one event each would bury every other event. A burst's
/// event is given when BURST_GAP_S passes without a rise, or at the end ([`Bursts::flush`]),
/// stamped with its last rise and naming its first, its count and the run's total.
#[derive(Debug, Default)]
pub struct Bursts {
    open: [Option<Burst>; 5],
}

impl Bursts {
    /// Sample `s` after `prev`: the events of bursts it ends, in time order.
    pub fn feed(&mut self, prev: Option<&PlantSample>, s: &PlantSample) -> Vec<Event> {
        let before = counters(&prev.copied().unwrap_or_default());
        let mut out = Vec::new();
        for (k, now) in counters(s).into_iter().enumerate() {
            let rose = now > before[k];
            if let Some(b) = self.open[k] {
                if s.t - b.to > BURST_GAP_S {
                    out.push(burst_event(k, b));
                    self.open[k] = None;
                }
            }
            if rose {
                let b =
                    self.open[k].get_or_insert(Burst { from: s.t, to: s.t, rises: 0, total: 0 });
                (b.to, b.rises, b.total) = (s.t, b.rises + (now - before[k]), now);
            }
        }
        out
    }

    /// The events of the bursts still open at the end of the run.
    pub fn flush(&mut self) -> Vec<Event> {
        (0..COUNTERS.len()).filter_map(|k| self.open[k].take().map(|b| burst_event(k, b))).collect()
    }
}

fn burst_event(k: usize, b: Burst) -> Event {
    let (level, what) = COUNTERS[k];
    let text = if b.rises == 1 {
        format!("{what} ({} in the run)", b.total)
    } else {
        format!(
            "{what}: {} times from {:.3} s to {:.3} s ({} in the run)",
            b.rises, b.from, b.to, b.total
        )
    };
    Event::new(b.to, level, "plant", text)
}

/// What sample `s` shows against the one before it: faults that began or ended, the final
/// sample (the counters' rises are [`Bursts`]).
pub fn changes(prev: Option<&PlantSample>, s: &PlantSample) -> Vec<Event> {
    let p = prev.copied().unwrap_or_default();
    let mut out = Vec::new();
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
        assert_eq!(e.len(), 1, "{e:?}");
        assert_eq!(e[0].text, "fault on: dropout");
        assert!(e[0].t == 1.001 && e[0].level == Level::Warning);
        let mut bursts = Bursts::default();
        assert!(bursts.feed(Some(&a), &b).is_empty(), "a burst is given when it ends");
        let later = PlantSample { t: 1.5, ..b };
        let e = bursts.feed(Some(&b), &later);
        let texts: Vec<&str> = e.iter().map(|e| e.text.as_str()).collect();
        assert_eq!(e.len(), 2, "{texts:?}");
        assert!(texts[0].starts_with("overrun") && texts[0].contains("(3 in the run)"));
        assert!(texts[1].starts_with("watchdog"));
        assert!(e.iter().all(|e| e.t == 1.001 && e.level == Level::Warning));
        // The same sample again shows nothing new; the fault's end is an event.
        assert!(changes(Some(&b), &b).is_empty());
        let c = PlantSample { faults: 0, ..b };
        assert_eq!(changes(Some(&b), &c)[0].text, "fault over: dropout");
    }

    /// A burst of overruns, one period after another, is one event with its count; a rise
    /// after the gap starts another; the end of the run gives what is still open.
    #[test]
    fn a_burst_of_overruns_is_one_event_with_its_count() {
        let mut bursts = Bursts::default();
        let mut prev = PlantSample::default();
        let mut events = Vec::new();
        for k in 1..=500u64 {
            let overruns = if k <= 300 {
                k
            } else if k < 450 {
                300
            } else {
                300 + (k - 449)
            };
            let s = PlantSample { t: k as f64 * 1e-3, overruns, ..Default::default() };
            events.extend(bursts.feed(Some(&prev), &s));
            prev = s;
        }
        events.extend(bursts.flush());
        let texts: Vec<&str> = events.iter().map(|e| e.text.as_str()).collect();
        assert_eq!(texts.len(), 2, "{texts:?}");
        assert!(
            texts[0].contains("300 times from 0.001 s to 0.300 s (300 in the run)"),
            "{texts:?}"
        );
        assert!(
            texts[1].contains("51 times from 0.450 s to 0.500 s (351 in the run)"),
            "{texts:?}"
        );
        assert!(bursts.flush().is_empty());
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
