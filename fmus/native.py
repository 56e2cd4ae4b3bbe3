"""The native plant FMU: fmus/native/plant.cpp over the pinocchio library shipped in the `pin`
wheel (headers from cmeel-eigen and the wheel's own), built on demand and cached.

The shared library is compiled once per source and compiler flags (about a minute); an FMU is
then only a zip of it, a modelDescription.xml and `resources/model.txt`: the robot as the plant
is (joint axes and placements, inertias with the payload and the parameter error already
applied, rotor inertia, friction, gravity). Variables have the names of the Python plant's
(controllers/plant.py), so a scenario switches with `plant.backend: native`; encoder
quantisation and velocity noise are not implemented natively.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import subprocess
import sysconfig
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pinocchio as pin

from controllers.block import perturbed_model
from controllers.model import RobotModel

HERE = Path(__file__).resolve().parent / "native"
FLAGS = ["-O2", "-std=c++17", "-shared", "-fPIC", "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
         "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION"]
UNSUPPORTED = ("encoder_resolution", "velocity_noise")


class NativeUnavailable(Exception):
    """The native plant cannot be built here (the reason says why)."""


def _prefix() -> Path:
    return Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"


def compile_library(cache_dir: Path) -> Path:
    """The plant's shared library, compiled once per source and flags."""
    src = HERE / "plant.cpp"
    prefix = _prefix()
    fmpy_dir = importlib.util.find_spec("fmpy").submodule_search_locations[0]
    includes = [prefix / "include", prefix / "include" / "eigen3", Path(fmpy_dir) / "c-code"]
    digest = hashlib.sha256(src.read_bytes() + " ".join(FLAGS).encode() + pin.__version__.encode()).hexdigest()[:16]
    lib = Path(cache_dir) / "native" / f"mocosim_plant_{digest}.so"
    if lib.is_file():
        return lib
    compiler = shutil.which("g++") or shutil.which("c++")
    if compiler is None:
        raise NativeUnavailable("no C++ compiler")
    for inc in includes[:2]:
        if not inc.is_dir():
            raise NativeUnavailable(f"headers missing: {inc} (install cmeel-eigen)")
    lib.parent.mkdir(parents=True, exist_ok=True)
    import fcntl

    with open(lib.with_suffix(".lock"), "w") as lock:  # parallel workers compile once, not each
        fcntl.flock(lock, fcntl.LOCK_EX)
        if lib.is_file():
            return lib
        fd, tmp = tempfile.mkstemp(suffix=".so", dir=lib.parent)
        os.close(fd)
        cmd = [compiler, *FLAGS, *[f"-I{i}" for i in includes], str(src), "-o", tmp, f"-L{prefix / 'lib'}",
               "-lpinocchio_default", f"-Wl,-rpath,{(prefix / 'lib').resolve()}"]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            os.unlink(tmp)
            raise NativeUnavailable("compilation failed: " + (run.stderr.strip().splitlines() or ["?"])[-1][:200])
        os.replace(tmp, lib)
    return lib


def model_text(model: RobotModel) -> str:
    """resources/model.txt: the robot as the C++ plant reads it (see plant.cpp's `load`)."""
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
    return "\n".join(lines) + "\n"


def _axis(jm) -> list[float]:
    """The rotation axis of a revolute joint model (RX, RY, RZ or unaligned)."""
    short = jm.shortname()
    if short in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return [1.0 if short.endswith(c) else 0.0 for c in "XYZ"]
    if "RevoluteUnaligned" in short:
        return list(jm.extract().axis)
    raise NativeUnavailable(f"joint type {short} is not supported by the native plant")


def _variables(n: int):
    """(name, type, causality, variability, start) in the value-reference order of plant.cpp."""
    def vec(name, start, causality="parameter", variability="fixed"):
        return [(f"{name}[{i + 1}]", "Real", causality, variability, start) for i in range(n)]
    out = vec("q0", 0.0) + vec("dq0", 0.0) + [("v_eps", "Real", "parameter", "fixed", 0.001),
                                              ("h_int", "Real", "parameter", "fixed", 2.5e-4)]
    out += vec("N", 1.0) + vec("Ka", 1.0) + vec("KT", 1.0) + vec("tau_max", 0.0)
    out += vec("tau", 0.0, "input", "continuous") + vec("u", 0.0, "input", "continuous")
    for name in ("q", "dq", "tau_applied"):
        out += vec(name, 0.0, "output", "continuous")
    out += [("E", "Real", "output", "continuous", 0.0), ("U", "Real", "output", "continuous", 0.0)]
    out += vec("q_m", 0.0, "output", "continuous") + vec("dq_m", 0.0, "output", "continuous")
    out += [("friction", "Integer", "parameter", "fixed", 1), ("input_mode", "Integer", "parameter", "fixed", 0)]
    return out


def _model_description(ident: str, n: int) -> str:
    variables = _variables(n)
    index = {v[0]: k + 1 for k, v in enumerate(variables)}
    rows = []
    for vr, (name, typ, causality, variability, start) in enumerate(variables):
        initial = ' initial="exact"' if causality in ("output", "parameter") else ""
        rows.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}" '
                    f'variability="{variability}"{initial}><{typ} start="{start}"/></ScalarVariable>')
    deps = " ".join(str(index[f"{p}[{i + 1}]"]) for p in ("tau", "u") for i in range(n))
    outs = []
    for name, typ, causality, _, _ in variables:
        if causality == "output":
            d = deps if name.startswith("tau_applied") else ""
            kind = f' dependenciesKind="{" ".join("dependent" for _ in deps.split())}"' if d else ""
            outs.append(f'      <Unknown index="{index[name]}" dependencies="{d}"{kind}/>')
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<fmiModelDescription fmiVersion="2.0" modelName="{ident}" guid="{{{ident}}}" '
            'generationTool="mocosim native plant" variableNamingConvention="structured">\n'
            f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="true" '
            'canNotUseMemoryManagementFunctions="true"/>\n  <ModelVariables>\n' + "\n".join(rows)
            + "\n  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n" + "\n".join(outs)
            + "\n    </Outputs>\n  </ModelStructure>\n</fmiModelDescription>\n")


def build_native_plant_fmu(spec: dict, p: dict, cache_dir: Path) -> Path:
    """The native plant FMU for a robot spec and the plant's resolved parameters (the model's
    perturbations are baked into resources/model.txt)."""
    for key in UNSUPPORTED:
        if np.any(np.asarray(p.get(key, 0.0)) > 0):
            raise NativeUnavailable(f"{key} is not implemented by the native plant")
    lib = compile_library(cache_dir)
    model = perturbed_model(RobotModel(spec), p)
    text = model_text(model)
    digest = hashlib.sha256(lib.read_bytes()[:4096] + lib.name.encode() + text.encode()).hexdigest()[:12]
    ident = f"mocosim_native_plant_{digest}"
    target = Path(cache_dir) / f"{ident}.fmu"
    if target.is_file():
        return target
    fd, tmp = tempfile.mkstemp(suffix=".fmu", dir=cache_dir)
    os.close(fd)
    with zipfile.ZipFile(tmp, "w") as z:
        z.writestr("modelDescription.xml", _model_description(ident, model.n))
        z.write(lib, f"binaries/linux64/{ident}.so")
        z.writestr("resources/model.txt", text)
    os.replace(tmp, target)
    return target


def native_values(p: dict) -> dict:
    """The resolved plant parameters the native FMU has (the rest are baked in or refused)."""
    keep = {"q0", "dq0", "v_eps", "h_int", "N", "Ka", "KT", "tau_max", "friction", "input_mode"}
    return {k: v for k, v in p.items() if k in keep}
