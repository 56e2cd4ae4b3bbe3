"""One run: scenario -> System -> Master with the MCAP recorder -> log file."""
from __future__ import annotations

import datetime
import functools
import hashlib
import importlib.metadata
import json
import platform
import re
from pathlib import Path

from . import safe_yaml
from .log import log_contract as LC
from .errors import UserError
from .cosim.master import Master, RunResult
from .log.recorder import ChannelSpec, McapRecorder
from .scenario.expand import Scenario
from .cosim.system import default_cache_dir

# a run whose joints spin faster than this has diverged: end it with a reason (scenario `guards:`)
DEFAULT_GUARDS = {"plant.q": 100.0, "plant.dq": 1000.0}  # [rad], [rad/s]

PACKAGES = ("mocosim", "numpy", "pin", "fmpy", "pythonfmu", "mcap", "rerun-sdk", "pydantic", "pyyaml")


@functools.lru_cache(maxsize=1)
def _versions() -> tuple:
    out = {"python": platform.python_version()}
    for p in PACKAGES:
        try:
            out[p] = importlib.metadata.version(p)
        except importlib.metadata.PackageNotFoundError:
            out[p] = "not installed"
    return tuple(out.items())


def versions() -> dict[str, str]:
    """The versions of Python and of the packages a run depends on (read once per process)."""
    return dict(_versions())


def safe_name(text: str) -> str:
    """A file-system safe name: letters, digits, '-', '_', '.', '=' (no path separators)."""
    out = re.sub(r"[^A-Za-z0-9_.=-]+", "_", str(text)).strip("._")
    return out[:120] or "run"


def channel_plan(sc: Scenario) -> tuple[list[ChannelSpec], tuple[str, str] | None]:
    """The JointState topics of the high-level form; generic scenarios get arrays (+ a plant
    /joint_states when a unit named 'plant' has q and dq)."""
    if sc.generic:
        roles = {u.name for u in sc.typed.units}
        c = sc.claims
        plant = c["plant"] if c else "plant"
        if plant not in roles:
            return [], None
        chans = [ChannelSpec(LC.JOINT_STATES, "joint_state", [(plant, "q"), (plant, "dq"), (plant, "tau_applied")])]
        if c:  # the loop the claims are about, on the channels the validator and the viewer read
            def part(ref):
                return tuple(ref.split(".")) if ref else None
            src = c["sources"]
            if "q_d" in src:
                chans.append(ChannelSpec(LC.REFERENCE, "joint_state", [part(src["q_d"]), part(src.get("dq_d")), None]))
            chans.append(ChannelSpec(LC.CONTROLLER_TAU, "joint_state", [None, None, part(c["torque"])]))
            chans += [ChannelSpec(LC.unit_topic("trajectory", v), "array", [part(src[v])])
                      for v in ("ddq_d", "X_d", "dX_d", "ddX_d") if v in src]
            chans += [ChannelSpec(LC.unit_topic("controller", o), "array", [(c["controller"], o)]) for o in c["outputs"]]
            passive = c["declared"].get("passive")
            if passive:
                chans += [ChannelSpec(LC.PASSIVE_INPUT, "array", [part(passive["input"])]),
                          ChannelSpec(LC.PASSIVE_OUTPUT, "array", [part(passive["output"])])]
        return chans, (plant, "q")
    return [
        ChannelSpec(LC.JOINT_STATES, "joint_state", [("plant", "q"), ("plant", "dq"), ("plant", "tau_applied")]),
        ChannelSpec(LC.REFERENCE, "joint_state", [("trajectory", "q_d"), ("trajectory", "dq_d"), None]),
        ChannelSpec(LC.CONTROLLER_TAU, "joint_state", [None, None, ("controller", "tau")]),
        ChannelSpec(LC.CONTROLLER_ERROR, "joint_state", [("controller", "e"), ("controller", "de"), None]),
    ], ("plant", "q")


def controller_period(sc: Scenario) -> int | str:
    """The claiming controller's period [ns] (it holds its torque that long), '' where none claims."""
    s = sc.typed
    if not sc.generic:
        return s.controller.period or s.period
    if not sc.claims:
        return ""
    unit = next(u for u in s.units if u.name == sc.claims["controller"])
    return unit.period or s.period


def belief_spec(sc: Scenario, role: str) -> dict:
    """The robot spec a unit runs with, perturbations included (for the log)."""
    spec = dict(sc.spec)
    p = sc.resolved.get(role, {})
    spec["perturbation"] = {k: p[k].tolist() for k in ("payload_mass", "payload_com", "param_error",
                                                        "param_error_seed") if k in p}
    return spec


def default_log_path(sc: Scenario, out_dir: Path) -> Path:
    """out_dir/<scenario name>-<local time to the microsecond>.mcap."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    return Path(out_dir) / f"{safe_name(sc.name)}-{stamp}.mcap"


def _timing_models(system) -> dict:
    """Each timed line's model (its trace's delays are in the scenario), by line name."""
    out = {}
    for c in system.connections:
        if c.timing is not None:
            m = c.timing
            out[m.line] = {"dist": m.dist, "min_ns": m.min_ns, "max_ns": m.max_ns, "loss": m.loss_model,
                           "p": m.loss_p, "r": m.loss_r, "seed": m.seed}
            if m.clock is not None:
                out[m.line]["clock_ppm"] = m.clock.drift_ppm
            if m.compute is not None:
                out[m.line].update(compute_max_ns=m.compute.max_ns, deadline_ns=m.compute.deadline_ns,
                                   policy=m.compute.policy)
    return out


def _run_metadata(sc: Scenario, system, master: Master, resume: dict | None, doc_text: str) -> dict[str, dict[str, str]]:
    """The log's metadata records: the run (scenario, law, robot, timing, overrides), the versions,
    each unit's FMU by SHA-256 and its backend (doc_text: the scenario as written to the log)."""
    s = sc.typed
    metadata = {
        LC.RUN_INFO: {"format": LC.FORMAT, "scenario_name": sc.name, "law": sc.law or "", "robot": sc.robot or "",
                    "seed": str(s.seed), "period_ns": str(system.period_ns),
                    "duration_ns": str(system.duration_ns), "form": "generic" if sc.generic else "high-level",
                    "scenario_sha256": hashlib.sha256(doc_text.encode()).hexdigest(),
                    "scenario_file": str(Path(sc.file).resolve()),
                    "resumed_from_ns": str(resume["t_ns"]) if resume else "",
                    "overrides": json.dumps(getattr(sc, "overrides", {}) or {}, default=str),
                    "latency_actuator_ns": "" if sc.generic else str(sc.line("actuator")[0]),
                    "latency_sensor_ns": "" if sc.generic else str(sc.line("sensor")[0]),
                    "controller_period_ns": str(controller_period(sc)),
                    "timing": json.dumps(_timing_models(system))},
        LC.VERSIONS: versions(),
        LC.FMUS: {u.name: d.sha256 for u, d in zip(system.units, master.descs)},
        LC.BACKENDS: {u.name: LC.backend_of(d.model_identifier, d.fmi_version)
                      for u, d in zip(system.units, master.descs)},
    }
    if sc.generic and sc.claims:
        metadata[LC.RUN_INFO]["law"] = sc.claims["declared"].get("law", "")
    return metadata


def _attachments(sc: Scenario, doc_text: str) -> list[tuple[str, str, bytes]]:
    """The log's attachments: the scenario (doc_text), its resolved parameters, the robot's URDF and
    each role's believed model; for a generic scenario's declared claims, the plant's true model and
    the claims (what the validator judges them with)."""
    attachments = [(LC.SCENARIO, "application/yaml", doc_text.encode()),
                   (LC.PARAMETERS, "application/json",
                    json.dumps(sc.resolved_parameters()).encode())]
    if sc.spec is not None:
        attachments.append((LC.URDF, "application/xml", sc.spec["urdf"].encode()))
        for role in ("plant", "controller"):
            if role in sc.resolved:
                attachments.append((LC.model_attachment(role), "application/json",
                                    json.dumps(belief_spec(sc, role)).encode()))
    if sc.generic and sc.claims:
        plant_p = sc.plant_values()
        spec = dict(sc.spec)
        spec["perturbation"] = {k: plant_p[k] for k in ("payload_mass", "payload_com", "param_error",
                                                        "param_error_seed") if k in plant_p}
        attachments.append((LC.model_attachment("plant"), "application/json", json.dumps(spec).encode()))
        attachments.append((LC.CLAIMS, "application/json", json.dumps(sc.claims, default=str).encode()))
    return attachments


@functools.lru_cache(maxsize=16)
def _joint_names(urdf: str, locked: tuple[str, ...]) -> tuple[str, ...]:
    """The model's joint names (a sweep's runs ask for the same robot's: built once per process)."""
    from mocosim.controllers.model import RobotModel

    return tuple(RobotModel({"urdf": urdf, "locked_joints": list(locked)}).joint_names)


def run_scenario(sc: Scenario, out_dir: Path | str = "logs", log_path: Path | None = None,
                 cache_dir: Path | None = None, checkpoint_every_ns: int | None = None,
                 resume: dict | None = None, observers: tuple = ()) -> tuple[Path, RunResult]:
    """Run a checked scenario and record it. Returns the log path and the run's result.
    With `checkpoint_every_ns`, the state of every unit is saved next to the log
    (`<log>.ckpt.json`) at that interval; `resume` (a loaded checkpoint) continues a run from
    its checkpoint into a new log that starts there. `observers` see the run too (Master.run)."""
    cache_dir = Path(cache_dir or default_cache_dir())
    system = sc.to_system(cache_dir)
    s = sc.typed
    guards = dict(s.guards)
    if not sc.generic and not guards:
        guards = dict(DEFAULT_GUARDS)
    log_path = Path(log_path) if log_path else default_log_path(sc, Path(out_dir))
    doc_text = safe_yaml.dump(sc.doc)
    try:
        master = Master(system, cache_dir, wall_limit_s=(s.wall_limit / 1e9 if s.wall_limit else None),
                        guards=guards, checkpoint_every_ns=checkpoint_every_ns,
                        checkpoint_path=log_path.with_suffix(".ckpt.json") if checkpoint_every_ns else None,
                        resume=resume, run_id={"scenario_sha256": hashlib.sha256(doc_text.encode()).hexdigest()})
    except UserError as exc:  # name the scenario file in the master's messages
        raise exc.in_file(sc.file) from None
    metadata = _run_metadata(sc, system, master, resume, doc_text)
    attachments = _attachments(sc, doc_text)
    channels, tf_source = channel_plan(sc)
    joint_names = list(_joint_names(sc.spec["urdf"], tuple(sc.spec.get("locked_joints") or ()))) \
        if sc.spec is not None else None
    tf_every = max(1, round(1e9 / s.tf_rate / system.period_ns))  # /tf at most tf_rate [Hz]
    rec = McapRecorder(log_path, channels=channels, joint_names=joint_names,
                       urdf=sc.spec["urdf"] if sc.spec else None, tf_source=tf_source if joint_names else None,
                       tf_every=tf_every, metadata=metadata, attachments=attachments,
                       compression=s.log_compression)
    result = master.run([rec, *observers])
    if result.traceback:  # a bug in mocosim: where it failed, beside the log, for the report
        from .outputs import write_new

        trace = log_path.with_name(log_path.name + ".traceback.txt")
        write_new(trace, result.traceback)
        result.reason += f" (a bug in mocosim; the traceback: {trace})"
    return log_path, result
