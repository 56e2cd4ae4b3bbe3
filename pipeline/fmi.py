"""FMUs through fmpy: the only module that imports fmpy.

`FmuDescription` is what the master needs from a modelDescription.xml; `FmuInstance` drives one
instance with value references and ctypes buffers prepared once (one get and one set call per
unit and step on the hot path). Every fmpy error passes through `_call` into a RunError.
"""
from __future__ import annotations

import ctypes
import hashlib
import shutil
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import fmpy
from fmpy import fmi2, fmi3
from fmpy.fmi1 import FMICallException

from .errors import RunError, UserError


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    type: str            # Real | Float64 | Integer | Int32 | Boolean | String ...
    causality: str       # input | output | parameter | local | independent | ...
    variability: str
    start: object
    dependencies: tuple[str, ...] | None  # outputs: inputs they depend on (None: all)
    dims: tuple[int, ...] = ()            # FMI 3 arrays


@dataclass
class FmuDescription:
    path: Path
    fmi_version: str
    model_identifier: str
    guid: str
    model_name: str
    variables: dict[str, Variable] = field(default_factory=dict)
    can_handle_variable_step: bool = True
    sha256: str = ""

    def of(self, causality: str) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == causality]


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def safe_extract(path: Path, target: Path) -> Path:
    """Unzip an FMU into `target`, refusing entries that would land outside it. Concurrent
    extractions (parallel workers) each unzip into their own folder; the first rename wins."""
    import tempfile

    target = Path(target)
    with zipfile.ZipFile(path) as z:
        for name in z.namelist():
            root = target.resolve()
            dest = (root / name).resolve()
            if root != dest and root not in dest.parents:
                raise UserError(f"archive entry {name!r} escapes its extraction folder", file=str(path))
        tmp = Path(tempfile.mkdtemp(prefix=target.name + ".", dir=target.parent))
        try:
            z.extractall(tmp)
            try:
                tmp.rename(target)
            except OSError:  # another process got there first: use theirs
                pass
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return target


def read_description(path: str | Path) -> FmuDescription:
    """The variables, structure and capabilities of an FMU (FMI 2.0 or 3.0, co-simulation)."""
    path = Path(path)
    if not path.is_file():
        raise UserError("FMU file not found", file=str(path))
    try:
        md = fmpy.read_model_description(str(path))
    except Exception as exc:  # fmpy raises many kinds for a corrupt archive or XML
        raise UserError(f"not a readable FMU ({exc})", file=str(path)) from None
    if md.coSimulation is None:
        raise UserError("the FMU has no co-simulation interface", file=str(path))
    deps = {}
    for out in md.outputs:
        deps[out.variable.name] = (None if out.dependencies is None
                                   else tuple(d.name for d in out.dependencies))
    variables = {}
    for v in md.modelVariables:
        dims = tuple(int(d.start) if d.start is not None else 0 for d in getattr(v, "dimensions", []) or [])
        variables[v.name] = Variable(v.name, int(v.valueReference), v.type, v.causality, v.variability,
                                     v.start, deps.get(v.name) if v.causality == "output" else None, dims)
    cs = md.coSimulation
    return FmuDescription(path=path, fmi_version=md.fmiVersion, model_identifier=cs.modelIdentifier,
                          guid=md.guid, model_name=md.modelName, variables=variables,
                          can_handle_variable_step=bool(getattr(cs, "canHandleVariableCommunicationStepSize", True)),
                          sha256=file_sha256(path))


def _status_name(status) -> str:
    return {1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}.get(int(status), str(status))


class FmuInstance:
    """One instance of an FMU. Real/Float64 signals on the hot path go through `get_real`
    and `set_real` with value-reference buffers prepared by `prepare`."""

    def __init__(self, desc: FmuDescription, name: str, unzip_dir: Path):
        self.desc, self.name = desc, name
        self.messages: list[str] = []
        kw = dict(guid=desc.guid, unzipDirectory=str(unzip_dir), modelIdentifier=desc.model_identifier,
                  instanceName=name)
        self.v3 = desc.fmi_version.startswith("3")
        self.fmu = fmi3.FMU3Slave(**kw) if self.v3 else fmi2.FMU2Slave(**kw)
        self._logger_refs = None
        self.failed = False  # an FMI call returned error/fatal: the instance may only be dropped

    # ---- error funnel --------------------------------------------------------------
    def _call(self, what: str, fn, *args, t_ns=None, variable=None):
        try:
            return fn(*args)
        except FMICallException as exc:
            self.failed = True
            last = f" ({self.messages[-1]})" if self.messages else ""
            raise RunError(f"{what} returned {_status_name(exc.status)}{last}", unit=self.name,
                           variable=variable, t_ns=t_ns) from None
        except OSError as exc:
            self.failed = True
            raise RunError(f"{what} crashed: {exc}", unit=self.name, variable=variable, t_ns=t_ns) from None

    def _log(self, *args):
        msg = args[-1]
        try:
            self.messages.append(msg.decode("utf-8", "replace") if isinstance(msg, bytes) else str(msg))
        except Exception:  # a logger must never raise into C
            pass
        del self.messages[:-20]

    # ---- life cycle ----------------------------------------------------------------
    def instantiate(self, start_time: float, stop_time: float | None, values: dict[str, object]):
        """Instantiate, set parameters and start values, initialise."""
        if self.v3:
            self._logger_refs = fmi3.fmi3LogMessageCallback(lambda env, st, cat, msg: self._log(msg))
            self._call("instantiate", self.fmu.instantiate, False, True, self._logger_refs)
            self._set_values(values)
            self._call("enterInitializationMode", self.fmu.enterInitializationMode, None, start_time, stop_time)
        else:
            cb = fmi2.fmi2CallbackFunctions()
            cb.logger = fmi2.fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: self._log(msg))
            cb.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
            cb.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmpy.free)
            try:
                from fmpy.logging import addLoggerProxy
                addLoggerProxy(ctypes.byref(cb))  # formats the variadic message in C
            except Exception:
                pass
            self._logger_refs = cb
            try:
                self.fmu.instantiate(callbacks=cb, loggingOn=True)
            except Exception as exc:
                self.failed = True
                last = f" ({self.messages[-1]})" if self.messages else ""
                raise RunError(f"instantiate failed: {exc}{last}", unit=self.name) from None
            self._call("setupExperiment", self.fmu.setupExperiment, None, start_time, stop_time)
            self._get_raw, self._set_raw = self._raw("fmi2GetReal"), self._raw("fmi2SetReal")
            self._step_raw = self._raw("fmi2DoStep")
            self._set_values(values)
            self._call("enterInitializationMode", self.fmu.enterInitializationMode)
        self._call("exitInitializationMode", self.fmu.exitInitializationMode)

    def _set_values(self, values: dict[str, object]):
        for name, value in values.items():
            var = self.desc.variables[name]
            t = var.type
            f = self.fmu
            if t in ("Real", "Float64", "Float32"):
                fn = f.setReal if not self.v3 else (f.setFloat64 if t == "Float64" else f.setFloat32)
                vals = list(np.asarray(value, dtype=float).reshape(-1))
            elif t in ("Boolean",):
                fn = f.setBoolean
                vals = [bool(x) for x in np.asarray(value).reshape(-1)]
            elif t == "String":
                fn = f.setString
                vals = [str(value)]
            else:
                fn = f.setInteger if not self.v3 else getattr(f, f"set{t}")
                vals = [int(x) for x in np.asarray(value).reshape(-1)]
            self._call(f"set {name}", fn, [var.vr], vals, variable=name)

    def terminate(self):
        """Terminate and free. After an error status the instance is dropped without any
        further call: pythonfmu 0.7.0 releases its Python objects when a call raises and
        releases them again when freed, which corrupts the host interpreter; FMI allows
        nothing but freeing an instance in the error state anyway, and leaking it is safe."""
        if self.failed or getattr(self.fmu, "component", None) is None:
            return
        try:
            self.fmu.terminate()
        except Exception:
            pass
        try:
            # free the instance but keep the shared library loaded: unloading a pythonfmu
            # library leaves objects behind that crash the garbage collector later
            if self.v3:
                self.fmu.fmi3FreeInstance(self.fmu.component)
            else:
                self.fmu.fmi2FreeInstance(self.fmu.component)
        except Exception:
            pass

    # ---- hot path ------------------------------------------------------------------
    def prepare(self, names: list[str]):
        """A (vr buffer, value buffer, numpy view) triple for repeated get/set of `names`."""
        n = len(names)
        if self.v3:
            vr = (fmi3.fmi3ValueReference * n)(*[self.desc.variables[x].vr for x in names])
            val = (fmi3.fmi3Float64 * max(n, 1))()
        else:
            vr = (fmi2.fmi2ValueReference * n)(*[self.desc.variables[x].vr for x in names])
            val = (fmi2.fmi2Real * max(n, 1))()
        return vr, val, np.ctypeslib.as_array(val)[:n], n

    def _raw(self, name):
        """The bare ctypes function (no per-call wrapper); its status is checked by `_check`."""
        raw = self.fmu._functions.get(name) if hasattr(self.fmu, "_functions") else None
        return raw if raw is not None else getattr(self.fmu, name)

    def _check(self, status, what, t_ns):
        if status > 1:  # error, fatal (discard and pending are not used by co-simulation here)
            self.failed = True
            last = f" ({self.messages[-1]})" if self.messages else ""
            raise RunError(f"{what} returned {_status_name(status)}{last}", unit=self.name, t_ns=t_ns)

    def get_real(self, buf, t_ns):
        vr, val, arr, n = buf
        if n:
            if self.v3:
                self._call("fmi3GetFloat64", self.fmu.fmi3GetFloat64, self.fmu.component, vr, n, val, n, t_ns=t_ns)
            else:
                st = self._get_raw(self.fmu.component, vr, n, val)
                if st:
                    self._check(st, "fmi2GetReal", t_ns)
        return arr

    def set_real(self, buf, t_ns):
        vr, val, arr, n = buf
        if n:
            if self.v3:
                self._call("fmi3SetFloat64", self.fmu.fmi3SetFloat64, self.fmu.component, vr, n, val, n, t_ns=t_ns)
            else:
                st = self._set_raw(self.fmu.component, vr, n, val)
                if st:
                    self._check(st, "fmi2SetReal", t_ns)

    def do_step(self, t_ns: int, h_ns: int):
        t, h = t_ns * 1e-9, h_ns * 1e-9
        if self.v3:
            self._call("doStep", self.fmu.doStep, t, h, t_ns=t_ns)
        else:
            st = self._step_raw(self.fmu.component, t, h, fmi2.fmi2True)
            if st:
                self._check(st, "doStep", t_ns)


def _state_calls(inst):
    f = inst.fmu
    return f.getFMUState, f.serializeFMUState, f.deserializeFMUState, f.setFMUState, f.freeFMUState


def get_state(inst: "FmuInstance") -> bytes:
    """The instance's full state, serialized (fmi2/3 Get + Serialize FMU state)."""
    get, ser, _, _, free = _state_calls(inst)
    state = inst._call("getFMUstate", get)
    try:
        return bytes(inst._call("serializeFMUstate", ser, state))
    finally:
        inst._call("freeFMUstate", free, state)


def set_state(inst: "FmuInstance", data: bytes) -> None:
    """Restore a state from get_state (DeSerialize + Set FMU state)."""
    _, _, de, put, free = _state_calls(inst)
    state = inst._call("deSerializeFMUstate", de, data)
    try:
        inst._call("setFMUstate", put, state)
    finally:
        inst._call("freeFMUstate", free, state)


def validate(path: str | Path) -> list[str]:
    """fmpy's validation problems of an FMU (empty when valid)."""
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(path)))


def extract_cached(desc: FmuDescription, cache_dir: Path) -> Path:
    """Unzip an FMU once into `cache_dir/<sha256>` and reuse it."""
    target = Path(cache_dir) / "unzipped" / desc.sha256[:24]
    if not target.is_dir():
        target.parent.mkdir(parents=True, exist_ok=True)
        safe_extract(desc.path, target)
    return target
