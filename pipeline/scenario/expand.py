"""A checked scenario (`Scenario`): the document, its typed form and every block's parameters
resolved; `expand()` turns it into the generic System (the high-level form's wiring),
`to_system()` also builds the FMUs (fmus/build.py). Every mistake is a UserError naming the
file, the key path and what was expected."""
from __future__ import annotations

import copy
import sys
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from mocosim.controllers.block import coerce_value, resolve_shape
from mocosim.controllers.registry import FILTERS, KINDS, LAWS, PLANTS, TRAJECTORIES
from mocosim.controllers.robots import BUILTIN_ROBOTS, robot_spec

from ..cosim.system import BlockSource, Connection, System, Unit, build_fmus, fmu_values
from ..cosim.timing import Clock
from ..errors import UserError, did_you_mean, excerpt, printable
from .load import _pydantic_error, split_override, load_document
from .lines import compute_time, inline_traces, line_timing
from .schema import BuiltinFmu, Delay, Generic, HighLevel, ModelBelief, Section, is_duration_key

class Scenario:
    """A checked scenario: the document (resolved values included) and its typed form."""

    def __init__(self, doc: dict, file: str = "<scenario>"):
        self.file = file
        self.doc = copy.deepcopy(doc)
        inline_traces(self.doc, file, _beside)  # (the log's scenario holds the delays a trace file gave)
        model_cls = Generic if "units" in doc else HighLevel
        try:
            self.typed = model_cls.model_validate(self.doc)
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
        if self.typed.checks:  # (the validator's registry, imported only to check them)
            from ..validation.adapters import check_settings
            for name, value in self.typed.checks.items():
                check_settings(name, value, file)
        self.resolved: dict[str, dict[str, np.ndarray]] = {}
        self.overrides: dict = {}   # what `load` applied on top of the file (for the log's metadata)
        if not self.generic:
            self._check_high_level()
        else:
            _check_duration(self.typed, file)
            for k, c in enumerate(self.typed.connections):
                t = line_timing(c.line or f"connection{k}", c.latency, c.loss, _seed(c.seed, self.typed), file,
                                f"connections[{k}].latency", f"connections[{k}].loss")
                longest = t.max_ns if t is not None else c.latency
                if longest >= self.typed.duration:
                    raise UserError(f"a latency of {longest / 1e9:g} s is not shorter than the run "
                                    f"({self.typed.duration / 1e9:g} s)", file=file, key=f"connections[{k}].latency")
        self.claims = self._check_claims() if self.generic else None
        _warn_bare_seconds(self.doc, self.typed.period, file)

    @classmethod
    def load(cls, path, overrides=None) -> "Scenario":
        """A scenario file with `--set` overrides, checked (UserError naming the file and the key)."""
        sc = cls(load_document(path, overrides), str(path))
        items = overrides.items() if isinstance(overrides, dict) else [split_override(o) for o in (overrides or [])]
        sc.overrides = {str(k): v for k, v in items}
        return sc

    # ---- the high-level form ---------------------------------------------------------
    def _check_high_level(self):
        s, n = self.typed, len(self._q_home())
        self.resolved["plant"] = self._plant_values(n)
        self.resolved["trajectory"] = self._trajectory_values(n)
        self.resolved["controller"] = self._controller_values(n)
        for role in ("plant", "trajectory", "controller"):
            per = getattr(s, role).period
            if per is not None and per % s.period:
                raise UserError(f"{per / 1e6:g} ms is not a multiple of the base period {s.period / 1e6:g} ms",
                                file=self.file, key=f"{role}.period")
        _check_duration(s, self.file)
        for key in ("sensor", "actuator"):
            timing = self.line(key)[1]  # (a timing model that cannot be: named at load)
            lat = timing.max_ns if timing is not None else getattr(s.latency, key)  # (compute time, clock included)
            if lat >= s.duration:
                raise UserError(f"a latency of {lat / 1e9:g} s is not shorter than the run ({s.duration / 1e9:g} s): "
                                "nothing would arrive (a bare number is in seconds; write e.g. '5ms')",
                                file=self.file, key=f"latency.{key}")

    def _plant_values(self, n: int) -> dict:
        """The plant's parameters: the scenario's, its model's belief, q0 at the robot's home, the
        sensor noise's seed the scenario's."""
        s = self.typed
        plant = PLANTS["rigid"]
        pvals = _block_values(plant, s.plant, {"backend", "model", "period"}, n, self, "plant")
        pvals.update(_belief(s.plant.model))
        pvals.setdefault("q0", np.asarray(self._q_home(), dtype=float))
        pvals.setdefault("noise_seed", s.seed)  # the scenario's seed drives the sensor noise
        return plant.resolve_params(n, pvals)

    def _trajectory_values(self, n: int) -> dict:
        """The trajectory's parameters, its start, goal and offset at the plant's q0 where not given."""
        s = self.typed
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
        return traj.resolve_params(n, tvals)

    def _controller_values(self, n: int) -> dict:
        """The law's parameters as it derives them (omega or the gains, not both) with its model's belief."""
        s = self.typed
        law = s.controller.law
        if law not in LAWS:
            raise UserError(f"unknown law {law!r}{did_you_mean(law, LAWS)}", file=self.file, key="controller.law")
        lcls = LAWS[law]
        cvals = _block_values(lcls, s.controller, {"law", "backend", "model", "period", "velocity", "velocity_filter",
                                                   "overrun"},
                              n, self, "controller")
        declared = {p.name for p in lcls.params}
        if "omega" in cvals and {"omega", "Kp"} <= declared:  # omega sets the PD(I) gains
            given = sorted({"Kp", "Kd", "Ki"} & declared & set(cvals))
            if given and np.any(np.asarray(cvals["omega"]) > 0):
                raise UserError(f"omega sets {', '.join(sorted({'Kp', 'Kd', 'Ki'} & declared))} for law {law!r}: "
                                f"give omega or {'/'.join(given)}, not both", file=self.file, key="controller.omega")
        cvals.update(_belief(s.controller.model))
        # instantiated once here so that gains a law derives (e.g. from omega) are what the log stores
        return lcls.create(self.spec, cvals).p

    # the reference inputs a law's claims read, and the outputs of the claiming unit the validator reads
    _REFERENCE = ("q_d", "dq_d", "ddq_d", "X_d", "dX_d", "ddX_d")
    _READ_OUTPUTS = ("chi_hat", "w", "e_tilde")

    def _check_claims(self) -> dict | None:
        """The claims a generic scenario's controller makes and where the validator reads them (None:
        none): the declared `claims:`, or a built-in law unit's own law. {controller, plant, declared
        (templates.resolve), sources (reference input -> unit.output feeding it), constants (reference
        input -> its value where nothing feeds it), torque, outputs (the claiming unit's outputs the
        validator reads)}."""
        from ..validation import templates

        s, file = self.typed, self.file
        units = {u.name: u for u in s.units}
        declared = dict(s.claims) or self._own_law_claims()
        if not declared:
            return None  # none, or several built-in laws: the scenario says which claims (claims:)
        if len(declared) > 1:
            raise UserError(f"the claims of one controller are judged per run, got {sorted(declared)}", file=file,
                            key="claims")
        ctrl, decl = next(iter(declared.items()))
        if ctrl not in units:
            raise UserError(f"unknown unit {ctrl!r}{did_you_mean(str(ctrl), units)}", file=file, key=f"claims.{ctrl}")
        if self.robot is None:
            raise UserError("claims are judged with the plant's true model: give `robot:` (a built-in robot or the "
                            "plant's URDF)", file=file, key="robot")
        plant = s.signals.plant
        if plant not in units:
            raise UserError(f"unknown unit {plant!r}{did_you_mean(plant, units)} (the robot's unit)", file=file,
                            key="signals.plant")
        resolved = templates.resolve(decl, _n_of(self.spec), file, f"claims.{ctrl}")
        sources, constants = self._reference_of(units, ctrl)
        self._check_signal_refs(units, ctrl, resolved)
        outputs = ()
        if isinstance(units[ctrl].fmu, BuiltinFmu) and "law" in resolved:
            outputs = tuple(p.name for p in LAWS[units[ctrl].fmu.name].outputs if p.name in self._READ_OUTPUTS)
        return {"controller": ctrl, "plant": plant, "declared": resolved, "sources": sources,
                "constants": constants, "torque": s.signals.torque or f"{ctrl}.tau", "outputs": list(outputs)}

    def _own_law_claims(self) -> dict:
        """The claims of the one built-in law unit, with its gains ({} for none or several, or
        without a robot; expand names an unknown law)."""
        own = [u for u in self.typed.units if isinstance(u.fmu, BuiltinFmu) and u.fmu.kind == "law"]
        if len(own) != 1 or self.robot is None or own[0].fmu.name not in LAWS:
            return {}
        u = own[0]
        params = {p.name for p in LAWS[u.fmu.name].params}
        return {u.name: {"template": u.fmu.name, **{k: v for k, v in u.values.items() if k in params}}}

    def _reference_of(self, units, ctrl: str) -> tuple[dict, dict]:
        """The claiming unit's reference inputs: the unit.output feeding each (signals.reference for
        q_d), else its constant value."""
        s = self.typed
        feeds = {c.dst: c.src for c in s.connections}
        sources, constants = {}, {}
        for var in self._REFERENCE:
            src = feeds.get(f"{ctrl}.{var}")
            if var == "q_d" and s.signals.reference is not None:
                src = s.signals.reference
            if src is not None:
                sources[var] = src
            elif var in units[ctrl].values:
                constants[var] = units[ctrl].values[var]
        return sources, constants

    def _check_signal_refs(self, units, ctrl: str, resolved: dict) -> None:
        """signals.reference, signals.torque and a passive block's input and output name unit.output."""
        s = self.typed
        for key, src in [("signals.reference", s.signals.reference), ("signals.torque", s.signals.torque),
                         *((f"claims.{ctrl}.{k}", v) for k, v in resolved.get("passive", {}).items() if k != "beta")]:
            if src is not None and (not isinstance(src, str) or src.count(".") != 1 or src.split(".")[0] not in units):
                raise UserError(f"expected unit.output of one of the units ({', '.join(units)}), got {str(src)[:60]!r}",
                                file=self.file, key=key)

    def _claims_reads(self) -> list[str]:
        """The unit outputs the validator reads for the declared claims (recorded with the run): the
        reference's, the commanded torque, the claiming law's own (chi_hat, w, e~), the built-in
        plant's applied torque, a passive block's input and output."""
        c = self.claims
        if not c:
            return []
        reads = list(c["sources"].values()) + [c["torque"]] + [f"{c['controller']}.{o}" for o in c["outputs"]]
        plant = next(u for u in self.typed.units if u.name == c["plant"])
        if isinstance(plant.fmu, BuiltinFmu) and plant.fmu.kind == "plant":
            reads.append(f"{c['plant']}.tau_applied")
        passive = c["declared"].get("passive")
        if passive:
            reads += [passive["input"], passive["output"]]
        return reads

    def plant_values(self) -> dict:
        """The generic form's plant unit's values that are the built-in plant's parameters (its friction,
        payload, substep...): what the validator takes the plant's true model with."""
        c = self.claims
        plant = next((u for u in self.typed.units if c and u.name == c["plant"]), None)
        if plant is None or not (isinstance(plant.fmu, BuiltinFmu) and plant.fmu.kind == "plant"):
            return {}
        declared = {p.name for p in PLANTS["rigid"].params}
        return {k: v for k, v in plant.values.items() if k in declared}

    def _q_home(self):
        return self.spec.get("q_home") or [0.0] * _n_of(self.spec)

    def named_configuration(self, name: str, key: str):
        """A joint configuration of the robot by name (UserError naming `key` when unknown)."""
        confs = dict(self.spec.get("configurations") or {})
        if self.spec.get("q_home") is not None:
            confs.setdefault("home", self.spec["q_home"])
        if name not in confs:
            raise UserError(f"unknown configuration {name!r}{did_you_mean(name, confs)}", file=self.file, key=key)
        return confs[name]

    @property
    def law(self) -> str | None:
        """The controller's law (None for a generic scenario)."""
        return None if self.generic else self.typed.controller.law

    def _start_ns(self, units) -> int:
        """t0 of a generic system: `start`, else the start time its FMUs declare when they agree
        (a notice when they do not: then 0)."""
        s = self.typed
        if s.start is not None:
            return s.start
        from ..cosim.fmi import read_description

        declared = {}
        for u in units:
            if not isinstance(u.fmu, BlockSource):
                t = read_description(u.fmu).start_time
                if t is not None:
                    declared[u.name] = t
        if len(set(declared.values())) > 1 or any(t < 0 for t in declared.values()):
            said = ", ".join(f"{n} {t:.9g} s" for n, t in declared.items())
            sys.stderr.write(printable(f"notice: {self.file}: the FMUs declare start times the run cannot share ({said}): it "
                                       "starts at 0 s (set start: to choose)") + "\n")
            return 0
        return round(next(iter(declared.values()), 0.0) * 1e9)

    def to_system(self, cache_dir: Path) -> System:
        """The generic System, FMUs built (or taken from the cache) by content hash."""
        try:
            return build_fmus(self.expand(), cache_dir)
        except UserError as exc:  # name the scenario file (`backend: native` that cannot be)
            raise exc.in_file(self.file) from None

    def expand(self) -> System:
        """The generic System this scenario describes: built-in units as BlockSources (what to
        build, not built yet), the wiring of the high-level form, what to record."""
        return self._generic_system() if self.generic else self._high_level_system()

    def _generic_system(self) -> System:
        """The generic form's units (built-in or FMU files), connections and records as written,
        with what its claims read recorded too."""
        s = self.typed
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
        conns = []
        for k, c in enumerate(s.connections):
            t = line_timing(c.line or f"connection{k}", c.latency, c.loss, _seed(c.seed, s), self.file,
                            f"connections[{k}].latency", f"connections[{k}].loss")
            conns.append(Connection(c.src, c.dst, t.min_ns if t is not None else c.latency, c.initial, t))
        conns = tuple(conns)
        record = list(s.record)
        record += [r for r in dict.fromkeys(self._claims_reads()) if r not in record]
        return System(s.period, s.duration, tuple(units), conns, tuple(record), coupling=s.coupling,
                      initialization=s.initialization, start_ns=self._start_ns(units))

    def _measurements(self, units: tuple) -> tuple[tuple, list[Connection]]:
        """The controller's q and dq from the plant (measured where its sensors are not ideal),
        through the sensor latency; dq differentiated from q by a filter unit when the
        controller asks; ddq where the law reads it (Craig's). (units, connections)."""
        s, spec = self.typed, self.spec
        sensor = self.line_connection("sensor")
        pp = self.resolved["plant"]  # ideal sensors: the measured outputs equal q, dq (not recorded twice)
        q_out = "q_m" if (pp["encoder_resolution"] > 0).any() else "q"
        dq_out = "dq_m" if (pp["velocity_noise"] > 0).any() else "dq"
        conns = [sensor(f"plant.{q_out}", "controller.q")]
        if s.controller.velocity == "differentiated":
            fp = {"T_f": np.array(s.controller.velocity_filter * 1e-9)}  # the controller's backend and period
            units = units + (Unit("differentiator", BlockSource(FILTERS["differentiator"], spec, fp,
                                                                self.backend(s.controller)),
                                  fmu_values(fp), s.controller.period, "filter"),)
            conns += [sensor(f"plant.{q_out}", "differentiator.q"),
                      Connection("differentiator.dq", "controller.dq", 0, "start")]
        else:
            conns.append(sensor(f"plant.{dq_out}", "controller.dq"))
        if "ddq" in {p.name for p in LAWS[s.controller.law].inputs}:  # measured accelerations: the plant's
            conns.append(sensor("plant.ddq", "controller.ddq"))
        return units, conns

    def _controller_clock(self):
        """The controller's drifting clock (None without one): it reads the newest measurement at its
        own instants, so the sensor's latency must be whole periods without losses (UserError otherwise)."""
        s = self.typed
        if s.clocks.controller is None:
            return None
        lat = s.latency
        if isinstance(lat.sensor, Delay) or lat.sensor % s.period or lat.loss.sensor != 0:
            raise UserError("a drifting controller clock needs a sensor latency of whole periods without losses (the "
                            "controller reads the newest measurement at its own instants)", file=self.file,
                            key="clocks.controller")
        clock = Clock(float(s.clocks.controller.drift_ppm), int(s.controller.period or s.period), 0)
        if clock.problem():
            raise UserError(clock.problem(), file=self.file, key="clocks.controller.drift_ppm")
        return clock

    def line(self, line: str):
        """(its shortest delay [ns], its Timing: None for a fixed latency without losses) of the
        high-level loop's `line` (sensor, actuator)."""
        lat = self.typed.latency
        value = getattr(lat, line)
        compute = compute_time(self.typed.controller.overrun, self.file) if line == "actuator" else None
        clock = self._controller_clock() if line == "actuator" else None
        timing = line_timing(line, value, getattr(lat.loss, line), _seed(lat.seed, self.typed), self.file,
                             f"latency.{line}", f"latency.loss.{line}", compute, clock)
        return (timing.min_ns if timing is not None else value), timing

    def line_connection(self, line: str):
        """src, dst -> the Connection of the high-level loop's `line`: its latency, initial value and
        timing (one message: the line's connections share its draws)."""
        shortest, timing = self.line(line)
        return lambda src, dst: Connection(src, dst, shortest, self.typed.latency.initial, timing)

    def _high_level_system(self) -> System:
        """Plant, trajectory and controller (and a differentiator) wired as the chapter's loop:
        the measurements through the sensor latency, the reference at once, the torque through
        the actuator latency; q, dq, the applied torque and the law's outputs recorded."""
        s = self.typed
        law = s.controller.law
        lcls = LAWS[law]
        units, conns = self._measurements((
            self._block_unit("plant", PLANTS["rigid"], s.plant),
            self._block_unit("trajectory", TRAJECTORIES[s.trajectory.kind], s.trajectory),
            self._block_unit("controller", lcls, s.controller),
        ))
        ins = {p.name for p in lcls.inputs}
        traj_outs = {p.name for p in TRAJECTORIES[s.trajectory.kind].outputs}
        missing = (ins - {"q", "dq", "ddq"}) - traj_outs
        if missing:
            raise UserError(f"law {law!r} needs {sorted(missing)} but trajectory {s.trajectory.kind!r} gives "
                            f"{sorted(traj_outs)}", file=self.file, key="trajectory.kind")
        conns += [Connection(f"trajectory.{v}", f"controller.{v}", 0, "start") for v in sorted(ins & traj_outs)]
        conns.append(self.line_connection("actuator")("controller.tau", "plant.tau"))
        record = ["plant.q", "plant.dq", "plant.tau_applied"]  # E and U: `record: [plant.E, plant.U]`
        if "X_d" in traj_outs:
            record += ["trajectory.X_d"]
        record += [f"controller.{p.name}" for p in lcls.outputs if p.name != "tau"]
        record += [r for r in s.record if r not in record]
        return System(s.period, s.duration, units, tuple(conns), tuple(record), coupling=s.coupling,
                      initialization=s.initialization)

    def fmu_files(self) -> dict[str, tuple[int, Path]]:
        """The FMU files a generic scenario names (not the built-in units): unit -> (index, path),
        a relative path from the scenario's folder, else from the working folder (`_beside`)."""
        out = {}
        for k, u in enumerate(self.typed.units if self.generic else ()):
            if isinstance(u.fmu, BuiltinFmu):
                continue
            path = Path(_beside(self.file, str(u.fmu)))
            if not path.is_file():
                raise UserError(f"FMU file not found: {u.fmu}", file=self.file, key=f"units[{k}].fmu")
            out[u.name] = (k, path)
        return out

    def backend(self, section) -> str:
        """A section's backend: its own `backend`, else the scenario's."""
        return section.backend if "backend" in section.model_fields_set else self.typed.backend

    def _block_unit(self, role: str, cls, section) -> Unit:
        """The plant, trajectory or law as a unit to build: its Block, its resolved parameters
        and the backend asked for (fmus/build.py builds it)."""
        p = self.resolved[role]
        return Unit(role, BlockSource(cls, self.spec, p, self.backend(section)), fmu_values(p), section.period, role)

    def resolved_parameters(self) -> dict:
        """Every block parameter with its value, defaults included (what the log stores); in the generic
        form with claims, the plant unit's parameters and the claims' gains."""
        if self.generic and self.claims:
            gains = self.claims["declared"].get("gains", {})
            return {"plant": {k: np.asarray(v, float).tolist() for k, v in self.plant_values().items()},
                    "controller": gains}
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


BARE_PERIODS = 100  # a bare number of seconds above this many periods is probably meant in milliseconds
_WARNED: set = set()  # (file, key): once per process (a batch loads its base for every run)


def _seed(given: int | None, typed) -> int:
    """A line's seed: its own, else the run's."""
    return int(typed.seed) if given is None else int(given)


def _warn_bare_seconds(node, period_ns: int, file: str, key: str = "") -> None:
    """A warning on stderr for a latency, period or filter time written as a bare number of
    seconds that is more than BARE_PERIODS periods ("latency.actuator: 3" is 3 s): the run's length
    (`duration`) is long by nature, not warned."""
    if isinstance(node, dict):
        for k, v in node.items():
            _warn_bare_seconds(v, period_ns, file, f"{key}.{k}" if key else str(k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _warn_bare_seconds(v, period_ns, file, f"{key}[{i}]")
    elif (isinstance(node, (int, float)) and not isinstance(node, bool) and period_ns and key != "duration"
          and is_duration_key(key) and node * 1e9 > BARE_PERIODS * period_ns and (file, key) not in _WARNED):
        _WARNED.add((file, key))
        sys.stderr.write(printable(f"warning: {file}: {key}: {node:g} = {node:g} s = {node * 1e9 / period_ns:.0f} "
                                   f"periods; write {node:g}ms for milliseconds") + "\n")


def _beside(file: str | None, name: str) -> str:
    """A relative path a scenario names, from the scenario's folder (as written next to it); where
    it is not there, from the working folder (as it was given)."""
    if name in BUILTIN_ROBOTS or not file or Path(name).is_absolute():
        return name
    there = Path(file).parent / name
    return str(there) if there.is_file() or not Path(name).is_file() else name


def _robot(name: str, file: str) -> dict:
    try:
        return robot_spec(_beside(file, name))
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
