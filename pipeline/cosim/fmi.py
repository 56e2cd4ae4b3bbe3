"""FMUs through fmpy: the only module that imports fmpy.

`FmuDescription` is what the master needs from a modelDescription.xml; `FmuInstance` drives one
instance with value references and ctypes buffers prepared once (one get and one set call per
unit and step on the hot path). Every fmpy error passes through `_call` into a RunError.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import re
import shutil
import zipfile
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
import json
import sys
import tempfile
from typing import Any, Callable
import zlib

import numpy as np
import fmpy
from fmpy import fmi2, fmi3
from fmpy.fmi1 import FMICallException

from ..errors import RunError, StopRequested, UserError, excerpt


@dataclass(frozen=True)
class Variable:
    """One variable of a modelDescription (an element of an FMI 3 array is one each)."""
    name: str
    vr: int
    type: str            # Real | Float64 | Integer | Int32 | Boolean | String ...
    causality: str       # input | output | parameter | local | independent | ...
    variability: str
    start: object
    dependencies: tuple[str, ...] | None  # outputs: inputs they depend on (None: all)
    index: int = 0                        # FMI 3 array element: its place in the array
    size: int = 1                         # FMI 3 array element: the array's number of elements
    initial: str | None = None            # exact | approx | calculated (None: not given)


@dataclass
class FmuDescription:
    """What the master needs of a modelDescription: version, identifiers, capabilities, variables by
    name."""
    path: Path
    fmi_version: str
    model_identifier: str
    guid: str
    model_name: str
    variables: dict[str, Variable] = field(default_factory=dict)
    can_handle_variable_step: bool = True
    sha256: str = ""
    start_time: float | None = None  # DefaultExperiment startTime [s], when declared

    def of(self, causality: str) -> list[Variable]:
        """The variables of a causality, in value-reference order."""
        return [v for v in self.variables.values() if v.causality == causality]

    def elements(self, name: str) -> list[str]:
        """The elements name[1], name[2], ... (name[i,j] ...) of the vector `name`, in index order;
        [] when it has none. (An index of every vector, made at the first call for these variables.)"""
        known = self.__dict__.get("_elements")
        if known is None or known[0] is not self.variables or known[1] != len(self.variables):
            vectors: dict[str, list[str]] = {}
            for v in self.variables:
                if "[" in v:
                    vectors.setdefault(v.split("[", 1)[0], []).append(v)
            sorted_: dict[str, list[str]] = {}
            known = self.__dict__["_elements"] = (self.variables, len(self.variables), vectors, sorted_)
        in_order: dict[str, list[str]] = known[3]
        if name not in in_order:  # sorted when asked for (ValueError for an index that is not a number)
            k = len(name) + 1
            in_order[name] = sorted(known[2].get(name, ()), key=lambda s: [int(x) for x in s[k:-1].split(",")])
        return list(in_order[name])


def file_sha256(path: Path) -> str:
    """The file's SHA-256, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


SHARED_MIN = 1 << 20  # bytes: an entry this large is kept once in the blobs folder, hard-linked


def safe_extract(path: Path, target: Path, blobs: Path | None = None) -> Path:
    """Unzip an FMU into `target`, refusing entries that would land outside it. Concurrent
    extractions (parallel workers) each unzip into their own folder; the first rename wins. With
    `blobs`, each entry of SHARED_MIN bytes or more is stored once there, named by its SHA-256, and
    hard-linked into `target` (every native FMU carries the same 9 MB of pinocchio and boost: a
    sweep over payloads extracted them once per run)."""
    target = Path(target)
    with zipfile.ZipFile(path) as z:
        for name in z.namelist():
            root = target.resolve()
            dest = (root / name).resolve()
            if root != dest and root not in dest.parents:
                raise UserError(f"archive entry {name!r} escapes its extraction folder", file=str(path))
        tmp = Path(tempfile.mkdtemp(prefix=target.name + ".", dir=target.parent))
        try:
            for info in z.infolist():
                if blobs is None or info.is_dir() or info.file_size < SHARED_MIN:
                    z.extract(info, tmp)
                else:
                    _link_shared(z, info, tmp / info.filename, Path(blobs))
            try:
                tmp.rename(target)
            except OSError:  # another process got there first: use theirs
                pass
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return target


def _link_shared(z: zipfile.ZipFile, info: zipfile.ZipInfo, dest: Path, blobs: Path) -> None:
    """Entry `info` of `z` at `dest`, as a hard link to its content in `blobs` (written there
    first when no entry had that content yet; a copy where the folder cannot hold links)."""
    blobs.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256()
    fd, part = tempfile.mkstemp(dir=blobs, suffix=".part")
    try:
        with os.fdopen(fd, "wb") as out, z.open(info) as src:  # streamed (and CRC-checked by zipfile)
            for chunk in iter(lambda: src.read(1 << 20), b""):
                digest.update(chunk)
                out.write(chunk)
        blob = blobs / digest.hexdigest()
        if blob.is_file() and file_sha256(blob) != digest.hexdigest():
            blob.unlink()  # a blob edited since: its name is its content's hash, or it is not used
        if not blob.is_file():
            from mocosim.fmus.files import readable_as_umask_allows

            readable_as_umask_allows(part)  # mkstemp's 0600 otherwise
            os.replace(part, blob)
    finally:
        if os.path.exists(part):
            os.unlink(part)
    dest.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(blob, dest)
    except OSError:
        shutil.copyfile(blob, dest)


_DESCRIPTIONS: dict[tuple[Any, ...], FmuDescription] = {}  # (path, size, mtime, sizes) -> description, per process


def read_description(path: str | Path, structural: dict[str, int] | None = None,
                     cache_dir: Path | None = None) -> FmuDescription:
    """The variables, structure and capabilities of an FMU (FMI 2.0 or 3.0, co-simulation), its
    arrays sized by the structural parameters' values in `structural` (name -> value, what the
    master sets in Configuration Mode) or else by their start values. Read once per process and
    file version (a batch or a benchmark runs the same FMUs often); for an FMU in `cache_dir` (the
    ones mocosim builds) once per file version, kept beside it (`_stored`)."""
    path = Path(path)
    if not path.is_file():
        raise UserError("FMU file not found", file=str(path))
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, tuple(sorted((structural or {}).items())))
    if key not in _DESCRIPTIONS:
        side = None if structural or cache_dir is None else _sidecar(path, st, Path(cache_dir))
        desc = _stored(side, path) if side else None
        if desc is None:
            desc = _read_description(path, structural or {})
            if side:
                _store(desc, side)
        _DESCRIPTIONS[key] = desc
    return _DESCRIPTIONS[key]


def _sidecar(path: Path, st: os.stat_result, cache_dir: Path) -> Path | None:
    """Where the description of an FMU of the cache is kept: <name>.fmu.<size>-<mtime>.json beside
    it (a new version of the file has another name). Only in the cache, which mocosim writes: an
    FMU a user hands over is read, and its SHA-256 computed, every time."""
    if path.resolve().parent != cache_dir.resolve():
        return None
    return path.with_name(f"{path.name}.{st.st_size}-{st.st_mtime_ns}.json")


def _store(desc: FmuDescription, side: Path) -> None:
    doc = {k: getattr(desc, k) for k in ("fmi_version", "model_identifier", "guid", "model_name",
                                         "can_handle_variable_step", "sha256", "start_time")}
    doc["variables"] = [dataclasses.astuple(v) for v in desc.variables.values()]
    try:
        fd, tmp = tempfile.mkstemp(dir=side.parent, suffix=".part")
        with os.fdopen(fd, "w") as f:
            json.dump(doc, f)
        os.replace(tmp, side)
    except OSError:  # a read-only cache: read it again next time
        pass


def _stored(side: Path, path: Path) -> FmuDescription | None:
    """The kept description, or None when there is none or it cannot be read (then it is read from
    the FMU again)."""
    try:
        doc = json.loads(side.read_text())
        variables = {}
        for name, vr, typ, causality, variability, start, deps, index, size, initial in doc["variables"]:
            variables[name] = Variable(name, vr, typ, causality, variability, start,
                                       None if deps is None else tuple(deps), index, size, initial)
        return FmuDescription(path=path, fmi_version=doc["fmi_version"], model_identifier=doc["model_identifier"],
                              guid=doc["guid"], model_name=doc["model_name"], variables=variables,
                              can_handle_variable_step=doc["can_handle_variable_step"], sha256=doc["sha256"],
                              start_time=doc["start_time"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _read_description(path: Path, structural: dict[str, int]) -> FmuDescription:
    try:
        md = fmpy.read_model_description(str(path))
    except Exception as exc:  # fmpy raises many kinds for a corrupt archive or XML
        raise UserError(f"not a readable FMU ({exc})", file=str(path)) from None
    _check_interface(md, path)
    variables, arrays = _variables(md, path, structural)
    _add_dependencies(md, variables, arrays)
    cs = md.coSimulation
    _check_binary(md, path)
    return FmuDescription(path=path, fmi_version=md.fmiVersion, model_identifier=cs.modelIdentifier,
                          guid=md.guid, model_name=md.modelName, variables=variables,
                          can_handle_variable_step=bool(getattr(cs, "canHandleVariableCommunicationStepSize", True)),
                          sha256=file_sha256(path), start_time=_start_time(md, path))


def _check_interface(md: Any, path: Path) -> None:  # md: fmpy's ModelDescription
    """Co-simulation without clocks: what this master runs (UserError naming what the FMU offers)."""
    if md.coSimulation is None:
        offers = [k for k, attr in (("Model Exchange", "modelExchange"), ("Scheduled Execution", "scheduledExecution"))
                  if getattr(md, attr, None) is not None]
        raise UserError("the FMU has no co-simulation interface" + (f" (it offers {' and '.join(offers)})" if offers else "")
                        + ": mocosim is a co-simulation master; it has no integrator for Model Exchange and no clocks "
                        "for Scheduled Execution", file=str(path))
    clocks = [v.name for v in md.modelVariables if v.type == "Clock"]
    if clocks:
        raise UserError(f"the FMU declares clocks ({', '.join(clocks[:3])}{', ...' if len(clocks) > 3 else ''}): FMI 3 "
                        "clocks (Synchronous Clocks in Co-Simulation, Scheduled Execution) are not supported; mocosim "
                        "steps each unit at its fixed period", file=str(path))


def _variables(md: Any, path: Path, structural: dict[str, int]) -> tuple[dict[str, Variable], dict[str, list[str]]]:
    """Every variable by name, an FMI 3 array as its elements (row-major, 1-based: y[1], m[1,2]),
    and each array's element names."""
    variables: dict[str, Variable] = {}
    arrays: dict[str, list[str]] = {}
    by_vr = {int(v.valueReference): v for v in md.modelVariables}
    for v in md.modelVariables:
        dims = [_dimension(d, by_vr, v.name, path, structural) for d in (getattr(v, "dimensions", None) or [])]
        if not dims:
            variables[v.name] = Variable(v.name, int(v.valueReference), v.type, v.causality, v.variability,
                                         v.start, None, initial=getattr(v, "initial", None))
            continue
        shape = tuple(dims)
        size = int(np.prod(shape))
        starts = str(v.start).split() if v.start not in (None, "") else [None] * size
        names = ([f"{v.name}[{i + 1}]" for i in range(size)] if len(shape) == 1 else
                 [f"{v.name}[{','.join(str(i + 1) for i in idx)}]" for idx in np.ndindex(*shape)])
        arrays[v.name] = names
        for k, ename in enumerate(names):
            variables[ename] = Variable(ename, int(v.valueReference), v.type, v.causality, v.variability,
                                        starts[k] if k < len(starts) else None, None, k, size,
                                        getattr(v, "initial", None))
    return variables, arrays


def _add_dependencies(md: Any, variables: dict[str, Variable], arrays: dict[str, list[str]]) -> None:
    """Each output's declared dependencies (None: undeclared, it depends on every input), arrays
    expanded to their elements."""
    def elements(name: str) -> list[str]:
        return arrays.get(name, [name])
    for out in md.outputs:
        dep = None if out.dependencies is None else tuple(d.name for d in out.dependencies)
        expanded = None if dep is None else tuple(e for d in dep for e in elements(d))
        for ename in elements(out.variable.name):
            if ename in variables:
                variables[ename] = dataclasses.replace(variables[ename], dependencies=expanded)


def _check_binary(md: Any, path: Path) -> None:
    """The modelIdentifier is a C identifier (it names the binary, binaries/<platform>/<id>.so: a
    path would load a library from outside the FMU) and the binary for this platform is there."""
    cs = md.coSimulation
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", cs.modelIdentifier or ""):
        raise UserError(f"modelIdentifier {cs.modelIdentifier[:80]!r} is not a C identifier (it names the "
                        "FMU's binary, so it may not be a path)", file=str(path))
    platform = fmpy.platform_tuple if str(md.fmiVersion).startswith("3") else fmpy.platform
    binary = f"binaries/{platform}/{cs.modelIdentifier}{fmpy.sharedLibraryExtension}"
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    if binary not in names:
        have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        raise UserError(f"the FMU has no binary for this platform ({binary}); it has: "
                        f"{', '.join(have) or 'none'}", file=str(path))


def _start_time(md: Any, path: Path) -> float | None:
    """The DefaultExperiment's startTime [s] (None when not declared; a value that is no finite time
    is refused naming the FMU)."""
    raw: Any = getattr(getattr(md, "defaultExperiment", None), "startTime", None)
    if raw in (None, ""):
        return None
    try:
        t = float(raw)
    except (TypeError, ValueError):
        t = float("nan")
    if not (np.isfinite(t) and abs(t) < 1e9):
        raise UserError(f"DefaultExperiment startTime {excerpt(raw)} is not a time in seconds", file=str(path))
    return t


INT_RANGE = {"Int8": (-2**7, 2**7 - 1), "Int16": (-2**15, 2**15 - 1), "Int32": (-2**31, 2**31 - 1),
             "Int64": (-2**63, 2**63 - 1), "UInt8": (0, 2**8 - 1), "UInt16": (0, 2**16 - 1), "UInt32": (0, 2**32 - 1),
             "UInt64": (0, 2**64 - 1), "Integer": (-2**31, 2**31 - 1)}  # FMI 2 Integer: 32 bits


def start_number(start: Any) -> float:
    """A start value (as fmpy reads it) as float64: booleans 0/1, missing 0."""
    if isinstance(start, str):
        start = {"true": 1.0, "false": 0.0}.get(start.strip().lower(), start)
    try:
        return float(start)
    except (TypeError, ValueError):
        return 0.0


def _dimension(d: Any, by_vr: dict[int, Any], array: str, path: Path, structural: dict[str, int]) -> int:
    """An FMI 3 array's size along one dimension: its start, or the value of the structural
    parameter it names (the one in `structural`, set in Configuration Mode, else its start)."""
    raw = d.start
    if raw is None:
        sp = d.variable
        if sp is None and d.valueReference is not None:
            sp = by_vr.get(int(d.valueReference))
        if sp is None or getattr(sp, "causality", None) != "structuralParameter":
            raise UserError(f"array {array!r} has a size given by value reference {d.valueReference}, which is no "
                            "structural parameter", file=str(path))
        raw = structural.get(sp.name, sp.start)
    try:
        size = int(str(raw).strip())
    except (TypeError, ValueError):
        raise UserError(f"array {array!r}: its size {excerpt(raw)} is not a whole number", file=str(path)) from None
    if not 1 <= size <= 1_000_000:
        raise UserError(f"array {array!r}: a size of {size} (expected 1 to 1000000)", file=str(path))
    return size


def _status_name(status: int) -> str:
    return {1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}.get(int(status), str(status))


@dataclass(frozen=True, slots=True)
class Buffer:
    """What repeated get/set of some Real/Float64 variables of one instance reuse."""
    vr: Any                 # ctypes array of value references
    c_values: Any           # ctypes array the FMU reads or writes
    values: np.ndarray      # the values, one per name (a view of c_values for FMI 2)
    n_vr: int               # number of value references
    n: int                  # number of values transferred (an FMI 3 array counts all its elements)
    perm: np.ndarray | None = None   # FMI 3: position of each name's element in `full`
    full: np.ndarray | None = None   # FMI 3: every element of the arrays transferred


# FMI variable types by what the master carries them as: numbers ride in the float64 outputs array
# (exact for every type but 64-bit integers beyond 2^53, which are refused when read), strings and
# binaries apart
FLOATS = ("Real", "Float64", "Float32")
INTEGERS = ("Integer", "Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32", "UInt64", "Enumeration")
NUMBERS = FLOATS + INTEGERS + ("Boolean",)
TEXTS = ("String", "Binary")
EXACT = 2.0 ** 53  # every integer of at most this size is a float64


def kind(vtype: str) -> str:
    """What a variable of FMI type `vtype` connects to: float, integer, boolean, string or binary
    (FMI 2 and FMI 3 types of one kind connect; an integer's range is checked when it is set)."""
    return ("float" if vtype in FLOATS else "integer" if vtype in INTEGERS else vtype.lower())


@dataclass(frozen=True, slots=True)
class TypedBuffer:
    """What repeated get/set of numeric variables of other types than Real/Float64 reuse: their
    values as float64 (one per name), transferred per type with that type's FMI call."""
    values: np.ndarray
    groups: tuple[tuple[Any, ...], ...]  # (fmi type, vrs, number of values, positions in `values`, positions in the transfer)
    names: tuple[str, ...]
    n: int


# (FMI version, guid, unzip folder, model identifier) -> fmpy slaves whose instance was freed, per process
_FREE_SLAVES: dict[tuple[str, str, str, str], list[Any]] = {}


class FmuInstance:
    """One instance of an FMU. Real/Float64 signals on the hot path go through `get_real`
    and `set_real` with value-reference buffers prepared by `prepare`."""

    def __init__(self, desc: FmuDescription, name: str, unzip_dir: Path):
        self.desc, self.name = desc, name
        self.messages: list[str] = []
        # (status, category, text) -> None: where the FMU's log messages go
        self.on_message: Callable[[int, str, str], None] | None = None
        kw = dict(guid=desc.guid, unzipDirectory=str(unzip_dir), modelIdentifier=desc.model_identifier,
                  instanceName=name)
        self.v3 = desc.fmi_version.startswith("3")
        self._slave_key = (desc.fmi_version, desc.guid, str(unzip_dir), desc.model_identifier)
        free = _FREE_SLAVES.get(self._slave_key)
        if free:  # fmpy's bindings of a library this process loaded before (18 ms an FMU to make again)
            self.fmu = free.pop()
            self.fmu.instanceName = name
        else:
            self.fmu = fmi3.FMU3Slave(**kw) if self.v3 else fmi2.FMU2Slave(**kw)
        self._logger_refs: Any = None
        self.given: dict[tuple[int, int], float] = {}  # (vr, element) -> the Real/Float64 value set at instantiation
        self.given_typed: dict[tuple[str, int, int], float] = {}  # (type, vr, element) -> any number set then
        self.text_given: dict[tuple[int, str], list[Any]] = {}  # (vr, type) -> a String/Binary array's elements as set
        self.failed = False  # an FMI call returned error/fatal: the instance may only be dropped
        self.initialised = False  # past exitInitializationMode
        self.stop_request = ""  # why the unit asked to end the simulation (FMI 3 terminateSimulation)

    # ---- error funnel --------------------------------------------------------------
    def _call(self, what: str, fn: Callable[..., Any], *args: Any, t_ns: int | None = None,
              variable: str | None = None) -> Any:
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

    def _log(self, status: int, category: Any, msg: Any) -> None:
        """The FMU's logger: the message kept (the last 20 go with an error status) and handed to
        `on_message(status, category, text)` (the master: stderr, the log)."""
        try:
            text = msg.decode("utf-8", "replace") if isinstance(msg, bytes) else str(msg)
            cat = category.decode("utf-8", "replace") if isinstance(category, bytes) else str(category or "")
            self.messages.append(text)
            del self.messages[:-20]
            if self.on_message is not None:
                self.on_message(int(status), cat, text)
        except Exception:  # a logger must never raise into C
            pass

    # ---- life cycle ----------------------------------------------------------------
    def instantiate(self, start_time: float, stop_time: float | None, values: dict[str, object],
                    initialise: bool = True) -> None:
        """Instantiate, set parameters and start values, enter Initialization Mode and (initialise)
        leave it; else the unit stays in Initialization Mode until `exit_initialization`."""
        if self.v3:
            self._logger_refs = lambda env, st, cat, msg: self._log(st, cat, msg)  # fmpy wraps and keeps it
            try:  # a co-simulation master without Event Mode or early return (FMI 3.0, 4.3.1)
                self.fmu.instantiate(visible=False, loggingOn=True, eventModeUsed=False, earlyReturnAllowed=False,
                                     logMessage=self._logger_refs)
            except Exception as exc:
                self.failed = True
                last = f" ({self.messages[-1]})" if self.messages else ""
                raise RunError(f"instantiate failed: {exc}{last}", unit=self.name) from None
            structural = {n: x for n, x in values.items() if self.desc.variables[n].causality == "structuralParameter"}
            if structural:  # FMI 3.0, 5.2.2: structural parameters are set in Configuration Mode
                self._call("enterConfigurationMode", self.fmu.enterConfigurationMode)
                self._set_values(structural)
                self._call("exitConfigurationMode", self.fmu.exitConfigurationMode)
            self._set_values({n: x for n, x in values.items() if n not in structural})
            self._call("enterInitializationMode", self.fmu.enterInitializationMode, None, start_time, stop_time)
        else:
            cb = fmi2.fmi2CallbackFunctions()
            cb.logger = fmi2.fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: self._log(st, cat, msg))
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
        if initialise:
            self.exit_initialization()

    def exit_initialization(self) -> None:
        self._call("exitInitializationMode", self.fmu.exitInitializationMode)
        self.initialised = True

    def _set_values(self, values: dict[str, object]) -> None:
        self._remember_given(values)
        grouped: dict[Any, list[tuple[int, str, object]]] = {}
        for name, value in values.items():  # FMI 3 array elements are set together, per array
            var = self.desc.variables[name]
            key = (var.vr, var.type) if var.size > 1 else name
            grouped.setdefault(key, []).append((var.index, name, value))
        for key, items in grouped.items():
            if isinstance(key, tuple):
                self._set_array(items)
            else:
                self._set_scalar(items[0][1], items[0][2])

    def _remember_given(self, values: dict[str, object]) -> None:
        """What each element holds now (prepare's FMI 3 buffers start from it)."""
        for name, value in values.items():
            var = self.desc.variables[name]
            if var.type in NUMBERS and not isinstance(value, (str, bytes)):
                try:
                    x = float(np.asarray(value, dtype=float).reshape(-1)[0])
                except (TypeError, ValueError, IndexError):
                    continue
                self.given_typed[(var.type, var.vr, var.index)] = x
                if var.type in ("Real", "Float64"):
                    self.given[(var.vr, var.index)] = x

    def _set_array(self, items: list[tuple[int, str, object]]) -> None:
        """An FMI 3 array's elements (index, name, value), every one given, set in one call."""
        var = self.desc.variables[items[0][1]]
        if len(items) != var.size:
            raise UserError(f"give every element of the array {items[0][1].split('[')[0]!r} "
                            f"({var.size} values)", key=items[0][1])
        items.sort()
        fn = self._typed_call(var.type, "set") if var.type in NUMBERS else getattr(self.fmu, f"set{var.type}")
        self._call(f"set {items[0][1]}", fn, [var.vr], [v for _, _, v in items], variable=items[0][1])

    def _set_scalar(self, name: str, value: Any) -> None:
        """One variable set by its type's call (an FMI 3 Enumeration as Int64, an FMI 2 one as Integer)."""
        var = self.desc.variables[name]
        t = var.type
        f = self.fmu
        if t in ("Real", "Float64", "Float32"):
            fn = f.setReal if not self.v3 else (f.setFloat64 if t == "Float64" else f.setFloat32)
            vals: list[Any] = list(np.asarray(value, dtype=float).reshape(-1))
        elif t == "Boolean":
            fn, vals = f.setBoolean, [bool(x) for x in np.asarray(value).reshape(-1)]
        elif t == "String":
            fn, vals = f.setString, [str(value)]
        elif t == "Binary":
            fn, vals = f.setBinary, [bytes(value)]
        else:  # the integers
            fn, vals = self._typed_call(t, "set"), [int(x) for x in np.asarray(value).reshape(-1)]
        self._call(f"set {name}", fn, [var.vr], vals, variable=name)

    def terminate(self) -> None:
        """Terminate and free. After an error status the instance is dropped without any
        further call: pythonfmu 0.7.0 releases its Python objects when a call raises and
        releases them again when freed, which corrupts the host interpreter; FMI allows
        nothing but freeing an instance in the error state anyway, and leaking it is safe."""
        if self.failed or getattr(self.fmu, "component", None) is None:
            return
        try:
            if self.initialised:  # (from Initialization Mode FMI allows freeing only)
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
            return
        self.fmu.component = None  # freed: the bindings may make another instance (a later run's), not this one
        _FREE_SLAVES.setdefault(self._slave_key, []).append(self.fmu)
        self.fmu = None

    # ---- hot path ------------------------------------------------------------------
    def prepare(self, names: list[str], out: np.ndarray | None = None) -> "Buffer | TypedBuffer":
        """A Buffer for repeated get/set of `names`; its numpy view is `out` when given
        (contiguous float64 of len(names): the values are read into it). FMI 3 arrays are
        transferred whole: their elements are gathered from / scattered into a full buffer
        (elements not named keep their value)."""
        n = len(names)
        if any(self.desc.variables[x].type not in ("Real", "Float64") for x in names):
            return self._typed_buffer(names, out)
        if not self.v3:
            vr = (fmi2.fmi2ValueReference * n)(*[self.desc.variables[x].vr for x in names])
            if out is not None and n:
                assert out.flags.c_contiguous and out.dtype == np.float64 and len(out) == n
                return Buffer(vr, np.ctypeslib.as_ctypes(out), out, n, n)
            val = (fmi2.fmi2Real * max(n, 1))()
            return Buffer(vr, val, np.ctypeslib.as_array(val)[:n], n, n)
        vrs, offset, total, perm = self._transfer(names)
        vr = (fmi3.fmi3ValueReference * len(vrs))(*vrs)
        val = (fmi3.fmi3Float64 * max(total, 1))()
        full = np.ctypeslib.as_array(val)[:total]
        by_vr: dict[tuple[int, int], Any] = {}
        for v in self.desc.variables.values():  # start values of the elements not named
            if v.vr in offset:
                by_vr[(v.vr, v.index)] = v.start
        by_vr.update({k: v for k, v in self.given.items() if k[0] in offset})  # the values given win
        for (r, i), st in by_vr.items():
            try:
                full[offset[r] + i] = float(st)
            except (TypeError, ValueError):
                pass
        return Buffer(vr, val, np.zeros(n) if out is None else out, len(vrs), total, perm, full)

    def _transfer(self, names: list[str]) -> tuple[list[int], dict[int, int], int, np.ndarray]:
        """(the value references of one transfer, each one's first place in it, the number of
        values, each name's place): an FMI 3 array moves whole, so its elements share one."""
        vrs: list[int] = []
        offset: dict[int, int] = {}
        total = 0
        for x in names:
            var = self.desc.variables[x]
            if var.vr not in offset:
                offset[var.vr] = total
                vrs.append(var.vr)
                total += var.size
        where = np.array([offset[self.desc.variables[x].vr] + self.desc.variables[x].index for x in names], dtype=int)
        return vrs, offset, total, where

    def _typed_buffer(self, names: list[str], out: np.ndarray | None) -> TypedBuffer:
        """A TypedBuffer of numeric variables of any type (Real/Float64 among them)."""
        by_type: dict[str, list[str]] = {}
        for x in names:
            t = self.desc.variables[x].type
            if t not in NUMBERS:
                raise UserError(f"{x} is a {t}: not a number", key=x)
            by_type.setdefault(t, []).append(x)
        groups = []
        for t, group in by_type.items():
            vrs, offset, total, where = self._transfer(group)
            at = np.array([names.index(x) for x in group], dtype=int)
            full = np.zeros(total)  # FMI 3 arrays are set whole: the elements not named keep their value
            for v in self.desc.variables.values():
                if v.vr in offset and v.type == t:
                    full[offset[v.vr] + v.index] = start_number(v.start)
            for (vt, r, i), given in self.given_typed.items():
                if vt == t and r in offset:
                    full[offset[r] + i] = given
            groups.append((t, vrs, total, at, where, full))
        values = np.zeros(len(names)) if out is None else out
        return TypedBuffer(values, tuple(groups), tuple(names), len(names))

    def _typed_call(self, t: str, what: str) -> Callable[..., Any]:
        f = self.fmu
        if not self.v3:
            name = {"Real": "Real", "Boolean": "Boolean"}.get(t, "Integer")
        else:
            name = "Int64" if t == "Enumeration" else t
        return getattr(f, f"{what}{name}")

    def get_typed(self, buf: TypedBuffer, t_ns: int | None) -> np.ndarray:
        """Read a TypedBuffer's variables into its values (64-bit integers beyond 2^53 refused:
        the master carries numbers as float64)."""
        for t, vrs, total, at, where, _ in buf.groups:
            got = self._call(f"get{t}", self._typed_call(t, "get"), vrs, *((total,) if self.v3 else ()), t_ns=t_ns)
            if t in ("Int64", "UInt64", "Enumeration"):  # compared as integers: 2^53 + 1 as a float is 2^53
                beyond = [j for j, w in enumerate(where) if abs(int(got[w])) > EXACT]
                if beyond:
                    j = beyond[0]
                    raise RunError(f"{t} value {got[where[j]]} is beyond 2^53: the master carries numbers as float64",
                                   unit=self.name, variable=buf.names[at[j]], t_ns=t_ns)
            vals = np.asarray([float(x) for x in got], dtype=float)[where]
            buf.values[at] = vals
        return buf.values

    def set_typed(self, buf: TypedBuffer, t_ns: int | None) -> None:
        """Give the unit a TypedBuffer's values, each as its variable's type (an integer out of
        its type's range is a RunError naming the variable)."""
        for t, vrs, _total, at, where, full in buf.groups:
            full[where] = buf.values[at]
            if t in FLOATS:
                vals = [float(x) for x in full]
            elif t == "Boolean":
                vals = [bool(x) for x in full]
            else:
                lo, hi = INT_RANGE.get(t, INT_RANGE["Int64" if self.v3 else "Int32"])  # Enumeration: Int64 / Integer
                for j, w in enumerate(where):
                    x = full[w]
                    if not (lo <= x <= hi and x == int(x)):
                        raise RunError(f"{x:g} is not {'an' if t[0] in 'AEIO' else 'a'} {t} (an integer in "
                                       f"[{lo}, {hi}])", unit=self.name,
                                       variable=buf.names[at[j]], t_ns=t_ns)
                vals = [int(x) for x in full]
            self._call(f"set{t}", self._typed_call(t, "set"), vrs, vals, t_ns=t_ns)

    def get_text(self, names: list[str], t_ns: int | None) -> list[Any]:
        """The values of String (str) or Binary (bytes) variables, one per name."""
        out = []
        for x in names:
            var = self.desc.variables[x]
            args = (var.size,) if self.v3 else ()
            got = self._call(f"get{var.type}", getattr(self.fmu, f"get{var.type}"), [var.vr], *args, t_ns=t_ns,
                             variable=x)
            v = got[var.index]
            out.append(v.decode("utf-8", "replace") if isinstance(v, bytes) and var.type == "String" else v)
        return out

    def set_text(self, names: list[str], values: list[Any], t_ns: int | None) -> None:
        """Give String or Binary variables their values (an element of an FMI 3 array: the array
        is set whole, its other elements kept as last given)."""
        for x, value in zip(names, values):
            var = self.desc.variables[x]
            whole = self.text_given.setdefault((var.vr, var.type), [None] * var.size)
            whole[var.index] = value
            vals = [("" if v is None else v) if var.type == "String" else (b"" if v is None else v) for v in whole]
            self._call(f"set{var.type}", getattr(self.fmu, f"set{var.type}"), [var.vr], vals, t_ns=t_ns, variable=x)

    def _raw(self, name: str) -> Any:
        """The bare ctypes function (no per-call wrapper); its status is checked by `check`."""
        raw = self.fmu._functions.get(name) if hasattr(self.fmu, "_functions") else None
        return raw if raw is not None else getattr(self.fmu, name)

    def bind(self, buf: "Buffer | TypedBuffer", what: str) -> Callable[[], int]:
        """A call without arguments that gets (what="get") or sets ("set") the values of a
        prepared buffer and returns the FMI status: for FMI 2 Reals the C function itself with its
        arguments bound (no Python in between); for FMI 3 and other types it raises on error and
        returns 0."""
        if not buf.n:
            return lambda: 0
        if self.v3 or isinstance(buf, TypedBuffer):  # (get_real and set_real take a TypedBuffer too)
            method = self.get_real if what == "get" else self.set_real

            def call() -> int:
                method(buf, None)
                return 0
            return call
        raw = self._get_raw if what == "get" else self._set_raw
        return functools.partial(raw, self.fmu.component, buf.vr, buf.n_vr, buf.c_values)

    def bind_step(self) -> Callable[[float, float, int], int]:
        """step(t [s], h [s], 1) -> FMI status: the doStep call with the instance bound. An FMI 3
        unit that sets terminateSimulation completes the step and sets `stop_request`."""
        if self.v3:
            def step(t: float, h: float, _: int) -> int:
                self._step3(t, h)
                return 0
            return step
        return functools.partial(self._step_raw, self.fmu.component)

    def _step3(self, t: float, h: float) -> None:
        _, terminate, early, last = self._call("doStep", self.fmu.doStep, t, h, t_ns=round(t * 1e9))
        if early:  # instantiated with earlyReturnAllowed = false: the FMU broke the contract
            self.failed = True
            raise RunError(f"doStep returned early at t = {last:.9g} s, which it was not allowed to",
                           unit=self.name, t_ns=round(t * 1e9))
        if terminate:
            self.stop_request = f"terminateSimulation after its step to t = {t + h:.9g} s"

    def check(self, status: int, what: str, t_ns: int | None) -> None:
        """A RunError for an error or fatal status (warnings pass); StopRequested when an FMI 2
        doStep is discarded because the FMU has terminated (fmi2Terminated)."""
        if status == 2 and what == "doStep" and t_ns is not None and not self.v3 and self._terminated():
            reached = self._last_successful_time()
            raise StopRequested(self.name, t_ns, "fmi2Discard and fmi2Terminated" +
                                ("" if reached is None else f"; it computed up to t = {reached:.9g} s"), reached)
        if status > 1:  # error, fatal (discard and pending are not used by co-simulation here)
            self.failed = True
            last = f" ({self.messages[-1]})" if self.messages else ""
            raise RunError(f"{what} returned {_status_name(status)}{last}", unit=self.name, t_ns=t_ns)

    def get_real(self, buf: "Buffer | TypedBuffer", t_ns: int | None) -> np.ndarray:
        if isinstance(buf, TypedBuffer):
            return self.get_typed(buf, t_ns)
        vr, val, arr, nvr, n = buf.vr, buf.c_values, buf.values, buf.n_vr, buf.n
        if n:
            if self.v3:
                self._call("fmi3GetFloat64", self.fmu.fmi3GetFloat64, self.fmu.component, vr, nvr, val, n, t_ns=t_ns)
                arr[:] = buf.full[buf.perm]  # type: ignore[index]  # (an FMI 3 Buffer has both: prepare)
            else:
                st = self._get_raw(self.fmu.component, vr, n, val)
                if st:
                    self.check(st, "fmi2GetReal", t_ns)
        return arr

    def set_real(self, buf: "Buffer | TypedBuffer", t_ns: int | None) -> None:
        if isinstance(buf, TypedBuffer):
            return self.set_typed(buf, t_ns)
        vr, val, arr, nvr, n = buf.vr, buf.c_values, buf.values, buf.n_vr, buf.n
        if n:
            if self.v3:
                buf.full[buf.perm] = arr  # type: ignore[index]  # (an FMI 3 Buffer has both: prepare)
                self._call("fmi3SetFloat64", self.fmu.fmi3SetFloat64, self.fmu.component, vr, nvr, val, n, t_ns=t_ns)
            else:
                st = self._set_raw(self.fmu.component, vr, n, val)
                if st:
                    self.check(st, "fmi2SetReal", t_ns)

    def _terminated(self) -> bool:
        try:
            return bool(self.fmu.getBooleanStatus(fmi2.fmi2Terminated))
        except Exception:  # an FMU without status queries has not terminated
            return False

    def _last_successful_time(self) -> float | None:
        try:
            return float(self.fmu.getRealStatus(fmi2.fmi2LastSuccessfulTime))
        except Exception:
            return None

    def do_step(self, t_ns: int, h_ns: int) -> None:
        t, h = t_ns * 1e-9, h_ns * 1e-9
        if self.v3:
            self._step3(t, h)
        else:
            st = self._step_raw(self.fmu.component, t, h, fmi2.fmi2True)
            if st:
                self.check(st, "doStep", t_ns)


def _state_calls(inst: "FmuInstance") -> tuple[Callable[..., Any], ...]:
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


def preload() -> None:
    """Import what this module imports lazily (fmpy's validation of a new FMU): a batch imports it once
    before it forks its workers."""
    import fmpy.validation  # noqa: F401


def validate(path: str | Path) -> list[str]:
    """fmpy's validation problems of an FMU (empty when valid)."""
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(path)))


def extract_cached(desc: FmuDescription, cache_dir: Path) -> Path:
    """Unzip an FMU once into `cache_dir/<sha256>` and reuse it, while every file there is the FMU's
    entry (its size and CRC-32, as the archive records them): an extraction edited since is removed
    and made again (what runs is what the log's SHA-256 names)."""
    target = Path(cache_dir) / "unzipped" / desc.sha256[:24]
    if target.is_dir() and not _extraction_matches(desc.path, target):
        sys.stderr.write(f"notice: the cached extraction of {desc.path.name} was changed: extracting it again\n")
        shutil.rmtree(target, ignore_errors=True)
    if not target.is_dir():
        target.parent.mkdir(parents=True, exist_ok=True)
        safe_extract(desc.path, target, blobs=target.parent / ".blobs")
    else:
        from mocosim.fmus.files import used

        md = target / "modelDescription.xml"
        used(md if md.is_file() else target)  # (the cache prunes the least recently used)
    return target


# (FMU path, its size and mtime, folder) -> {file: (inode, size, mtime)} of an extraction found whole, per process
_EXTRACTIONS: dict[tuple[Any, ...], dict[Path, tuple[int, int, int]]] = {}


def _version(f: Path) -> tuple[int, int, int]:
    st = f.stat()
    return st.st_ino, st.st_size, st.st_mtime_ns


def _extraction_matches(fmu: Path, folder: Path) -> bool:
    """Whether every file entry of the FMU is in `folder` with its size and CRC-32; checked once per
    process and version of the files (a file written since, or replaced, is checked again)."""
    try:
        st = fmu.stat()
        key = (str(fmu.resolve()), st.st_size, st.st_mtime_ns, str(folder))
        seen = _EXTRACTIONS.get(key)
        if seen is not None and all(f.is_file() and _version(f) == v for f, v in seen.items()):
            return True
        versions = {}
        with zipfile.ZipFile(fmu) as z:
            for info in z.infolist():
                if info.is_dir():
                    continue
                f = folder / info.filename
                if not f.is_file() or f.stat().st_size != info.file_size:
                    return False
                crc = 0
                with open(f, "rb") as fh:
                    for block in iter(lambda: fh.read(1 << 20), b""):
                        crc = zlib.crc32(block, crc)
                if crc & 0xFFFFFFFF != info.CRC:
                    return False
                versions[f] = _version(f)
    except (OSError, zipfile.BadZipFile):
        return False
    _EXTRACTIONS[key] = versions
    return True
