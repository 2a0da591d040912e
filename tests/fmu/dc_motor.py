"""The DC motor of dc_motor_model.py as an FMI 2.0 Co-Simulation FMU, built with pythonfmu."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

import dc_motor_model as model


class DCMotor(Fmi2Slave):
    author = "eps-hil tests"
    description = "DC motor driving a spring-damper load"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.V = 0.0
        self.register_variable(Real("V", causality=Fmi2Causality.input, description="armature voltage (V)"))
        for name, value, doc in model.PARAMETERS:
            setattr(self, name, value)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable, description=doc))
        # A fault to inject: from this time on every step fails (an FMU that gives up mid-run).
        self.fail_at = -1.0
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable,
                                    description="time from which every step fails (s; < 0: never)"))
        for name, doc in model.OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output, description=doc))

    def exit_initialization_mode(self):
        # A log message, so that the rig's forwarding of an FMU's log is tested with it.
        self.log(f"DC motor ready: spring k = {self.k} N m/rad")

    def do_step(self, current_time, step_size):
        if 0.0 <= self.fail_at <= current_time:
            self.log(f"winding burnt out at t = {current_time} s", Fmi2Status.error)
            return False
        model.step(self, step_size)
        return True
