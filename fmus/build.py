"""A built-in Block as an FMU: its native twin (fmus/native.py) or its Python unit (pythonfmu,
fmus/slave.py), as the backend asks: auto (the twin where there is one and it builds, else the
Python unit with the reason why), native (the twin, else NativeUnavailable), python."""
from __future__ import annotations

from pathlib import Path


def block_fmu(cls, spec: dict | None, params: dict | None, backend: str, cache_dir: Path,
              role: str = "") -> tuple[Path, dict | None, str | None]:
    """(the FMU of Block class `cls` for robot `spec`, the parameter values it takes (None:
    `params` is None, the unit's own values), a notice when `auto` falls back to the Python unit).
    `params`: the block's resolved parameters (name -> array). `native` and `native-fmi3` (the
    native unit as an FMI 3.0 FMU) raise NativeUnavailable (with the reason) where `auto` falls back."""
    notice = None
    if backend in ("auto", "native", "native-fmi3"):
        from .native import NativeUnavailable, build_native_fmu

        try:
            fmu, values = build_native_fmu(cls, spec, params or {}, cache_dir, fmi=3 if backend == "native-fmi3" else 2)
            return fmu, values, None
        except NativeUnavailable as exc:
            if backend != "auto":
                raise
            notice = f"native {role or cls.kind} unavailable ({exc}); using the Python one"
    from .slave import build_block_fmu  # pythonfmu, imported only for a Python unit (a tenth of a second)

    return build_block_fmu(cls, spec, cache_dir), params, notice
