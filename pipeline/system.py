"""The generic form of a co-simulation: units (FMU + values), connections, periods, in ns.

A scenario's high-level form expands into this; users may also write it directly to bring
their own FMUs (see pipeline/scenario.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class Unit:
    """One FMU instance. `values`: parameters and start values by FMI variable name (a vector
    name such as `Kp` sets Kp[1..n]). `period_ns`: its own step, a multiple of the base period."""
    name: str
    fmu: Path
    values: dict = field(default_factory=dict)
    period_ns: int | None = None
    role: str = ""  # plant | trajectory | controller | filter | "" (user FMU)


@dataclass(frozen=True)
class Connection:
    """`src` = "unit.variable" -> `dst` = "unit.variable" (vector names connect element-wise).

    latency_ns: the value sampled at t_k reaches dst at t_k + latency_ns.
    initial: what dst holds before the first value arrives: "start" (its own start value),
    "first" (the first value sent, as if it had always been there), or a number.
    """
    src: str
    dst: str
    latency_ns: int = 0
    initial: str | float = "start"


@dataclass(frozen=True)
class System:
    period_ns: int
    duration_ns: int
    units: tuple[Unit, ...]
    connections: tuple[Connection, ...]
    record: tuple[str, ...] = ()  # extra "unit.variable" outputs to record (connected ones always are)
    start_ns: int = 0
    coupling: str = "gauss-seidel"  # or "jacobi": every unit steps on the previous instant's outputs
