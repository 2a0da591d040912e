//! The plant's state vector as every process names it (section 2 of the paper, after (14)).

/// Number of states.
pub const N_STATES: usize = 8;

/// x = [theta_c, omega_c, theta_m, omega_m, x_r, v_r, beta, gamma]: the names of the
/// state's components in every file the rig writes and every flag it reads.
pub const STATE_NAMES: [&str; N_STATES] =
    ["theta_c", "omega_c", "theta_m", "omega_m", "x_r", "v_r", "beta", "gamma"];

/// The SI unit of each state.
pub const STATE_UNITS: [&str; N_STATES] =
    ["rad", "rad/s", "rad", "rad/s", "m", "m/s", "rad", "rad/s"];

/// The EPS plant's outputs as the rig's sample carries them (docs/protocol.md, "Signals"): the
/// eight states of (14), the torque sensor T_sen of (3), the driver torque T_d, the vehicle
/// speed v and the delay tau of the motor-rack coupling; name, unit. Any other plant
/// announces its own list; the EPS's laws find theirs by these names.
pub const EPS_OUTPUTS: [(&str, &str); N_STATES + 4] = [
    ("theta_c", "rad"),
    ("omega_c", "rad/s"),
    ("theta_m", "rad"),
    ("omega_m", "rad/s"),
    ("x_r", "m"),
    ("v_r", "m/s"),
    ("beta", "rad"),
    ("gamma", "rad/s"),
    ("T_sen", "N·m"),
    ("T_d", "N·m"),
    ("v", "m/s"),
    ("tau", "s"),
];

/// The EPS plant's one input, the motor current command I_m of (4).
pub const EPS_INPUTS: [(&str, &str); 1] = [("I_m", "A")];

/// The index of T_sen among [`EPS_OUTPUTS`] (the measured signals are the states and it).
pub const T_SEN: usize = N_STATES;

/// Signals a sample carries at most: a plant's outputs (docs/protocol.md, "Signals"). A plant
/// with more maps the ones the loop needs.
pub const MAX_OUTPUTS: usize = 24;

/// Signals a command carries at most: a plant's inputs.
pub const MAX_INPUTS: usize = 4;

/// One period's inputs, the first `n` of a plant's used (the rest 0).
pub type Inputs = [f64; MAX_INPUTS];

/// The indices of the EPS's driver torque, vehicle speed and coupling delay among
/// [`EPS_OUTPUTS`].
pub const T_D: usize = N_STATES + 1;
pub const V: usize = N_STATES + 2;
pub const TAU: usize = N_STATES + 3;

/// The plant-side limit of its inputs: one bound for every input, or one per input in the
/// plant's order (`[plant] limit = 80` or `[10, 2]`; `--limit 80` or `--limit 10,2`). A command
/// beyond is clamped and counted.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits(pub Vec<f64>);

impl Limits {
    pub fn one(v: f64) -> Self {
        Self(vec![v])
    }

    /// Each input's bound for a plant of `n` inputs, or why the limits do not fit it.
    pub fn per_input(&self, n: usize) -> Result<Inputs, String> {
        let mut out = [f64::INFINITY; MAX_INPUTS];
        match self.0.as_slice() {
            [one] => out.iter_mut().for_each(|o| *o = *one),
            each if each.len() == n => out[..n].copy_from_slice(each),
            each => {
                return Err(format!(
                    "gives {} bounds; the plant has {n} input{} (one bound for all, or one each)",
                    each.len(),
                    if n == 1 { "" } else { "s" }
                ))
            }
        }
        Ok(out)
    }

    /// Every bound a positive number, or the first that is not.
    pub fn check(&self) -> Result<(), String> {
        match self.0.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            Some(v) => Err(format!("must be positive, got {v}")),
            None if self.0.is_empty() => Err("needs at least one bound".into()),
            None => Ok(()),
        }
    }
}

impl std::str::FromStr for Limits {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let each: Result<Vec<f64>, _> = s.split(',').map(|v| v.trim().parse::<f64>()).collect();
        each.map(Self)
            .map_err(|_| format!("'{s}': expected a number, or numbers separated by commas"))
    }
}

impl std::fmt::Display for Limits {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let each: Vec<String> = self.0.iter().map(|v| v.to_string()).collect();
        f.write_str(&each.join(","))
    }
}

/// A number for one bound, a list for one per input.
impl serde::Serialize for Limits {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.0.as_slice() {
            [one] => s.serialize_f64(*one),
            each => each.serialize(s),
        }
    }
}

impl<'de> serde::Deserialize<'de> for Limits {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(serde::Deserialize)]
        #[serde(untagged)]
        enum Given {
            One(f64),
            Each(Vec<f64>),
        }
        Ok(match Given::deserialize(d)? {
            Given::One(v) => Self(vec![v]),
            Given::Each(v) => Self(v),
        })
    }
}

#[cfg(test)]
mod limit_tests {
    use super::*;

    #[test]
    fn one_bound_is_every_input_s_and_a_list_is_one_each() {
        let one: Limits = "80".parse().unwrap();
        assert_eq!(one.per_input(1).unwrap()[0], 80.0);
        assert_eq!(one.per_input(3).unwrap()[..3], [80.0; 3]);
        let each: Limits = "10, 2".parse().unwrap();
        assert_eq!(each.per_input(2).unwrap()[..2], [10.0, 2.0]);
        let e = each.per_input(1).unwrap_err();
        assert!(e.starts_with("gives 2 bounds; the plant has 1 input "), "{e}");
        assert!("10,x".parse::<Limits>().is_err());
        assert!(Limits(vec![1.0, -2.0]).check().unwrap_err().contains("-2"));
        assert_eq!(serde_json::to_string(&one).unwrap(), "80.0");
        assert_eq!(serde_json::to_string(&each).unwrap(), "[10.0,2.0]");
        let back: Limits = serde_json::from_str("[10.0,2.0]").unwrap();
        assert_eq!(back, each);
        assert_eq!(serde_json::from_str::<Limits>("80").unwrap(), one);
        assert_eq!(each.to_string(), "10,2");
    }
}
