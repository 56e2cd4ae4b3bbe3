"""Timing models of a connection: a delay that varies from sample to sample and samples that are lost.

A line (one message: the connections that share its name) draws, for each instant t_k it sends
at, a delay d_k [ns] and whether the sample is lost, from its own seeded streams:
  fixed    d_k = low
  uniform  d_k uniform on the integers low..high (the master's resolution is 1 ns)
  normal   d_k = round(mean + std N(0, 1)), clipped to [low, high]
  trace    d_k = trace[k mod len(trace)] (a recorded sequence, replayed in order)
  loss     bernoulli: lost with probability p, each sample alone; gilbert: a two-state chain, good
           -> bad with probability p, bad -> good with r, lost in the bad state (bursts; on average
           p / (p + r) of the samples)
A sender's compute time c_k (Compute: the same distributions, a deadline D and a policy) adds to the
delay of its line: the output computed from the inputs at t_k leaves at t_k + c_k (late, and skip
when c_k <= D), or never when c_k > D under skip (the period's output is skipped: the receiver keeps
the last one). Each period's job is released at its instant whatever the last one did (no queue).

A sender whose clock drifts (Clock: drift_ppm against the receiver's, its nominal period H) acts at
its own instants tau_j = t_0 + j H / (1 + drift): at each it reads the newest sample of its inputs
(taken at a master instant) and its output leaves then. In the master it is evaluated at the
instant t_k before tau_j and its output's delay grows by tau_j - t_k, the first of its instants in
[t_k, t_k + H); a period holding none of its instants (a slow clock) sends nothing, the second of
two (a fast clock, with the same inputs) is not computed again.
The delay, the loss and the compute time have their own streams (numpy PCG64 from SeedSequence(seed, the line's
name), drawn BLOCK samples at a time), and both are drawn for every sample, so one line's draws
do not depend on the others' or on whether a sample is lost. What the receiver holds is the master's (cosim/master.py): the
newest sample by send time among those that have arrived.
"""
from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Callable, Iterable

import numpy as np

DISTS = ("fixed", "uniform", "normal", "trace")
BLOCK = 256  # samples drawn at once (a checkpoint keeps the generators' states at the block's start)
LOSS_MODELS = ("none", "bernoulli", "gilbert")


POLICIES = ("late", "skip")


@dataclass(frozen=True)
class Clock:
    """A sender's clock against the receiver's: drift_ppm fast (> 0) or slow, its nominal period
    H [ns] and its start t_0 [ns]."""
    drift_ppm: float
    period_ns: int
    start_ns: int = 0

    def first_instant(self, t_ns: int) -> int:
        """Its first instant at or after t_ns [ns] (t_0 + j H / (1 + drift), floored to the ns)."""
        q = Fraction(self.period_ns) / (1 + Fraction(str(self.drift_ppm)) / 1_000_000)
        j = math.ceil(Fraction(t_ns - self.start_ns) / q)
        return self.start_ns + math.floor(j * q)

    def problem(self) -> str:
        if not (math.isfinite(self.drift_ppm) and abs(self.drift_ppm) < 1e5):
            return f"a clock's drift is a finite number of ppm below 10^5, got {self.drift_ppm}"
        if self.period_ns <= 0:
            return f"a clock's period is > 0, got {self.period_ns} ns"
        return ""


@dataclass(frozen=True)
class Compute:
    """A sender's compute time per sample [ns] (its distribution as Timing's delay), its deadline
    (0: none) and what an overrun does (POLICIES)."""
    dist: str = "fixed"
    low_ns: int = 0
    high_ns: int = 0
    mean_ns: float = 0.0
    std_ns: float = 0.0
    trace_ns: tuple[int, ...] = ()
    deadline_ns: int = 0
    policy: str = "late"

    def problem(self) -> str:
        """What is wrong with it, in words ("" when nothing is)."""
        if self.policy not in POLICIES:
            return f"an overrun's policy is late or skip, got {self.policy!r}"
        if self.policy == "skip" and self.deadline_ns <= 0:
            return "skip needs a deadline > 0"
        return _dist_problem(self.dist, self.low_ns, self.high_ns, self.mean_ns, self.std_ns, self.trace_ns)

    @property
    def max_ns(self) -> int:
        return max(self.trace_ns) if self.dist == "trace" else (self.low_ns if self.dist == "fixed" else self.high_ns)


def _dist_problem(dist: str, low: int, high: int, mean: float, std: float, trace: tuple[int, ...]) -> str:
    if dist not in DISTS:
        return f"dist must be one of {', '.join(DISTS)}, got {dist!r}"
    if dist == "trace" and (not trace or min(trace) < 0):
        return "a trace needs at least one delay, none negative"
    if dist in ("uniform", "normal") and not 0 <= low <= high:
        return f"needs 0 <= low <= high, got low {low} ns and high {high} ns"
    if dist == "normal" and not (std >= 0 and np.isfinite(mean)):
        return f"needs a finite mean and std >= 0, got mean {mean} ns and std {std} ns"
    return ""


def _block(rng: np.random.Generator, dist: str, low: int, high: int, mean: float, std: float) -> list[int]:
    """BLOCK draws of a distribution (uniform, normal; zeros for fixed and trace, read elsewhere)."""
    if dist == "uniform":
        return rng.integers(low, high, size=BLOCK, endpoint=True).tolist()
    if dist == "normal":
        return np.clip(np.rint(mean + std * rng.standard_normal(BLOCK)), low, high).astype(np.int64).tolist()
    return [0] * BLOCK


def _value(dist: str, drawn: int, low: int, trace: tuple[int, ...], k: int) -> int:
    """The k-th value of a distribution given its block's draw."""
    if dist in ("uniform", "normal"):
        return drawn
    if dist == "trace":
        return trace[k % len(trace)]
    return low


@dataclass(frozen=True)
class Timing:
    """A line's timing model (the System's; the scenario's `latency:` expands into it) [ns]."""
    line: str                      # its name: connections with one name share its draws
    dist: str = "fixed"            # DISTS
    low_ns: int = 0
    high_ns: int = 0
    mean_ns: float = 0.0           # normal
    std_ns: float = 0.0            # normal
    trace_ns: tuple[int, ...] = ()  # trace
    loss_model: str = "none"       # LOSS_MODELS
    loss_p: float = 0.0            # bernoulli: P(lost); gilbert: P(good -> bad)
    loss_r: float = 0.0            # gilbert: P(bad -> good)
    seed: int = 0
    compute: Compute | None = None  # the sender's compute time (an overrun model), added to the delay
    clock: Clock | None = None      # the sender's clock, drifting: its instants' offset added to the delay

    @property
    def min_ns(self) -> int:
        """The shortest delay it can draw."""
        return min(self.trace_ns) if self.dist == "trace" else self.low_ns

    @property
    def max_ns(self) -> int:
        """The longest delay it can draw (its compute time's included)."""
        own = max(self.trace_ns) if self.dist == "trace" else (self.low_ns if self.dist == "fixed" else self.high_ns)
        return own + (self.compute.max_ns if self.compute is not None else 0) + (
            self.clock.period_ns if self.clock is not None else 0)

    def off_grid(self, period_ns: int) -> bool:
        """Whether some delay it can draw is not a whole number of `period_ns` (it can then arrive
        inside the receiver's step)."""
        if self.clock is not None or (self.compute is not None and self.compute.max_ns):
            return True
        if self.dist == "trace":
            return any(d % period_ns for d in self.trace_ns)
        return bool(self.low_ns % period_ns) or self.max_ns > self.low_ns

    def problem(self) -> str:
        """What is wrong with it, in words ("" when nothing is)."""
        wrong = _dist_problem(self.dist, self.low_ns, self.high_ns, self.mean_ns, self.std_ns, self.trace_ns)
        if wrong:
            return wrong
        if self.compute is not None and self.compute.problem():
            return "compute time: " + self.compute.problem()
        if self.clock is not None and self.clock.problem():
            return self.clock.problem()
        if self.loss_model not in LOSS_MODELS:
            return f"loss model must be one of {', '.join(LOSS_MODELS[1:])}, got {self.loss_model!r}"
        if not (0.0 <= self.loss_p <= 1.0 and 0.0 <= self.loss_r <= 1.0):
            return f"loss probabilities must be in [0, 1], got p {self.loss_p} and r {self.loss_r}"
        if self.loss_model == "gilbert" and self.loss_p > 0 and self.loss_r == 0:
            return "a gilbert loss with r = 0 loses every sample after its first loss"
        return ""


class Stream:
    """A line's draws along a run, one per sending instant (the connections of the line, each
    pushing at that instant, get the same one); `listeners` are told each (t, delay, lost)."""

    def __init__(self, spec: Timing):
        self.spec = spec
        root = np.random.SeedSequence([int(spec.seed) & 0xFFFFFFFF, zlib.crc32(spec.line.encode())])
        delay_seq, loss_seq, compute_seq = root.spawn(3)
        self.delay_rng = np.random.Generator(np.random.PCG64(delay_seq))
        self.loss_rng = np.random.Generator(np.random.PCG64(loss_seq))
        self.compute_rng = np.random.Generator(np.random.PCG64(compute_seq))
        self.k = 0          # samples drawn (the trace's position)
        self.bad = False    # gilbert: the chain's state
        self.last: tuple[int, int, bool] | None = None  # (t, delay, lost) of the last instant drawn
        self.listeners: list[Callable[[int, str, int, bool, int, bool], None]] = []
        self._i: int = 0
        self._d: list[int] = []
        self._u: list[float] = []
        self._c: list[int] = []
        self._refill()

    def draw(self, t_ns: int) -> tuple[int, bool]:
        """(delay [ns], lost) of the sample sent at t_ns."""
        last = self.last
        if last is not None and last[0] == t_ns:
            return last[1], last[2]
        i = self._i
        if i == BLOCK:
            self._refill()
            i = 0
        s = self.spec
        d = _value(s.dist, self._d[i], s.low_ns, s.trace_ns, self.k)
        lost = self._lost(self._u[i])
        c, over = 0, False
        if s.compute is not None:
            cs = s.compute
            c = _value(cs.dist, self._c[i], cs.low_ns, cs.trace_ns, self.k)
            over = 0 < cs.deadline_ns < c
            lost = lost or (over and cs.policy == "skip")
            d += c
        if s.clock is not None:  # the sender acts at its own first instant of the period
            offset = s.clock.first_instant(t_ns) - t_ns
            lost = lost or offset >= s.clock.period_ns
            d += offset
        self._i = i + 1
        self.k += 1
        self.last = (t_ns, d, lost)
        for tell in self.listeners:
            tell(t_ns, s.line, d, lost, c, over)
        return d, lost

    def _refill(self) -> None:
        """The next BLOCK delays (for uniform and normal) and uniforms of the loss, drawn at once."""
        s = self.spec
        self._at_block = (self.delay_rng.bit_generator.state, self.loss_rng.bit_generator.state,
                          self.compute_rng.bit_generator.state)
        self._d = _block(self.delay_rng, s.dist, s.low_ns, s.high_ns, s.mean_ns, s.std_ns)
        self._u = self.loss_rng.random(BLOCK).tolist()  # for every sample: the stream does not depend on outcomes
        cs = s.compute
        self._c = _block(self.compute_rng, cs.dist, cs.low_ns, cs.high_ns, cs.mean_ns, cs.std_ns) if cs else []
        self._i = 0

    def _lost(self, u: float) -> bool:
        s = self.spec
        if s.loss_model == "bernoulli":
            return u < s.loss_p
        if s.loss_model == "gilbert":
            self.bad = (u < s.loss_p) if not self.bad else not (u < s.loss_r)
            return self.bad
        return False

    # ---- checkpoints ------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """Everything its next draws depend on, as JSON values."""
        return {"delay": self._at_block[0], "loss": self._at_block[1], "compute": self._at_block[2], "i": self._i,
                "k": self.k, "bad": self.bad, "last": None if self.last is None else list(self.last)}

    def restore(self, state: dict[str, Any]) -> None:
        """The state `state()` gave (ValueError, KeyError or TypeError when it is not one)."""
        i, k, bad, last = state["i"], state["k"], state["bad"], state["last"]
        if not (isinstance(k, int) and k >= 0 and isinstance(bad, bool) and isinstance(i, int) and 0 <= i <= BLOCK):
            raise ValueError("the stream's position or state is not one")
        self.delay_rng.bit_generator.state = state["delay"]
        self.loss_rng.bit_generator.state = state["loss"]
        self.compute_rng.bit_generator.state = state["compute"]
        self._refill()  # the block the checkpoint was in, drawn again
        self._i = i
        self.k, self.bad = k, bad
        if last is not None:
            t, d, lost = last
            if not (isinstance(t, int) and isinstance(d, int) and isinstance(lost, bool)):
                raise ValueError("the stream's last draw is not one")
            last = (t, d, lost)
        self.last = last


def streams(specs: Iterable[Timing]) -> dict[str, Stream]:
    """One Stream per line name (the specs of one name must be equal: ValueError otherwise)."""
    out: dict[str, Stream] = {}
    for spec in specs:
        if spec.line in out and out[spec.line].spec != spec:
            raise ValueError(f"line {spec.line!r} has two timing models")
        out.setdefault(spec.line, Stream(spec))
    return out
