"""Claims by declaration: what a controller that is not one of mocosim's laws (an FMU from another
tool, a ROS 2 controller whose bag is judged) says it does, as one of the chapter's claim
templates with its parameters, judged from the log with the plant's true model.

    {template: computed_torque, omega: 20, xi: 1}     # a law's claims: [14.25]/[14.26] ...
    {template: pd_gravity, Kp: [...], Kd: [...]}      # [14.11]-[14.16] ...
    {template: passive, input: ctrl.s, output: ctrl.tau, beta: 0}   # integral of input . output >= -beta
    {lyapunov: my_package.module:V, Kp: [...]}       # V(model, gains, motion) of an installed package

A template is any law's name (`mocosim list`): its claims, its Lyapunov function, its conditions,
evaluated with the declared parameters. A Lyapunov function is taken only from the entry points
an installed package declares under `mocosim.lyapunov` (never from a log or a scenario by its
module path alone): a log names it, the validator looks it up among what is installed.
"""
from __future__ import annotations

from typing import ClassVar
import importlib.metadata  # (entry_points read through the module: what is installed, at call time)

import numpy as np

from mocosim.controllers.block import Param
from mocosim.controllers.law import Law
from mocosim.controllers.registry import LAWS

from ..errors import UserError, did_you_mean

PASSIVE = "passive"
LYAPUNOV_ENTRY_POINTS = "mocosim.lyapunov"
_PASSIVE_KEYS = ("input", "output", "beta")


def resolve(decl, n: int, file: str | None, key: str) -> dict:
    """A claim declaration checked and resolved (UserError naming `key` otherwise):
    {"law": name, "gains": {param: list}} for a law's template (every parameter of the law, its
    defaults where the declaration leaves one out), {"passive": {"input", "output", "beta"}}, or
    {"lyapunov": entry point value, "gains": {...}}."""
    if not isinstance(decl, dict):
        raise UserError("expected a mapping such as {template: computed_torque, omega: 20, xi: 1}", file=file, key=key)
    if "lyapunov" in decl:
        return _lyapunov(decl, file, key)
    template = decl.get("template")
    if template is None:
        raise UserError("expected `template:` (a law's name, or passive) or `lyapunov:`", file=file, key=key)
    if template == PASSIVE:
        return _passive(decl, file, key)
    return _law_template(decl, template, n, file, key)


def _lyapunov(decl: dict, file: str | None, key: str) -> dict:
    """A declared Lyapunov function (an entry point) with its gains."""
    if "template" in decl:
        raise UserError("give a template or a lyapunov function, not both", file=file, key=key)
    ep = lyapunov_entry_point(decl["lyapunov"], file, f"{key}.lyapunov")
    gains = {k: _numbers(v, file, f"{key}.{k}") for k, v in decl.items() if k != "lyapunov"}
    return {"lyapunov": ep, "gains": gains}


def _passive(decl: dict, file: str | None, key: str) -> dict:
    """A passive block: its input and output (unit.output each) and its beta >= 0."""
    unknown = [k for k in decl if k not in ("template",) + _PASSIVE_KEYS]
    if unknown:
        raise UserError(f"unknown key {unknown[0]!r}{did_you_mean(str(unknown[0]), _PASSIVE_KEYS)}", file=file,
                        key=f"{key}.{unknown[0]}")
    for k in ("input", "output"):
        if not isinstance(decl.get(k), str) or decl[k].count(".") != 1:
            raise UserError("expected unit.output", file=file, key=f"{key}.{k}")
    beta = decl.get("beta", 0.0)
    if isinstance(beta, bool) or not isinstance(beta, (int, float)) or not np.isfinite(beta) or beta < 0:
        raise UserError("expected a number >= 0", file=file, key=f"{key}.beta")
    return {"passive": {"input": decl["input"], "output": decl["output"], "beta": float(beta)}}


def _law_template(decl: dict, template, n: int, file: str | None, key: str) -> dict:
    """A law's claims as a template: its gains (every parameter but the model's, the law's
    defaults where not given)."""
    if not isinstance(template, str) or template not in LAWS:
        raise UserError(f"unknown template {str(template)[:40]!r}{did_you_mean(str(template), list(LAWS) + [PASSIVE])}",
                        file=file, key=f"{key}.template")
    cls = LAWS[template]
    declared = {p.name for p in cls.params} - {"payload_mass", "payload_com", "param_error", "param_error_seed"}
    given = {}
    for k, v in decl.items():
        if k == "template":
            continue
        if k not in declared:
            raise UserError(f"unknown parameter {str(k)[:40]!r} of template {template}{did_you_mean(str(k), declared)}",
                            file=file, key=f"{key}.{k}")
        given[k] = _numbers(v, file, f"{key}.{k}")
    try:
        resolved = cls.resolve_params(n, given)
    except (KeyError, ValueError, TypeError) as exc:
        raise UserError(str(exc)[:200], file=file, key=key) from None
    return {"law": template, "gains": {k: v.tolist() for k, v in resolved.items() if k in declared}}


def _numbers(value, file, key):
    if isinstance(value, bool):
        raise UserError("expected a number or a list of numbers, got a boolean", file=file, key=key)
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise UserError(f"expected a number or a list of numbers, got {str(value)[:40]!r}", file=file, key=key) from None
    if not np.isfinite(a).all() or a.ndim > 2:
        raise UserError("expected finite numbers", file=file, key=key)
    return a.tolist()


def lyapunov_entry_point(name, file: str | None = None, key: str = "lyapunov"):
    """The installed `mocosim.lyapunov` entry point named `name` (by its name or its 'module:attr'
    value): UserError when no installed package declares it. Never an import of a name as such."""
    eps = list(importlib.metadata.entry_points(group=LYAPUNOV_ENTRY_POINTS))
    for ep in eps:
        if name in (ep.name, ep.value):
            return ep.value
    known = [ep.name for ep in eps]
    raise UserError(f"{str(name)[:80]!r} is not a Lyapunov function an installed package declares (entry points "
                    f"{LYAPUNOV_ENTRY_POINTS}: {', '.join(known) or 'none installed'})", file=file, key=key)


def lyapunov_law(value: str, gains: dict) -> type[Law]:
    """A Law class around an installed Lyapunov function (`value`: an entry point's 'module:attr'),
    so that the validator judges it as a law's: its V and V_dot with the plant's true model."""
    ep = next((ep for ep in importlib.metadata.entry_points(group=LYAPUNOV_ENTRY_POINTS) if ep.value == value), None)
    if ep is None:
        raise UserError(f"the log's Lyapunov function {value[:80]!r} is not installed here (entry points "
                        f"{LYAPUNOV_ENTRY_POINTS})")
    fn = ep.load()

    class UserLyapunov(Law):
        name: ClassVar[str] = f"lyapunov:{ep.name}"
        title = f"the Lyapunov function {ep.name} ({value})"
        params = Law.params + tuple(Param(k) for k in gains)  # (their names: the validator reads the logged values)
        claims = ("lyapunov_nonincreasing", "vdot_bound", "bounded")

        @classmethod
        def lyapunov(cls, model, g, s):
            return fn(model, g, s)

    return UserLyapunov
