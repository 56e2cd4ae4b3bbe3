"""A controller FMU from elsewhere, in Python with pythonfmu and numpy only (no mocosim import):
computed torque [14.22] + [14.24] for the Slotine-Li two-link arm from its closed-form model (the
same as tests/cfmu/ct_planar2.h). Built by tests/test_foreign_controllers.py with pythonfmu's
builder; `variant` 1 flips the Coriolis term's sign."""
import math

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

A1 = 0.12 + 0.25 + 0.25 + 2.0 * 0.36 + 2.0
A2 = 0.25 + 2.0 * 0.36
A3, A4 = 1.2 * math.cos(math.pi / 6), 1.2 * math.sin(math.pi / 6)
INPUTS = ("q", "dq", "q_d", "dq_d", "ddq_d")


class ct_planar2_py(Fmi2Slave):
    author = "a user of another toolchain"
    description = "computed torque for the two-link arm, numpy only"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.omega, self.xi, self.variant = 20.0, 1.0, 0
        self.u = {name: np.zeros(2) for name in INPUTS}
        self.tau = np.zeros(2)
        self.register_variable(Real("omega", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("xi", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Integer("variant", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        for name in INPUTS:
            for j in range(2):
                self.register_variable(Real(f"{name}[{j + 1}]", causality=Fmi2Causality.input,
                                            getter=lambda n=name, j=j: float(self.u[n][j]),
                                            setter=lambda v, n=name, j=j: self.u[n].__setitem__(j, v)))
        for j in range(2):
            self.register_variable(Real(f"tau[{j + 1}]", causality=Fmi2Causality.output,
                                        getter=lambda j=j: float(self._torque()[j])))

    def _torque(self):
        u = self.u
        Kp, Kd = self.omega ** 2, 2 * self.xi * self.omega
        w = u["ddq_d"] + Kd * (u["dq_d"] - u["dq"]) + Kp * (u["q_d"] - u["q"])
        c, s = math.cos(u["q"][1]), math.sin(u["q"][1])
        H = np.array([[A1 + 2 * A3 * c + 2 * A4 * s, A2 + A3 * c + A4 * s], [A2 + A3 * c + A4 * s, A2]])
        h = (-1.0 if self.variant == 1 else 1.0) * (A3 * s - A4 * c)
        dq = u["dq"]
        return H @ w + np.array([-h * (2 * dq[0] * dq[1] + dq[1] ** 2), h * dq[0] ** 2])

    def do_step(self, current_time, step_size):
        return True
