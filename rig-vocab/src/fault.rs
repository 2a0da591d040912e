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

    /// The EPS output's name (`all` for every output).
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

    /// Parses [`Fault::SYNTAX`], e.g. `offset:T_sen:1.5@2+0.5` or `cmd-drop@1+0.02`, its
    /// channel one of the EPS's outputs ([`FaultSpec::resolve`] for another plant's).
    pub fn parse(spec: &str) -> Result<Self, SpecError> {
        FaultSpec::parse(spec)?.resolve(&EPS_OUTPUTS.map(|(n, _)| n))
    }
}

/// A fault as written in a scenario, a flag or the plant's run configuration: everything
/// typed but its channel, an output's name that only the plant's outputs resolve (the
/// EPS's, or an FMU's as the scenario maps them), so that a fault on an FMU's output is
/// named as the plant names it.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultSpec {
    /// The fault, its channel `all` until resolved.
    fault: Fault,
    /// The channel's name; None: every output, or a kind that takes no channel.
    channel: Option<String>,
}

impl FaultSpec {
    pub fn kind(&self) -> FaultKind {
        self.fault.kind
    }

    /// Parses [`Fault::SYNTAX`]; the channel is whatever name the arguments put there.
    pub fn parse(spec: &str) -> Result<Self, SpecError> {
        let err = |why: String| SpecError::new("fault", spec, why);
        let (what, when) =
            spec.split_once('@').ok_or_else(|| err(format!("expected {}", Fault::SYNTAX)))?;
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
            .ok_or_else(|| err(format!("unknown kind '{name}'; expected {}", Fault::SYNTAX)))?;
        let args: Vec<&str> = parts.collect();
        // Which argument is the channel follows from their count: a kind with a value takes
        // CH:V (gain also V alone, on every output), stuck takes CH or nothing.
        let (channel, value) = match (kind.takes(), args.as_slice()) {
            ((_, false), []) => (None, None),
            ((true, false), [ch]) => (Some(*ch), None),
            ((true, true), [ch, v]) => (Some(*ch), Some(*v)),
            ((true, true), [v]) if kind == FaultKind::Gain => (None, Some(*v)),
            ((true, true), _) => {
                return Err(err(format!(
                    "{name} needs a channel and a value ({name}:CH:V, CH an output's name or \
                     all), got '{}'",
                    args.join(":")
                )))
            }
            ((false, true), [v]) => (None, Some(*v)),
            _ => {
                return Err(err(format!("wrong arguments for {name}; expected {}", Fault::SYNTAX)))
            }
        };
        if channel == Some("") {
            return Err(err("the channel's name is empty".into()));
        }
        let value = match value {
            None => 0.0,
            Some(v) => v
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(format!("value '{v}' is not a finite number")))?,
        };
        if kind == FaultKind::Noise && value < 0.0 {
            return Err(err("noise STD must not be negative".into()));
        }
        let fault = Fault { kind, channel: Channel::ALL, value, start, duration };
        Ok(Self { fault, channel: channel.filter(|c| *c != "all").map(str::to_string) })
    }

    /// The fault on a plant whose outputs are `outputs`, in the order its samples carry them;
    /// a channel that is not one of them is an error naming those that are.
    pub fn resolve(&self, outputs: &[&str]) -> Result<Fault, SpecError> {
        let Some(name) = &self.channel else {
            return Ok(self.fault);
        };
        let i = outputs.iter().position(|n| n == name).ok_or_else(|| {
            SpecError::new(
                "fault",
                &self.to_string(),
                format!(
                    "the plant has no output '{name}'; its outputs are {}, or all",
                    outputs.join(", ")
                ),
            )
        })?;
        Ok(Fault { channel: Channel(i as u32), ..self.fault })
    }
}

impl std::str::FromStr for FaultSpec {
    type Err = SpecError;

    fn from_str(spec: &str) -> Result<Self, SpecError> {
        Self::parse(spec)
    }
}

impl std::fmt::Display for FaultSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write_spec(f, &self.fault, self.channel.as_deref().unwrap_or("all"))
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
        write_spec(f, self, self.channel.name())
    }
}

fn write_spec(f: &mut std::fmt::Formatter<'_>, fault: &Fault, channel: &str) -> std::fmt::Result {
    let (takes_ch, takes_val) = fault.kind.takes();
    f.write_str(fault.kind.name())?;
    if takes_ch && (channel != "all" || takes_val) {
        write!(f, ":{channel}")?;
    }
    if takes_val {
        write!(f, ":{}", fault.value)?;
    }
    write!(f, "@{}", fault.start)?;
    if fault.duration.is_finite() {
        write!(f, "+{}", fault.duration)?;
    }
    Ok(())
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
            ("offset:T_sen@1", "needs a channel and a value"),
            ("stuck:omega@1", "no output 'omega'; its outputs are theta_c, omega_c,"),
            ("stuck:@1", "name is empty"),
        ] {
            let e = Fault::parse(spec).unwrap_err();
            assert!(e.to_string().contains(needle), "{spec}: {e}");
        }
    }

    /// A channel is an output's name: the plant's own, resolved where its outputs are known.
    #[test]
    fn a_channel_is_resolved_against_the_plants_outputs() {
        let spec = FaultSpec::parse("offset:w:0.5@1+2").unwrap();
        assert_eq!(spec.to_string(), "offset:w:0.5@1+2");
        let f = spec.resolve(&["theta", "w", "i"]).unwrap();
        assert_eq!(
            (f.kind, f.channel, f.value, f.start),
            (FaultKind::Offset, Channel(1), 0.5, 1.0)
        );
        let e = spec.resolve(&["theta", "i"]).unwrap_err().to_string();
        assert!(e.contains("no output 'w'; its outputs are theta, i, or all"), "{e}");
        let all = FaultSpec::parse("gain:all:2@0").unwrap();
        assert_eq!(all.resolve(&[]).unwrap().channel, Channel::ALL);
        assert_eq!(FaultSpec::parse("gain:2@0").unwrap().resolve(&[]).unwrap().value, 2.0);
        assert_eq!(FaultSpec::parse("cmd-range:5@0").unwrap().to_string(), "cmd-range:5@0");
    }
}
