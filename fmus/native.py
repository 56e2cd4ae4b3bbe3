"""Native FMUs: C++ over the pinocchio library shipped in the `pin` wheel (headers from
cmeel-eigen and the wheel's own), built on demand and cached.

- the plant, fmus/native/plant.cpp: the equations and sensors of controllers/plant.py;
- laws, trajectories and the differentiator, fmus/native/blocks.cpp: the Blocks named in
  NATIVE_BLOCKS (the adaptive laws with pinocchio's joint-torque regressor), with the variables of
  their Python FMUs (one per element of each declared parameter and port, in the
  declaration's order); `backend: auto` (the default) uses them.

The C++ knows the units and their variables from declared.hpp, generated here from the Python
declarations (fmus/declared.py) into each build's work folder, and says in native/implements.cpp
which variables it handles of each unit: the build checks that first, so a variable added to or
renamed in Python and not in C++ fails it in a second, naming the unit.

Each shared library is compiled once per version of its sources and the compiler flags, its
translation units side by side (LIBRARIES); an FMU is
then only a zip of it, a modelDescription.xml and resources: `model.txt`, the robot as the unit
is or believes it (joint axes and placements, inertias with the payload and the parameter error
already applied, rotor inertia, friction, gravity), and for blocks `unit.txt`, the Block's name,
its variables' value references and, for a law tuned by [14.10] (pd_gravity, pid), the inertia bound a_j of its
belief (the tunings of [14.10] need it; it is computed here, as the Python law computes it).
"""
from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import shutil
import subprocess
import sysconfig
import tempfile
import threading
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
import json

import numpy as np
import pinocchio as pin

from mocosim.controllers.block import MODEL_PARAMS, perturbed_model
from mocosim.controllers.model import RobotModel

from .declared import NATIVE_UNITS, header
from .files import build_once, readable_as_umask_allows, rebuild_notice, seal, sealed, used

HERE = Path(__file__).resolve().parent / "native"
FLAGS = ["-O3", "-DNDEBUG", "-std=c++17", "-shared", "-fPIC", "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
         "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
         "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
         # the regressor's joint visitor passes 7 arguments: boost fusion's invoke allows 6 by default
         "-DBOOST_FUSION_INVOKE_MAX_ARITY=12", "-DBOOST_FUSION_INVOKE_PROCEDURE_MAX_ARITY=12",
         "-DBOOST_FUSION_INVOKE_FUNCTION_OBJECT_MAX_ARITY=12"]
# the libraries are found next to the unit's own (the FMU's binaries folder holds pinocchio and boost)
LINK = ["-lpinocchio_default", "-Wl,-rpath,$ORIGIN"]


class NativeUnavailable(Exception):
    """The native plant cannot be built here (the reason says why)."""


@functools.lru_cache(maxsize=None)
def _prefix() -> Path:
    return Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"  # (fixed for a process)


def include_dirs() -> list[Path]:
    """The header folders the native sources compile against: pinocchio's and Eigen's (the pin
    wheel's cmeel prefix), fmpy's FMI 2 headers, fmus/native."""
    prefix = _prefix()
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.submodule_search_locations:
        raise NativeUnavailable("fmpy's FMI headers are not installed")
    fmpy_dir = spec.submodule_search_locations[0]
    return [prefix / "include", prefix / "include" / "eigen3", Path(fmpy_dir) / "c-code", HERE]


# the laws, trajectories and the differentiator with a C++ implementation (fmus/declared.py, the one list)
NATIVE_BLOCKS = {kind: names for kind, names in NATIVE_UNITS.items() if kind != "plant"}


# each shared library and its translation units (each a group of source files compiled as one),
# compiled side by side, the largest first: the plant; the laws, trajectories and differentiator
# (blocks.cpp loads them and holds the FMI functions). Every unit parses pinocchio's headers (about
# 7 s of CPU): blocks.cpp and laws.cpp, the two small ones, share one; the two large ones (about
# 40 s each) run on the two cores while the small ones fill in (54 s where 62 s in five units).
LIBRARIES = {"plant": (("plant.cpp",),), "blocks": (("adaptive.cpp",), ("task.cpp",), ("blocks.cpp", "laws.cpp"))}
IMPLEMENTS = "implements.cpp"  # what the C++ handles of each unit, checked against declared.hpp before the build
_JOBS = threading.BoundedSemaphore(os.cpu_count() or 1)  # compilers at once, over every library


def build_all(cache_dir: Path) -> list[Path]:
    """Every native library, their translation units compiled side by side (one per core)."""
    with ThreadPoolExecutor(len(LIBRARIES)) as pool:
        return list(pool.map(lambda name: compile_library(cache_dir, name), ("blocks", "plant")))


_DIGESTS: dict[tuple, str] = {}  # (library, its files' stats, declared.hpp) -> its version's digest, per process


def _digest(name: str, sources: tuple[Path, ...], declared: str) -> str:
    """The version of library `name`: a digest of its sources, the headers, declared.hpp, the flags
    and pinocchio's version; the files read again only when one's modification time or size
    changed (a process's runs ask for it each time)."""
    files = (*sources, *sorted(HERE.glob("*.hpp")), HERE / IMPLEMENTS)
    key = (name, declared, tuple((f, st.st_mtime_ns, st.st_size) for f, st in ((f, f.stat()) for f in files)))
    digest = _DIGESTS.get(key)
    if digest is None:
        code = (b"".join(s.read_bytes() for s in sources) + repr(LIBRARIES[name]).encode()
                + b"".join(h.read_bytes() for h in files[len(sources):-1]) + declared.encode()
                + (HERE / IMPLEMENTS).read_bytes())
        digest = hashlib.sha256(code + " ".join(FLAGS + LINK).encode() + pin.__version__.encode()).hexdigest()[:16]
        _DIGESTS[key] = digest
    return digest


def compile_library(cache_dir: Path, name: str = "plant") -> Path:
    """The shared library `name` of LIBRARIES, compiled once per version of its sources, the
    headers and the flags."""
    units = [[HERE / s for s in group] for group in LIBRARIES[name]]
    sources = [s for group in units for s in group]
    prefix = _prefix()
    includes = include_dirs()
    declared = header()  # declared.hpp, from the Python declarations
    lib = Path(cache_dir) / "native" / f"mocosim_{name}_{_digest(name, tuple(sources), declared)}.so"
    if lib.is_file():
        used(lib)
        return lib
    compiler = shutil.which("g++") or shutil.which("c++")
    if compiler is None:
        raise NativeUnavailable("no C++ compiler")
    for inc in includes[:2]:
        if not inc.is_dir():
            raise NativeUnavailable(f"headers missing: {inc} (install cmeel-eigen)")

    def run(cmd):
        with _JOBS:
            return subprocess.run(cmd, capture_output=True, text=True)

    def build(tmp: Path, work: Path) -> bool:
        print(f"building the native library {name} (once per version of the code; {_estimate(cache_dir, name)}) ...",
              file=sys.stderr, flush=True)
        start = time.monotonic()
        (work / "declared.hpp").write_text(declared)
        includes_here = [work, *includes]
        checked = run([compiler, "-std=c++17", "-fsyntax-only", f"-I{work}", str(HERE / IMPLEMENTS)])
        if checked.returncode != 0:  # the C++ does not handle what the Python declares: said first, in a second
            said = [ln for ln in checked.stderr.splitlines() if "error" in ln]
            raise NativeUnavailable("the C++ units do not match their Python declarations: "
                                    + (said[0].split("error:", 1)[-1].strip() if said else checked.stderr[-300:]))
        tus = []
        for group in units:  # a group of several files: one translation unit that includes them
            tu = group[0] if len(group) == 1 else work / f"{'_'.join(s.stem for s in group)}.cpp"
            if len(group) > 1:
                tu.write_text("".join(f'#include "{s}"\n' for s in group))
            tus.append(tu)
        objects = [work / f"{tu.stem}.o" for tu in tus]
        compile_flags = [f for f in FLAGS if f != "-shared"]
        with ThreadPoolExecutor(len(tus)) as pool:
            jobs = {pool.submit(run, [compiler, *compile_flags, "-c", *[f"-I{i}" for i in includes_here], str(tu),
                                      "-o", str(o)]): tu for tu, o in zip(tus, objects)}
            runs = []
            for k, done in enumerate(as_completed(jobs), 1):  # a line per translation unit as it ends
                runs.append(done.result())
                print(f"  {name}: compiled {jobs[done].name} ({k} of {len(tus)}) at {time.monotonic() - start:.0f} s",
                      file=sys.stderr, flush=True)
        failed = next((r for r in runs if r.returncode != 0), None)
        if failed is None:
            failed = run([compiler, "-shared", "-fPIC", *map(str, objects), "-o", str(tmp),
                          f"-L{prefix / 'lib'}", *LINK])
            failed = failed if failed.returncode != 0 else None
        took = time.monotonic() - start
        print(f"{'built' if failed is None else 'failed to build'} {name} in {took:.0f} s", file=sys.stderr, flush=True)
        if failed is None:
            _measured(cache_dir, name, took)
        if failed is not None:
            raise NativeUnavailable("compilation failed: " + (failed.stderr.strip().splitlines() or ["?"])[-1][:200])
        return True

    build_once(lib, build)  # parallel workers compile once, not each
    return lib


BUILD_TIMES = "build-seconds.json"  # in the cache's native/: how long each library's last build took here
_TIMES_LOCK = threading.Lock()  # build_all builds both libraries at once, each writing its time


def _estimate(cache_dir: Path, name: str) -> str:
    """How long the build will take: the last one's time on this machine, else what it took on 2 idle
    cores where it was measured (a busy machine takes several times longer)."""
    try:
        last = float(json.loads((Path(cache_dir) / "native" / BUILD_TIMES).read_text())[name])
    except (OSError, ValueError, KeyError, TypeError):
        return "about a minute on 2 idle cores, several on a busy machine"
    return f"about {last:.0f} s, as its last build here took"


def _measured(cache_dir: Path, name: str, seconds: float) -> None:
    """Keep a library's build time for the next estimate (best effort: a cache that cannot be written
    only loses the estimate)."""
    path = Path(cache_dir) / "native" / BUILD_TIMES
    with _TIMES_LOCK:
        _record_time(path, name, seconds)


def _record_time(path: Path, name: str, seconds: float) -> None:
    try:
        times = json.loads(path.read_text())
    except (OSError, ValueError):  # none yet, or not ours to read: a new record
        times = {}
    times = {**(times if isinstance(times, dict) else {}), name: round(seconds, 1)}
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{threading.get_ident()}.part")
    try:
        tmp.write_text(json.dumps(times))
        tmp.replace(path)
    except OSError:
        pass


def model_text(model: RobotModel) -> str:
    """resources/model.txt: the robot as the native units read it (robot.hpp `load_robot`)."""
    m = model.model
    lines = [f"n {model.n}", "gravity " + " ".join(repr(float(g)) for g in m.gravity.linear)]
    for j in range(1, m.njoints):
        axis = _axis(m.joints[j])
        M = m.jointPlacements[j]
        I = m.inertias[j]
        Ic = I.inertia
        vals = [m.parents[j], *axis, *M.translation, *M.rotation.reshape(-1), I.mass, *I.lever,
                Ic[0, 0], Ic[0, 1], Ic[0, 2], Ic[1, 1], Ic[1, 2], Ic[2, 2]]
        lines.append("joint " + " ".join(repr(float(v)) if not isinstance(v, (int, np.integer)) else str(int(v))
                                         for v in vals))
    for name, v in (("armature", m.armature), ("Fv", model.Fv), ("Fc", model.Fc), ("Foff", model.Foff)):
        lines.append(name + " " + " ".join(repr(float(x)) for x in v))
    ee = m.frames[model.ee_id]  # the end-effector frame: its joint and its placement there
    lines.append(f"ee {int(ee.parentJoint)} " + " ".join(repr(float(x)) for x in
                                                        (*ee.placement.translation, *ee.placement.rotation.reshape(-1))))
    return "\n".join(lines) + "\n"


def _axis(jm) -> list[float]:
    """The rotation axis of a revolute joint model (RX, RY, RZ or unaligned)."""
    short = jm.shortname()
    if short in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return [1.0 if short.endswith(c) else 0.0 for c in "XYZ"]
    if "RevoluteUnaligned" in short:
        return list(jm.extract().axis)
    raise NativeUnavailable(f"joint type {short} is not supported by the native plant")


def _about(cls, layout: dict) -> dict[str, tuple[str, str]]:
    """declared name -> (description, unit) of a Block's parameters and ports (its declaration)."""
    return {d.name: (d.description, d.unit) for d in (*cls.params, *cls.inputs, *cls.outputs) if d.name in layout}


def _attrs(about, decl: str, fmi: int) -> tuple[str, str]:
    """(the description attribute of a declaration's variables, the declaredType attribute of its
    Real / Float64 ones): from the Block declaration (fmus/units.py)."""
    from .units import declared_type

    text, unit = about.get(decl, ("", ""))
    desc = f" description={quoteattr(text + (f' [{unit}]' if unit else ''))}" if text or unit else ""
    t = declared_type(unit)
    return desc, (f" declaredType={quoteattr(t)}" if t else "")


def _model_description(ident: str, variables, layout: dict, depends, about) -> str:
    """modelDescription.xml of (name, type, causality, variability, start) in value-reference
    order; depends(output name) -> the input names it depends on at the same instant. Outputs are
    calculated (from the parameters, inputs and state: no start of their own), and initial unknowns."""
    from .units import type_definitions, unit_definitions

    index = {v[0]: k + 1 for k, v in enumerate(variables)}
    decl_of = {variables[k][0]: decl for decl, (first, size) in layout.items() for k in range(first, first + size)}
    rows = []
    for vr, (name, typ, causality, variability, start) in enumerate(variables):
        desc, declared = _attrs(about, decl_of[name], 2)
        declared = declared if typ == "Real" else ""
        if causality == "output":
            rows.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="output" '
                        f'variability="{variability}" initial="calculated"{desc}><{typ}{declared}/></ScalarVariable>')
            continue
        initial = ' initial="exact"' if causality == "parameter" else ""
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}" '
                    f'variability="{variability}"{initial}{desc}><{typ}{declared} start="{start}"/></ScalarVariable>')
    outs, initial_unknowns = [], []
    for name, _typ, causality, _, _ in variables:
        if causality == "output":
            deps = [str(index[d]) for d in depends(name)]
            kind = f' dependenciesKind="{" ".join("dependent" for _ in deps)}"' if deps else ""
            outs.append(f'      <Unknown index="{index[name]}" dependencies="{" ".join(deps)}"{kind}/>')
            initial_unknowns.append(f'      <Unknown index="{index[name]}"/>')
    units = [u for _, u in about.values()]
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<fmiModelDescription fmiVersion="2.0" modelName="{ident}" guid="{{{ident}}}" '
            'generationTool="mocosim native" variableNamingConvention="structured">\n'
            f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="true" '
            'canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" '
            'canSerializeFMUstate="true"/>\n' + unit_definitions(units) + type_definitions(units, 2)
            + "  <ModelVariables>\n" + "\n".join(rows)
            + "\n  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n" + "\n".join(outs)
            + "\n    </Outputs>\n    <InitialUnknowns>\n" + "\n".join(initial_unknowns)
            + "\n    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n")


def _variable3(decl: str, first: int, elems: list, about) -> str:
    """One declared parameter or port as an FMI 3.0 variable (an array of its elements where it
    has several), its value reference its first element's."""
    kinds = {"Real": "Float64", "Integer": "Int32"}
    name, typ, causality, variability, _ = elems[0]
    t = kinds[typ]
    desc, declared = _attrs(about, decl, 3)
    declared = declared if t == "Float64" else ""
    if causality == "output":
        initial, start = ' initial="calculated"', ""
    else:
        initial = ' initial="exact"' if causality == "parameter" else ""
        start = ' start="' + " ".join(str(e[4]) for e in elems) + '"'
    head = (f'    <{t} name="{decl}" valueReference="{first}" causality="{causality}" '
            f'variability="{variability}"{initial}{desc}{declared}{start}')
    if len(elems) == 1 and name == decl:
        return head + "/>"
    shape = [int(x) for x in elems[-1][0][len(decl) + 1:-1].split(",")]  # the last element: x[n] or x[k,n]
    dims = "".join(f'<Dimension start="{d}"/>' for d in shape)
    return f"{head}>{dims}</{t}>"


def _structure3(variables, layout: dict, depends, first_of: dict) -> list[str]:
    """ModelStructure: each output with the variables it depends on, then the initial unknowns."""
    outs, initial_unknowns = [], []
    for first, size in layout.values():
        if variables[first][2] == "output":
            deps = sorted({first_of[d] for e in variables[first:first + size] for d in depends(e[0])})
            kind = f' dependenciesKind="{" ".join("dependent" for _ in deps)}"' if deps else ""
            outs.append(f'    <Output valueReference="{first}" dependencies="{" ".join(map(str, deps))}"{kind}/>')
            initial_unknowns.append(f'    <InitialUnknown valueReference="{first}"/>')
    return outs + initial_unknowns


def _model_description3(ident: str, variables, layout: dict, depends, about) -> str:
    """The FMI 3.0 modelDescription of the same unit: each declared parameter and port one variable
    (a vector or matrix an array of its elements, Float64 or Int32), its value reference its first
    element's (fmi3.hpp maps an array to its elements); dependencies between variables; outputs
    calculated, and initial unknowns."""
    from .units import type_definitions, unit_definitions

    first_of = {e[0]: first for first, size in layout.values() for e in variables[first:first + size]}
    rows = [_variable3(decl, first, variables[first:first + size], about) for decl, (first, size) in layout.items()]
    units = [u for _, u in about.values()]
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<fmiModelDescription fmiVersion="3.0" modelName="{ident}" instantiationToken="{{{ident}}}" '
            'generationTool="mocosim native" variableNamingConvention="flat">\n'
            f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="true" '
            'canGetAndSetFMUState="true" canSerializeFMUState="true"/>\n' + unit_definitions(units)
            + type_definitions(units, 3) + "  <ModelVariables>\n"
            f'    <Float64 name="time" valueReference="{len(variables)}" causality="independent" '
            'variability="continuous"/>\n' + "\n".join(rows)
            + "\n  </ModelVariables>\n  <ModelStructure>\n" + "\n".join(_structure3(variables, layout, depends, first_of))
            + "\n  </ModelStructure>\n</fmiModelDescription>\n")


def build_native_plant_fmu(cls, spec: dict, p: dict, cache_dir: Path, fmi: int = 2) -> Path:
    """The native plant FMU (FMI `fmi`: 2 or 3) for a robot spec and the plant's resolved
    parameters (the model's perturbations are baked into resources/model.txt)."""
    lib = compile_library(cache_dir)
    model = perturbed_model(RobotModel(spec), p)
    variables, layout = _block_variables(cls, model.n)
    xml = _description(fmi, variables, layout, _depends(cls, model.n), _about(cls, layout))
    return _fmu(cache_dir, "mocosim_native_plant", lib, xml,
                {"model.txt": model_text(model), "unit.txt": unit_text(cls, model.n, variables, layout)}, fmi)


def _description(fmi: int, variables, layout: dict, depends, about) -> str:
    if fmi not in (2, 3):
        raise ValueError(f"FMI {fmi}: 2 or 3")
    return (_model_description(IDENT, variables, layout, depends, about) if fmi == 2
            else _model_description3(IDENT, variables, layout, depends, about))


IDENT = "@IDENT@"  # the model identifier's place in a modelDescription, before it is known


def _fmu(cache_dir: Path, prefix: str, lib: Path, xml: str, resources: dict[str, str], fmi: int = 2) -> Path:
    """The FMU (cached by content): modelDescription, the shared library (binaries/linux64 for
    FMI 2, binaries/x86_64-linux for FMI 3), the resources."""
    platform = "linux64" if fmi == 2 else "x86_64-linux"
    h = hashlib.sha256(lib.name.encode() + xml.encode())
    for name, text in sorted(resources.items()):
        h.update(name.encode() + b"\0" + text.encode())
    ident = f"{prefix}_{h.hexdigest()[:12]}"
    target = Path(cache_dir) / f"{ident}.fmu"
    if target.is_file():
        if sealed(target):
            used(target)
            return target
        rebuild_notice(target)
    fd, tmp = tempfile.mkstemp(suffix=".fmu", dir=cache_dir)
    os.close(fd)
    shutil.copyfile(_bundle(cache_dir, platform), tmp)  # pinocchio and boost, compressed once
    with zipfile.ZipFile(tmp, "a", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml.replace(IDENT, ident))
        z.write(lib, f"binaries/{platform}/{ident}.so")
        for name, text in resources.items():
            z.writestr(f"resources/{name}", text)
    readable_as_umask_allows(tmp)
    os.replace(tmp, target)  # atomic: a concurrent builder never sees half an FMU
    seal(target)
    return target


def _bundle(cache_dir: Path, platform: str) -> Path:
    """A zip of the libraries every native FMU carries (bundled_libraries, in binaries/<platform>),
    compressed once per version of them: each FMU starts as a copy of it (compressing pinocchio's
    9 MB took 0.4 s of each new FMU, which a sweep over payloads builds one per run)."""
    deps = bundled_libraries()
    h = hashlib.sha256(platform.encode())
    for dep in deps:
        st = dep.stat()
        h.update(f"{dep}\0{st.st_size}\0{st.st_mtime_ns}\0".encode())
    target = Path(cache_dir) / "native" / f"bundle_{platform}_{h.hexdigest()[:16]}.zip"

    def build(tmp: Path, work: Path) -> bool:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            for dep in deps:  # self-contained: another machine needs only glibc and libstdc++
                z.write(dep, f"binaries/{platform}/{dep.name}")
        return True

    if not target.is_file():
        build_once(target, build)
    return target


@functools.lru_cache(maxsize=None)
def bundled_libraries() -> tuple[Path, ...]:
    """The shared libraries a unit's library needs beyond the system's: this installation's
    pinocchio and what it links from the same prefix (boost), as the loader resolves them (ldd)."""
    prefix = (_prefix() / "lib").resolve()
    pinocchio = prefix / "libpinocchio_default.so"
    out = subprocess.run(["ldd", str(pinocchio)], capture_output=True, text=True, check=False)
    found = [pinocchio]
    for line in out.stdout.splitlines():
        parts = line.split("=>")
        if len(parts) == 2 and parts[1].strip().startswith("/"):
            path = Path(parts[1].split("(")[0].strip()).resolve()
            if path.parent == prefix and path not in found:
                found.append(path)
    return tuple(found)


# ---- laws and trajectories ----------------------------------------------------------------
def has_native(cls) -> bool:
    """Whether Block class `cls` has a C++ implementation (fmus/declared.py NATIVE_UNITS)."""
    return cls.name in NATIVE_BLOCKS.get(cls.kind, ())


def _block_variables(cls, n: int):
    """(name, type, causality, variability, start) of every element of `cls`'s parameters,
    inputs and outputs, in declaration order (value reference = position), and the layout:
    declared name -> (first value reference, number of elements)."""
    from mocosim.controllers.block import resolve_shape
    from .names import element_names

    defaults = cls.resolve_params(n)
    out: list[tuple] = []
    layout: dict[str, tuple[int, int]] = {}
    for group, causality, variability in ((cls.params, "parameter", "fixed"), (cls.inputs, "input", "continuous"),
                                          (cls.outputs, "output", "continuous")):
        for decl in group:
            shape = resolve_shape(decl.size, n, cls.n_chi(n))
            names = element_names(decl.name, shape)
            layout[decl.name] = (len(out), len(names))
            starts = defaults[decl.name].reshape(-1) if causality == "parameter" else np.zeros(len(names))
            typ = "Integer" if getattr(decl, "integer", False) else "Real"
            for ename, st in zip(names, starts):
                out.append((ename, typ, causality, variability, int(st) if typ == "Integer" else repr(float(st))))
    return out, layout


def _check_native(cls) -> None:
    """NativeUnavailable (with the units that are native) when the Block class has no native twin."""
    if not has_native(cls):
        raise NativeUnavailable(f"{cls.kind} {cls.name!r} has no native implementation "
                                f"(native: {', '.join(NATIVE_BLOCKS.get(cls.kind, ()))})")


def build_native_block_fmu(cls, spec: dict, p: dict, cache_dir: Path, fmi: int = 2) -> Path:
    """The native FMU of a law or trajectory Block for a robot spec; a law's model (its belief:
    payload and parameter error of `p`) is baked into resources/model.txt."""
    _check_native(cls)
    lib = compile_library(cache_dir, "blocks")
    base = RobotModel(spec)
    n = base.n
    variables, layout = _block_variables(cls, n)
    belief = perturbed_model(base, p) if cls.kind == "law" or cls.needs_model else None  # a law's, the IK's
    bound = None
    if belief is not None and cls.tunes_from_inertia_bound:  # the tunings of [14.10] (pd_gravity, pid)
        from mocosim.controllers.pid import inertia_bound

        bound = inertia_bound(belief)
    xml = _description(fmi, variables, layout, _depends(cls, n), _about(cls, layout))
    resources = {"unit.txt": unit_text(cls, n, variables, layout, bound),
                 **({"model.txt": model_text(belief)} if belief is not None else {})}
    return _fmu(cache_dir, f"mocosim_native_{cls.kind}_{cls.name}", lib, xml, resources, fmi)


def unit_text(cls, n: int, variables: list, layout: dict, bound=None) -> str:
    """resources/unit.txt (robot.hpp `Layout`): the Block's name, n, the first output's value
    reference, the start values before it, the inertia bound where given, every declared
    variable's value references."""
    first = layout[cls.outputs[0].name][0]  # the outputs come last (_block_variables)
    lines = [f"kind {cls.name}", f"n {n}", f"outputs {first}",
             "start " + " ".join(str(v[4]) for v in variables[:first])]
    if bound is not None:
        lines.append("bound " + " ".join(repr(float(a)) for a in bound))
    return "\n".join(lines + [f"var {k} {o} {m}" for k, (o, m) in layout.items()]) + "\n"


def with_start_values(unit_txt: str, starts: dict[int, float]) -> str:
    """unit.txt (unit_text) with the start values of some value references replaced."""
    lines = unit_txt.splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith("start"))
    start = lines[at].split()[1:]
    for vr, v in starts.items():
        if vr < len(start):
            start[vr] = repr(float(v))
    lines[at] = " ".join(["start", *start])
    return "\n".join(lines) + "\n"


def _depends(cls, n: int):
    """output element name -> the input element names it depends on at the same instant."""
    from mocosim.controllers.block import resolve_shape
    from .names import element_names

    ins = {i.name: element_names(i.name, resolve_shape(i.size, n)) for i in cls.inputs}
    by_element = {}
    for port in cls.outputs:
        deps = [e for i in cls.depends(port.name) for e in ins[i]]
        for ename in element_names(port.name, resolve_shape(port.size, n, cls.n_chi(n))):
            by_element[ename] = deps
    return lambda e: by_element.get(e, [])


_BUILT: dict[str, Path] = {}  # what build_native_fmu was asked (its digest) -> the FMU it gave, per process


def _plain(x):
    return np.asarray(x).tolist() if isinstance(x, np.ndarray) else repr(x)


def build_native_fmu(cls, spec: dict, p: dict, cache_dir: Path, fmi: int = 2) -> tuple[Path, dict]:
    """The native FMU (FMI `fmi`: 2 or 3) of Block class `cls` (the plant, a law or a trajectory)
    and the values of `p` it takes (a plant's model perturbations are baked in). Asked again in this
    process for the same block, robot, model values (payload, parameter error: what of `p` an FMU bakes
    in; the others are start values set at instantiation) and library, the FMU it built (while it is
    there, sealed): a sweep's runs ask for the same FMUs (the robot models, the descriptions, the inertia
    bound otherwise made again each run; tests/test_native.py checks that nothing else of p is baked in)."""
    if cls.kind != "plant":
        _check_native(cls)
    lib = compile_library(cache_dir, "plant" if cls.kind == "plant" else "blocks")  # (1.5 ms when built)
    baked = {m.name: np.asarray(p[m.name]).tolist() for m in MODEL_PARAMS if m.name in p}  # (all of p it bakes in)
    key = hashlib.sha256(json.dumps([cls.__module__, cls.__qualname__, spec, baked, str(lib), fmi], sort_keys=True,
                                    default=_plain).encode()).hexdigest()  # (a digest: the spec holds the URDF)
    built = _BUILT.get(key)
    if built is not None and built.is_file() and sealed(built):
        used(built)
        return built, p
    fmu = (build_native_plant_fmu(cls, spec, p, cache_dir, fmi) if cls.kind == "plant"
           else build_native_block_fmu(cls, spec, p, cache_dir, fmi))
    _BUILT[key] = fmu
    return fmu, p
