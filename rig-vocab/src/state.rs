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
