//! How the plant is paced.

use crate::error::SpecError;

/// Lockstep: the plant waits for the answer to every sample, so a run is deterministic and
/// runs as fast as the processes can. Real time: the plant is paced by its period timer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Mode {
    Lockstep,
    #[default]
    Realtime,
}

impl Mode {
    pub const ALL: [Mode; 2] = [Self::Lockstep, Self::Realtime];

    /// The name in scenario files, flags and summary.json.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lockstep => "lockstep",
            Self::Realtime => "realtime",
        }
    }

    pub fn is_lockstep(self) -> bool {
        self == Self::Lockstep
    }

    /// `RigInfo::lockstep`'s value (1 lockstep, 0 real time).
    pub fn code(self) -> u32 {
        self.is_lockstep() as u32
    }

    pub fn from_code(c: u32) -> Self {
        if c != 0 {
            Self::Lockstep
        } else {
            Self::Realtime
        }
    }
}

impl std::str::FromStr for Mode {
    type Err = SpecError;

    fn from_str(s: &str) -> Result<Self, SpecError> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| SpecError::new("mode", s, "expected lockstep or realtime"))
    }
}

/// Written and read by name, so a scenario file's `mode = "lockstep"` is a `Mode` and a
/// misspelt one is refused with what is allowed.
impl serde::Serialize for Mode {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for Mode {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_codes_round_trip() {
        for m in Mode::ALL {
            assert_eq!(m.name().parse::<Mode>(), Ok(m));
            assert_eq!(Mode::from_code(m.code()), m);
        }
        assert!("real-time".parse::<Mode>().unwrap_err().to_string().contains("mode 'real-time'"));
    }
}
