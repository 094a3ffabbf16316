"""The floor of the toolchain: one input copied to one output (built by frogslider bench). It
imports numpy, as every numerical Python FMU does: a fresh process pays that import too."""
import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class TrivialCopy(Fmi2Slave):
    author = "frogslider bench"
    description = "y = u"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = float(np.float64(self.u))
        return True
