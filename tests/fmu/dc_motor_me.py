"""The DC motor of dc_motor_model.py as an FMI 3.0 Model Exchange FMU, built with pythonfmu3:
the FMU gives the derivatives of its three states and the importer integrates them."""
from pythonfmu3 import Fmi3Causality, Fmi3Initial, Fmi3SlaveBase, Fmi3Variability, Float64, ModelExchange

import dc_motor_model as model


class DCMotorME(Fmi3SlaveBase, ModelExchange):
    author = "eps-hil tests"
    description = "DC motor driving a spring-damper load (Model Exchange)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.V = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("V", causality=Fmi3Causality.input, start=0.0,
                                       description="armature voltage (V)"))
        for name, value, doc in model.PARAMETERS[:-1]:
            setattr(self, name, value)
            self.register_variable(Float64(name, causality=Fmi3Causality.parameter, start=value,
                                           variability=Fmi3Variability.tunable, description=doc))
        # The states as outputs, each followed by its derivative (a local naming it by value
        # reference: the states are 2 + len(parameters) on, two apart).
        first = 2 + len(model.PARAMETERS) - 1
        for j, (name, doc) in enumerate(model.OUTPUTS):
            setattr(self, name, 0.0)
            setattr(self, "der_" + name, 0.0)
            self.register_variable(Float64(name, causality=Fmi3Causality.output, start=0.0,
                                           variability=Fmi3Variability.continuous,
                                           initial=Fmi3Initial.exact, description=doc))
            self.register_variable(Float64("der_" + name, causality=Fmi3Causality.local,
                                           variability=Fmi3Variability.continuous,
                                           derivative=first + 2 * j, description="d/dt " + name))

    def get_continuous_state_derivatives(self):
        self.der_i = (self.V - self.R * self.i - self.K * self.omega) / self.L
        self.der_omega = (self.K * self.i - self.b * self.omega - self.k * self.theta) / self.J
        self.der_theta = self.omega
        return [self.der_i, self.der_omega, self.der_theta]
