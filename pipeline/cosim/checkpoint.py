"""Checkpoints of a run: everything needed to continue from the top of an instant (each unit's
serialized FMU state, what the connections hold and what every receiver was last given), and
the checks that a checkpoint handed back (`--resume`, a file that may come from anyone) is one
of this run before any of it is used.
"""
from __future__ import annotations

import base64
import binascii
import collections
import json
from pathlib import Path
from typing import Any, NoReturn, Sequence
import hashlib
import stat
import tempfile

import numpy as np

from ..errors import RunError, UserError
from .fmi import get_state, set_state

FORMAT = 1


MAX_BYTES = 256 * 1024 * 1024  # a checkpoint file larger than this is no checkpoint of ours


def seal_of(data: dict[str, Any]) -> str:
    """The SHA-256 of a checkpoint's contents (everything but the seal itself): a checkpoint whose
    step, time, states or connections were edited since it was written does not match it."""
    body = {k: v for k, v in data.items() if k != "seal"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, allow_nan=False).encode()).hexdigest()


def save(path: Path | None, k: int, t: int, period_ns: int, units: Sequence[Any], insts: Sequence[Any],
         set_bufs: Sequence[Any], lines: Sequence[Any], run: dict[str, Any] | None = None,
         streams: dict[str, Any] | None = None) -> dict[str, Any]:
    """The checkpoint of instant k (t = t0 + k h), written atomically to `path` when given; `run`
    names the run it belongs to (the scenario's and the FMUs' SHA-256: what --resume must match),
    `streams` the timed lines' draws (cosim/timing.py), and the seal covers it all."""
    data = {"format": FORMAT, "k": k, "t_ns": t, "period_ns": period_ns, "run": run or {},
            "units": {u.name: base64.b64encode(get_state(inst)).decode() for u, inst in zip(units, insts)},
            "inputs": [buf.values.tolist() for buf in set_bufs],
            "lines": [{"queue": [[a, s, v.tolist()] for a, s, v in ln.queue],
                       "current": None if ln.current is None else ln.current.tolist()} for ln in lines],
            "streams": {name: s.state() for name, s in (streams or {}).items()}}
    data["seal"] = seal_of(data)
    if path:
        fd, tmp = tempfile.mkstemp(prefix=f".{Path(path).name}.", suffix=".part", dir=Path(path).parent)
        with open(fd, "w") as f:
            f.write(json.dumps(data))
        Path(tmp).replace(path)
    return data


def _refuse_constant(name: str) -> NoReturn:
    raise ValueError(f"{name} is not a number a checkpoint holds")


def load(path: Path, file_key: str = "--resume") -> dict[str, Any]:
    """A checkpoint file someone hands over: a regular file of at most MAX_BYTES, JSON without NaN
    or Infinity, not nested deeper than a checkpoint is, its seal intact (UserError otherwise)."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError:
        raise UserError("checkpoint file not found", file=str(path), key=file_key) from None
    if not stat.S_ISREG(st.st_mode):
        raise UserError("not a regular file (a device, a pipe or a folder is no checkpoint)", file=str(path),
                        key=file_key)
    if st.st_size > MAX_BYTES:
        raise UserError(f"{st.st_size} bytes: larger than a checkpoint ({MAX_BYTES})", file=str(path), key=file_key)
    try:
        data = json.loads(path.read_bytes()[:MAX_BYTES + 1], parse_constant=_refuse_constant)
    except RecursionError:
        raise UserError("not a checkpoint (nested too deep)", file=str(path), key=file_key) from None
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise UserError(f"not a readable checkpoint ({str(exc)[:80]})", file=str(path), key=file_key) from None
    if not isinstance(data, dict) or data.get("seal") != seal_of(data):
        raise UserError("not a checkpoint mocosim wrote, or one edited since (its seal does not match its contents)",
                        file=str(path), key=file_key)
    return data


def resume_step(ck: dict[str, Any], K: int, h: int, t0: int, n_units: int) -> int:
    """The step a checkpoint resumes at, if it is one of this run (UserError naming --resume)."""
    try:
        k, t = int(ck["k"]), int(ck["t_ns"])
        units, lines, inputs = ck["units"], ck["lines"], ck["inputs"]
        ok = (ck.get("format") == FORMAT and 0 <= k < K and t == t0 + k * h and isinstance(units, dict)
              and isinstance(lines, list) and isinstance(inputs, list) and len(inputs) == n_units)
    except (KeyError, TypeError, ValueError):
        ok = False
    if not ok:
        raise UserError(f"not a checkpoint of this run (its step must be in [0, {K}) at t = t0 + k h, with "
                        "every unit's state)", key="--resume")
    return k


def _decoded(ck: dict[str, Any], units: Sequence[Any], set_bufs: Sequence[Any],
             lines: Sequence[Any]) -> tuple[list[bytes], list[np.ndarray], list[Any]]:
    """The checkpoint's unit states, input buffers and connection contents, each shaped as this
    scenario's (UserError when one does not fit)."""
    try:
        states = [base64.b64decode(ck["units"][u.name], validate=True) for u in units]
        inputs = [np.asarray(v, dtype=float).reshape(buf.values.shape) for buf, v in zip(set_bufs, ck["inputs"])]
        held = []
        for ln, saved in zip(lines, ck["lines"]):
            width = len(ln.dst_slots)
            queue = collections.deque((int(a), int(s), np.asarray(v, dtype=float).reshape(width))
                                      for a, s, v in saved["queue"])
            cur = None if saved["current"] is None else np.asarray(saved["current"], dtype=float).reshape(width)
            held.append((queue, cur))
    except (KeyError, TypeError, ValueError, binascii.Error):
        raise UserError("the checkpoint's states, inputs or connections do not fit this scenario",
                        key="--resume") from None
    return states, inputs, held


def _plausible(t: int, inputs: list[np.ndarray], held: list[Any]) -> bool:
    """Every value finite, every queued sample sent by t and arriving at t or after."""
    return (all(np.isfinite(v).all() for v in inputs)
            and all(cur is None or np.isfinite(cur).all() for _, cur in held)
            and all(np.isfinite(v).all() and a >= t and s <= t for queue, _ in held for a, s, v in queue))


def restore(ck: dict[str, Any], period_ns: int, units: Sequence[Any], insts: Sequence[Any], set_bufs: Sequence[Any],
            lines: Sequence[Any], streams: dict[str, Any] | None = None) -> None:
    """Put the checkpoint's states, input buffers, connection contents and timed lines' draws
    back, after checking that every part fits this scenario (nothing is changed when one does not)."""
    streams = streams or {}
    saved_streams = ck.get("streams", {})
    if ck.get("period_ns") != period_ns or set(ck["units"]) != {u.name for u in units} \
            or len(ck["lines"]) != len(lines) or not isinstance(saved_streams, dict) \
            or set(saved_streams) != set(streams):
        raise UserError("the checkpoint does not belong to this scenario", key="--resume")
    states, inputs, held = _decoded(ck, units, set_bufs, lines)
    if not _plausible(int(ck.get("t_ns", 0)), inputs, held):
        raise UserError("the checkpoint holds a value that is not finite, or a sample that arrives before or was "
                        "sent after its instant", key="--resume")
    _restore_streams(streams, saved_streams)
    for u, inst, state in zip(units, insts, states):
        try:
            set_state(inst, state)
        except RunError as exc:  # a state the unit refuses (crafted, or of another build of it)
            raise UserError(f"the checkpoint's state of unit {u.name} is refused by the unit: {exc.message}",
                            key="--resume") from None
    for buf, values in zip(set_bufs, inputs):
        buf.values[:] = values
    for ln, (queue, cur) in zip(lines, held):
        ln.queue, ln.current = queue, cur


def _restore_streams(streams: dict[str, Any], saved: dict[str, Any]) -> None:
    """Each timed line's draws from where the checkpoint left them (UserError for a state that is not one)."""
    for name, stream in streams.items():
        try:
            stream.restore(saved[name])
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise UserError(f"the checkpoint's draws of line {name!r} are not a state of its timing model "
                            f"({str(exc)[:80]})", key="--resume") from None
