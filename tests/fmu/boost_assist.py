"""A controller as an FMI 2.0 Co-Simulation FMU, built with pythonfmu: the EPS's boost assist,
I_m = kb T_sen saturated at +-imax, computed in each step from the input set before it."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status


class BoostAssist(Fmi2Slave):
    author = "eps-hil tests"
    description = "boost assist: motor current from the torque sensor"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.T_sen, self.I_m, self.kb, self.imax = 0.0, 0.0, 3.0, 80.0
        self.register_variable(Real("T_sen", causality=Fmi2Causality.input, description="torque sensor (N m)"))
        self.register_variable(Real("I_m", causality=Fmi2Causality.output, description="motor current (A)"))
        for name, doc in [("kb", "boost (A per N m)"), ("imax", "current limit (A)")]:
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable, description=doc))

    def exit_initialization_mode(self):
        # A warning, so that the rig's forwarding of a controller FMU's log is tested with it.
        self.log(f"boost assist ready: kb = {self.kb}", Fmi2Status.warning)

    def do_step(self, current_time, step_size):
        self.I_m = max(-self.imax, min(self.imax, self.kb * self.T_sen))
        return True
