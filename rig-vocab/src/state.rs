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
