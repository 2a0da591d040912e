"""A DC motor driving a spring-damper load, as a Co-Simulation FMU (FMI 2.0) built with
pythonfmu: a plant that is not the EPS, written with a tool the rig did not write.

    L di/dt = V - R i - K_e omega          (armature)
    J domega/dt = K_t i - b omega - k theta   (rotor and load on a torsion spring)
    dtheta/dt = omega

Each step integrates with RK4 over `substeps` equal sub-steps, the input V held.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class DCMotor(Fmi2Slave):
    author = "eps-hil tests"
    description = "DC motor driving a spring-damper load"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.V = 0.0
        self.R = 1.0
        self.L = 0.01
        self.K = 0.05
        self.J = 1e-4
        self.b = 1e-4
        self.k = 0.5
        self.substeps = 10.0
        self.i = 0.0
        self.omega = 0.0
        self.theta = 0.0
        self.register_variable(Real("V", causality=Fmi2Causality.input, description="armature voltage (V)"))
        for name, doc in [("R", "armature resistance (ohm)"), ("L", "armature inductance (H)"),
                          ("K", "torque and back-emf constant (N m/A)"), ("J", "rotor and load inertia (kg m2)"),
                          ("b", "viscous friction (N m s/rad)"), ("k", "spring stiffness (N m/rad)"),
                          ("substeps", "RK4 sub-steps per step")]:
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable, description=doc))
        for name, doc in [("i", "armature current (A)"), ("omega", "rotor speed (rad/s)"),
                          ("theta", "rotor angle (rad)")]:
            self.register_variable(Real(name, causality=Fmi2Causality.output, description=doc))

    def _f(self, x):
        i, w, th = x
        return ((self.V - self.R * i - self.K * w) / self.L,
                (self.K * i - self.b * w - self.k * th) / self.J,
                w)

    def do_step(self, current_time, step_size):
        n = max(1, int(self.substeps))
        h = step_size / n
        x = (self.i, self.omega, self.theta)
        for _ in range(n):
            k1 = self._f(x)
            k2 = self._f(tuple(a + 0.5 * h * d for a, d in zip(x, k1)))
            k3 = self._f(tuple(a + 0.5 * h * d for a, d in zip(x, k2)))
            k4 = self._f(tuple(a + h * d for a, d in zip(x, k3)))
            x = tuple(a + h / 6.0 * (d1 + 2 * d2 + 2 * d3 + d4) for a, d1, d2, d3, d4 in zip(x, k1, k2, k3, k4))
        self.i, self.omega, self.theta = x
        return True
