//! Sensor and command faults, each active over [start, start + duration) in simulated time.

use crate::error::SpecError;
use crate::state::{EPS_OUTPUTS, T_SEN};

/// What goes wrong. The codes are those of `RigControl::kind` and the bits of
/// `PlantSample::faults` (1 << code), docs/protocol.md.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// The measured channel freezes at its value when the fault starts.
    Stuck = 1,
    /// `value` is added to the measured channel (its unit).
    Offset = 2,
    /// The measured channel is multiplied by `value`.
    Gain = 3,
    /// White Gaussian noise of standard deviation `value` is added (the channel's unit).
    Noise = 4,
    /// No measurement reaches the controller: samples carry the DROPOUT flag and NaN
    /// measurements, and the controller does not answer them.
    Dropout = 5,
    /// The plant keeps receiving the command that arrived last before the fault.
    CmdFreeze = 6,
    /// Commands are lost on the way to the plant (the watchdog sees silence).
    CmdDrop = 7,
    /// Commands arrive as `value` amperes (to be clamped by the plant's limit).
    CmdRange = 8,
    /// Commands arrive as NaN (to be rejected by the plant).
    CmdNan = 9,
}

impl FaultKind {
    pub const NAMES: [(&'static str, FaultKind); 9] = [
        ("stuck", Self::Stuck),
        ("offset", Self::Offset),
        ("gain", Self::Gain),
        ("noise", Self::Noise),
        ("dropout", Self::Dropout),
        ("cmd-freeze", Self::CmdFreeze),
        ("cmd-drop", Self::CmdDrop),
        ("cmd-range", Self::CmdRange),
        ("cmd-nan", Self::CmdNan),
    ];

    pub fn from_code(c: u32) -> Option<Self> {
        Self::NAMES.iter().map(|(_, k)| *k).find(|k| *k as u32 == c)
    }

    pub fn name(self) -> &'static str {
        Self::NAMES.iter().find(|(_, k)| *k == self).map_or("?", |(n, _)| n)
    }

    pub fn on_sensor(self) -> bool {
        (self as u32) <= Self::Dropout as u32
    }

    /// Whether the kind takes a channel, and a value.
    fn takes(self) -> (bool, bool) {
        match self {
            Self::Stuck => (true, false),
            Self::Offset | Self::Gain | Self::Noise => (true, true),
            Self::CmdRange => (false, true),
            _ => (false, false),
        }
    }
}

/// Which measured signal a sensor fault acts on: the index of one of the plant's outputs
/// (the order the rig announces on rig/signals; for the EPS, `EPS_OUTPUTS`), or all of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channel(pub u32);

impl Channel {
    pub const T_SEN: Channel = Channel(T_SEN as u32);
    pub const ALL: Channel = Channel(u32::MAX);

    /// An EPS output's name, or `all`.
    pub fn parse(s: &str) -> Option<Self> {
        let names: [&str; EPS_OUTPUTS.len()] = EPS_OUTPUTS.map(|(n, _)| n);
        Self::parse_in(s, &names)
    }

    /// One of `outputs` by name, or `all`.
    pub fn parse_in(s: &str, outputs: &[&str]) -> Option<Self> {
        if s == "all" {
            return Some(Self::ALL);
        }
        outputs.iter().position(|n| *n == s).map(|i| Channel(i as u32))
    }

    /// The name `parse` reads.
    pub fn name(self) -> &'static str {
        match self {
            Self::ALL => "all",
            Channel(i) => EPS_OUTPUTS.get(i as usize).map_or("?", |(n, _)| n),
        }
    }

    /// Whether output `i` is affected.
    #[inline]
    pub fn covers(self, i: usize) -> bool {
        self == Self::ALL || self.0 as usize == i
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    pub kind: FaultKind,
    pub channel: Channel,
    pub value: f64,
    /// Simulated time the fault starts (s).
    pub start: f64,
    /// How long it lasts (s); infinite: to the end of the run.
    pub duration: f64,
}

impl Fault {
    pub const SYNTAX: &'static str = "KIND[:CHANNEL][:VALUE]@START[+DURATION], KIND one of \
         stuck[:CH] offset:CH:V gain[:CH]:V noise:CH:STD dropout cmd-freeze cmd-drop \
         cmd-range:AMPS cmd-nan, CH an output's name (the EPS's: a state, T_sen, T_d, v, tau) or all";

    #[inline]
    pub fn active(&self, t: f64) -> bool {
        t >= self.start && t < self.start + self.duration
    }

    /// Parses [`Fault::SYNTAX`], e.g. `offset:T_sen:1.5@2+0.5` or `cmd-drop@1+0.02`.
    pub fn parse(spec: &str) -> Result<Self, SpecError> {
        let err = |why: String| SpecError::new("fault", spec, why);
        let (what, when) =
            spec.split_once('@').ok_or_else(|| err(format!("expected {}", Self::SYNTAX)))?;
        let time = |s: &str, name: &str| -> Result<f64, SpecError> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| err(format!("{name} '{s}' is not a non-negative time in s")))
        };
        let (start, duration) = match when.split_once('+') {
            Some((s, d)) => (time(s, "START")?, time(d, "DURATION")?),
            None => (time(when, "START")?, f64::INFINITY),
        };
        let mut parts = what.split(':');
        let name = parts.next().unwrap_or("");
        let kind = FaultKind::NAMES
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, k)| *k)
            .ok_or_else(|| err(format!("unknown kind '{name}'; expected {}", Self::SYNTAX)))?;
        let args: Vec<&str> = parts.collect();
        let (takes_ch, takes_val) = kind.takes();
        let mut rest = args.as_slice();
        let mut channel = Channel::ALL;
        if takes_ch {
            if let Some(ch) = rest.first().and_then(|s| Channel::parse(s)) {
                channel = ch;
                rest = &rest[1..];
            } else if matches!(kind, FaultKind::Offset | FaultKind::Noise) {
                return Err(err(format!(
                    "{name} needs a channel (an output's name: a state, T_sen, T_d, v or tau), got '{}'",
                    rest.first().unwrap_or(&"")
                )));
            }
        }
        let value = match (takes_val, rest) {
            (false, []) => 0.0,
            (true, [v]) => v
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(format!("value '{v}' is not a finite number")))?,
            _ => return Err(err(format!("wrong arguments for {name}; expected {}", Self::SYNTAX))),
        };
        if kind == FaultKind::Noise && value < 0.0 {
            return Err(err("noise STD must not be negative".into()));
        }
        Ok(Self { kind, channel, value, start, duration })
    }
}

impl std::str::FromStr for Fault {
    type Err = SpecError;

    fn from_str(spec: &str) -> Result<Self, SpecError> {
        Self::parse(spec)
    }
}

/// The spec syntax that [`Fault::parse`] reads: the channel where the kind takes one and it
/// is not every channel, the value where it takes one, the duration unless infinite.
impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (takes_ch, takes_val) = self.kind.takes();
        f.write_str(self.kind.name())?;
        if takes_ch && (self.channel != Channel::ALL || takes_val) {
            write!(f, ":{}", self.channel.name())?;
        }
        if takes_val {
            write!(f, ":{}", self.value)?;
        }
        write!(f, "@{}", self.start)?;
        if self.duration.is_finite() {
            write!(f, "+{}", self.duration)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_with_defaults() {
        let f = Fault::parse("offset:T_sen:1.5@2+0.5").unwrap();
        assert_eq!(
            (f.kind, f.channel, f.value, f.start, f.duration),
            (FaultKind::Offset, Channel::T_SEN, 1.5, 2.0, 0.5)
        );
        let f = Fault::parse("stuck@1").unwrap();
        assert_eq!((f.channel, f.duration), (Channel::ALL, f64::INFINITY));
        let f = Fault::parse("gain:omega_m:0.5@0+1").unwrap();
        assert_eq!((f.channel, f.value), (Channel(3), 0.5));
        assert!(f.active(0.0) && f.active(0.999) && !f.active(1.0));
        assert_eq!(Fault::parse("cmd-range:1e6@1").unwrap().value, 1e6);
    }

    #[test]
    fn bad_specs_name_the_problem() {
        for (spec, needle) in [
            ("offset:1.5@2", "needs a channel"),
            ("wobble@1", "unknown kind 'wobble'"),
            ("stuck", "expected KIND"),
            ("cmd-nan:3@1", "wrong arguments"),
            ("noise:T_sen:x@1", "value 'x'"),
            ("dropout@-1", "START '-1'"),
        ] {
            let e = Fault::parse(spec).unwrap_err();
            assert!(e.to_string().contains(needle), "{spec}: {e}");
        }
    }
}
