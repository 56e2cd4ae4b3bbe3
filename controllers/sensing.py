"""Velocity from the measured position: numerical differentiation with an optional filter."""
from __future__ import annotations

import numpy as np

from .block import Block, Param, Port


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

    def initial_state(self):
        return np.zeros(2 * self.n + 2)  # q_prev, y_prev, h_prev, started

    def _estimate(self, q, x):
        n = self.n
        q_prev, y_prev, h, started = x[:n], x[n:2 * n], x[2 * n], x[2 * n + 1]
        if not started or h <= 0:
            return np.zeros(n)
        raw = (q - q_prev) / h
        alpha = h / (float(self.p["T_f"]) + h)
        return y_prev + alpha * (raw - y_prev)

    def output(self, t, u, x):
        return {"dq": self._estimate(u["q"], x)}

    def update(self, t, u, x, h):
        y = self._estimate(u["q"], x)
        return np.concatenate([u["q"], y, [h, 1.0]])
