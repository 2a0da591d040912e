//! Delay profiles and faults as `RigControl` messages (docs/protocol.md), both ways: the one
//! codec of the live controls. A placement's and a fault kind's code is its enum's
//! discriminant (rig_vocab); a delay kind's code is below.

use crate::{control, RigControl};
use rig_vocab::{Channel, DelayProfile, Fault, FaultKind, Placement};

/// `kind` of SET_DELAY, with its parameters a, b, c.
pub mod delay_kind {
    /// Constant a seconds.
    pub const CONST: u32 = 0;
    /// a/2 (1 - cos 2π b t): between 0 and a seconds at b Hz.
    pub const SINE: u32 = 1;
    /// Rise from 0 at slope b to a, then hold.
    pub const RAMP: u32 = 2;
    /// Rise from 0 at slope b to a, drop to 0, repeat.
    pub const SAW: u32 = 3;
    /// Bounded random walk in [0, a] with |slope| <= b, seed c.
    pub const RANDOM: u32 = 4;
    /// Square wave between 0 and a, switching every b seconds.
    pub const JUMP: u32 = 5;
}
use delay_kind as c;

pub fn delay_message(p: Placement, d: DelayProfile) -> RigControl {
    let (kind, a, b, cc) = match d {
        DelayProfile::Constant(t) => (c::CONST, t, 0.0, 0.0),
        DelayProfile::Sine { max, freq } => (c::SINE, max, freq, 0.0),
        DelayProfile::Ramp { max, eps } => (c::RAMP, max, eps, 0.0),
        DelayProfile::Saw { max, eps } => (c::SAW, max, eps, 0.0),
        DelayProfile::Random { max, eps, seed } => (c::RANDOM, max, eps, seed as f64),
        DelayProfile::Jump { max, period } => (c::JUMP, max, period, 0.0),
    };
    RigControl { command: control::SET_DELAY, target: p as u32, kind, request: 0, a, b, c: cc }
}

/// The placement and profile of a SET_DELAY message; None when malformed.
pub fn delay_of(m: &RigControl) -> Option<(Placement, DelayProfile)> {
    let ok = |v: f64| v.is_finite() && v >= 0.0;
    let pos = |v: f64| ok(v) && v > 0.0;
    let p = Placement::from_code(m.target)?;
    let (a, b) = (m.a, m.b);
    let d = match m.kind {
        c::CONST if ok(a) => DelayProfile::Constant(a),
        c::SINE if ok(a) && ok(b) => DelayProfile::Sine { max: a, freq: b },
        c::RAMP if ok(a) && pos(b) => DelayProfile::Ramp { max: a, eps: b },
        c::SAW if ok(a) && pos(b) => DelayProfile::Saw { max: a, eps: b },
        c::RANDOM if ok(a) && pos(b) && ok(m.c) => {
            DelayProfile::Random { max: a, eps: b, seed: m.c as u64 }
        }
        c::JUMP if ok(a) && pos(b) => DelayProfile::Jump { max: a, period: b },
        _ => return None,
    };
    Some((p, d))
}

/// A live fault: it starts when the plant sees it, so `start` is not sent.
pub fn fault_message(f: &Fault) -> RigControl {
    RigControl {
        command: control::SET_FAULT,
        target: f.channel.0,
        kind: f.kind as u32,
        request: 0,
        a: f.value,
        b: f.duration,
        c: 0.0,
    }
}

/// The fault of a SET_FAULT message, starting at `now`; None when malformed.
pub fn fault_of(m: &RigControl, now: f64) -> Option<Fault> {
    let kind = FaultKind::from_code(m.kind)?;
    let channel = m.target == Channel::ALL.0 || (m.target as usize) < crate::MAX_OUTPUTS;
    if !channel || !m.a.is_finite() || m.b.is_nan() || m.b < 0.0 {
        return None;
    }
    let duration = if m.b == 0.0 { f64::INFINITY } else { m.b };
    Some(Fault { kind, channel: Channel(m.target), value: m.a, start: now, duration })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_profile_and_fault_round_trips() {
        for spec in [
            "const:0.01",
            "sine:0.02:3",
            "ramp:0.01:0.5",
            "saw:0.01:0.9",
            "random:0.02:0.5:9",
            "jump:0.01:0.2",
        ] {
            let d = DelayProfile::parse(spec).unwrap();
            for p in Placement::ALL {
                assert_eq!(delay_of(&delay_message(p, d)), Some((p, d)), "{spec}");
            }
        }
        let f = Fault::parse("noise:T_sen:0.3@0+2").unwrap();
        assert_eq!(fault_of(&fault_message(&f), 0.0), Some(f));
        let all = Fault::parse("gain:all:2@0").unwrap();
        assert_eq!(fault_of(&fault_message(&all), 0.0), Some(all));
        // A channel is an output's index (a sample holds MAX_OUTPUTS) or all.
        let mut beyond = fault_message(&f);
        beyond.target = crate::MAX_OUTPUTS as u32;
        assert_eq!(fault_of(&beyond, 0.0), None);
        beyond.target = crate::MAX_OUTPUTS as u32 - 1;
        assert!(fault_of(&beyond, 0.0).is_some());
        let mut bad = delay_message(Placement::Plant, DelayProfile::Constant(0.01));
        bad.a = f64::NAN;
        assert_eq!(delay_of(&bad), None);
        bad.target = 7;
        assert_eq!(delay_of(&bad), None);
    }

    /// docs/protocol.md's tables give every fault kind's and delay kind's code as the code
    /// defines it, and the placements' and channels' codes.
    #[test]
    fn the_protocol_document_states_the_codes() {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/protocol.md");
        let doc = std::fs::read_to_string(p).unwrap();
        for (name, kind) in FaultKind::NAMES {
            let row = format!("| {} | `{name}", kind as u32);
            assert!(doc.contains(&row), "docs/protocol.md lacks the fault row '{row}'");
        }
        for spec in ["const:0", "sine:1:1", "ramp:1:1", "saw:1:1", "random:1:1", "jump:1:1"] {
            let m = delay_message(Placement::Plant, DelayProfile::parse(spec).unwrap());
            let (kind, _) = spec.split_once(':').unwrap();
            let row = format!("| `{kind}:");
            let line = doc.lines().find(|l| l.starts_with(&row)).unwrap_or_else(|| panic!("{row}"));
            assert!(line.contains(&format!("| {} |", m.kind)), "{line}");
        }
        for p in Placement::ALL {
            assert!(doc.contains(&format!("{} {}", p as u32, p.name())), "placement {}", p.name());
        }
        assert!(doc.contains(&format!("{} T_sen, ", Channel::T_SEN.0)));
        assert!(doc.contains(&format!("{} all", Channel::ALL.0)));
    }
}
