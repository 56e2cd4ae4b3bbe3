"""Scenario documents: load (safe YAML), check once at the edge into typed objects, expand.

Two forms, one per document:
- high level: `robot`, `period`, `duration`, `plant`, `trajectory`, `controller`, `latency`
  (`sensor`, `actuator`), expanded into plant, trajectory and controller FMUs and their
  connections;
- generic: `units` (each an FMU path, or a built-in block, with values) and `connections`,
  for bringing one's own FMUs.
Durations are "1ms", "0.5 s", "250us", "10 ns" or a number of seconds; they become integer ns.
Every mistake is a UserError naming the file, the key path and what was expected.
"""
from __future__ import annotations

import copy
import math
import os
import re
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError

from mocosim.controllers.block import coerce_value, resolve_shape
from mocosim.controllers.registry import FILTERS, KINDS, LAWS, PLANTS, TRAJECTORIES
from mocosim.controllers.robots import BUILTIN_ROBOTS, robot_spec

from . import safe_yaml
from .errors import UserError, did_you_mean, excerpt
from .system import BlockSource, Connection, System, Unit, build_fmus, fmu_values

_UNITS_NS = {"s": 1_000_000_000, "ms": 1_000_000, "us": 1_000, "µs": 1_000, "ns": 1}
_DURATION = re.compile(r"^\s*([-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(s|ms|us|µs|ns)?\s*$")


def _ns(x: float) -> int:
    if not math.isfinite(x) or abs(x) > 2 ** 62:
        raise ValueError("expected a duration below 146 years")
    return int(round(x))


def parse_duration(value: Any) -> int:
    """'1ms', '0.5 s', 2e-3 (seconds) -> integer nanoseconds."""
    if isinstance(value, bool):
        raise ValueError("expected a duration such as '1ms', '0.5 s' or a number of seconds")
    if isinstance(value, (int, float)):
        return _ns(float(value) * 1e9)
    if isinstance(value, str):
        m = _DURATION.match(value)
        if m:
            return _ns(float(m.group(1)) * _UNITS_NS[m.group(2) or "s"])
    raise ValueError(f"expected a duration such as '1ms', '0.5 s' or a number of seconds, got {excerpt(value)}")


def _nonneg(v: int) -> int:
    if v < 0:
        raise ValueError(f"expected a duration >= 0, got {v / 1e9:g} s")
    return v


def _positive(v: int) -> int:
    if v <= 0:
        raise ValueError(f"expected a duration > 0, got {v / 1e9:g} s")
    return v


Duration = Annotated[int, BeforeValidator(parse_duration)]
NonNegDuration = Annotated[int, BeforeValidator(lambda v: _nonneg(parse_duration(v)))]
PosDuration = Annotated[int, BeforeValidator(lambda v: _positive(parse_duration(v)))]
Initial = Literal["start", "first"] | float


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Payload(_Strict):
    mass: float = Field(0.0, ge=0, description="a point mass at the tool [kg]")
    com: list[float] = Field([0.0, 0.0, 0.0], min_length=3, max_length=3,
                             description="its position in the end-effector frame [m]")


class ModelBelief(_Strict):
    """The robot as a unit believes it (controller) or is (plant)."""
    payload: Payload = Field(Payload(), description="a payload the unit's model carries")
    param_error: float = Field(0.0, gt=-1, description="relative error on every body's inertial parameters")
    param_error_seed: int = Field(-1, ge=-1, lt=2 ** 31, description="-1: all bodies scaled by 1 + param_error; "
                                  "else the seed of one uniform draw per body (an FMI Integer)")


class Latency(_Strict):
    sensor: NonNegDuration = Field(0, description="plant -> controller (q, dq, ddq): a value sampled at t "
                                   "arrives at t + sensor")
    actuator: NonNegDuration = Field(0, description="controller -> plant (tau)")
    initial: Initial = Field("start", description="what a receiver holds before the first value arrives: its "
                             "start value, the first value sent (first), or a number")


class Section(BaseModel):
    """A block section: its own keys plus the block's declared parameters (checked later)."""
    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)


BACKEND = "python: the Block in Python (pythonfmu); native: its C++ twin over pinocchio, where there is one"
PERIOD = "the unit's own step, a multiple of the base period (default: the base period)"


class PlantSection(Section):
    """The plant's keys, then any parameter of the plant Block (Laws and blocks reference)."""
    backend: Literal["python", "native"] = Field("python", description=BACKEND)
    model: ModelBelief = Field(ModelBelief(), description="the true robot: the robot file plus a payload or an "
                               "error")
    period: PosDuration | None = Field(None, description=PERIOD)


class TrajectorySection(Section):
    """The trajectory's kind, then any parameter of that trajectory Block."""
    kind: str = Field("constant", description="constant, quintic, sines or task_quintic (mocosim list)")
    backend: Literal["python", "native"] = Field("python", description=BACKEND)
    period: PosDuration | None = Field(None, description=PERIOD)


class ControllerSection(Section):
    """The law, then any parameter of that law's Block (gains, switches)."""
    law: str = Field(description="the control law (mocosim list; Laws and blocks reference)")
    backend: Literal["python", "native"] = Field("python", description=BACKEND)
    model: ModelBelief = Field(ModelBelief(), description="the robot as the law believes it (the plant's robot "
                               "file plus this payload or error)")
    period: PosDuration | None = Field(None, description=PERIOD)
    velocity: Literal["measured", "differentiated"] = Field("measured", description="dq from the plant, or "
                                                            "differentiated from q by a filter unit")
    velocity_filter: NonNegDuration = Field(0, description="T_f of the differentiator (0: a backward difference)")




class _Run(_Strict):
    """The keys both forms share: the run's name, time grid, seed, checks, guards and log."""
    name: str | None = Field(None, description="the run's name (default: the file's stem): it names the log")
    description: str = Field("", description="free text, kept in the log")
    period: PosDuration = Field(description="the base period h of the master (the control period)")
    duration: NonNegDuration = Field(description="simulated time, a multiple of the period")
    seed: int = Field(0, ge=0, lt=2 ** 31,
                      description="seed of every random draw of the run (an FMI Integer: 32 bits)")
    checks: dict[str, Any] = Field({}, description="per check: false (off), true (on) or a mapping of its settings "
                                   "(Checks and the gate)")
    guards: dict[str, float] = Field({}, description="unit.variable -> bound on |value|: the run ends early when "
                                     "one is passed")
    wall_limit: PosDuration | None = Field(None, description="end the run early after this much wall-clock time")
    coupling: Literal["gauss-seidel", "jacobi"] = Field("gauss-seidel", description="gauss-seidel: outputs in "
                                                        "dependency order within an instant; jacobi: all outputs "
                                                        "before any input")
    tf_rate: float = Field(100.0, ge=1e-3, le=1e9,
                           description="/tf at most this often [Hz] (every step if the period allows)")
    log_compression: Literal["zstd", "none"] = Field("zstd", description="MCAP chunk compression (none: 5 times "
                                                     "larger, not faster)")


class HighLevel(_Run):
    """A scenario of one robot: the plant, a trajectory and a law, with latency and checks."""
    robot: str = Field(description="a built-in robot (mocosim list) or a robot YAML file next to the "
                                   "scenario")
    backend: Literal["python", "native"] = Field("python", description="every unit's, unless its section says "
                                                 "otherwise. " + BACKEND)
    plant: PlantSection = Field(PlantSection(), description="the robot as it is")
    trajectory: TrajectorySection = Field(TrajectorySection(), description="the reference")
    controller: ControllerSection = Field(description="the law")
    latency: Latency = Field(Latency(), description="the delays of the loop's two connections")
    record: list[str] = Field([], description="more unit outputs to record, as unit.output (the joint states, "
                                              "reference, torque and errors always are)")


class BuiltinFmu(_Strict):
    kind: Literal["plant", "trajectory", "law"] = Field(description="which kind of block")
    name: str = Field(description="the block's name (mocosim list)")
    robot: str = Field(description="the robot it is built for")


class GenericUnit(_Strict):
    # an identifier: it names the unit in connections (unit.variable) and its files on export
    name: str = Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]{0,63}$", description="an identifier: it names the unit in "
                      "connections (unit.variable) and its files on export")
    fmu: str | BuiltinFmu = Field(description="an FMU file (next to the scenario), or a built-in block")
    period: PosDuration | None = Field(None, description=PERIOD)
    values: dict[str, Any] = Field({}, description="parameters and input start values by FMI name (a vector name "
                                   "sets every element; a scalar broadcasts)")


class GenericConnection(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False)
    src: str = Field(alias="from", description="unit.output (a vector name connects element by element)")
    dst: str = Field(alias="to", description="unit.input")
    latency: NonNegDuration = Field(0, description="a value sampled at t arrives at t + latency")
    initial: Initial = Field("start", description="what the receiver holds before the first value arrives")


class Generic(_Run):
    """A system of any FMUs (ours or others') and their connections."""
    robot: str | None = Field(None, description="the robot, for the 3D view and the validation checks")
    units: list[GenericUnit] = Field(description="the FMU instances")
    connections: list[GenericConnection] = Field([], description="output -> input, with a latency")
    record: list[str] = Field([], description="unit.output to record")


# ---- loading ---------------------------------------------------------------------------
def _loc(loc) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _walk(model_cls, loc):
    """(the location as the user wrote it, the field names of the model it ends in): pydantic's
    location without its union-member tags ('BuiltinFmu', 'str') and validator tags."""
    cls, members, out = model_cls, {}, []
    for part in loc:
        if isinstance(part, str) and ("[" in part or part == "function-after"):
            continue
        if isinstance(part, str) and part in members:  # the union member pydantic tried
            cls, members = members[part], {}
            continue
        out.append(part)
        if isinstance(part, int) or cls is None:
            continue
        f = cls.model_fields.get(part)
        if f is None:
            cls, members = None, {}
            continue
        ann = f.annotation
        cls = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
        args = [a for a in getattr(ann, "__args__", ()) or () if isinstance(a, type)]
        members = {a.__name__: (a if issubclass(a, BaseModel) else None) for a in args} if len(args) > 1 else {}
        for arg in args:
            if issubclass(arg, BaseModel):
                cls = arg
    return tuple(out), (list(cls.model_fields) if cls else [])


def _pydantic_error(exc: ValidationError, file: str, model_cls) -> UserError:
    errors = exc.errors()
    # a typo first, then a missing key (a union's model member says more than its str member)
    err = next((e for e in errors if e["type"] == "extra_forbidden"),
               next((e for e in errors if e["type"] == "missing"), errors[0]))
    loc, _ = _walk(model_cls, err["loc"])
    key = _loc(loc)
    if err["type"] == "extra_forbidden":
        _, fields = _walk(model_cls, err["loc"][:-1])
        return UserError(f"unknown key {loc[-1]!r}{did_you_mean(loc[-1], fields)}", file=file, key=key)
    if err["type"] == "missing":
        return UserError("required key is missing", file=file, key=key)
    msg = err["msg"].removeprefix("Value error, ")
    return UserError(f"{msg[:300]} (got {excerpt(err.get('input'))})" if "got" not in msg else msg[:300], file=file,
                     key=key)


MAX_KEY_PARTS = 16


def _index(node: list, part: str, dotted: str) -> int:
    if not part.isdigit() or int(part) >= len(node):
        raise UserError(f"cannot set {excerpt(dotted)}: {excerpt(part)} is not an index of a list of {len(node)}",
                        key=dotted[:200])
    return int(part)


def set_dotted(doc: dict, dotted: str, value: Any) -> None:
    """doc['a']['b'] = value for 'a.b' (creates sections; list indices allowed: 'a.0.b').
    A guard's key is itself dotted: 'guards.plant.dq' sets doc['guards']['plant.dq']."""
    parts = dotted.split(".")
    if len(parts) > MAX_KEY_PARTS or len(dotted) > 1000:
        raise UserError(f"a key of at most {MAX_KEY_PARTS} parts is expected, got {len(parts)}", key=dotted[:200])
    if parts[0] == "guards" and len(parts) > 2:
        parts = ["guards", ".".join(parts[1:])]
    node = doc
    for p in parts[:-1]:
        if isinstance(node, list):
            node = node[_index(node, p, dotted)]
        else:
            node = node.setdefault(p, {})
        if not isinstance(node, (dict, list)):
            raise UserError(f"cannot set {dotted!r}: {p!r} is not a section", key=dotted)
    if isinstance(node, list):
        node[_index(node, parts[-1], dotted)] = value
    else:
        node[parts[-1]] = value


def read_yaml_mapping(path: str | Path, what: str = "scenario file") -> dict:
    """Safe-load a YAML file whose top level is a mapping (scenarios, batches, suites)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{what} not found", file=str(path))
    try:
        doc = safe_yaml.load(path.read_text(), file=str(path))
    except UnicodeDecodeError:
        raise UserError("not a text file", file=str(path)) from None
    if not isinstance(doc, dict):
        raise UserError("expected a mapping of keys at the top level", file=str(path))
    return doc


def validated(model_cls, doc: dict, path: str | Path):
    """doc as a `model_cls` (pydantic), or a UserError naming the file and the key."""
    try:
        return model_cls.model_validate(doc)
    except ValidationError as exc:
        raise _pydantic_error(exc, str(path), model_cls) from None


def load_document(path: str | Path, overrides: list[str] | dict | None = None) -> dict:
    """Safe-load a YAML scenario and apply `key.path=value` overrides (values parsed as YAML)."""
    doc = read_yaml_mapping(path)
    from_cli = not isinstance(overrides, dict)  # --set on the command line, else a batch's or a suite's
    items = overrides.items() if not from_cli else [_split_override(o) for o in (overrides or [])]
    for key, value in items:
        try:
            set_dotted(doc, key, value)
        except UserError as exc:  # the override's mistake, not the file's
            if from_cli:
                raise UserError(exc.detail, key=f"--set {str(exc.key)[:200]}") from None
            raise UserError(exc.detail, file=str(path), key=exc.key) from None
    return doc


def _split_override(text: str):
    if "=" not in text:
        raise UserError(f"expected dotted.key=value, got {excerpt(text)}", key="--set")
    key, raw = text.split("=", 1)
    try:
        return key.strip(), safe_yaml.load(raw)
    except UserError:
        raise UserError(f"cannot parse the value of {key[:80]!r}", key="--set") from None


class Scenario:
    """A checked scenario: the document (resolved values included) and its typed form."""

    def __init__(self, doc: dict, file: str = "<scenario>"):
        self.file = file
        self.doc = copy.deepcopy(doc)
        model_cls = Generic if "units" in doc else HighLevel
        try:
            self.typed = model_cls.model_validate(doc)
        except ValidationError as exc:
            raise _pydantic_error(exc, file, model_cls) from None
        self.generic = model_cls is Generic
        self.name = self.typed.name or Path(file).stem
        self.spec = None
        self.robot = self.typed.robot
        if self.robot is not None:
            self.spec = _robot(self.robot, file)
            try:
                from mocosim.controllers.model import RobotModel
                RobotModel(self.spec)
            except Exception as exc:  # pinocchio's parser errors come in many types
                raise UserError(f"cannot build a robot model from {self.robot!r}: {exc}", file=file,
                                key="robot") from None
        from .validate import known_check
        for name, value in (self.typed.checks or {}).items():
            known_check(name, file)
            if not (isinstance(value, (dict, bool)) or value is None):
                raise UserError("expected true, false or a mapping of the check's settings", file=file,
                                key=f"checks.{name}")
        self.resolved: dict[str, dict[str, np.ndarray]] = {}
        self.overrides: dict = {}   # what `load` applied on top of the file (for the log's metadata)
        if not self.generic:
            self._check_high_level()
        else:
            _check_duration(self.typed, file)
            for k, c in enumerate(self.typed.connections):
                if c.latency >= self.typed.duration:
                    raise UserError(f"a latency of {c.latency / 1e9:g} s is not shorter than the run "
                                    f"({self.typed.duration / 1e9:g} s)", file=file, key=f"connections[{k}].latency")

    @classmethod
    def load(cls, path, overrides=None) -> "Scenario":
        sc = cls(load_document(path, overrides), str(path))
        items = overrides.items() if isinstance(overrides, dict) else [_split_override(o) for o in (overrides or [])]
        sc.overrides = {str(k): v for k, v in items}
        return sc

    # ---- the high-level form ---------------------------------------------------------
    def _check_high_level(self):
        s, n = self.typed, len(self._q_home())
        plant = PLANTS["rigid"]
        pvals = _block_values(plant, s.plant, {"backend", "model", "period"}, n, self, "plant")
        pvals.update(_belief(s.plant.model))
        pvals.setdefault("q0", np.asarray(self._q_home(), dtype=float))
        pvals.setdefault("noise_seed", s.seed)  # the scenario's seed drives the sensor noise
        self.resolved["plant"] = plant.resolve_params(n, pvals)
        kind = s.trajectory.kind
        if kind not in TRAJECTORIES:
            raise UserError(f"unknown trajectory {kind!r}{did_you_mean(kind, TRAJECTORIES)}",
                            file=self.file, key="trajectory.kind")
        traj = TRAJECTORIES[kind]
        tvals = _block_values(traj, s.trajectory, {"kind", "backend", "period"}, n, self, "trajectory")
        q0 = self.resolved["plant"]["q0"]
        for key in ("q_start", "q_goal", "q_offset"):
            if key in {p.name for p in traj.params} and key not in tvals:
                tvals[key] = q0
        self.resolved["trajectory"] = traj.resolve_params(n, tvals)
        law = s.controller.law
        if law not in LAWS:
            raise UserError(f"unknown law {law!r}{did_you_mean(law, LAWS)}", file=self.file, key="controller.law")
        lcls = LAWS[law]
        cvals = _block_values(lcls, s.controller, {"law", "backend", "model", "period", "velocity", "velocity_filter"},
                              n, self, "controller")
        declared = {p.name for p in lcls.params}
        if "omega" in cvals and {"omega", "Kp"} <= declared:  # omega sets the PD(I) gains
            given = sorted({"Kp", "Kd", "Ki"} & declared & set(cvals))
            if given and np.any(np.asarray(cvals["omega"]) > 0):
                raise UserError(f"omega sets {', '.join(sorted({'Kp', 'Kd', 'Ki'} & declared))} for law {law!r}: "
                                f"give omega or {'/'.join(given)}, not both", file=self.file, key="controller.omega")
        cvals.update(_belief(s.controller.model))
        # instantiated once here so that gains a law derives (e.g. from omega) are what the log stores
        self.resolved["controller"] = lcls.create(self.spec, cvals).p
        for role in ("plant", "trajectory", "controller"):
            per = getattr(s, role).period
            if per is not None and per % s.period:
                raise UserError(f"{per / 1e6:g} ms is not a multiple of the base period {s.period / 1e6:g} ms",
                                file=self.file, key=f"{role}.period")
        _check_duration(s, self.file)
        for key in ("sensor", "actuator"):
            lat = getattr(s.latency, key)
            if lat >= s.duration:
                raise UserError(f"a latency of {lat / 1e9:g} s is not shorter than the run ({s.duration / 1e9:g} s): "
                                "nothing would arrive (a bare number is in seconds; write e.g. '5ms')",
                                file=self.file, key=f"latency.{key}")

    def _q_home(self):
        return self.spec.get("q_home") or [0.0] * _n_of(self.spec)

    def named_configuration(self, name: str, key: str):
        confs = dict(self.spec.get("configurations") or {})
        if self.spec.get("q_home") is not None:
            confs.setdefault("home", self.spec["q_home"])
        if name not in confs:
            raise UserError(f"unknown configuration {name!r}{did_you_mean(name, confs)}", file=self.file, key=key)
        return confs[name]

    @property
    def law(self) -> str | None:
        return None if self.generic else self.typed.controller.law

    def to_system(self, cache_dir: Path) -> System:
        """The generic System, FMUs built (or taken from the cache) by content hash."""
        return build_fmus(self.expand(), cache_dir)

    def expand(self) -> System:
        """The generic System this scenario describes: built-in units as BlockSources (what to
        build, not built yet), the wiring of the high-level form, what to record."""
        s = self.typed
        if self.generic:
            units = []
            for k, u in enumerate(s.units):
                if isinstance(u.fmu, BuiltinFmu):
                    b = u.fmu
                    if b.name not in KINDS[b.kind]:
                        raise UserError(f"unknown {b.kind} {b.name!r}{did_you_mean(b.name, KINDS[b.kind])}",
                                        file=self.file, key=f"units[{k}].fmu.name")
                    path = BlockSource(KINDS[b.kind][b.name], _robot(b.robot, self.file))
                else:
                    path = self.fmu_files()[u.name][1]
                units.append(Unit(u.name, path, dict(u.values), u.period, ""))
            conns = tuple(Connection(c.src, c.dst, c.latency, c.initial) for c in s.connections)
            return System(s.period, s.duration, tuple(units), conns, tuple(s.record), coupling=s.coupling)
        spec = self.spec
        law = s.controller.law
        units = (
            self._block_unit("plant", PLANTS["rigid"], s.plant),
            self._block_unit("trajectory", TRAJECTORIES[s.trajectory.kind], s.trajectory),
            self._block_unit("controller", LAWS[law], s.controller),
        )
        lat, init = s.latency, s.latency.initial
        lcls = LAWS[law]
        ins = {p.name for p in lcls.inputs}
        pp = self.resolved["plant"]  # ideal sensors: the measured outputs equal q, dq (not recorded twice)
        q_out = "q_m" if (pp["encoder_resolution"] > 0).any() else "q"
        dq_out = "dq_m" if (pp["velocity_noise"] > 0).any() else "dq"
        conns = [Connection(f"plant.{q_out}", "controller.q", lat.sensor, init)]
        if s.controller.velocity == "differentiated":
            units = units + (Unit("differentiator", BlockSource(FILTERS["differentiator"], spec),
                                  {"T_f": s.controller.velocity_filter * 1e-9}, s.controller.period, "filter"),)
            conns += [Connection(f"plant.{q_out}", "differentiator.q", lat.sensor, init),
                      Connection("differentiator.dq", "controller.dq", 0, "start")]
        else:
            conns.append(Connection(f"plant.{dq_out}", "controller.dq", lat.sensor, init))
        if "ddq" in ins:  # measured accelerations (Craig's law): the plant's, with the sensor latency
            conns.append(Connection("plant.ddq", "controller.ddq", lat.sensor, init))
        traj_outs = {p.name for p in TRAJECTORIES[s.trajectory.kind].outputs}
        missing = (ins - {"q", "dq", "ddq"}) - traj_outs
        if missing:
            raise UserError(f"law {law!r} needs {sorted(missing)} but trajectory {s.trajectory.kind!r} gives "
                            f"{sorted(traj_outs)}", file=self.file, key="trajectory.kind")
        conns += [Connection(f"trajectory.{v}", f"controller.{v}", 0, "start") for v in sorted(ins & traj_outs)]
        conns.append(Connection("controller.tau", "plant.tau", lat.actuator, init))
        record = ["plant.q", "plant.dq", "plant.tau_applied"]  # E and U: `record: [plant.E, plant.U]`
        if "X_d" in traj_outs:
            record += ["trajectory.X_d"]
        record += [f"controller.{p.name}" for p in lcls.outputs if p.name != "tau"]
        record += [r for r in s.record if r not in record]
        return System(s.period, s.duration, units, tuple(conns), tuple(record), coupling=s.coupling)

    def fmu_files(self) -> dict[str, tuple[int, Path]]:
        """The FMU files a generic scenario names (not the built-in units): unit -> (index, path),
        a relative path taken from the working folder if it is there, else next to the scenario."""
        out = {}
        for k, u in enumerate(self.typed.units if self.generic else ()):
            if isinstance(u.fmu, BuiltinFmu):
                continue
            path = Path(u.fmu)
            if not path.is_absolute():
                path = (Path(self.file).parent / path) if not path.is_file() else path
            if not path.is_file():
                raise UserError(f"FMU file not found: {u.fmu}", file=self.file, key=f"units[{k}].fmu")
            out[u.name] = (k, path)
        return out

    def backend(self, section) -> str:
        """A section's backend: its own `backend`, else the scenario's."""
        return section.backend if "backend" in section.model_fields_set else self.typed.backend

    def _block_unit(self, role: str, cls, section) -> Unit:
        """The plant, trajectory or law as a unit to build: its Block, its resolved parameters
        and the backend asked for (fmus/build.py builds it, native falling back to Python)."""
        p = self.resolved[role]
        return Unit(role, BlockSource(cls, self.spec, p, self.backend(section)), fmu_values(p), section.period, role)

    def resolved_parameters(self) -> dict:
        """Every block parameter with its value, defaults included (what the log stores)."""
        return {role: {k: v.tolist() for k, v in p.items()} for role, p in self.resolved.items()}


def _check_duration(s, file: str) -> None:
    if s.duration <= 0:
        raise UserError("expected a duration > 0 (at least one period)", file=file, key="duration")
    if s.duration < s.period:
        raise UserError(f"{s.duration / 1e9:g} s is shorter than the period {s.period / 1e9:g} s", file=file,
                        key="duration")
    if s.duration % s.period:
        raise UserError(f"{s.duration / 1e9:g} s is not a multiple of the period {s.period / 1e9:g} s",
                        file=file, key="duration")


def _n_of(spec):
    from mocosim.controllers.model import RobotModel
    return RobotModel(spec).n


def _robot(name: str, file: str) -> dict:
    try:
        return robot_spec(name)
    except KeyError:
        raise UserError(f"unknown robot {name!r}{did_you_mean(name, BUILTIN_ROBOTS)} "
                        "(or give the path of a .urdf file)", file=file, key="robot") from None
    except (OSError, ValueError) as exc:
        raise UserError(f"cannot read the robot: {exc}", file=file, key="robot") from None


def _belief(m: ModelBelief) -> dict:
    return {"payload_mass": m.payload.mass, "payload_com": m.payload.com,
            "param_error": m.param_error, "param_error_seed": m.param_error_seed}


def _block_values(cls, section: Section, own: set[str], n: int, sc: Scenario, where: str) -> dict:
    """The section's extra keys checked against the block's declared parameters."""
    declared = {p.name: p for p in cls.params}
    hidden = {"payload_mass", "payload_com", "param_error", "param_error_seed"}
    out = {}
    for key, value in (section.model_extra or {}).items():
        if key not in declared or key in hidden:
            valid = (set(declared) - hidden) | own
            raise UserError(f"unknown key {key!r} for {cls.name!r}{did_you_mean(key, valid)}",
                            file=sc.file, key=f"{where}.{key}")
        p = declared[key]
        shape = resolve_shape(p.size, n, cls.n_chi(n))
        if isinstance(value, str) and shape == (n,):
            value = sc.named_configuration(value, f"{where}.{key}")
        if isinstance(value, bool) and not p.integer:
            raise UserError("expected a number or a list of numbers, got a boolean", file=sc.file,
                            key=f"{where}.{key}")
        try:
            arr = np.asarray(value, dtype=float)
            if not np.isfinite(arr).all():
                raise ValueError("expected finite numbers")
            out[key] = coerce_value(p, arr, shape)
        except (ValueError, TypeError) as exc:
            msg = str(exc)[:300] if "expected" in str(exc) else f"expected numbers, got {excerpt(value)}"
            if shape == (n,):
                msg += f"; {cls.name} on this {n}-joint robot takes one value per joint"
            raise UserError(msg, file=sc.file, key=f"{where}.{key}") from None
    return out


def default_cache_dir() -> Path:
    """The FMU cache: $MOCOSIM_CACHE, else ~/.cache/mocosim; a folder mocosim can write (else a
    UserError naming MOCOSIM_CACHE)."""
    path = Path(os.environ.get("MOCOSIM_CACHE", Path.home() / ".cache" / "mocosim"))
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot use {path} as the FMU cache ({exc.strerror or exc})", key="MOCOSIM_CACHE") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise UserError(f"the FMU cache {path} is not writable", key="MOCOSIM_CACHE")
    return path
