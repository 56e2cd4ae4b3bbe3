"""The generic form of a co-simulation: units (FMU + values), connections, periods, in ns.

A scenario's high-level form expands into this; users may also write it directly to bring
their own FMUs (see pipeline/scenario/).
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
import stat
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..errors import UserError
from .timing import Timing

if TYPE_CHECKING:
    from mocosim.controllers.block import Block


@dataclass(frozen=True)
class BlockSource:
    """A built-in Block to be built as an FMU (`build_fmus`): its class, the robot it is for,
    its resolved parameters (name -> array; None: the unit's values as given) and the backend."""
    cls: type[Block]
    spec: dict[str, Any] | None
    params: dict[str, Any] | None = None
    backend: str = "python"


@dataclass(frozen=True)
class Unit:
    """One FMU instance. `values`: parameters and start values by FMI variable name (a vector
    name such as `Kp` sets Kp[1..n]). `period_ns`: its own step, a multiple of the base period.
    `fmu`: the file, or a BlockSource until `build_fmus` builds it."""
    name: str
    fmu: Path | BlockSource
    values: dict[str, Any] = field(default_factory=dict)
    period_ns: int | None = None
    role: str = ""  # plant | trajectory | controller | filter | "" (user FMU)


@dataclass(frozen=True)
class Connection:
    """`src` = "unit.variable" -> `dst` = "unit.variable" (vector names connect element-wise).

    latency_ns: the value sampled at t_k reaches dst at t_k + latency_ns.
    initial: what dst holds before the first value arrives: "start" (its own start value),
    "first" (the first value sent, as if it had always been there), or a number.
    timing: a delay that varies from sample to sample and losses (cosim/timing.py), in place of
    latency_ns; the connections of one line (its name) share its draws.
    """
    src: str
    dst: str
    latency_ns: int = 0
    initial: str | float = "start"
    timing: Timing | None = None


@dataclass(frozen=True)
class System:
    """A co-simulation: base period and duration [ns], units, connections, extra outputs to record,
    the coupling."""
    period_ns: int
    duration_ns: int
    units: tuple[Unit, ...]
    connections: tuple[Connection, ...]
    record: tuple[str, ...] = ()  # extra "unit.variable" outputs to record (connected ones always are)
    start_ns: int = 0
    coupling: str = "gauss-seidel"  # or "jacobi": every unit steps on the previous instant's outputs
    initialization: str = "start-values"  # or "exchange": inputs made consistent in Initialization Mode


def fmu_values(p: dict[str, Any]) -> dict[str, Any]:
    """Resolved parameters (arrays) as FMU values: a flat list per vector, a float per scalar."""
    return {k: (np.asarray(v).reshape(-1).tolist() if np.ndim(v) else float(v)) for k, v in p.items()}


def build_fmus(system: System, cache_dir: Path, notify: Callable[[str], None] | None = None) -> System:
    """The System with every BlockSource built (or taken from the cache, by content hash);
    `notify(text)` receives the notices (default: one line on stderr each)."""
    from mocosim.fmus.build import block_fmu
    from mocosim.fmus.native import NativeUnavailable

    units = []
    for u in system.units:
        if isinstance(u.fmu, BlockSource):
            b = u.fmu
            try:
                path, values, notice = block_fmu(b.cls, b.spec, b.params, b.backend, cache_dir, role=u.role)
            except NativeUnavailable as exc:  # `backend: native` asked for what cannot be
                raise UserError(f"no native {u.role or b.cls.kind} here: {exc} (backend: auto falls back to the "
                                "Python unit)", key=f"{u.role}.backend" if u.role else "backend") from None
            if notice:
                (notify or (lambda text: print(text, file=sys.stderr)))(f"notice: {notice}")
            u = replace(u, fmu=path, values=fmu_values(values) if values is not None else u.values)
        units.append(u)
    return replace(system, units=tuple(units))


def default_cache_dir() -> Path:
    """The FMU cache: $MOCOSIM_CACHE (a relative path taken from the working folder; empty: unset),
    else ~/.cache/mocosim; a folder mocosim can write (else a UserError naming MOCOSIM_CACHE).
    Absolute: FMUs are opened by file URI."""
    path = Path(os.environ.get("MOCOSIM_CACHE") or Path.home() / ".cache" / "mocosim").absolute()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot use {path} as the FMU cache ({exc.strerror or exc})", key="MOCOSIM_CACHE") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise UserError(f"the FMU cache {path} is not writable", key="MOCOSIM_CACHE")
    _check_owner(path)
    return path


def _check_owner(path: Path) -> None:
    """The cache runs what is in it: refused when another user owns it or anyone may write to it
    (a world-writable folder without the sticky bit), unless MOCOSIM_SHARED_CACHE=1 says it is a
    shared cache on purpose (then a notice)."""
    st = path.stat()
    others = st.st_mode & stat.S_IWOTH and not st.st_mode & stat.S_ISVTX
    foreign = hasattr(os, "getuid") and st.st_uid != os.getuid()
    if not (others or foreign):
        return
    why = ("owned by another user" if foreign else "") + (" and " if foreign and others else "") + \
        ("writable by every user" if others else "")
    if os.environ.get("MOCOSIM_SHARED_CACHE") == "1":
        sys.stderr.write(f"notice: the FMU cache {path} is {why}: used as a shared cache (MOCOSIM_SHARED_CACHE=1)\n")
        return
    raise UserError(f"the FMU cache {path} is {why}: another user could put the code a run loads there; use a "
                    "folder of your own, or set MOCOSIM_SHARED_CACHE=1 for a shared cache on purpose",
                    key="MOCOSIM_CACHE")
