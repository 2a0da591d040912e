//! Delay profiles and faults as `RigControl` messages (docs/protocol.md), both ways.

use super::fault::{Channel, Fault, FaultKind};
use super::schedule::Placement;
use crate::discrete::DelayProfile;
use shm_schema::{control as c, RigControl};

pub fn delay_message(p: Placement, d: DelayProfile) -> RigControl {
    let (kind, a, b, cc) = match d {
        DelayProfile::Constant(t) => (c::DELAY_CONST, t, 0.0, 0.0),
        DelayProfile::Sine { max, freq } => (c::DELAY_SINE, max, freq, 0.0),
        DelayProfile::Ramp { max, eps } => (c::DELAY_RAMP, max, eps, 0.0),
        DelayProfile::Saw { max, eps } => (c::DELAY_SAW, max, eps, 0.0),
        DelayProfile::Random { max, eps, seed } => (c::DELAY_RANDOM, max, eps, seed as f64),
        DelayProfile::Jump { max, period } => (c::DELAY_JUMP, max, period, 0.0),
    };
    RigControl { command: c::SET_DELAY, target: p as u32, kind, _pad: 0, a, b, c: cc }
}

/// The placement and profile of a SET_DELAY message; None when malformed.
pub fn delay_of(m: &RigControl) -> Option<(Placement, DelayProfile)> {
    let ok = |v: f64| v.is_finite() && v >= 0.0;
    let pos = |v: f64| ok(v) && v > 0.0;
    let p = Placement::from_code(m.target)?;
    let (a, b) = (m.a, m.b);
    let d = match m.kind {
        c::DELAY_CONST if ok(a) => DelayProfile::Constant(a),
        c::DELAY_SINE if ok(a) && ok(b) => DelayProfile::Sine { max: a, freq: b },
        c::DELAY_RAMP if ok(a) && pos(b) => DelayProfile::Ramp { max: a, eps: b },
        c::DELAY_SAW if ok(a) && pos(b) => DelayProfile::Saw { max: a, eps: b },
        c::DELAY_RANDOM if ok(a) && pos(b) && ok(m.c) => {
            DelayProfile::Random { max: a, eps: b, seed: m.c as u64 }
        }
        c::DELAY_JUMP if ok(a) && pos(b) => DelayProfile::Jump { max: a, period: b },
        _ => return None,
    };
    Some((p, d))
}

/// A live fault: it starts when the plant sees it, so `start` is not sent.
pub fn fault_message(f: &Fault) -> RigControl {
    RigControl {
        command: c::SET_FAULT,
        target: f.channel.0,
        kind: f.kind as u32,
        _pad: 0,
        a: f.value,
        b: f.duration,
        c: 0.0,
    }
}

/// The fault of a SET_FAULT message, starting at `now`; None when malformed.
pub fn fault_of(m: &RigControl, now: f64) -> Option<Fault> {
    let kind = FaultKind::from_code(m.kind)?;
    if m.target > c::CHANNEL_ALL || !m.a.is_finite() || m.b.is_nan() || m.b < 0.0 {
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
        let mut bad = delay_message(Placement::Plant, DelayProfile::Constant(0.01));
        bad.a = f64::NAN;
        assert_eq!(delay_of(&bad), None);
        bad.target = 7;
        assert_eq!(delay_of(&bad), None);
    }
}
