"""A built-in Block as an FMU: its Python unit (pythonfmu, fmus/slave.py) or, when asked for,
its native twin (fmus/native.py), falling back to the Python unit with the reason why."""
from __future__ import annotations

from pathlib import Path


def block_fmu(cls, spec: dict | None, params: dict | None, backend: str, cache_dir: Path,
              role: str = "") -> tuple[Path, dict | None, str | None]:
    """(the FMU of Block class `cls` for robot `spec`, the parameter values it takes (None:
    `params` is None, the unit's own values), a notice when the native unit was asked for and is
    not available). `params`: the block's resolved parameters (name -> array)."""
    from .slave import build_block_fmu

    notice = None
    if backend == "native":
        from .native import NativeUnavailable, build_native_fmu

        try:
            fmu, values = build_native_fmu(cls, spec, params or {}, cache_dir)
            return fmu, values, None
        except NativeUnavailable as exc:
            notice = f"native {role or cls.kind} unavailable ({exc}); using the Python one"
    return build_block_fmu(cls, spec, cache_dir), params, notice
