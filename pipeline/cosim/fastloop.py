"""The master's compiled hot path (fastloop.c): the instants of a run, a chunk at a time, for
the common case: every unit an FMI 2 binary, one rate, every latency a whole number of periods,
and observers that take the instants' outputs as rows (`on_instants`). Python plans, sets up,
checkpoints, handles every fault (rebuilt from what the C loop reports, with the Python master's
own messages) and every other case; the semantics are Master._run's (tests/test_fastloop.py
runs the same systems both ways and compares every value and every end).

The library is compiled once per version of fastloop.c into the FMU cache (a C compiler is
needed; without one the Python loop runs). MOCOSIM_FASTLOOP=0 turns it off.
"""
from __future__ import annotations

import ctypes as C
import hashlib
import os
import shutil
import subprocess
from pathlib import Path
import collections
import sys
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

if TYPE_CHECKING:
    from .fmi import Buffer, FmuInstance
    from .master import Guards, Master

SOURCE = Path(__file__).resolve().parent / "fastloop.c"
FLAGS = ["-O2", "-shared", "-fPIC", "-std=c99", "-D_POSIX_C_SOURCE=199309L"]
CHUNK = 128  # instants per call: what a signal may wait for (about 2 ms of the panda loop)

P64 = C.POINTER(C.c_int64)
PD = C.POINTER(C.c_double)
PU = C.POINTER(C.c_uint)


class _Unit(C.Structure):
    """A unit: its component, fmi2SetReal (same signature as fmi2GetReal) and fmi2DoStep, its input
    buffer (set_vr, set_n, set_val: the master's numpy array), the delayed lines into it, its period [s]."""
    _fields_ = [("comp", C.c_void_p), ("set", C.c_void_p), ("step", C.c_void_p), ("set_vr", PU),
                ("set_n", C.c_int64), ("set_val", PD), ("n_delayed_in", C.c_int64), ("delayed_in", P64),
                ("h_s", C.c_double)]


class _Seg(C.Structure):
    """A segment: its unit, fmi2GetReal, the value references and its slice of the outputs array; whether
    its inputs are set first; the latency-0 copies it feeds, the units they write into, its delayed lines."""
    _fields_ = [("unit", C.c_int64), ("get", C.c_void_p), ("vr", PU), ("n", C.c_int64), ("val", PD),
                ("must_set", C.c_int64), ("n_copies", C.c_int64), ("copies", P64), ("n_recv", C.c_int64),
                ("recv", P64), ("n_lines", C.c_int64), ("lines", P64)]


class _Copy(C.Structure):
    """A latency-0 line: dst[dst_slots[j]] = src[src_slots[j]], j < m."""
    _fields_ = [("dst", PD), ("src", PD), ("dst_slots", P64), ("src_slots", P64), ("m", C.c_int64)]


class _Line(C.Structure):
    """A delayed line and its queue: a ring of `cap` entries of m values with arrival and send times [ns];
    latency [ns]; `first`: the first value sent is held until it arrives; the value held (current)."""
    _fields_ = [("src", PD), ("src_idx", P64), ("m", C.c_int64), ("dst_slots", P64), ("latency", C.c_int64),
                ("first", C.c_int64), ("cap", C.c_int64), ("arrive", P64), ("sent", P64), ("ring", PD),
                ("head", C.c_int64), ("count", C.c_int64), ("has_current", C.c_int64), ("current", PD),
                ("fresh", C.c_int64)]


class _Guard(C.Structure):
    """A divergence guard: |outputs[j]| <= bound for start <= j < stop."""
    _fields_ = [("start", C.c_int64), ("stop", C.c_int64), ("bound", C.c_double)]


class _Loop(C.Structure):
    """The run: the tables, the receivers' flags, the outputs array, when each segment was last read
    [ns], t0 and h [ns], the last instant K, the start and limit of the wall clock [s] (limit < 0: none)."""
    _fields_ = [("nU", C.c_int64), ("nS", C.c_int64), ("nL", C.c_int64), ("nG", C.c_int64), ("n_out", C.c_int64),
                ("units", C.POINTER(_Unit)), ("segs", C.POINTER(_Seg)), ("copies", C.POINTER(_Copy)),
                ("lines", C.POINTER(_Line)), ("guards", C.POINTER(_Guard)), ("unsent", C.POINTER(C.c_int8)),
                ("dirty", C.POINTER(C.c_int8)), ("outputs", PD), ("stamps", P64), ("t0", C.c_int64),
                ("h", C.c_int64), ("K", C.c_int64), ("wall0", C.c_double), ("wall_limit", C.c_double)]


class Outcome(C.Structure):
    """What one call did: rows observed, the run's steps, the instant it ended at and, for a
    fault, its kind (FAULTS), the segment, guard or unit, and the FMI status."""
    _fields_ = [("rows", C.c_int64), ("steps", C.c_int64), ("k", C.c_int64), ("kind", C.c_int64),
                ("which", C.c_int64), ("status", C.c_int64)]


# what stopped a call (Outcome.kind; 0: nothing), by code: fastloop.c returns them by these names
FAULT = {"set before get": 1, "get": 2, "non-finite": 3, "guard": 4, "set": 5, "step": 6, "wall": 7, "queue": 8}
FAULTS = {code: name for name, code in FAULT.items()}

# the structs fastloop.c walks, in C's order and names; the C definitions are generated from these
# (header(), included by fastloop.c as fastloop_structs.h), so both sides read one layout, and the
# library's sizes are checked against these at load
STRUCTS = {"Unit": _Unit, "Seg": _Seg, "Copy": _Copy, "Line": _Line, "Guard": _Guard, "Loop": _Loop,
           "Outcome": Outcome}
_FUNCTIONS = {("Unit", "set"): "get_real_fn", ("Unit", "step"): "step_fn", ("Seg", "get"): "get_real_fn"}
_C_TYPES: dict[Any, str] = {C.c_void_p: "void *", C.c_int64: "int64_t", C.c_double: "double", PU: "const unsigned int *",
            PD: "double *", P64: "int64_t *", C.POINTER(C.c_int8): "int8_t *",
            **{C.POINTER(cls): f"{name} *" for name, cls in STRUCTS.items()}}


def header() -> str:
    """fastloop_structs.h: the FMI 2 function types, every struct of STRUCTS and the fault codes."""
    out = ["/* Generated by pipeline/cosim/fastloop.py (STRUCTS, FAULT): do not edit. */", "#include <stddef.h>",
           "#include <stdint.h>",
           "typedef int (*get_real_fn)(void *c, const unsigned int *vr, size_t n, double *v);  /* also fmi2SetReal */",
           "typedef int (*step_fn)(void *c, double t, double h, int no_set_prior);"]
    for name, cls in STRUCTS.items():
        fields = "".join(f"  {_FUNCTIONS.get((name, f[0]), _C_TYPES[f[1]])} {f[0]};\n".replace("* ", "*")
                         for f in cls._fields_)
        out.append(f"typedef struct {{\n{fields}}} {name};")
    out.append("enum { " + ", ".join(f"FAULT_{n.upper().replace(' ', '_').replace('-', '_')} = {c}"
                                     for n, c in FAULT.items()) + " };")
    out.append("static const int64_t MOCOSIM_FASTLOOP_SIZES[] = {"
               + ", ".join(f"sizeof({n})" for n in STRUCTS) + "};")
    return "\n".join(out) + "\n"


def _sizes_match(dll: C.CDLL) -> bool:
    """The library's struct sizes are ctypes' (a library built from another layout is not used)."""
    dll.mocosim_fastloop_sizeof.argtypes = [C.c_int64]
    dll.mocosim_fastloop_sizeof.restype = C.c_int64
    return all(dll.mocosim_fastloop_sizeof(i) == C.sizeof(cls) for i, cls in enumerate(STRUCTS.values()))


_LIB: dict[Path, C.CDLL] = {}


def library(cache_dir: Path) -> C.CDLL | None:
    """The compiled hot path (ctypes), or None without a C compiler (or when turned off)."""
    if os.environ.get("MOCOSIM_FASTLOOP", "1") == "0":
        return None
    structs = header()
    code = SOURCE.read_bytes() + structs.encode()
    digest = hashlib.sha256(code + " ".join(FLAGS).encode()).hexdigest()[:16]
    lib = Path(cache_dir) / "native" / f"mocosim_fastloop_{digest}.so"
    if lib not in _LIB:
        if not lib.is_file():
            cc = shutil.which("cc") or shutil.which("gcc")
            if cc is None:
                return None
            from mocosim.fmus.files import build_once

            def compile_c(tmp: Path, work: Path) -> bool:  # quietly: without the library the Python loop runs
                (work / "fastloop_structs.h").write_text(structs)
                return subprocess.run([cc, *FLAGS, f"-I{work}", str(SOURCE), "-o", str(tmp)],
                                      capture_output=True).returncode == 0

            if not build_once(lib, compile_c):  # concurrent runs compile once
                return None
        try:
            dll = C.CDLL(str(lib))  # the GIL is released during a call: a Python unit takes it itself
        except OSError:  # not a library (a broken build): the Python loop runs; the next call builds it again
            lib.unlink(missing_ok=True)
            return None
        if not _sizes_match(dll):
            sys.stderr.write(f"notice: the compiled loop {lib.name} lays out its tables otherwise than this code: the "
                             "Python loop runs\n")
            return None
        dll.mocosim_fastloop_run.argtypes = [C.POINTER(_Loop), C.c_int64, C.c_int64, PD, C.POINTER(Outcome)]
        dll.mocosim_fastloop_run.restype = C.c_int
        _LIB[lib] = dll
    from mocosim.fmus.files import used

    used(lib)  # (the cache prunes the least recently used)
    return _LIB[lib]


def _ptr(a: np.ndarray, kind: Any) -> Any:
    return a.ctypes.data_as(kind)


def _address(fn: Any) -> int:
    """The address of a ctypes function or pointer."""
    return int(C.cast(fn, C.c_void_p).value or 0)


class FastLoop:
    """The C loop's view of one run: every table it walks, with the arrays they point at kept
    alive here. `load` takes the delayed lines' contents and the receivers' flags from the
    Python master, `store` gives the lines back (for a checkpoint)."""

    def __init__(self, dll: C.CDLL, master: Master, insts: list[FmuInstance], get_bufs: list[Buffer],
                 set_bufs: list[Buffer], guards: "Guards", K: int, wall0: float) -> None:
        self.dll, self.master = dll, master
        self.sinks: list[Callable[[int, np.ndarray], None]] = []  # the observers' rows (the master's)
        keep: list[Any] = []
        self._keep = keep

        def arr(values: Any, dtype: Any = np.int64) -> np.ndarray:
            a = np.ascontiguousarray(np.asarray(values, dtype=dtype))
            a = a if a.size else np.zeros(1, dtype=dtype)
            keep.append(a)
            return a

        seg_calls = master._seg_plan
        lines = master.lines
        delayed = [ln for ln in lines if not ln.direct]
        self.delayed = delayed
        d_index = {id(ln): j for j, ln in enumerate(delayed)}
        outputs = master.outputs
        units = (_Unit * len(insts))()
        for i, (inst, buf) in enumerate(zip(insts, set_bufs)):
            din = arr([d_index[id(ln)] for ln in master.delayed_into[i]])
            units[i] = _Unit(_address(inst.fmu.component), _address(inst._set_raw), _address(inst._step_raw),
                             C.cast(buf.vr, PU), buf.n, _ptr(buf.values, PD), len(master.delayed_into[i]),
                             _ptr(din, P64), master.periods[i] * 1e-9)
        copies: list[_Copy] = []
        segs = (_Seg * len(seg_calls))()
        line_tabs = (_Line * max(len(delayed), 1))()
        a_of = [a for a, _ in master.output_slices]
        for k, call in enumerate(seg_calls):
            buf = get_bufs[k]
            mine = [ln for ln in lines if ln.src_seg == k]
            cidx = []
            for ln in mine:
                if ln.direct:
                    dst = set_bufs[ln.dst_unit].values
                    cidx.append(len(copies))
                    copies.append(_Copy(_ptr(dst, PD), _ptr(outputs[a_of[k]:], PD),
                                        _ptr(arr(ln.dst_slots), P64), _ptr(arr(ln.src_idx), P64), len(ln.src_idx)))
            recv = sorted({ln.dst_unit for ln in mine if ln.direct})
            lidx = [d_index[id(ln)] for ln in mine if not ln.direct]
            segs[k] = _Seg(call.unit, _address(insts[call.unit]._get_raw), C.cast(buf.vr, PU), buf.n,
                           _ptr(outputs[a_of[k]:], PD), int(call.must_set), len(cidx), _ptr(arr(cidx), P64),
                           len(recv), _ptr(arr(recv), P64), len(lidx), _ptr(arr(lidx), P64))
        copy_tab = (_Copy * max(len(copies), 1))(*copies)
        guard_tab = (_Guard * max(len(guards), 1))(*[_Guard(sl.start, sl.stop, bound) for sl, bound, _ in guards])
        self.unsent = arr(master._unsent, np.int8)
        self.dirty = arr(master._dirty, np.int8)
        self.stamps = arr(master.seg_stamp)
        self.line_tabs = line_tabs
        for j, ln in enumerate(delayed):
            m = len(ln.src_idx)
            line_tabs[j] = _Line(_ptr(outputs[a_of[ln.src_seg]:], PD), _ptr(arr(ln.src_idx), P64), m,
                                 _ptr(arr(ln.dst_slots), P64), ln.latency_ns, int(ln.initial == "first"))
        h = master.system.period_ns
        limit = master.wall_limit_s
        self.loop = _Loop(len(insts), len(seg_calls), len(delayed), len(guards), len(outputs), units, segs, copy_tab,
                          line_tabs, guard_tab, _ptr(self.unsent, C.POINTER(C.c_int8)),
                          _ptr(self.dirty, C.POINTER(C.c_int8)), _ptr(outputs, PD), _ptr(self.stamps, P64),
                          master.system.start_ns, h, K, wall0, -1.0 if limit is None else float(limit))
        keep += [units, segs, copy_tab, guard_tab, line_tabs]
        self.rows = np.empty((CHUNK, max(len(outputs), 1)))
        self.outcome = Outcome()

    def load(self) -> bool:
        """The delayed lines' queues, held values and flags from the Python master; False when a
        queue is not what a run of this system makes (a crafted checkpoint: the Python loop
        takes it as it is)."""
        h = self.master.system.period_ns
        self.line_arrays = []
        for j, ln in enumerate(self.delayed):
            m = len(ln.src_idx)
            q = list(ln.queue)
            if any(a != s + ln.latency_ns for a, s, _ in q) or any(b[1] <= a[1] for a, b in zip(q, q[1:])):
                return False
            cap = ln.latency_ns // h + 2 + len(q)
            arrive, sent, ring = np.zeros(cap, np.int64), np.zeros(cap, np.int64), np.zeros((cap, max(m, 1)))
            for e, (a, s, v) in enumerate(q):
                arrive[e], sent[e], ring[e, :m] = a, s, v
            current = np.zeros(max(m, 1)) if ln.current is None else np.array(ln.current, dtype=float)
            self.line_arrays.append((arrive, sent, ring, current))
            t = self.line_tabs[j]
            t.cap, t.arrive, t.sent, t.ring = cap, _ptr(arrive, P64), _ptr(sent, P64), _ptr(ring, PD)
            t.head, t.count, t.has_current, t.current = 0, len(q), int(ln.current is not None), _ptr(current, PD)
            t.fresh = int(ln.fresh)
        self.unsent[:len(self.master._unsent)] = self.master._unsent
        self.dirty[:len(self.master._dirty)] = self.master._dirty
        return True

    def store(self) -> None:
        """The delayed lines' contents back into the Python master's lines."""
        for j, ln in enumerate(self.delayed):
            t, (arrive, sent, ring, current) = self.line_tabs[j], self.line_arrays[j]
            at = [(t.head + e) % t.cap for e in range(t.count)]  # a line carries m >= 1 elements: a row each
            ln.queue = collections.deque((int(arrive[e]), int(sent[e]), ring[e].copy()) for e in at)
            ln.current = current.copy() if t.has_current else None
            ln.fresh = bool(t.fresh)
        self.master._unsent[:] = [bool(x) for x in self.unsent[:len(self.master._unsent)]]
        self.master._dirty[:] = [bool(x) for x in self.dirty[:len(self.master._dirty)]]

    def run(self, k_from: int, k_to: int, steps: int) -> Outcome:
        """Instants k_from .. k_to - 1 (at most CHUNK): rows[:outcome.rows] are their outputs."""
        o = self.outcome
        o.steps = steps
        self.dll.mocosim_fastloop_run(C.byref(self.loop), k_from, k_to, _ptr(self.rows, PD), C.byref(o))
        return o
