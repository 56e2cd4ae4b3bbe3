"""Block: a sampled unit declared once (parameters, ports) and run as pure numerics.

At a communication instant t_k, with inputs u_k and state x_k:

    y_k     = output(t_k, u_k, x_k)        (direct feedthrough where `feedthrough` says so)
    x_{k+1} = update(t_k, u_k, x_k, h)     (h: the step to the next instant)

Laws, the plant and trajectory generators are Blocks; `fmus/` turns any Block into an FMU with
one variable per element of each declared parameter and port, so nothing is named twice.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Iterable, Optional

import numpy as np

if TYPE_CHECKING:
    from .model import RobotModel

Values = dict[str, np.ndarray]  # a unit's parameters, inputs or outputs by name
Size = int | str | tuple[int | str, ...]  # 1 (scalar), "n" (one per joint), k, or (k, "n") for a k x n matrix


@dataclass(frozen=True)
class Port:
    """An input or output signal. size: 1, "n", k or (k, "n")."""
    name: str
    size: Size = "n"
    unit: str = ""
    description: str = ""


@dataclass(frozen=True)
class Param:
    """A parameter with its default (scalar defaults broadcast to the whole shape)."""
    name: str
    default: float | list[float] = 0.0
    size: Size = "n"
    unit: str = ""
    description: str = ""
    integer: bool = False  # an FMI Integer (switches, counts, seeds)
    low: float | None = None    # every value >= low
    above: float | None = None  # every value > above
    choices: tuple[float, ...] | None = None  # a switch: every value one of these


# The model a unit believes (laws) or is (plant): the robot spec plus these perturbations.
MODEL_PARAMS = (
    Param("payload_mass", 0.0, 1, "kg", "point mass at the tool", low=0.0),
    Param("payload_com", 0.0, 3, "m", "its position in the end-effector frame"),
    Param("param_error", 0.0, 1, "1", "relative error on every body's inertial parameters", above=-1.0),
    Param("param_error_seed", -1, 1, "1", "-1: all bodies scaled by 1+param_error; else uniform draws",
          integer=True, low=-1),
)


def perturbed_model(model: "RobotModel", p: Values) -> "RobotModel":
    """`model` with the payload and parameter error of MODEL_PARAMS values in p."""
    if float(p.get("payload_mass", 0.0)):
        model = model.with_payload(float(p["payload_mass"]), p["payload_com"])
    if float(p.get("param_error", 0.0)):
        seed = int(p["param_error_seed"])
        model = model.with_param_error(float(p["param_error"]), None if seed < 0 else seed)
    return model


def resolve_shape(size: Size, n: int, n_chi: int = 0) -> tuple[int, ...]:
    """Shape of a declared size for a robot with n joints (and n_chi dynamic parameters)."""
    def one(s: int | str) -> int:
        return n if s == "n" else n_chi if s == "chi" else int(s)
    if isinstance(size, tuple):
        return tuple(one(s) for s in size)
    k = one(size)
    return () if k == 1 and size == 1 else (k,)


def coerce_value(param: Param, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """A parameter value as an array of the declared shape (a scalar broadcasts).

    Raises:
        ValueError: with the expected shape, when the value does not fit.
    """
    a = np.asarray(value, dtype=float)
    if a.size == 1:
        out = np.full(shape, float(a.reshape(-1)[0]))
    elif a.size == int(np.prod(shape)) and shape != ():
        out = a.reshape(shape).copy()
    else:
        want = "a number" if shape == () else f"a number or a list of {int(np.prod(shape))} numbers"
        raise ValueError(f"expected {want} (shape {shape}), got shape {a.shape}")
    _check_limits(param, out)
    return out


def _check_limits(param: Param, out: np.ndarray) -> None:
    """ValueError when a value is not finite or breaks the parameter's limits (integer, choices, bounds)."""
    if not np.isfinite(out).all():
        raise ValueError("expected finite numbers")
    if param.integer and (np.any(out != np.round(out)) or np.any(out < -2 ** 31) or np.any(out >= 2 ** 31)):
        raise ValueError("expected integers in [-2^31, 2^31) (they travel as FMI Integer values)")
    if param.choices is not None and not np.isin(out, param.choices).all():
        raise ValueError(f"expected one of {', '.join(str(c) for c in param.choices)}, got "
                         f"{float(out.reshape(-1)[~np.isin(out.reshape(-1), param.choices)][0]):g}")
    if param.low is not None and np.any(out < param.low):
        raise ValueError(f"expected values >= {param.low:g}, got {float(np.min(out)):g}")
    if param.above is not None and np.any(out <= param.above):
        raise ValueError(f"expected values > {param.above:g}, got {float(np.min(out)):g}")


class Block:
    """Base of every sampled unit. Subclasses declare params, inputs, outputs, and implement
    `initial_state`, `output`, `update`."""

    name: ClassVar[str] = ""
    title: ClassVar[str] = ""
    equations: ClassVar[str] = ""
    kind: ClassVar[str] = "law"  # law | plant | trajectory | filter
    params: ClassVar[tuple[Param, ...]] = ()
    inputs: ClassVar[tuple[Port, ...]] = ()
    outputs: ClassVar[tuple[Port, ...]] = ()
    # output name -> input names it depends on at the same instant; None: all outputs on all inputs
    feedthrough: ClassVar[dict[str, tuple[str, ...]] | None] = None
    needs_model: ClassVar[bool] = True
    # `omega` tunes the gains by [14.10] from the inertia bound a_j of the model (pid.inertia_bound),
    # which a native twin is handed in its unit.txt; other laws' omega is a bandwidth
    tunes_from_inertia_bound: ClassVar[bool] = False

    def __init__(self, model: Optional["RobotModel"], p: Values, n: int | None = None) -> None:
        self.model = model
        if model is not None:
            self.n = model.n
        elif n is not None:
            self.n = int(n)
        else:
            raise TypeError(f"{type(self).__name__}: a Block without a model needs n")
        self.p = p

    @classmethod
    def create(cls, spec: dict[str, Any], given: dict[str, Any] | None = None) -> "Block":
        """An instance for the robot `spec` with parameters `given` (defaults elsewhere)."""
        from .model import RobotModel

        base = RobotModel(spec)
        p = cls.resolve_params(base.n, given)
        return cls(perturbed_model(base, p) if cls.needs_model else None, p, base.n)

    # -- declaration helpers --------------------------------------------------------
    @classmethod
    def n_chi(cls, n: int) -> int:
        return 0

    @classmethod
    def shapes(cls, ports_or_params: Iterable[Port | Param], n: int) -> dict[str, tuple[int, ...]]:
        """The array shape of each port or parameter of the declaration for n joints."""
        return {x.name: resolve_shape(x.size, n, cls.n_chi(n)) for x in ports_or_params}

    @classmethod
    def resolve_params(cls, n: int, given: dict[str, Any] | None = None) -> Values:
        """Defaults overridden by `given`; every value shaped as declared."""
        given = dict(given or {})
        unknown = set(given) - {p.name for p in cls.params}
        if unknown:
            raise KeyError(f"unknown parameter(s) {sorted(unknown)} for {cls.name}")
        shapes = cls.shapes(cls.params, n)
        return {p.name: coerce_value(p, given.get(p.name, p.default), shapes[p.name]) for p in cls.params}

    @classmethod
    def depends(cls, output: str) -> tuple[str, ...]:
        """Inputs that `output` depends on at the same instant."""
        if cls.feedthrough is None:
            return tuple(i.name for i in cls.inputs)
        return tuple(cls.feedthrough.get(output, ()))

    # -- behaviour ------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        return np.zeros(0)

    def output(self, t: float, u: dict[str, np.ndarray], x: np.ndarray) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def update(self, t: float, u: dict[str, np.ndarray], x: np.ndarray, h: float) -> np.ndarray:
        return x
