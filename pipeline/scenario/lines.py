"""A scenario's timing of its lines: a latency written as a fixed duration or as a delay drawn per
sample (schema.Delay), with losses (schema.Loss), into the master's Timing (cosim/timing.py).

A trace given as a file is read once, at load, into the document itself (its delays in ns), so that
the scenario a log stores holds it: the log alone re-runs the run.
"""
from __future__ import annotations

from pathlib import Path

from ..cosim.timing import Clock, Compute, Timing
from ..errors import UserError, excerpt
from .schema import Delay, Loss, Overrun, parse_duration

MAX_TRACE_BYTES = 16 * 1024 * 1024  # a trace file larger than this is refused (about 10^6 delays)


def _trace_spots(doc: dict) -> list[tuple[dict, str, str]]:
    """Where a document may hold a delay model: (its parent mapping, its key there, its dotted key)."""
    spots = []
    ctrl = doc.get("controller")
    if isinstance(ctrl, dict) and isinstance(ctrl.get("overrun"), dict):
        spots.append((ctrl, "overrun", "controller.overrun"))
    lat = doc.get("latency")
    if isinstance(lat, dict):
        spots += [(lat, k, f"latency.{k}") for k in ("sensor", "actuator")]
    conns = doc.get("connections")
    if isinstance(conns, list):
        spots += [(c, "latency", f"connections[{i}].latency") for i, c in enumerate(conns) if isinstance(c, dict)]
    return spots


def inline_traces(doc: dict, file: str, beside) -> None:
    """Each `latency: {dist: trace, file: F}` of the document (the high-level form's two lines, the
    generic form's connections) replaced by its delays, read from F (`beside(file, F)`: from the
    scenario's folder); UserError naming the file, the key and the line of F that is wrong."""
    for parent, k, key in _trace_spots(doc):
        value = parent.get(k)
        if isinstance(value, dict) and "file" in value:
            name = value["file"]
            if not isinstance(name, str) or not name:
                raise UserError(f"expected the name of a file of delays, got {excerpt(name)}", file=file,
                                key=f"{key}.file")
            parent[k] = {**{x: v for x, v in value.items() if x != "file"},
                         "trace": [f"{d}ns" for d in read_trace(Path(beside(file, name)), file, f"{key}.file")]}


def read_trace(path: Path, file: str, key: str) -> list[int]:
    """The delays [ns] of a trace file: one duration per line ('1.5ms', or seconds), blank lines and
    what follows # left out."""
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_TRACE_BYTES + 1)
    except OSError as exc:
        raise UserError(f"cannot read the trace {path} ({exc.strerror or exc})", file=file, key=key) from None
    if len(data) > MAX_TRACE_BYTES:
        raise UserError(f"the trace {path} is larger than {MAX_TRACE_BYTES} bytes", file=file, key=key)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise UserError(f"the trace {path} is not text", file=file, key=key) from None
    out = []
    for i, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            d = parse_duration(line)
        except ValueError as exc:
            raise UserError(f"line {i} of the trace {path}: {exc}", file=file, key=key) from None
        if d < 0:
            raise UserError(f"line {i} of the trace {path}: a delay is >= 0, got {excerpt(line)}", file=file, key=key)
        out.append(d)
    if not out:
        raise UserError(f"the trace {path} holds no delay", file=file, key=key)
    return out


def compute_time(o: Overrun | None, file: str, key: str = "controller.overrun") -> Compute | None:
    """The controller's compute-time model (None without one); UserError naming `key` for one that
    cannot be."""
    if o is None:
        return None
    if o.dist == "trace" and not o.trace:
        raise UserError("a trace needs its compute times (trace: [...] or file: ...)", file=file, key=key)
    if o.dist in ("uniform", "normal") and o.high is None:
        raise UserError(f"a {o.dist} compute time needs its longest value, high", file=file, key=f"{key}.high")
    if o.dist == "normal" and o.mean is None:
        raise UserError("a normal compute time needs its mean", file=file, key=f"{key}.mean")
    c = Compute(o.dist, o.low, o.high if o.high is not None else o.low, float(o.mean or 0), float(o.std),
                tuple(o.trace or ()), o.deadline, o.policy)
    wrong = c.problem()
    if wrong:
        raise UserError(wrong, file=file, key=key)
    return c


def _loss_model(loss: float | Loss, file: str, loss_key: str) -> tuple[str, float, float]:
    """(the loss model, p, r) of a line's `loss` (a probability: Bernoulli; a mapping)."""
    if isinstance(loss, Loss):
        if loss.model == "gilbert" and loss.r is None:
            raise UserError("a gilbert loss needs r, the probability of leaving a burst", file=file,
                            key=f"{loss_key}.r")
        return loss.model, loss.p, loss.r if loss.r is not None else 0.0
    return ("bernoulli", float(loss), 0.0) if loss > 0 else ("none", 0.0, 0.0)


def line_timing(line: str, latency: int | Delay, loss: float | Loss, seed: int, file: str,
                key: str, loss_key: str, compute: Compute | None = None, clock: Clock | None = None) -> Timing | None:
    """The Timing of a line (None: a fixed latency without losses, the master's plain delay line);
    UserError naming `key` (latency.<line>, connections[k].latency) or `loss_key` for a model that
    cannot be."""
    lm, p, r = _loss_model(loss, file, loss_key)
    if isinstance(latency, int):
        if lm == "none" and compute is None and clock is None:
            return None
        return Timing(line, "fixed", low_ns=latency, loss_model=lm, loss_p=p, loss_r=r, seed=seed, compute=compute,
                      clock=clock)
    d = latency
    if d.dist == "trace":
        if not d.trace:
            raise UserError("a trace needs its delays (trace: [...] or file: ...)", file=file, key=key)
        spec = Timing(line, "trace", trace_ns=tuple(d.trace), loss_model=lm, loss_p=p, loss_r=r, seed=seed,
                      compute=compute, clock=clock)
    else:
        if d.high is None:
            raise UserError(f"a {d.dist} delay needs its longest value, high", file=file, key=f"{key}.high")
        if d.dist == "normal" and d.mean is None:
            raise UserError("a normal delay needs its mean", file=file, key=f"{key}.mean")
        spec = Timing(line, d.dist, low_ns=d.low, high_ns=d.high, mean_ns=float(d.mean or 0), std_ns=float(d.std),
                      loss_model=lm, loss_p=p, loss_r=r, seed=seed, compute=compute, clock=clock)
    wrong = spec.problem()
    if wrong:
        raise UserError(wrong, file=file, key=key)
    return spec
