"""The DC motor driving a spring-damper load that the test FMUs wrap (FMI 2.0 in dc_motor.py,
FMI 3.0 in dc_motor3.py): a plant that is not the EPS, in a tool the rig did not write.

    L di/dt = V - R i - K omega             (armature)
    J domega/dt = K i - b omega - k theta   (rotor and load on a torsion spring)
    dtheta/dt = omega

One step integrates with RK4 over `substeps` equal sub-steps, the input V held.
"""

PARAMETERS = [
    ("R", 1.0, "armature resistance (ohm)"),
    ("L", 0.01, "armature inductance (H)"),
    ("K", 0.05, "torque and back-emf constant (N m/A)"),
    ("J", 1e-4, "rotor and load inertia (kg m2)"),
    ("b", 1e-4, "viscous friction (N m s/rad)"),
    ("k", 0.5, "spring stiffness (N m/rad)"),
    ("substeps", 10.0, "RK4 sub-steps per step"),
]
OUTPUTS = [("i", "armature current (A)"), ("omega", "rotor speed (rad/s)"), ("theta", "rotor angle (rad)")]


def step(m, step_size):
    """Advances the model `m` (an object with the parameters, V, i, omega, theta) by one step."""
    def f(x):
        i, w, th = x
        return ((m.V - m.R * i - m.K * w) / m.L, (m.K * i - m.b * w - m.k * th) / m.J, w)

    n = max(1, int(m.substeps))
    h = step_size / n
    x = (m.i, m.omega, m.theta)
    for _ in range(n):
        k1 = f(x)
        k2 = f(tuple(a + 0.5 * h * d for a, d in zip(x, k1)))
        k3 = f(tuple(a + 0.5 * h * d for a, d in zip(x, k2)))
        k4 = f(tuple(a + h * d for a, d in zip(x, k3)))
        x = tuple(a + h / 6.0 * (d1 + 2 * d2 + 2 * d3 + d4) for a, d1, d2, d3, d4 in zip(x, k1, k2, k3, k4))
    m.i, m.omega, m.theta = x
