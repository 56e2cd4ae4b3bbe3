"""The scenario schema: the two forms of a document as typed pydantic models (one base for the
keys they share), and durations ("1ms", "0.5 s", "250us", "10 ns" or seconds -> integer ns).

- high level: `robot`, `period`, `duration`, `plant`, `trajectory`, `controller`, `latency`
  (`sensor`, `actuator`), expanded into plant, trajectory and controller units and their
  connections;
- generic: `units` (each an FMU path, or a built-in block, with values) and `connections`,
  for bringing one's own FMUs.
"""
from __future__ import annotations

import math
import re
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, Tag

from ..errors import excerpt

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


def is_duration_key(key: str) -> bool:
    """Whether a scenario key is a duration (latency, period, duration, velocity_filter; not
    latency.initial, a value)."""
    parts = key.split(".")
    if parts[-1] in ("initial", "seed", "dist", "file", "line") or "loss" in parts:
        return False
    return key.split(".")[0] in ("latency", "period", "duration") or key.endswith(".period") \
        or key.endswith(".latency") or key.endswith("velocity_filter")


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
    """A point mass at the tool."""
    mass: float = Field(0.0, ge=0, description="a point mass at the tool [kg]")
    com: list[float] = Field([0.0, 0.0, 0.0], min_length=3, max_length=3,
                             description="its position in the end-effector frame [m]")


class ModelBelief(_Strict):
    """The robot as a unit believes it (controller) or is (plant)."""
    payload: Payload = Field(Payload(), description="a payload the unit's model carries")
    param_error: float = Field(0.0, gt=-1, description="relative error on every body's inertial parameters")
    param_error_seed: int = Field(-1, ge=-1, lt=2 ** 31, description="-1: all bodies scaled by 1 + param_error; "
                                  "else the seed of one uniform draw per body (an FMI Integer)")


Probability = Annotated[float, Field(ge=0.0, le=1.0)]


class Delay(_Strict):
    """A delay drawn for each sample sent (the master's resolution: 1 ns)."""
    dist: Literal["uniform", "normal", "trace"] = Field(description="uniform on [low, high]; normal (mean, std) "
                                                        "clipped to [low, high]; trace: the delays given, in order "
                                                        "and again from the first")
    low: NonNegDuration = Field(0, description="the shortest delay")
    high: NonNegDuration | None = Field(None, description="the longest delay (uniform, normal)")
    mean: NonNegDuration | None = Field(None, description="normal: its mean")
    std: NonNegDuration = Field(0, description="normal: its standard deviation")
    trace: list[NonNegDuration] | None = Field(None, description="trace: the delays, one per sample")
    file: str | None = Field(None, description="trace: a text file of delays, one per line (a duration as in a "
                             "scenario; # starts a comment), from the scenario's folder")


class Overrun(Delay):
    """The controller's compute time per period: its torque leaves that long after the instant it
    read its inputs at (added to the actuator's delay), an overrun past the deadline late or skipped."""
    deadline: NonNegDuration = Field(0, description="the period's deadline (0: none): a compute time beyond it is "
                                     "an overrun")
    policy: Literal["late", "skip"] = Field("late", description="late: the torque leaves when computed; skip: an "
                                            "overrun's torque is never sent (the plant keeps the last)")


class Loss(_Strict):
    """Which samples of a line never arrive (the receiver keeps the last one)."""
    model: Literal["bernoulli", "gilbert"] = Field("bernoulli", description="bernoulli: each sample lost with "
                                                   "probability p; gilbert: bursts, good -> bad with p, bad -> good "
                                                   "with r, lost in the bad state")
    p: Probability = Field(description="bernoulli: the probability that a sample is lost; gilbert: of a burst starting")
    r: Probability | None = Field(None, description="gilbert: the probability of leaving a burst")


def _kind(v: Any) -> str:
    """A latency or loss written as a mapping (a model) or as a value: the one the input is checked as."""
    return "model" if isinstance(v, (dict, BaseModel)) else "value"


LatencyValue = Annotated[Annotated[Delay, Tag("model")] | Annotated[NonNegDuration, Tag("value")],
                         Discriminator(_kind)]
LossValue = Annotated[Annotated[Loss, Tag("model")] | Annotated[Probability, Tag("value")], Discriminator(_kind)]


class LineLosses(_Strict):
    """The losses of the high-level loop's two lines."""
    sensor: LossValue = Field(0.0, description="plant -> controller (q, dq, ddq: one message)")
    actuator: LossValue = Field(0.0, description="controller -> plant (tau)")


class Latency(_Strict):
    """The latencies of the high-level loop's connections: a fixed delay, or one drawn per sample."""
    sensor: LatencyValue = Field(0, description="plant -> controller (q, dq, ddq): a value sampled at t "
                                 "arrives at t + sensor")
    actuator: LatencyValue = Field(0, description="controller -> plant (tau)")
    initial: Initial = Field("start", description="what a receiver holds before the first value arrives: its "
                             "start value, the first value sent (first), or a number")
    loss: LineLosses = Field(LineLosses(), description="the probability that a sample is lost, per line")
    seed: int | None = Field(None, description="the seed of the lines' delays and losses (each line its own "
                             "stream; default: the run's seed)")


class Section(BaseModel):
    """A block section: its own keys plus the block's declared parameters (checked later)."""
    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)


BACKEND = ("auto (default): the C++ twin over pinocchio where there is one and it builds here, else the Python "
           "unit with a notice that says why; native: the C++ twin or an error; native-fmi3: the C++ twin as an FMI "
           "3.0 FMU (vectors as arrays; the same values); python: the Block in Python (pythonfmu)")
Backend = Literal["auto", "native", "native-fmi3", "python"]
PERIOD = "the unit's own step, a multiple of the base period (default: the base period)"


class PlantSection(Section):
    """The plant's keys, then any parameter of the plant Block (Laws and blocks reference)."""
    backend: Backend = Field("auto", description=BACKEND)
    model: ModelBelief = Field(ModelBelief(), description="the true robot: the robot file plus a payload or an "
                               "error")
    period: PosDuration | None = Field(None, description=PERIOD)


class TrajectorySection(Section):
    """The trajectory's kind, then any parameter of that trajectory Block."""
    kind: str = Field("constant", description="constant, quintic, sines or task_quintic (mocosim list)")
    backend: Backend = Field("auto", description=BACKEND)
    period: PosDuration | None = Field(None, description=PERIOD)


class ControllerSection(Section):
    """The law, then any parameter of that law's Block (gains, switches)."""
    law: str = Field(description="the control law (mocosim list; Laws and blocks reference)")
    backend: Backend = Field("auto", description=BACKEND)
    model: ModelBelief = Field(ModelBelief(), description="the robot as the law believes it (the plant's robot "
                               "file plus this payload or error)")
    period: PosDuration | None = Field(None, description=PERIOD)
    velocity: Literal["measured", "differentiated"] = Field("measured", description="dq from the plant, or "
                                                            "differentiated from q by a filter unit")
    velocity_filter: NonNegDuration = Field(0, description="T_f of the differentiator (0: a backward difference)")
    overrun: Overrun | None = Field(None, description="its compute time per period, drawn per sample (seeded by "
                                    "latency.seed), a deadline and what an overrun does")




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
    guards: dict[str, float] = Field({}, description="unit.output -> bound on |value| (of an output: an input or "
                                     "a parameter is refused): the run ends early when one is passed")
    wall_limit: PosDuration | None = Field(None, description="end the run early after this much wall-clock time")
    coupling: Literal["gauss-seidel", "jacobi"] = Field("gauss-seidel", description="gauss-seidel: outputs in "
                                                        "dependency order within an instant; jacobi: all outputs "
                                                        "before any input")
    initialization: Literal["start-values", "exchange"] = Field(
        "start-values", description="start-values: at t0 every input holds its start value until the first "
        "exchange; exchange: values are exchanged in Initialization Mode first, as libcosim does (docs: Interop)")
    tf_rate: float = Field(100.0, ge=1e-3, le=1e9,
                           description="/tf at most this often [Hz] (every step if the period allows)")
    log_compression: Literal["zstd", "none"] = Field("zstd", description="MCAP chunk compression (none: 5 times "
                                                     "larger, not faster)")


class ClockDrift(_Strict):
    """A unit's clock against the plant's."""
    drift_ppm: float = Field(description="parts per million its clock runs fast (> 0) or slow (< 0): it acts at its "
                             "own instants j H / (1 + drift)")


class Clocks(_Strict):
    """The units' clocks (the plant's is the reference)."""
    controller: ClockDrift | None = Field(None, description="the controller's: its torque leaves at its own instants")


class HighLevel(_Run):
    """A scenario of one robot: the plant, a trajectory and a law, with latency and checks."""
    robot: str = Field(description="a built-in robot (mocosim list) or a robot YAML file next to the "
                                   "scenario")
    backend: Backend = Field("auto", description="every unit's, unless its section says "
                                                 "otherwise. " + BACKEND)
    plant: PlantSection = Field(PlantSection(), description="the robot as it is")
    trajectory: TrajectorySection = Field(TrajectorySection(), description="the reference")
    controller: ControllerSection = Field(description="the law")
    latency: Latency = Field(Latency(), description="the delays of the loop's two connections")
    clocks: Clocks = Field(Clocks(), description="clocks that drift against the plant's")
    record: list[str] = Field([], description="more unit outputs to record, as unit.output (the joint states, "
                                              "reference, torque and errors always are)")


class BuiltinFmu(_Strict):
    """A built-in block as a generic unit's FMU."""
    kind: Literal["plant", "trajectory", "law"] = Field(description="which kind of block")
    name: str = Field(description="the block's name (mocosim list)")
    robot: str = Field(description="the robot it is built for")


class GenericUnit(_Strict):
    """A unit of the generic form: a name, an FMU (a file or a built-in block), values, a period."""
    # an identifier: it names the unit in connections (unit.variable) and its files on export
    name: str = Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]{0,63}$", description="an identifier: it names the unit in "
                      "connections (unit.variable) and its files on export")
    fmu: str | BuiltinFmu = Field(description="an FMU file (next to the scenario), or a built-in block")
    period: PosDuration | None = Field(None, description=PERIOD)
    values: dict[str, Any] = Field({}, description="parameters and input start values by FMI name (a vector name "
                                   "sets every element; a scalar broadcasts)")


class GenericConnection(BaseModel):
    """A connection of the generic form: from, to, latency, initial value."""
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False)
    src: str = Field(alias="from", description="unit.output (a vector name connects element by element)")
    dst: str = Field(alias="to", description="unit.input")
    latency: LatencyValue = Field(0, description="a value sampled at t arrives at t + latency (fixed, or drawn "
                                  "per sample)")
    initial: Initial = Field("start", description="what the receiver holds before the first value arrives")
    loss: LossValue = Field(0.0, description="the probability that a sample is lost")
    line: str | None = Field(None, pattern=r"^[A-Za-z][A-Za-z0-9_]{0,63}$", description="the line (one message) "
                             "it belongs to: connections of one line share its delays and losses (default: its own)")
    seed: int | None = Field(None, description="the seed of its delays and losses (default: the run's seed)")


class Signals(_Strict):
    """Where the validator finds the loop in a generic system (validated against its units at load)."""
    plant: str = Field("plant", description="the unit that is the robot: outputs q and dq (and tau_applied, the "
                       "torque it applied, where it has one)")
    reference: str | None = Field(None, description="unit.output of q_d; default: what feeds the claiming "
                                  "controller's q_d, or its q_d value (dq_d and ddq_d: what feeds them, their "
                                  "values, or 0)")
    torque: str | None = Field(None, description="unit.output of the commanded torque; default: the claiming "
                               "controller's tau")


class Generic(_Run):
    """A system of any FMUs (ours or others') and their connections."""
    robot: str | None = Field(None, description="the robot (a built-in name or a URDF file): the 3D view, and "
                              "the plant's true model the claims are judged with")
    start: NonNegDuration | None = Field(None, description="the run's start time t0; default: the start time its "
                                         "FMUs declare (DefaultExperiment startTime) when they agree, else 0")
    units: list[GenericUnit] = Field(description="the FMU instances")
    connections: list[GenericConnection] = Field([], description="output -> input, with a latency")
    record: list[str] = Field([], description="unit.output to record")
    claims: dict[str, Any] = Field({}, description="controller unit -> the claims it makes: {template: <a law's "
                                   "name>, <its parameters>}, {template: passive, input: unit.output, output: "
                                   "unit.output, beta: 0} or {lyapunov: <an installed mocosim.lyapunov entry "
                                   "point>, <its gains>}; a built-in law unit claims its own law's by default "
                                   "(Validate your own controller)")
    signals: Signals = Field(Signals(), description="where the validator reads the plant, the reference and the "
                             "commanded torque")


# ---- loading ---------------------------------------------------------------------------
