"""A bare pythonfmu slave: input u, output y = u + time. ``run.py`` builds it twice,
once as is and once with ``import numpy`` added (the only difference)."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Bare(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u, self.y = 0.0, 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, t, h):
        self.y = self.u + t + h
        return True
