"""One generic FMI 2.0 co-simulation wrapper for every Block, and the builder of its FMUs.

This is the only module that imports pythonfmu. A generated script (one per FMU, with a unique
file and class name, see `build_block_fmu`) subclasses `BlockSlave` and names the Block; the
robot spec travels in the FMU as `resources/robot.json`, so the FMU is self-contained (it needs
a Python host with mocosim installed, as every pythonfmu FMU needs its Python packages).

FMI variables are derived from the Block's declaration, one per element, named `x` for a
scalar, `x[i]` for a vector and `x[i,j]` for a matrix (1-based, FMI structured naming):
parameters (causality parameter, variability fixed), inputs, outputs (initial exact). Each
output declares its dependencies on the inputs (`Block.depends`), so masters see no spurious
algebraic loops. Outputs are computed on demand from the inputs last set (direct feedthrough);
`doStep` advances the Block's state.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu import __version__ as PYTHONFMU_VERSION

import importlib

from mocosim.fmus.names import element_names  # noqa: F401 (shared with fmus/native.py)
from mocosim.controllers.block import resolve_shape
from mocosim.controllers.model import RobotModel

from .files import readable_as_umask_allows, rebuild_notice, seal, sealed, used

FORMAT_VERSION = "4"  # bump when the generated script or the wrapper's FMI interface changes


def block_ref(cls) -> str:
    """'module:QualName' of a Block class, importable in the FMU's host."""
    return f"{cls.__module__}:{cls.__qualname__}"


def load_block(ref: str):
    """The Block class named by 'module:Class' (the reference an FMU's script carries)."""
    module, _, name = ref.partition(":")
    obj = importlib.import_module(module)
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


def _balance_module_references(module_name: str) -> None:
    """pythonfmu 0.7.0's C loader (findClass) releases one reference to the slave module's
    globals that it never took, at every fmi2Instantiate. A module with few functions then
    loses its globals and the next instance crashes the process. Give the reference back
    (only when loaded by that C loader, which passes `logger`)."""
    import ctypes
    import sys

    module = sys.modules.get(module_name)
    if module is not None:
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(vars(module)))


class BlockSlave(Fmi2Slave):
    """FMU facade of a Block; subclasses set `block` to the Block's 'module:QualName'."""

    block = ""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if "logger" in kwargs:
            _balance_module_references(type(self).__module__)
        cls = load_block(self.block)
        self._cls = cls
        spec_path = Path(self.resources or ".") / "robot.json"
        self._spec = json.loads(spec_path.read_text()) if spec_path.is_file() else None
        self._n = RobotModel(self._spec).n if self._spec else 0
        n, nchi = self._n, cls.n_chi(self._n)
        self.description = f"{cls.title} {cls.equations}".strip()
        self._p = cls.resolve_params(n)
        self._u = {x.name: np.zeros(resolve_shape(x.size, n, nchi)) for x in cls.inputs}
        self._y = {x.name: np.zeros(resolve_shape(x.size, n, nchi)) for x in cls.outputs}
        self._table = {}  # value reference -> (array, flat index, is_output)
        self._units = {}  # Real element name -> its declaration's unit
        self._deps = {}   # output element name -> names of input elements it depends on
        input_elems = {x.name: element_names(x.name, self._u[x.name].shape) for x in cls.inputs}
        for prm in cls.params:
            arr = self._p[prm.name]
            for k, ename in enumerate(element_names(prm.name, arr.shape)):
                self._register(ename, arr, k, Fmi2Causality.parameter, prm, integer=prm.integer)
        for port in cls.inputs:
            for k, ename in enumerate(input_elems[port.name]):
                self._register(ename, self._u[port.name], k, Fmi2Causality.input, port)
        for port in cls.outputs:
            deps = [e for i in cls.depends(port.name) for e in input_elems[i]]
            for k, ename in enumerate(element_names(port.name, self._y[port.name].shape)):
                self._register(ename, self._y[port.name], k, Fmi2Causality.output, port)
                self._deps[ename] = deps
        self._block = None
        self._x = None
        self._t = 0.0
        self._fresh = False  # outputs are up to date with (t, u, x)
        self._initialised = False  # past exit_initialization_mode

    # ---- variables -----------------------------------------------------------------
    def _register(self, ename, arr, k, causality, decl, integer=False):
        flat = arr.reshape(-1)
        is_out = causality == Fmi2Causality.output

        def getter():
            if is_out:
                self._refresh()
            return flat[k]

        def setter(v):
            flat[k] = v
            self._fresh = False

        kw = dict(causality=causality, getter=getter, setter=None if is_out else setter,
                  description=(decl.description + (f" [{decl.unit}]" if decl.unit else "")) or None)
        if causality == Fmi2Causality.parameter:
            kw["variability"] = Fmi2Variability.fixed
        elif is_out:  # computed from the parameters, the inputs and the state: no start of its own
            kw["initial"] = Fmi2Initial.calculated
            kw["variability"] = Fmi2Variability.continuous
        else:
            kw["variability"] = Fmi2Variability.continuous
        var = Integer(ename, **kw) if integer else Real(ename, **kw)
        self.register_variable(var, nested=False)
        if not integer:
            self._units[ename] = decl.unit
        self._table[var.value_reference] = (flat, k, is_out)

    def to_xml(self, model_options=None):
        """pythonfmu's description plus each output's `dependencies` (FMI 2.0 §2.2.8), the outputs
        as initial unknowns (they are calculated), and the declarations' units as unit definitions
        and declared types (fmus/units.py: as the native units declare them)."""
        from xml.etree import ElementTree as ET

        from .units import declared_type, type_definitions, unit_definitions

        root = super().to_xml(model_options or {})
        index = {v.name: i + 1 for i, v in enumerate(self.vars.values())}
        outputs = root.find("ModelStructure").find("Outputs")
        initial = ET.SubElement(root.find("ModelStructure"), "InitialUnknowns") if outputs is not None else None
        for unknown in outputs if outputs is not None else ():
            name = list(self.vars.values())[int(unknown.get("index")) - 1].name
            deps = self._deps.get(name, [])
            unknown.set("dependencies", " ".join(str(index[d]) for d in deps))
            if deps:
                unknown.set("dependenciesKind", " ".join("dependent" for _ in deps))
            ET.SubElement(initial, "Unknown", index=unknown.get("index"))
        for sv in root.find("ModelVariables"):
            t = declared_type(self._units.get(sv.get("name"), ""))
            if t:
                sv.find("Real").set("declaredType", t)
        at = list(root).index(root.find("CoSimulation")) + 1
        units = list(self._units.values())
        for k, text in enumerate(x for x in (unit_definitions(units), type_definitions(units, 2)) if x):
            root.insert(at + k, ET.fromstring(text))
        return root

    # fast paths: one table look-up per element, no per-variable type dispatch
    def get_real(self, vrs):
        tab = self._table
        if any(tab[vr][2] for vr in vrs):
            self._refresh()
        return [float(tab[vr][0][tab[vr][1]]) for vr in vrs]

    def set_real(self, vrs, values):
        tab = self._table
        for vr, v in zip(vrs, values):
            arr, k, _ = tab[vr]
            arr[k] = v
        self._fresh = False

    # ---- behaviour -----------------------------------------------------------------
    def _make_block(self):
        from mocosim.controllers.block import perturbed_model

        cls = self._cls
        model = perturbed_model(RobotModel(self._spec), self._p) if cls.needs_model else None
        self._block = cls(model, self._p, self._n)
        self._x = self._block.initial_state()
        self._fresh = False

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t = float(start_time)

    def exit_initialization_mode(self):
        self._make_block()
        self._initialised = True

    def _refresh(self):
        if self._fresh:
            return
        if self._block is None or not self._initialised:
            self._make_block()  # in Initialization Mode: the initial state of the start values last set
        y = self._block.output(self._t, self._u, self._x)
        for name, arr in self._y.items():
            arr.flat[:] = y[name]
        self._fresh = True

    def do_step(self, current_time, step_size):
        if self._block is None:
            self._make_block()
        self._x = self._block.update(current_time, self._u, self._x, step_size)
        self._t = current_time + step_size
        self._fresh = False
        return True

    # ---- FMU state (get/set/serialize) ---------------------------------------------
    def _get_fmu_state(self):
        return {"t": self._t, "x": np.asarray(self._x).tolist(),
                "u": {k: v.tolist() for k, v in self._u.items()},
                "p": {k: v.tolist() for k, v in self._p.items()}}

    def _set_fmu_state(self, state):
        self._t = float(state["t"])
        for k, v in state["p"].items():
            self._p[k][...] = np.asarray(v)
        for k, v in state["u"].items():
            self._u[k][...] = np.asarray(v)
        if self._block is None:
            self._make_block()
        self._initialised = True
        self._x = np.asarray(state["x"], dtype=float)
        self._fresh = False


# ---- building ------------------------------------------------------------------------
_SCRIPT = '''"""Generated by mocosim (format {fmt}): the block {ref!r} for robot {robot!r}."""
import mocosim.fmus.slave as _wrapper  # a module, not a class: the FMU's loader looks for exactly one class


class {ident}(_wrapper.BlockSlave):
    block = {ref!r}


def _globals_anchor():
    """Holds a reference to this module's globals (see _balance_module_references)."""
'''


def _source_digest() -> str:
    """Hash of the code an FMU runs (controllers/ and fmus/), so a change rebuilds."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parent.parent
    for pkg in ("controllers", "fmus"):
        for f in sorted((root / pkg).rglob("*")):
            if f.suffix in (".py", ".yaml") and "__pycache__" not in f.parts:
                h.update(f.relative_to(root).as_posix().encode())
                h.update(f.read_bytes())
    return h.hexdigest()


def block_fmu_id(cls, spec: dict | None) -> str:
    """Content hash of an FMU: format, wrapper and law code, block, robot spec, pythonfmu version."""
    import inspect

    h = hashlib.sha256()
    try:
        module = inspect.getmodule(cls)
        block_source = inspect.getsource(module) if module is not None else ""
    except (OSError, TypeError):
        block_source = ""
    for part in (FORMAT_VERSION, PYTHONFMU_VERSION, _source_digest(), block_ref(cls), block_source,
                 json.dumps(spec, sort_keys=True)):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


def build_block_fmu(cls, spec: dict | None, cache_dir: Path) -> Path:
    """Build (or reuse from the cache) the FMU of Block class `cls` for robot `spec`
    (None for a block with fixed sizes and no robot)."""
    digest = block_fmu_id(cls, spec)
    robot = re.sub(r"[^A-Za-z0-9]", "_", (spec or {}).get("name", "none"))
    name = re.sub(r"[^A-Za-z0-9]", "_", cls.name or cls.__name__)
    ident = f"mocosim_{cls.kind}_{name}_{robot}_{digest[:12]}"
    cache_dir = Path(cache_dir)
    target = cache_dir / f"{ident}.fmu"
    if target.is_file():
        if sealed(target):
            used(target)
            return target
        rebuild_notice(target)
    cache_dir.mkdir(parents=True, exist_ok=True)
    from pythonfmu.builder import FmuBuilder

    with tempfile.TemporaryDirectory(prefix="mocosim_build_") as tmp_name:
        tmp = Path(tmp_name)
        script = tmp / f"{ident}.py"
        script.write_text(_SCRIPT.format(fmt=FORMAT_VERSION, ref=block_ref(cls),
                                         robot=(spec or {}).get("name"), ident=ident))
        files = []
        if spec is not None:
            (tmp / "robot.json").write_text(json.dumps(spec))
            files.append(tmp / "robot.json")
        out = FmuBuilder.build_FMU(script, dest=tmp / "out", project_files=files,
                                   needsExecutionTool="true", canGetAndSetFMUstate="true",
                                   canSerializeFMUstate="true")
        fd, partial = tempfile.mkstemp(prefix=f".{ident}.", suffix=".part", dir=cache_dir)
        os.close(fd)
        shutil.copyfile(out, partial)
        readable_as_umask_allows(partial)
        os.replace(partial, target)  # atomic: a concurrent builder never sees half an FMU
        seal(target)
    return target
