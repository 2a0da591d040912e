//! The running loop checked against its certificate: the loop delay each period's input
//! carried, against the delay bound h a delay-dependent certificate was proved for.
//!
//! A delay-dependent certificate (docs/delay-dependent.md) proves stability for a total loop
//! delay of at most h: the hold of a control period and the transport delays in it. Over the
//! period that ends at sample j the plant applied the answer to sample `u_seq`, whose
//! measurement the controller saw `tau_meas` late; the input was therefore as old as
//!
//!   d_j = (t_j - t_{u_seq}) + tau_meas(t_{u_seq})
//!
//! at the end of the period, its worst. This counts the hold (t_j - t_{u_seq} = dt for an answer
//! in time), the command path's delay (an answer the command path held back, or one that came
//! late and left the previous one held, is an older `u_seq`) and the measurement path's. A
//! period on the watchdog's fallback ran on no answer at all: the loop was open, outside any
//! certificate. The fraction of periods within h is `certificate.coverage` in summary.json.

use crate::record::events::{Event, Level};
use rig_vocab::RigError;
use serde::Serialize;
use shm_schema::PlantSample;

/// The certificate a run's controller was given, and the delay bound it proves.
#[derive(Debug, Clone, PartialEq)]
pub struct CertBound {
    pub file: String,
    /// The total loop delay the certificate covers (s): `delay_dependent.h_s`.
    pub h_s: f64,
}

/// The delay-dependent certificate a controller command names with `--cert FILE`, if any: a
/// delay-independent one bounds no delay and gives none. The file is the controller's to
/// judge (another binary's `--cert` may be something else): one that does not read as a
/// certificate with a positive `delay_dependent.h_s` gives no bound, and the controller says
/// what is wrong with it; only a stated h that is not a positive number is refused (exit 2).
pub fn bound_of(command: &[String]) -> Result<Option<CertBound>, RigError> {
    let named = command.iter().enumerate().find_map(|(i, a)| match a.strip_prefix("--cert=") {
        Some(f) => Some(f.to_string()),
        None => (a == "--cert").then(|| command.get(i + 1).cloned()).flatten(),
    });
    let Some(file) = named else { return Ok(None) };
    let read = std::fs::read_to_string(&file).ok();
    let Some(v) = read.and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok()) else {
        return Ok(None);
    };
    let h = v.get("delay_dependent").and_then(|d| d.get("h_s"));
    match h.map(|h| h.as_f64().filter(|h| h.is_finite() && *h > 0.0)) {
        None => Ok(None),
        Some(Some(h_s)) => Ok(Some(CertBound { file, h_s })),
        Some(None) => Err(RigError::usage(format!(
            "controller.command --cert {file}: delay_dependent.h_s is not a positive number"
        ))),
    }
}

/// A stretch of periods outside the certificate.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Excursion {
    pub start_t: f64,
    pub end_t: f64,
    /// The largest loop delay in it (s), over the periods that ran on an answer.
    pub peak_delay_s: f64,
    /// Some period in it ran on the fallback (no answer: the loop was open).
    pub open_loop: bool,
}

/// What summary.json says under `certificate`.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct CertCoverage {
    pub file: String,
    pub h_s: f64,
    /// Periods checked: every sample after the first.
    pub checked: u64,
    /// Of those, the ones whose input was at most h old.
    pub within: u64,
    /// within / checked (0 when nothing was checked).
    pub coverage: f64,
    /// The largest loop delay of a period that ran on an answer (s), and when.
    pub worst_delay_s: f64,
    pub worst_t: f64,
    /// Stretches outside the certificate, and the (at most) five with the largest delay.
    pub excursions: u64,
    pub worst_excursions: Vec<Excursion>,
}

/// The samples kept to look up the sample an answer answered (periods): an answer older than
/// this is far outside any certificate a 1 kHz loop has.
const RING: usize = 4096;
const KEPT: usize = 5;
/// Events, one per excursion as it ends, for the first this many.
const MAX_EVENTS: u64 = 20;

/// The coverage of a run, fed sample by sample (nothing allocated per sample).
pub struct Coverage {
    out: CertCoverage,
    /// (t, tau_meas) of sample seq at seq % RING, and which seq is there.
    ring: Vec<(u64, f64, f64)>,
    current: Option<Excursion>,
}

impl Coverage {
    pub fn new(bound: &CertBound) -> Self {
        let out = CertCoverage {
            file: bound.file.clone(),
            h_s: bound.h_s,
            worst_excursions: Vec::with_capacity(KEPT + 1),
            ..Default::default()
        };
        Self { out, ring: vec![(u64::MAX, 0.0, 0.0); RING], current: None }
    }

    /// The loop delay of the period that ended at `s` (None: it ran on no answer).
    pub fn delay(&self, s: &PlantSample) -> Option<f64> {
        let (seq, t, tau) = self.ring[(s.u_seq % RING as u64) as usize];
        (s.u_seq != u64::MAX && seq == s.u_seq).then_some(s.t - t + tau)
    }

    /// Takes one sample; an excursion that ends with it is returned as an event (the first
    /// ones only).
    pub fn feed(&mut self, s: &PlantSample) -> Option<Event> {
        self.ring[(s.seq % RING as u64) as usize] = (s.seq, s.t, s.tau_meas);
        if s.seq == 0 {
            return None;
        }
        let d = self.delay(s);
        let o = &mut self.out;
        o.checked += 1;
        if let Some(d) = d.filter(|d| *d > o.worst_delay_s) {
            (o.worst_delay_s, o.worst_t) = (d, s.t);
        }
        let within = d.is_some_and(|d| d <= o.h_s * (1.0 + 1e-9));
        if within {
            o.within += 1;
            return self
                .close()
                .filter(|_| self.out.excursions <= MAX_EVENTS)
                .map(|x| self.event(x));
        }
        let x = self.current.get_or_insert(Excursion { start_t: s.t, ..Default::default() });
        x.end_t = s.t;
        x.peak_delay_s = x.peak_delay_s.max(d.unwrap_or(0.0));
        x.open_loop |= d.is_none();
        None
    }

    /// Ends the excursion under way, if any, and keeps it among the worst.
    fn close(&mut self) -> Option<Excursion> {
        let x = self.current.take()?;
        let o = &mut self.out;
        o.excursions += 1;
        let worse = |a: &Excursion, b: &Excursion| {
            (b.open_loop, b.peak_delay_s).partial_cmp(&(a.open_loop, a.peak_delay_s))
        };
        o.worst_excursions.push(x);
        o.worst_excursions.sort_by(|a, b| worse(a, b).unwrap_or(std::cmp::Ordering::Equal));
        o.worst_excursions.truncate(KEPT);
        Some(x)
    }

    fn event(&self, x: Excursion) -> Event {
        let what = if x.open_loop {
            "the loop ran open (fallback)".to_string()
        } else {
            format!("the loop delay reached {:.3} ms", x.peak_delay_s * 1e3)
        };
        Event::new(
            x.start_t,
            Level::Warning,
            "certificate",
            format!(
                "outside the certificate's h = {:.3} ms from t = {} s to {} s: {what}",
                self.out.h_s * 1e3,
                x.start_t,
                x.end_t
            ),
        )
    }

    /// The figures, the excursion still under way counted.
    pub fn finish(mut self) -> CertCoverage {
        self.close();
        let o = &mut self.out;
        o.coverage = if o.checked == 0 { 0.0 } else { o.within as f64 / o.checked as f64 };
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seq: u64, u_seq: u64, tau_meas: f64) -> PlantSample {
        PlantSample { seq, t: seq as f64 * 1e-3, u_seq, tau_meas, ..Default::default() }
    }

    fn bound() -> CertBound {
        CertBound { file: "c.json".into(), h_s: 2e-3 }
    }

    /// In time, each period runs on the answer to the sample before: 1 ms, within 2 ms. A
    /// measurement delay adds to it; an answer held over a period is one period older; the
    /// fallback is the loop open. Each stretch outside is one excursion, the worst first.
    #[test]
    fn the_loop_delay_is_the_hold_plus_the_paths_and_excursions_are_counted() {
        let mut c = Coverage::new(&bound());
        let mut events = Vec::new();
        let run = [
            sample(0, u64::MAX, 0.0),
            sample(1, 0, 0.0),
            sample(2, 1, 0.5e-3),     // 1 ms + tau_meas(1) = 0: within
            sample(3, 2, 0.0),        // 1 ms + tau_meas(2) = 0.5 ms: within
            sample(4, 2, 0.0),        // held: 2 ms + 0.5 ms, outside
            sample(5, 2, 0.0),        // still held: 3.5 ms, outside
            sample(6, 5, 0.0),        // within: closes the first excursion
            sample(7, u64::MAX, 0.0), // the fallback: open loop
            sample(8, 7, 0.0),
        ];
        for s in &run {
            events.extend(c.feed(s));
        }
        assert_eq!(c.delay(&run[3]), Some(1.5e-3));
        let f = c.finish();
        assert_eq!((f.checked, f.within, f.excursions), (8, 5, 2));
        assert_eq!(f.coverage, 5.0 / 8.0);
        assert!((f.worst_delay_s - 3.5e-3).abs() < 1e-15 && f.worst_t == 5e-3, "{f:?}");
        assert!(f.worst_excursions[0].open_loop, "the open loop is the worst");
        let x = f.worst_excursions[1];
        assert_eq!((x.start_t, x.end_t, x.open_loop), (run[4].t, run[5].t, false));
        assert_eq!(events.len(), 2);
        let span = format!("from t = {} s to {} s", run[4].t, run[5].t);
        let e = &events[0].text;
        assert!(e.contains(&span) && e.contains("3.500 ms"), "{e}");
    }

    #[test]
    fn the_bound_comes_from_a_delay_dependent_certificate_only() {
        let d = std::env::temp_dir().join(format!("eps_hil_cov_{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let dd = d.join("dd.json");
        std::fs::write(&dd, r#"{"delay_dependent": {"h_s": 0.002}}"#).unwrap();
        let di = d.join("di.json");
        std::fs::write(&di, r#"{"X": []}"#).unwrap();
        let cmd = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let got = bound_of(&cmd(&["ctrl-proc", "run", "--cert", dd.to_str().unwrap()])).unwrap();
        assert_eq!(got.map(|b| b.h_s), Some(0.002));
        let eq = format!("--cert={}", dd.display());
        assert!(bound_of(&cmd(&["ctrl-proc", &eq])).unwrap().is_some());
        assert_eq!(bound_of(&cmd(&["ctrl-proc", "--cert", di.to_str().unwrap()])).unwrap(), None);
        assert_eq!(bound_of(&cmd(&["ctrl-proc", "run"])).unwrap(), None);
        // The controller judges a file it cannot use; the monitor takes no bound from it.
        assert_eq!(bound_of(&cmd(&["x", "--cert", "/nonexistent.json"])).unwrap(), None);
        let bad = d.join("bad.json");
        std::fs::write(&bad, r#"{"delay_dependent": {"h_s": -1}}"#).unwrap();
        let e = bound_of(&cmd(&["x", "--cert", bad.to_str().unwrap()])).unwrap_err();
        assert!(e.msg.contains("delay_dependent.h_s is not a positive number"), "{}", e.msg);
        let _ = std::fs::remove_dir_all(&d);
    }
}
