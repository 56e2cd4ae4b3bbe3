"""Small Blocks whose co-simulated answer is known in closed form (test units for the master)."""
import numpy as np

from mocosim.controllers.block import Block, Param, Port


class Clock(Block):
    """y(t_k) = t_k [s]."""
    name, kind, needs_model = "clock", "test", False
    outputs = (Port("y", 1),)
    feedthrough = {}

    def output(self, t, u, x):
        return {"y": np.array([t])}


class Pass(Block):
    """y = u (direct feedthrough)."""
    name, kind, needs_model = "pass", "test", False
    inputs = (Port("u", 1),)
    outputs = (Port("y", 1),)

    def output(self, t, u, x):
        return {"y": u["u"].copy()}


class Step(Block):
    """y = 1 for t >= t_step (sampled at the communication instants)."""
    name, kind, needs_model = "step", "test", False
    params = (Param("t_step", 0.0, 1),)
    outputs = (Port("y", 1),)
    feedthrough = {}

    def output(self, t, u, x):
        return {"y": np.array([1.0 if t >= float(self.p["t_step"]) - 1e-12 else 0.0])}


class Integrator(Block):
    """x' = u, y = x (no feedthrough); exact for piecewise-constant u."""
    name, kind, needs_model = "integrator", "test", False
    inputs = (Port("u", 1),)
    outputs = (Port("y", 1),)
    feedthrough = {}

    def initial_state(self):
        return np.zeros(1)

    def output(self, t, u, x):
        return {"y": x.copy()}

    def update(self, t, u, x, h):
        return x + h * u["u"]


class DoubleIntegrator(Block):
    """x'' = u, exact over a step with u held: x += v h + u h^2/2, v += u h."""
    name, kind, needs_model = "double_integrator", "test", False
    params = (Param("x0", 1.0, 1), Param("v0", 0.0, 1))
    inputs = (Port("u", 1),)
    outputs = (Port("x", 1), Port("v", 1))
    feedthrough = {}

    def initial_state(self):
        return np.array([float(self.p["x0"]), float(self.p["v0"])])

    def output(self, t, u, x):
        return {"x": x[:1].copy(), "v": x[1:].copy()}

    def update(self, t, u, x, h):
        a = float(u["u"])
        return np.array([x[0] + x[1] * h + 0.5 * a * h * h, x[1] + a * h])


class AppliedPlant(DoubleIntegrator):
    """The double integrator that also outputs the input it holds (as the rigid plant's
    tau_applied): y_u depends on u, x and v do not."""
    name = "double_integrator_applied"
    outputs = DoubleIntegrator.outputs + (Port("u_applied", 1),)
    feedthrough = {"u_applied": ("u",)}

    def output(self, t, u, x):
        return {**super().output(t, u, x), "u_applied": u["u"].copy()}


class PD(Block):
    """u = -kp x - kd v (direct feedthrough)."""
    name, kind, needs_model = "pd", "test", False
    params = (Param("kp", 100.0, 1), Param("kd", 20.0, 1))
    inputs = (Port("x", 1), Port("v", 1))
    outputs = (Port("u", 1),)

    def output(self, t, u, x):
        return {"u": np.array(-float(self.p["kp"]) * float(u["x"]) - float(self.p["kd"]) * float(u["v"]))}


class Faulty(Block):
    """Misbehaves from t_fault on: mode 1 raises in doStep, 2 outputs NaN, 3 runs away upwards,
    4 runs away downwards, 5 raises when its output is read (fmi2GetReal fails)."""
    name, kind, needs_model = "faulty", "test", False
    params = (Param("t_fault", 0.01, 1), Param("mode", 1, 1, integer=True))
    inputs = (Port("u", 1),)
    outputs = (Port("y", 1),)
    feedthrough = {}

    def initial_state(self):
        return np.zeros(1)

    def output(self, t, u, x):
        if int(self.p["mode"]) == 2 and t >= float(self.p["t_fault"]) - 1e-12:
            return {"y": np.array([np.nan])}
        if int(self.p["mode"]) == 5 and t >= float(self.p["t_fault"]) - 1e-12:
            raise RuntimeError("injected fault in the output")
        return {"y": x.copy()}

    def update(self, t, u, x, h):
        if t >= float(self.p["t_fault"]) - 1e-12:
            if int(self.p["mode"]) == 1:
                raise RuntimeError("injected fault")
            if int(self.p["mode"]) == 3:
                return x * 10 + 1
            if int(self.p["mode"]) == 4:
                return x * 10 - 1
        return x + h
