"""The co-simulation master: fixed base period, per-unit periods, latencies, feedthrough order.

Time is an integer count of nanoseconds, t_k = t_0 + k h (never accumulated).

At each communication instant t_k:
 1. Output evaluation in dependency order. Every needed output y of unit U depends (per its
    modelDescription) on some inputs of U; an input fed by a zero-latency connection makes y
    depend on the source output. Outputs are evaluated in a topological order of that graph,
    so latency 0 is zero-order-hold digital control: the torque computed from q(t_k) acts over
    [t_k, t_k + h]. A cycle is an algebraic loop: an error that names it.
 2. Before a unit's outputs are read, the inputs they depend on are set to the latest value
    that has *arrived* by t_k. A value sampled at t_s on a connection of latency L arrives at
    t_s + L (whole periods act as a delay line; nothing is rounded).
 3. Each unit whose period divides t_k - t_0 steps over [t_k, t_k + h_U]. Values sent at or
    before t_k that arrive strictly inside the step split it at their arrival instants (the
    unit must accept variable step sizes); values sent later are taken at the unit's next
    communication instant. Before the first arrival a receiver holds its start value, the
    first value sent ("first") or a given number (Connection.initial).
Observers receive every evaluated output after step 1 and the end status; they never change
the simulation. A fault (FMU error status, exception in a unit, non-finite output) ends the run
early with a RunError naming unit, variable and time; what was observed until then is kept.
"""
from __future__ import annotations

import collections
import contextlib
import functools
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator, NamedTuple, Sequence

import numpy as np

from . import checkpoint
from ..errors import RunError, StopRequested, UserError, printable
from .fmi import Buffer, FmuInstance, extract_cached, start_number
from .plan import Segment, guard_runs, make_plan, start_values, unit_description
from .system import System
from .timing import Stream, Timing, streams

if TYPE_CHECKING:
    from .fastloop import FastLoop
    from .plan import Plan

Guards = list[tuple[slice, float, Any]]  # the divergence guards: (slots, bound, (unit, variable) per slot)



@dataclass
class RunResult:
    """How a run ended: status, the last instant reached, steps, the reason and which unit and
    variable."""
    status: str              # completed | ended_early | interrupted | internal_error (a bug of mocosim's)
    t_end_ns: int
    steps: int
    reason: str = ""
    unit: str | None = None
    variable: str | None = None
    wall_s: float = 0.0
    signal: int | None = None  # the signal that interrupted the run
    traceback: str = ""        # internal_error: where mocosim's own code failed

    @property
    def completed(self) -> bool:
        """Whether the run reached its end (or a unit asked to end it there)."""
        return self.status == "completed"


@contextlib.contextmanager
def _graceful_interrupt(stop: list[int]) -> Iterator[None]:
    """Ctrl-C, SIGTERM or SIGHUP ask the run to stop at the next step boundary (so that no FMU
    call is cut in half and the log ends cleanly); a second one interrupts at once. stop[0]
    holds the signal's number."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        if stop[0]:
            raise KeyboardInterrupt
        stop[0] = signum

    previous = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


INTERNAL_ERROR = 70  # EX_SOFTWARE (sysexits.h): a bug in mocosim, not a fault of the run


def exit_code(result: "RunResult") -> int:
    """0 completed, 1 ended early (a fault of the run: divergence, an FMU's error), 70 an internal
    error (a bug in mocosim's own code), 128 + the signal's number when a signal interrupted it."""
    if result.completed:
        return 0
    if result.status == "interrupted":
        return 128 + (result.signal or signal.SIGINT)
    return INTERNAL_ERROR if result.status == "internal_error" else 1


@dataclass(frozen=True, slots=True)
class OutputLayout:
    """What an observer may read of a run: the units, the segments of the instant's order and
    where each sits in `values`, the array of every output read (the master's own: read it,
    never write it), and `stamps`, when each segment was last read [ns] (-1: not yet)."""
    units: tuple[str, ...]
    segments: tuple[Segment, ...]
    slices: tuple[tuple[int, int], ...]
    values: np.ndarray
    stamps: list[int]
    start_ns: int
    period_ns: int                 # the base period
    periods: tuple[int, ...]       # each unit's period [ns]
    texts: tuple[tuple[str, str, str], ...] = ()  # String/Binary outputs read: (unit, name, type), on_texts' order

    def where(self) -> dict[str, dict[str, tuple[int, int]]]:
        """unit -> output -> (segment, position in it)."""
        out: dict[str, dict[str, tuple[int, int]]] = {}
        for k, seg in enumerate(self.segments):
            for j, nme in enumerate(seg.names):
                out.setdefault(self.units[seg.unit], {})[nme] = (k, j)
        return out


class InstantSinks(NamedTuple):
    """How an observer takes the instants (Observer.instant_sinks): `each(t_ns)` at every instant
    (it reads OutputLayout.values itself: the Python loop), and/or `rows(t_first_ns, rows)` with the
    instants' outputs as rows (the compiled loop hands over chunks; the Python loop one row each)."""
    each: Callable[[int], None] | None = None
    rows: Callable[[int, np.ndarray], None] | None = None


class Observer:
    """Receives what the master evaluated; must not change anything."""

    def on_start(self, layout: OutputLayout) -> None: ...
    def on_outputs(self, t_ns: int, unit: str, names: list[str], values: np.ndarray) -> None: ...
    def on_instant(self, t_ns: int) -> None: ...

    def instant_sinks(self) -> InstantSinks:
        """How it takes the instants, asked after on_start: by default its own on_instant (its
        class's, or one it set on itself) and its on_instants(t_first_ns, rows) where it has one."""
        own = type(self).on_instant is not Observer.on_instant or "on_instant" in vars(self)
        rows = getattr(self, "on_instants", None)
        return InstantSinks(self.on_instant if own else None, rows if callable(rows) else None)

    def on_texts(self, t_ns: int, values: list[Any]) -> None: ...  # the layout's texts read at t (None: not read)
    def on_message(self, t_ns: int, unit: str, status: int, category: str, text: str) -> None: ...  # an FMU's log
    def on_timing(self, t_ns: int, line: str, delay_ns: int, lost: bool, compute_ns: int = 0,
                  overrun: bool = False) -> None: ...  # a timed line's draw at t (its delay includes compute_ns)
    def on_end(self, result: RunResult) -> None: ...


ECHOED = 20  # an FMU's warnings echoed on stderr per unit and run (all of them go to the log)


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """A slice for consecutive indices (a view, no copy), else the index array."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


@dataclass
class _Line:
    """A connection group: elements from one source segment to one receiver, one latency.
    With latency 0 the line is direct: a value sent is written into the receiver's input
    buffer at once (no queue); otherwise it waits in `queue` (in the order sent) until its
    arrival instant. A timed line (`stream`, cosim/timing.py) draws each sample's delay and
    whether it is lost; the receiver takes the newest sample by send time among those arrived
    (an older one arriving after it is never taken, as a receiver that reads timestamps does)."""
    src_seg: int
    src_idx: np.ndarray
    dst_unit: int
    dst_slots: np.ndarray     # indices in the receiver's input array
    latency_ns: int
    initial: str | float
    timing: Timing | None = None  # its delay drawn per sample and losses, None for a fixed latency
    queue: collections.deque[tuple[int, int, np.ndarray]] = field(default_factory=collections.deque)
    current: np.ndarray | None = None  # delayed lines: the value arrived last
    fresh: bool = False                # `first`: the first value was sent and not yet given to the receiver
    stream: Stream | None = None       # the draws of a timed line, for the run (Master._new_streams)

    @property
    def direct(self) -> bool:
        """A latency-0 line: values go straight into the receiver's input buffer."""
        return not self.latency_ns and self.timing is None

    def push(self, t_ns: int, values: np.ndarray) -> None:
        """A delayed line's value sent at t_ns (a timed line's: unless it is lost)."""
        v = values[self.src_idx]  # a copy (index array)
        if self.current is None and self.initial == "first":
            self.current, self.fresh = v, True  # held from now until the first arrival
        if self.stream is None:
            self.queue.append((t_ns + self.latency_ns, t_ns, v))
            return
        delay, lost = self.stream.draw(t_ns)
        if not lost:
            self.queue.append((t_ns + delay, t_ns, v))

    def advance(self, t_ns: int) -> bool:
        """Take what arrived by t_ns, the newest sent; True when something did (or the `first`
        value is new). What was sent before it is dropped, arrived or not."""
        q = self.queue
        arrived, self.fresh = self.fresh, False
        if self.stream is None:  # arrivals in the order sent
            while q and q[0][0] <= t_ns:
                self.current = q.popleft()[2]
                arrived = True
            return arrived
        last = -1
        for j, (a, _, _) in enumerate(q):
            if a <= t_ns:
                last = j
        if last >= 0:
            for _ in range(last):
                q.popleft()
            self.current = q.popleft()[2]
            arrived = True
        return arrived

    def cuts(self, t_ns: int, end_ns: int) -> list[int]:
        """The instants strictly inside (t_ns, end_ns) where a sample sent by t_ns arrives and is
        taken (one that a newer sample overtakes is not)."""
        if self.stream is None:
            return [a for a, s, _ in self.queue if t_ns < a < end_ns and s <= t_ns]
        out, overtaken_at = [], end_ns
        for a, s, _ in reversed(self.queue):
            if s <= t_ns and t_ns < a < overtaken_at:
                out.append(a)
            overtaken_at = min(overtaken_at, a)
        return out


def _instant_call(obs: "Observer", outputs: np.ndarray) -> Callable[[int], None]:
    """What the Python loop calls at each instant for an observer (Observer.instant_sinks): its
    `each`, or for one that only takes rows, the instant's outputs as a row; else nothing."""
    sinks = obs.instant_sinks()
    if sinks.each is None and sinks.rows is not None:
        row, rows = outputs[None, :], sinks.rows
        return lambda t: rows(t, row)
    return sinks.each or obs.on_instant


def _non_finite(names: list[str], values: np.ndarray, unit: str, t: int) -> None:
    """The RunError of a segment's first non-finite output."""
    bad = names[int(np.flatnonzero(~np.isfinite(values))[0])]
    raise RunError("non-finite output", unit=unit, variable=bad, t_ns=t)


def _check_guards(out: np.ndarray, guards: Guards, t: int) -> None:
    """A RunError for the first output beyond its guard's bound (a value held since its last
    read passed then: every guarded slot is checked)."""
    for where, bound, names in guards:
        v = out[where].tolist()  # (a list's max and min cost less than numpy's here)
        if max(v) > bound or min(v) < -bound:
            j = next(j for j, x in enumerate(v) if abs(x) > bound)
            unit, nme = names[j]
            raise RunError(f"diverged: |{nme}| = {abs(v[j]):.6g} > {bound:g}", unit=unit, variable=nme, t_ns=t)


@dataclass
class _TextLine:
    """A String/Binary connection: what was sent, when it arrives, what the receiver was given."""
    src: int
    src_name: str
    dst: int
    dst_name: str
    latency_ns: int
    initial: str | float
    queue: collections.deque[tuple[int, Any]] = field(default_factory=collections.deque)
    current: object = None
    given: bool = False

    def push(self, t_ns: int, value: Any) -> None:
        if self.current is None and self.initial == "first":
            self.current = value
        self.queue.append((t_ns + self.latency_ns, value))

    def advance(self, t_ns: int) -> bool:
        """Take what arrived by t_ns; True when the receiver must be given `current`."""
        changed = self.current is not None and not self.given
        while self.queue and self.queue[0][0] <= t_ns:
            value = self.queue.popleft()[1]
            changed = changed or value != self.current
            self.current = value
        self.given = self.given or changed
        return changed


class _SegmentCall(NamedTuple):
    """What reading one segment at an instant takes, bound once per run (a named tuple: the hot
    loop unpacks it, which costs less than reading attributes)."""
    seg: int
    unit: int
    inst: FmuInstance
    get: Callable[[], int]    # () -> status: reads the segment's outputs into `values`
    values: np.ndarray        # the segment's slice of the outputs array
    names: list[str]
    copies: list[tuple[np.ndarray, Any, Any]]  # direct lines: (receiver buffer, its slots, our slots)
    receivers: list[int]      # units a direct line writes into
    delayed: list[_Line]      # delayed lines from this segment
    must_set: bool            # its outputs depend on connected inputs: set them first
    set_inputs: Callable[[], int]  # () -> status: gives the unit its input buffer
    zeros: np.ndarray         # for the finiteness test (values . 0 is nan for inf and nan)
    unit_name: str


class _Stepper(NamedTuple):
    """What stepping one unit takes, bound once per run."""
    unit: int
    inst: FmuInstance
    period_ns: int
    set_buf: Buffer
    set_inputs: Callable[[], int]
    step: Callable[[float, float, int], int]  # (t [s], h [s], new step flag) -> status
    period_s: float
    may_cut: bool             # a value can arrive inside its step: split it there
    delayed: bool             # it has delayed lines in


@dataclass(eq=False)
class _Run:
    """One run's state, from instantiation to the end: the instances, their buffers and bound calls."""
    observers: list[Observer]
    wall0: float                                   # perf_counter at the start [s]
    started: list[Observer] = field(default_factory=list)  # observers whose on_start ran (each gets on_end)
    insts: list[FmuInstance] = field(default_factory=list)  # per unit, in the system's order
    get_bufs: list[Any] = field(default_factory=list)  # per segment: its outputs' buffer (fmi.Buffer, TypedBuffer)
    set_bufs: list[Any] = field(default_factory=list)  # per unit: its connected inputs' buffer
    guards: Guards = field(default_factory=list)  # (slots, bound, names) of the guards
    steppers: list[_Stepper] = field(default_factory=list)  # per unit
    instant_calls: list[Callable[[int], None]] = field(default_factory=list)  # per observer: its call at each instant
    fast: FastLoop | None = None                   # the compiled loop, when it runs this one
    every: int = 0                                 # checkpoint every this many steps (0: none)
    single_rate: bool = True                       # every unit at the base period


def _check_system(system: System) -> None:
    """UserError for a system the master cannot run: its period, duration, coupling and
    initialization, unit names that repeat, a unit's period not a multiple of the base period."""
    if system.period_ns <= 0:
        raise UserError("must be > 0", key="period")
    if system.duration_ns < 0:
        raise UserError("must be >= 0", key="duration")
    if system.coupling not in ("gauss-seidel", "jacobi"):
        raise UserError(f"expected 'gauss-seidel' or 'jacobi', got {system.coupling!r}", key="coupling")
    if system.initialization not in ("start-values", "exchange"):
        raise UserError(f"expected 'start-values' or 'exchange', got {system.initialization!r}",
                        key="initialization")
    if len({u.name for u in system.units}) != len(system.units):
        raise UserError("unit names must be unique", key="units")
    for u in system.units:
        p = u.period_ns or system.period_ns
        if p % system.period_ns:
            raise UserError(f"period {p} ns of unit {u.name!r} is not a multiple of the base "
                            f"period {system.period_ns} ns", key=f"units.{u.name}.period")


class Master:
    """Runs one System. `cache_dir` holds unzipped FMUs (reused across runs)."""

    def __init__(self, system: System, cache_dir: Path, wall_limit_s: float | None = None,
                 guards: dict[str, float] | None = None, checkpoint_every_ns: int | None = None,
                 checkpoint_path: Path | None = None, resume: dict[str, Any] | None = None,
                 run_id: dict[str, Any] | None = None) -> None:
        self.system = system
        self.cache_dir = Path(cache_dir)
        self.wall_limit_s = wall_limit_s
        self.guards = guards or {}   # "unit.variable" (vector names allowed) -> bound on |value|
        self.checkpoint_every_ns = checkpoint_every_ns
        self.checkpoint_path = Path(checkpoint_path) if checkpoint_path else None
        self.resume = resume         # a checkpoint (see `checkpoint`) to continue from
        self.run_id = run_id or {}   # what names this run in its checkpoints (the caller's: its scenario)
        _check_system(system)
        self.jacobi = system.coupling == "jacobi"
        self.exchange = system.initialization == "exchange"
        self.units = list(system.units)
        self.index = {u.name: i for i, u in enumerate(self.units)}
        self.descs = [unit_description(u, self.cache_dir) for u in self.units]
        self.periods = [u.period_ns or system.period_ns for u in self.units]
        self._plan()
        if self.text_lines and (checkpoint_every_ns or resume):
            raise UserError("a system with String or Binary connections cannot be checkpointed (what they carry "
                            "is not saved)", key="--checkpoint-every" if checkpoint_every_ns else "--resume")
        self.start_values = [start_values(u, d) for u, d in zip(self.units, self.descs)]

    # ---- planning ------------------------------------------------------------------
    def _plan(self) -> None:
        """The pure plan (pipeline/cosim/plan.py), and the run-time lines that carry its links."""
        plan = make_plan(self.units, self.descs, self.system.connections, self.system.record, self.guards,
                         self.periods, self.jacobi)
        self.plan = plan
        nU = len(self.units)
        self.segments = plan.segments
        self.in_names = [list(x) for x in plan.in_names]
        self._lines(plan, nU)
        self.output_slices = list(plan.output_slices)
        self.outputs = np.zeros(plan.n_outputs)  # every output read, a slice per segment
        self.seg_stamp = [-1] * len(plan.segments)  # when each segment was last read [ns]
        self.may_cut = list(plan.may_cut)
        self.texts = list(plan.texts)
        self.text_lines = [_TextLine(*ln[:6]) for ln in plan.text_links]
        self.text_sources = [self.texts.index((ln.src, ln.src_name)) for ln in self.text_lines]  # in on_texts' list
        self.layout = self._output_layout(plan)

    def _lines(self, plan: Plan, nU: int) -> None:
        """The run-time lines of the plan's links, by receiving unit (and the delayed ones) and by
        source segment."""
        self.lines = [_Line(ln.src_seg, ln.src_idx, ln.dst_unit, ln.dst_slots, ln.latency_ns, ln.initial, ln.timing)
                      for ln in plan.links]
        self.streams: dict[str, Stream] = {}
        self.lines_into = [[ln for ln in self.lines if ln.dst_unit == i] for i in range(nU)]
        self.delayed_into = [[ln for ln in lines if not ln.direct] for lines in self.lines_into]
        self.lines_from_seg = [[ln for ln in self.lines if ln.src_seg == k] for k in range(len(plan.segments))]

    def _output_layout(self, plan: Plan) -> OutputLayout:
        """What observers may read of the run (OutputLayout), over the master's own arrays."""
        texts = tuple((self.units[i].name, x, self.descs[i].variables[x].type) for i, x in self.texts)
        return OutputLayout(tuple(u.name for u in self.units), plan.segments, plan.output_slices, self.outputs,
                            self.seg_stamp, self.system.start_ns, self.system.period_ns, tuple(self.periods), texts)

    # ---- running -------------------------------------------------------------------
    def run(self, observers: Sequence[Observer] = ()) -> RunResult:
        """Run the system to its duration (or from a checkpoint) with the observers; a fault ends
        the run, not the caller: the RunResult says how it ended."""
        sysm = self.system
        h = sysm.period_ns
        K = sysm.duration_ns // h
        if K * h != sysm.duration_ns:
            raise UserError(f"duration {sysm.duration_ns} ns is not a multiple of the period {h} ns",
                            key="duration")
        t0 = sysm.start_ns
        k0 = self._checked_resume(K, h, t0) if self.resume else 0
        result = RunResult("completed", t0 + k0 * h, k0)
        self.t_ns = t0
        stop = [0]  # the signal that asks the run to stop (0: none)
        with _graceful_interrupt(stop):
            return self._run(observers, K, k0, result, stop)

    def _run(self, observers: Sequence[Observer], K: int, k0: int, result: RunResult, stop: list[int]) -> RunResult:
        """Steps k0..K of the run into `result`; stop[0] is set by a signal. Instantiate, bind, loop;
        whatever ends the run is classified into `result` (_end), and every unit is terminated."""
        h, t0 = self.system.period_ns, self.system.start_ns
        run = _Run(list(observers), time.perf_counter())
        self._echoed: dict[str, int] = {}
        self.t_ns, self._fast = t0 + k0 * h, None
        self._msg_observers = [o for o in observers if type(o).on_message is not Observer.on_message]
        self._new_streams(observers)
        try:
            for obs in observers:
                obs.on_start(self.layout)
                run.started.append(obs)
            self._instantiate(run)
            self._bind(run)
            run.fast = self._fast = self._fast_loop(run.insts, run.get_bufs, run.set_bufs, run.guards, K, run.wall0,
                                                    run.observers, run.single_rate)
            if run.fast is not None:
                self._run_chunks(run.fast, K, k0, result, stop, run.insts, run.set_bufs, run.guards, run.every)
            else:
                self._python_loop(run, K, k0, result, stop)
        except StopRequested as exc:  # completed, at the last instant every unit reached
            result.reason, result.unit, result.t_end_ns = str(exc), exc.unit, self.t_ns
            try:
                self._complete_instant(exc, result, run.steppers, run.set_bufs, run.guards, run.instant_calls, run.fast)
            except RunError as err:
                self._ended_early(result, err)
        except UserError:
            raise
        except (Exception, KeyboardInterrupt) as exc:  # KeyboardInterrupt: the user's stop (or a signal's)
            self._end(result, exc, stop)
        finally:
            for inst in run.insts:
                inst.terminate()
            result.wall_s = time.perf_counter() - run.wall0
            for obs in run.started:
                obs.on_end(result)
        return result

    def _new_streams(self, observers: Sequence[Observer]) -> None:
        """The timed lines' draws for a run from its start (a checkpoint restores their state),
        told to the observers that take them."""
        self.streams = streams(ln.timing for ln in self.lines if ln.timing is not None)
        tell: list[Callable[[int, str, int, bool, int, bool], None]] = [
            o.on_timing for o in observers if type(o).on_timing is not Observer.on_timing]
        for s in self.streams.values():
            s.listeners = tell
        for ln in self.lines:
            ln.stream = self.streams[ln.timing.line] if ln.timing is not None else None

    def _end(self, result: RunResult, exc: BaseException, stop: list[int]) -> None:
        """What ended the run early, into `result`: a run fault (RunError), the user's interrupt,
        the machine's limits (a full disk, memory), or a bug in mocosim's own code (an FMU's faults
        come as RunError), each for this run only."""
        if isinstance(exc, RunError):
            self._ended_early(result, exc)
        elif isinstance(exc, KeyboardInterrupt):
            signum = int(stop[0]) if stop[0] else int(signal.SIGINT)
            result.status, result.t_end_ns, result.signal = "interrupted", self.t_ns, signum
            result.reason = ("interrupted by the user" if signum == signal.SIGINT
                             else f"interrupted by {signal.Signals(signum).name}")
        elif isinstance(exc, (OSError, MemoryError)):
            result.status, result.reason = "ended_early", f"{type(exc).__name__}: {exc}"
            result.t_end_ns = self.t_ns
        else:
            result.status, result.reason = "internal_error", f"internal error: {type(exc).__name__}: {exc}"
            result.t_end_ns, result.traceback = self.t_ns, traceback.format_exc()

    def _instantiate(self, run: "_Run") -> None:
        """Every unit instantiated with its start values (not yet initialised)."""
        t0, duration = self.system.start_ns, self.system.duration_ns
        for u, desc, values in zip(self.units, self.descs, self.start_values):
            inst = FmuInstance(desc, u.name, extract_cached(desc, self.cache_dir))
            inst.on_message = functools.partial(self._fmu_message, u.name)
            run.insts.append(inst)
            inst.instantiate(t0 * 1e-9, (t0 + duration) * 1e-9, values, initialise=False)

    def _bind(self, run: "_Run") -> None:
        """The run's buffers and bound calls: inputs from their start values (or the lines'
        `initial`), Initialization Mode left (after `exchange`), a checkpoint restored, the
        instant's segment calls and the units' steppers."""
        h, t0 = self.system.period_ns, self.system.start_ns
        insts = run.insts
        self.seg_stamp[:] = [-1] * len(self.segments)
        run.get_bufs = [insts[seg.unit].prepare(list(seg.names), self.outputs[a:b])
                        for seg, (a, b) in zip(self.segments, self.output_slices)]
        run.set_bufs = [insts[i].prepare(self.in_names[i]) for i in range(len(insts))]
        self._initial_inputs(run.set_bufs)
        if self.exchange and not self.resume:
            self._exchange(insts, run.get_bufs, run.set_bufs, t0)
        for inst in insts:
            inst.exit_initialization()
        self._unsent = [True] * len(insts)  # every unit's inputs are set at the first instant
        self._dirty = [False] * len(insts)  # a direct line wrote into the unit's input buffer
        run.guards = [(g.slots, g.bound, g.names) for g in guard_runs(self.plan, self.units, self.descs, self.guards)]
        if self.resume:
            self._restore(insts, run.set_bufs)
        run.every = self.checkpoint_every_ns // h if self.checkpoint_every_ns else 0
        run.single_rate = all(p == h for p in self.periods)
        self._bind_calls(run)

    def _bind_calls(self, run: "_Run") -> None:
        """The observers' calls, the instant's segment calls and the units' steppers, bound."""
        insts = run.insts
        # observers that want each segment's values as it is read (others read self.outputs)
        self._out_observers = [o for o in run.observers if type(o).on_outputs is not Observer.on_outputs]
        run.instant_calls = [_instant_call(o, self.outputs) for o in run.observers]
        setters = [inst.bind(buf, "set") for inst, buf in zip(insts, run.set_bufs)]
        self._seg_plan = [self._segment_call(k, seg, insts, run.get_bufs[k], run.set_bufs, setters[seg.unit])
                          for k, seg in enumerate(self.segments)]
        run.steppers = [_Stepper(i, inst, self.periods[i], run.set_bufs[i], setters[i], inst.bind_step(),
                                 self.periods[i] * 1e-9, self.may_cut[i], bool(self.delayed_into[i]))
                        for i, inst in enumerate(insts)]

    def _initial_inputs(self, set_bufs: list[Any]) -> None:
        """Receivers start from their start values; a line with a numeric `initial` holds it (in the
        receiver's buffer when direct, as the line's current value when delayed)."""
        for i, buf in enumerate(set_bufs):
            for j, nme in enumerate(self.in_names[i]):
                start = self.start_values[i].get(nme, self.descs[i].variables[nme].start)
                buf.values[j] = start_number(start)
        for ln in self.lines:
            if ln.initial not in ("start", "first"):
                if ln.direct:
                    set_bufs[ln.dst_unit].values[ln.dst_slots] = float(ln.initial)
                else:
                    ln.current = np.full(len(ln.dst_slots), float(ln.initial))

    def _segment_call(self, k: int, seg: Segment, insts: list[FmuInstance], get_buf: Any, set_bufs: list[Any],
                      setter: Callable[[], int]) -> "_SegmentCall":
        """Segment k's bound read and where its values go (direct copies, delayed lines)."""
        i, lines = seg.unit, self.lines_from_seg[k]
        copies = [(set_bufs[ln.dst_unit].values, _as_slice(ln.dst_slots), _as_slice(ln.src_idx))
                  for ln in lines if ln.direct]
        return _SegmentCall(k, i, insts[i], insts[i].bind(get_buf, "get"), get_buf.values, list(seg.names), copies,
                            sorted({ln.dst_unit for ln in lines if ln.direct}), [ln for ln in lines if not ln.direct],
                            bool(seg.inputs), setter, np.zeros(len(seg.names)), self.units[i].name)

    def _python_loop(self, run: "_Run", K: int, k0: int, result: RunResult, stop: list[int]) -> None:
        """Instants k0..K in Python: evaluate (outputs, guards, observers), then step the active
        units; checkpoints, a unit's request to end, signals and the wall-clock limit between."""
        h, t0 = self.system.period_ns, self.system.start_ns
        insts, periods, every = run.insts, self.periods, run.every
        active = [True] * len(insts)
        ending = False  # a unit asked to end the simulation at the next instant
        stoppable = [inst for inst in insts if inst.v3]  # only FMI 3 units ask by a flag (FMI 2 raise)
        for k in range(k0, K + 1):
            t = t0 + k * h
            self.t_ns = t
            if every and k > k0 and k % every == 0 and k < K and not ending:
                self.checkpoint(k, t, insts, run.set_bufs)
            if not run.single_rate:
                active = [(t - t0) % p == 0 for p in periods]
            self._evaluate(t, active, run.set_bufs, run.guards)
            if self.texts:
                self._read_texts(t, active, insts, run.observers)
            for call in run.instant_calls:
                call(t)
            if k == K or ending:
                break
            if self.text_lines:
                self._give_texts(t, active, insts)
            unsent, dirty = self._unsent, self._dirty
            for stepper in run.steppers:
                if active[stepper.unit]:
                    self._step_unit(stepper, t, unsent, dirty)
            result.steps = k + 1
            result.t_end_ns = t + h
            ending = self._after_step(run, stoppable, t + h, result, stop) or ending

    def _after_step(self, run: "_Run", stoppable: list[FmuInstance], t_next: int, result: RunResult,
                    stop: list[int]) -> bool:
        """Between two instants: True when an FMI 3 unit asked to end the simulation (every unit has
        made this step: its outputs are read and observed, then the end); a signal or the wall-clock
        limit ends the run here."""
        asked = next((inst for inst in stoppable if inst.stop_request), None) if stoppable else None
        if asked is not None:
            result.reason = f"unit {asked.name!r} asked to end the simulation ({asked.stop_request})"
            result.unit = asked.name
        if stop[0]:
            raise KeyboardInterrupt
        if self.wall_limit_s is not None and time.perf_counter() - run.wall0 > self.wall_limit_s:
            raise RunError(f"wall-clock limit of {self.wall_limit_s} s exceeded", t_ns=t_next)
        return asked is not None

    def _exchange(self, insts: list[FmuInstance], get_bufs: list[Any], set_bufs: list[Any], t0: int) -> None:
        """`initialization: exchange`, the start-up of a master that exchanges values in
        Initialization Mode (libcosim's): N rounds, N the number of units, each unit given the inputs
        its latency-0 connections carry and read, then every such value passed on (a round is
        Jacobi's). Delayed connections hold their `initial` until their first arrival."""
        direct = [(k, ln) for k, lines in enumerate(self.lines_from_seg) for ln in lines if ln.direct]
        for _ in range(len(insts)):
            for inst, buf in zip(insts, set_bufs):
                inst.set_real(buf, t0)
            for seg, buf in zip(self.segments, get_bufs):
                insts[seg.unit].get_real(buf, t0)
            for k, ln in direct:
                set_bufs[ln.dst_unit].values[ln.dst_slots] = get_bufs[k].values[ln.src_idx]

    def _now(self) -> int:
        """The instant the run is at [ns] (in the compiled loop: the one it last began)."""
        fast = self._fast
        return self.t_ns if fast is None else self.system.start_ns + fast.outcome.k * self.system.period_ns

    def _fmu_message(self, unit: str, status: int, category: str, text: str) -> None:
        """An FMU's log message: to the observers (the log's /rosout) at the instant it came, and a
        warning or a discard on stderr too (an error ends the run with its message)."""
        t = self._now()
        for obs in self._msg_observers:
            obs.on_message(t, unit, status, category, text)
        if status in (1, 2):
            n = self._echoed[unit] = self._echoed.get(unit, 0) + 1
            if n <= ECHOED:
                kind = "warning" if status == 1 else "discard"
                more = f" (further messages of unit {unit!r}: in the log's /rosout)" if n == ECHOED else ""
                sys.stderr.write(printable(f"{kind}: unit {unit!r}, t = {t * 1e-9:.9g} s: {text}{more}") + "\n")

    def _ended_early(self, result: RunResult, exc: RunError) -> None:
        if exc.t_ns is None:  # raised where the instant is not known (a bound call): it is this one
            exc = RunError(exc.message, unit=exc.unit, variable=exc.variable, t_ns=self.t_ns)
        result.status, result.reason = "ended_early", str(exc)
        result.unit, result.variable = exc.unit, exc.variable
        result.t_end_ns = exc.t_ns if exc.t_ns is not None else self.t_ns

    def _step_unit(self, s: "_Stepper", t: int, unsent: list[bool], dirty: list[bool]) -> None:
        """Unit s.unit's step from instant t: its inputs given if they changed, then doStep (split
        at the arrivals inside it when a latency can fall there)."""
        i = s.unit
        if (s.delayed or unsent[i] or dirty[i]) and self._apply_arrivals(i, t, s.set_buf):
            st = s.set_inputs()
            if st > 1:
                s.inst.check(st, "fmi2SetReal", t)
        if s.may_cut:
            self._split_step(i, s.inst, t, s.period_ns, s.set_buf)
        else:
            st = s.step(t * 1e-9, s.period_s, 1)
            if st > 1:
                s.inst.check(st, "doStep", t)

    def _complete_instant(self, exc: StopRequested, result: RunResult, steppers: list[_Stepper], set_bufs: list[Any],
                          guards: Guards, instant_calls: list[Callable[[int], None]],
                          fast: FastLoop | None) -> None:
        """An FMI 2 unit that ends the simulation with the step it was given complete (fmi2Discard,
        fmi2Terminated, its last successful time the step's end, as the Reference FMUs' Stair does):
        the others make their step of this instant too, and the outputs at its end are read and
        observed (the terminated unit is read, not given inputs) before the run ends there."""
        i, t, h = self.index[exc.unit], self.t_ns, self.system.period_ns
        if exc.reached_s is None or self.periods[i] != h or abs(exc.reached_s * 1e9 - (t + h)) > 1.0:
            return  # the step is not complete: the run ends at t, the last instant every unit reached
        if fast is not None:
            fast.store()  # the delayed lines' contents back from the compiled loop
        t0 = self.system.start_ns
        active = [(t - t0) % p == 0 for p in self.periods]
        for s in steppers[i + 1:]:  # the units after it in the instant's order (the ones before have stepped)
            if active[s.unit]:
                self._step_unit(s, t, self._unsent, self._dirty)
        t1 = t + h
        self.t_ns = t1
        self._evaluate(t1, [(t1 - t0) % p == 0 for p in self.periods], set_bufs, guards, frozen=i)
        for call in instant_calls:
            call(t1)
        result.steps = (t1 - t0) // h
        result.t_end_ns = t1
        result.reason = (f"unit {exc.unit!r} asked to end the simulation at t = {t1 * 1e-9:.9g} s ({exc.detail.split(';')[0]}"
                         f" after its full step to t = {exc.reached_s:.9g} s)")

    # ---- String and Binary signals ---------------------------------------------------------
    def _read_texts(self, t: int, active: list[bool], insts: list[FmuInstance], observers: list[Observer]) -> None:
        """The String/Binary outputs of the units active at t, to the observers and into their
        connections (read after the numbers of the instant: a text never feeds through to a
        number within one instant)."""
        values: list[Any] = [None] * len(self.texts)
        for j, (i, name) in enumerate(self.texts):
            if active[i]:
                values[j] = insts[i].get_text([name], t)[0]
        for obs in observers:
            obs.on_texts(t, values)
        for ln, at in zip(self.text_lines, self.text_sources):
            if active[ln.src]:
                ln.push(t, values[at])

    def _give_texts(self, t: int, active: list[bool], insts: list[FmuInstance]) -> None:
        """Before the units step at t: each text input that received a new value is set (a value
        arriving inside a step waits for the unit's next step)."""
        for ln in self.text_lines:
            if active[ln.dst] and ln.advance(t):
                insts[ln.dst].set_text([ln.dst_name], [ln.current], t)

    # ---- the compiled hot path (pipeline/cosim/fastloop.py) ----------------------------------
    def _fast_loop(self, insts: list[FmuInstance], get_bufs: list[Any], set_bufs: list[Any], guards: Guards, K: int,
                   wall0: float, observers: list[Observer], single_rate: bool) -> FastLoop | None:
        """The compiled loop of this run when it can run it (one rate, FMI 2 units, latencies of
        whole periods, observers that take rows), else None: the Python loop runs."""
        if not single_rate or any(self.may_cut) or self.streams or any(inst.v3 for inst in insts) or self._out_observers \
                or self.texts or not all(type(b) is Buffer for b in list(get_bufs) + list(set_bufs)):
            return None
        sinks = []
        for obs in observers:
            takes = obs.instant_sinks()
            if takes.rows is not None:
                sinks.append(takes.rows)
            elif takes.each is not None:
                return None  # it reads the outputs at each instant itself
        from . import fastloop

        dll = fastloop.library(self.cache_dir)
        if dll is None:
            return None
        fast = fastloop.FastLoop(dll, self, insts, get_bufs, set_bufs, guards, K, wall0)
        if not fast.load():
            return None
        fast.sinks = sinks
        return fast

    def _run_chunks(self, fast: FastLoop, K: int, k0: int, result: RunResult, stop: list[int],
                    insts: list[FmuInstance], set_bufs: list[Any], guards: Guards, every: int) -> None:
        """Instants k0..K in the compiled loop, a chunk at a time; checkpoints, signals and faults
        here, as the Python loop handles them."""
        from .fastloop import CHUNK

        h, t0 = self.system.period_ns, self.system.start_ns
        n_out = len(self.outputs)
        k = k0
        while True:
            self.t_ns = t0 + k * h
            if every and k > k0 and k % every == 0 and k < K:
                fast.store()
                self.checkpoint(k, self.t_ns, insts, set_bufs)
            k_to = min(K + 1, k + CHUNK)
            if every:
                k_to = min(k_to, (k // every + 1) * every)
            o = fast.run(k, k_to, result.steps)
            self.seg_stamp[:] = fast.stamps[:len(self.seg_stamp)].tolist()
            self.t_ns = t = t0 + o.k * h
            if o.rows:
                rows = fast.rows[:o.rows, :n_out]
                for sink in fast.sinks:
                    sink(t0 + k * h, rows)
            result.steps, result.t_end_ns = o.steps, t0 + o.steps * h
            if o.kind:
                self._fast_fault(o, insts, guards, t)
            if o.k == K:
                return
            if stop[0]:
                raise KeyboardInterrupt
            k = k_to

    def _fast_fault(self, o: Any, insts: list[FmuInstance], guards: Guards, t: int) -> None:
        """Raise what the Python loop raises for the fault the compiled loop reported."""
        from .fastloop import FAULT, FAULTS

        kind, which = o.kind, o.which
        if kind in (FAULT["set before get"], FAULT["get"], FAULT["non-finite"]):
            call = self._seg_plan[which]
            if kind == FAULT["non-finite"]:
                _non_finite(call.names, call.values, call.unit_name, t)
            insts[call.unit].check(o.status, "fmi2SetReal" if kind == FAULT["set before get"] else "fmi2GetReal", t)
        elif kind == FAULT["guard"]:
            _check_guards(self.outputs, guards, t)
        elif kind in (FAULT["set"], FAULT["step"]):
            insts[which].check(o.status, "fmi2SetReal" if kind == FAULT["set"] else "doStep", t)
        elif kind == FAULT["wall"]:
            raise RunError(f"wall-clock limit of {self.wall_limit_s} s exceeded", t_ns=t + self.system.period_ns)
        raise RunError(f"the compiled loop stopped ({FAULTS.get(kind, f'fault {kind}')}) where the Python loop would "
                       "not", t_ns=t)

    # ---- checkpoints (pipeline/cosim/checkpoint.py) --------------------------------------
    def checkpoint(self, k: int, t: int, insts: list[FmuInstance], set_bufs: list[Any]) -> dict[str, Any]:
        """Everything needed to continue from the top of instant k, written atomically."""
        return checkpoint.save(self.checkpoint_path, k, t, self.system.period_ns, self.units, insts, set_bufs,
                               self.lines, self.checkpoint_run(), self.streams)

    def checkpoint_run(self) -> dict[str, Any]:
        """What a checkpoint of this run carries and a resumed one must match: the caller's id of the
        run (its scenario) and each unit's FMU by SHA-256."""
        return {**self.run_id, "fmus": {u.name: d.sha256 for u, d in zip(self.units, self.descs)}}

    def _checked_resume(self, K: int, h: int, t0: int) -> int:
        assert self.resume is not None
        if self.resume.get("run") != self.checkpoint_run():
            raise UserError("the checkpoint is of another run: its scenario or its FMUs are not these (resume it "
                            "with the scenario, the overrides and the FMUs it was written with)", key="--resume")
        return checkpoint.resume_step(self.resume, K, h, t0, len(self.units))

    def _restore(self, insts: list[FmuInstance], set_bufs: list[Any]) -> None:
        assert self.resume is not None
        checkpoint.restore(self.resume, self.system.period_ns, self.units, insts, set_bufs, self.lines, self.streams)
        self._unsent = [True] * len(insts)

    def _evaluate(self, t: int, active: list[bool], set_bufs: list[Any], guards: Guards, frozen: int = -1) -> None:
        """The instant's outputs in the plan's order (unit `frozen`, one that has terminated, is read
        without being given inputs)."""
        stamp, out_obs, dirty = self.seg_stamp, self._out_observers, self._dirty
        for (k, i, inst, get, values, names, copies, receivers, delayed, must_set, set_call, zeros,
             unit) in self._seg_plan:
            if not active[i]:
                continue
            if must_set and i != frozen and self._apply_arrivals(i, t, set_bufs[i]):
                st = set_call()
                if st > 1:
                    inst.check(st, "fmi2SetReal", t)
            st = get()
            if st > 1:
                inst.check(st, "fmi2GetReal", t)
            if values.dot(zeros) != 0.0:  # x * 0 is 0 for every finite x, nan for nan and inf
                _non_finite(names, values, unit, t)
            for dst, dst_slots, src_slots in copies:  # latency 0: into the receiver's buffer now
                dst[dst_slots] = values[src_slots]
            for j in receivers:
                dirty[j] = True
            for ln in delayed:
                ln.push(t, values)
            stamp[k] = t
            for obs in out_obs:
                obs.on_outputs(t, unit, names, values)
        if guards:
            _check_guards(self.outputs, guards, t)

    def _apply_arrivals(self, i: int, t: int, buf: Any) -> bool:
        """Write into unit i's input buffer what has arrived on its delayed connections by t
        (direct ones wrote there when sent). True when the buffer differs from what the unit
        was last given (so that it must be set)."""
        arr = buf.values
        unsent = self._unsent[i]
        changed = unsent or self._dirty[i]
        for ln in self.delayed_into[i]:
            if ln.advance(t) or (unsent and ln.current is not None):
                arr[ln.dst_slots] = ln.current
                changed = True
        self._unsent[i] = self._dirty[i] = False
        return changed

    def _split_step(self, i: int, inst: FmuInstance, t: int, H: int, set_buf: Any) -> None:
        """Step over [t, t + H], split at the arrival instants inside it of values sent by t."""
        cuts = sorted({a for ln in self.delayed_into[i] for a in ln.cuts(t, t + H)})
        s = t
        for c in cuts:
            inst.do_step(s, c - s)
            if self._apply_arrivals(i, c, set_buf):
                inst.set_real(set_buf, c)
            s = c
        inst.do_step(s, t + H - s)
