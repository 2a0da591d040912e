"""The DC motor of dc_motor_model.py as an FMI 3.0 Co-Simulation FMU, built with pythonfmu3."""
from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64

import dc_motor_model as model


class DCMotor3(Fmi3Slave):
    author = "eps-hil tests"
    description = "DC motor driving a spring-damper load"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.V = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("V", causality=Fmi3Causality.input, start=0.0,
                                       description="armature voltage (V)"))
        for name, value, doc in model.PARAMETERS:
            setattr(self, name, value)
            self.register_variable(Float64(name, causality=Fmi3Causality.parameter, start=value,
                                           variability=Fmi3Variability.tunable, description=doc))
        for name, doc in model.OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Float64(name, causality=Fmi3Causality.output, description=doc))

    def do_step(self, current_time, step_size):
        model.step(self, step_size)
        self.time = current_time + step_size
        return True
