"""Law: a controller Block with the chapter's standard ports, and the model it believes.

Every law reads the measured state (q, dq) and the reference (q_d, dq_d, ddq_d) and outputs the
joint torque Gamma [N m], the errors e = q_d - q, de = dq_d - dq, and its Lyapunov candidate V
where the chapter gives one. Its model (the controller's belief) is built from the robot spec
with its own payload and parameter error, so it may differ from the plant's.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Callable, ClassVar

import numpy as np

from .block import MODEL_PARAMS, Block, Param, Port, Values

if TYPE_CHECKING:
    from .model import RobotModel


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


@dataclass(slots=True)
class Motion:
    """k samples of what a law's Lyapunov function reads: the state, the reference and the law's
    own state where V needs it (rows are instants; (k, n) arrays, (k, p) for chi_hat)."""
    q: np.ndarray      # rad
    dq: np.ndarray     # rad/s
    q_d: np.ndarray    # rad
    dq_d: np.ndarray   # rad/s
    ddq_d: np.ndarray  # rad/s^2
    e_tilde: np.ndarray | None = None  # the filtered error of [14.67] (paden_panja_filtered), rad
    chi_hat: np.ndarray | None = None  # the parameter estimates (adaptive laws), RobotModel.chi layout

    @property
    def e(self) -> np.ndarray:
        """The position error e = q_d - q [rad]."""
        return self.q_d - self.q

    @property
    def de(self) -> np.ndarray:
        """The velocity error e_dot = dq_d - dq [rad/s]."""
        return self.dq_d - self.dq

    @classmethod
    def at(cls, u: Values, **state: np.ndarray) -> "Motion":
        """One instant (k = 1) from a law's inputs."""
        return cls(u["q"][None], u["dq"][None], u["q_d"][None], u["dq_d"][None], u["ddq_d"][None],
                   **{k: v[None] for k, v in state.items()})


@dataclass
class Lyapunov:
    """A law's Lyapunov function along k samples, as its chapter states it. Its closed-form
    derivative and its passive output are computed when asked for (`V_dot`, `y`): a law that
    outputs V at every step does not pay for them."""
    V: np.ndarray              # (k,) in J (rad^2/s^2 for the computed-torque error equation)
    eq: str                    # which equations, for reports
    passive: Callable[[], np.ndarray]             # -> y
    rate: Callable[[], np.ndarray] | None = None  # -> V_dot; None: V is not claimed to decrease

    @cached_property
    def V_dot(self) -> np.ndarray | None:
        """(k,) the chapter's closed form of dV/dt along the samples, or None."""
        return None if self.rate is None else self.rate()

    @cached_property
    def y(self) -> np.ndarray:
        """(k, n) the passive output: V_dot's sensitivity to the torque."""
        return self.passive()


@dataclass(frozen=True)
class LawCondition:
    """A condition the law's claims need (its chapter's), seen along k samples: `broken` is True
    where it does not hold ((k,) along the run, or one value for a condition of the setting)."""
    name: str
    broken: np.ndarray | bool
    value: str                     # what was seen, for reports
    checks: tuple[str, ...] = ()   # the claims it is a condition of (empty: every chapter claim of the law)


@dataclass(frozen=True)
class PassiveBlock:
    """A feedback block the chapter states passive from its input u to its output y:
    integral_0^t y^T u >= -beta (k samples, (k, n) arrays)."""
    y: np.ndarray
    u: np.ndarray
    beta: float
    eq: str


def inertias(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """A(q_k) for every row of q: (k, n, n)."""
    return np.array([model.A(x) for x in q])


def quadratic(x: np.ndarray, M: np.ndarray) -> np.ndarray:
    """x_k^T M x_k per row; M (k, n, n) matrices or (n,) a diagonal."""
    if M.ndim == 3:
        return (x[:, None, :] @ M @ x[:, :, None])[:, 0, 0]
    return (x * x) @ M


class Law(Block):
    """A controller Block: reads q, dq and the reference, outputs the torque, the errors and V where
    the chapter gives it; declares its claims (default checks) and its Lyapunov function."""
    kind = "law"
    model: RobotModel  # a law always has its model (needs_model)
    params: ClassVar[tuple[Param, ...]] = MODEL_PARAMS
    inputs: ClassVar[tuple[Port, ...]] = MEASURED_INPUTS + REFERENCE_INPUTS
    outputs: ClassVar[tuple[Port, ...]] = LAW_OUTPUTS
    # names of the validation checks the law's claims map to (see pipeline/validation/checks.py)
    claims: ClassVar[tuple[str, ...]] = ()
    # the closed loop the law makes of the robot with an exact model, for the validator's ideal sampled loop
    # (pipeline/validation/ideal.py): "tracking" ([14.22] + [14.24]), "position" ([14.22] + [14.29]),
    # "task" ([14.33] + [14.35]); None for a law whose claim is no error equation
    error_scheme: ClassVar[str | None] = None
    # the claims the chapter makes for a constant q_d only (regulation): not applicable on a moving one
    regulation_claims: ClassVar[tuple[str, ...]] = ()
    # how the validator reads the law's claims (pipeline/validation: no law is named there)
    V_unit: ClassVar[str] = "J"              # the unit of V (rad^2/s^2 for an error equation's)
    held_input: ClassVar[str] = "tau"        # what the hold keeps over a period: its change bounds V's (w for [14.23])
    error_signal: ClassVar[str] = "e"        # what `converges` sends to 0 by default ("e_tilde_and_de": [14.68])
    no_lyapunov: ClassVar[str] = ""          # why no V is judged where the chapter gives none
    euler_allowance: ClassVar[str | None] = None  # the adaptation's Euler step: "slotine_li" or "craig"
    # what V bounds of the parameter error (`bounded`): (its name, its factor on 1/2 chi~^T F chi~)
    parameter_bound: ClassVar[tuple[str, float] | None] = None

    @staticmethod
    def errors(u: Values) -> tuple[np.ndarray, np.ndarray]:
        """e = q_d - q, de = dq_d - dq."""
        return u["q_d"] - u["q"], u["dq_d"] - u["dq"]

    @classmethod
    def passive_block(cls, model: RobotModel, g: Values, s: Motion) -> PassiveBlock | None:
        """The feedback block the chapter states passive for this law along `s` (with `model`),
        or None where it states none."""
        return None

    @classmethod
    def conditions(cls, model: RobotModel, g: Values, s: Motion) -> list[LawCondition]:
        """The conditions of the law's own claims that a run can break by its setting, seen along
        `s` with `model` (the general ones, gains > 0, no saturation, regulation, are the
        validator's)."""
        return []

    @classmethod
    def lyapunov(cls, model: RobotModel, g: Values, s: Motion) -> Lyapunov | None:
        """The law's Lyapunov function V, its V_dot and passive output along `s`, evaluated with
        `model` (the law: its belief; the validator: the plant's true model) and the gains `g`
        (the law's resolved parameters). None where the chapter gives none."""
        return None

    def lyapunov_now(self, u: Values, **state: np.ndarray) -> np.ndarray:
        """V at this instant as the law believes it (its declaration with its own model), (1,)."""
        lyap = self.lyapunov(self.model, self.p, Motion.at(u, **state))
        if lyap is None:
            raise ValueError(f"law {self.name!r} declares no Lyapunov function")
        return lyap.V
