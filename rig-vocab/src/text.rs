//! Spec strings as typed values: every spec type reads its syntax (`FromStr`), writes it back
//! (`Display`), and is written and read by serde as that text, so that a scenario file, a
//! flag and the JSON run configuration spell it alike and it is parsed once, where it enters.

/// `Serialize` as the type's `Display`, `Deserialize` through its `FromStr` (whose error is
/// the message a file's reader shows). The type must round-trip: `t.to_string().parse() ==
/// Ok(t)`, which each type's tests hold.
#[macro_export]
macro_rules! serde_as_text {
    ($($t:ty),+ $(,)?) => {$(
        impl serde::Serialize for $t {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.collect_str(self)
            }
        }

        impl<'de> serde::Deserialize<'de> for $t {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let s = <std::borrow::Cow<'de, str>>::deserialize(d)?;
                s.parse().map_err(serde::de::Error::custom)
            }
        }
    )+};
}

serde_as_text!(crate::DelayProfile, crate::Fault, crate::FaultSpec, crate::DelayEvent);

#[cfg(test)]
mod tests {
    use crate::{DelayEvent, DelayProfile, Fault, FaultSpec};

    /// What a spec type writes, it reads back equal: the JSON run configuration loses nothing.
    #[test]
    fn every_spec_type_round_trips_through_its_text() {
        for spec in [
            "const:0.002",
            "ramp:0.02:0.5",
            "saw:0.01:0.9",
            "sine:0.02:3",
            "random:0.02:0.7:5",
            "jump:0.01:0.25",
        ] {
            let d: DelayProfile = spec.parse().unwrap();
            assert_eq!(d.to_string().parse::<DelayProfile>().unwrap(), d, "{spec}");
            let json = serde_json::to_string(&d).unwrap();
            assert_eq!(serde_json::from_str::<DelayProfile>(&json).unwrap(), d);
        }
        for spec in [
            "offset:T_sen:1.5@2+0.5",
            "stuck@1",
            "stuck:omega_m@1+2",
            "gain:omega_m:0.5@0+1",
            "noise:theta_c:0.01@3",
            "dropout@1+0.01",
            "cmd-freeze@0.5+0.1",
            "cmd-drop@1+0.02",
            "cmd-range:1e6@1",
            "cmd-nan@2",
        ] {
            let f: Fault = spec.parse().unwrap();
            assert_eq!(f.to_string().parse::<Fault>().unwrap(), f, "{spec} as {f}");
            let json = serde_json::to_string(&f).unwrap();
            assert_eq!(serde_json::from_str::<Fault>(&json).unwrap(), f);
            let s: FaultSpec = spec.parse().unwrap();
            assert_eq!(s.to_string().parse::<FaultSpec>().unwrap(), s, "{spec} as {s}");
        }
        for spec in ["1.5=measurement:saw:0.01:0.5", "2=const:0.002", "0=command:jump:0.01:1"] {
            let e: DelayEvent = spec.parse().unwrap();
            assert_eq!(e.to_string().parse::<DelayEvent>().unwrap(), e, "{spec} as {e}");
        }
        let bad = serde_json::from_str::<DelayProfile>("\"saw:1\"").unwrap_err().to_string();
        assert!(bad.contains("delay 'saw:1': expected const"), "{bad}");
    }
}
