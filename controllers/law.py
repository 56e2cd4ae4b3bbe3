"""Law: a controller Block with the chapter's standard ports, and the model it believes.

Every law reads the measured state (q, dq) and the reference (q_d, dq_d, ddq_d) and outputs the
joint torque Gamma [N m], the errors e = q_d - q, de = dq_d - dq, and its Lyapunov candidate V
where the chapter gives one. Its model (the controller's belief) is built from the robot spec
with its own payload and parameter error, so it may differ from the plant's.
"""
from __future__ import annotations

from typing import ClassVar

from .block import MODEL_PARAMS, Block, Param, Port


REFERENCE_INPUTS = (
    Port("q_d", "n", "rad", "desired joint position"),
    Port("dq_d", "n", "rad/s", "desired joint velocity"),
    Port("ddq_d", "n", "rad/s^2", "desired joint acceleration"),
)
MEASURED_INPUTS = (
    Port("q", "n", "rad", "measured joint position"),
    Port("dq", "n", "rad/s", "measured joint velocity"),
)
LAW_OUTPUTS = (
    Port("tau", "n", "N m", "commanded joint torque"),
    Port("e", "n", "rad", "position error q_d - q"),
    Port("de", "n", "rad/s", "velocity error dq_d - dq"),
    Port("V", 1, "J", "Lyapunov candidate of the law"),
)


class Law(Block):
    kind = "law"
    params: ClassVar[tuple[Param, ...]] = MODEL_PARAMS
    inputs: ClassVar[tuple[Port, ...]] = MEASURED_INPUTS + REFERENCE_INPUTS
    outputs: ClassVar[tuple[Port, ...]] = LAW_OUTPUTS
    # names of the validation checks the law's claims map to (see pipeline/checks.py)
    claims: ClassVar[tuple[str, ...]] = ()

    @staticmethod
    def errors(u):
        """e = q_d - q, de = dq_d - dq."""
        return u["q_d"] - u["q"], u["dq_d"] - u["dq"]
