"""Sensing: the velocity noise's random stream, and the velocity from the measured position
(numerical differentiation with an optional filter)."""
from __future__ import annotations

import math

import numpy as np

from .block import Block, Param, Port


_MASK = (1 << 64) - 1


def _mix(z: int) -> int:
    """splitmix64: z + the golden-ratio increment, then its finaliser (mod 2^64)."""
    z = (z + 0x9E3779B97F4A7C15) & _MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return z ^ (z >> 31)


def standard_normals(seed: int, t_ns: int, n: int) -> np.ndarray:
    """n independent N(0, 1) draws for (seed, t in ns): counter-based, so the same at every
    evaluation of an instant, in every process, and in the C++ plant (fmus/native/plant.cpp):
    key = mix(mix(seed) ^ t_ns); draw i from u1, u2 = the top 53 bits of mix(key + 2i + 1),
    mix(key + 2i + 2), as (k + 1/2) 2^-53 in (0, 1); Box-Muller: sqrt(-2 ln u1) cos(2 pi u2)."""
    key = _mix(_mix(seed & _MASK) ^ (t_ns & _MASK))
    out = np.empty(n)
    for i in range(n):
        u1 = ((_mix((key + 2 * i + 1) & _MASK) >> 11) + 0.5) * 2.0 ** -53
        u2 = ((_mix((key + 2 * i + 2) & _MASK) >> 11) + 0.5) * 2.0 ** -53
        out[i] = math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
    return out


class Differentiator(Block):
    """dq_est(t_k) = y_k, y_k = y_{k-1} + alpha (raw_k - y_{k-1}), raw_k = (q_k - q_{k-1}) / h,
    alpha = h / (T_f + h) (T_f = 0: the plain backward difference). Before two samples, 0."""

    name = "differentiator"
    title = "Velocity by backward difference of the position (first-order filter)"
    equations = "§14.7"
    kind = "filter"
    needs_model = False
    params = (Param("T_f", 0.0, 1, "s", "filter time constant (0: none)"),)
    inputs = (Port("q", "n", "rad", "measured position"),)
    outputs = (Port("dq", "n", "rad/s", "estimated velocity"),)

    def initial_state(self) -> np.ndarray:
        return np.zeros(2 * self.n + 2)  # q_prev, y_prev, h_prev, started

    def _estimate(self, q: np.ndarray, x: np.ndarray) -> np.ndarray:
        n = self.n
        q_prev, y_prev, h, started = x[:n], x[n:2 * n], x[2 * n], x[2 * n + 1]
        if not started or h <= 0:
            return np.zeros(n)
        raw = (q - q_prev) / h
        alpha = h / (float(self.p["T_f"]) + h)
        return np.asarray(y_prev + alpha * (raw - y_prev))

    def output(self, t: float, u: dict[str, np.ndarray], x: np.ndarray) -> dict[str, np.ndarray]:
        return {"dq": self._estimate(u["q"], x)}

    def update(self, t: float, u: dict[str, np.ndarray], x: np.ndarray, h: float) -> np.ndarray:
        y = self._estimate(u["q"], x)
        return np.concatenate([u["q"], y, [h, 1.0]])
