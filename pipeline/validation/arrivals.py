"""What a receiver held along a run whose line was timed (a delay drawn per sample, losses): from the
log's /timing/<line> channel (each sample's send instant, delay and whether it was lost), by the
master's rule written here again from its definition: at any instant tau the receiver holds the
sample sent last among those not lost that arrived by tau (s_j + d_j <= tau).
"""
from __future__ import annotations

import numpy as np

from ..log import log_contract as LC
from ..log.logreader import RunLog


def line_draws(log: RunLog, line: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(send instants [ns], delays [ns], lost) of a timed line, None when the log has none."""
    sig = log.signals.get(f"{LC.TIMING}/{line}")
    if sig is None or "data" not in sig.fields or not len(sig.t_ns) or sig.fields["data"].shape[1] < 2:
        return None
    data = sig.fields["data"]
    return sig.t_ns.astype(np.int64), np.rint(data[:, 0] * 1e9).astype(np.int64), data[:, 1] != 0


def taken_inside(t_ns: np.ndarray, send_ns: np.ndarray, delay_ns: np.ndarray, lost: np.ndarray) -> list[list]:
    """Per step k of the grid t_ns (k = 0 .. K-1): the samples taken strictly inside (t_k, t_k+1), as
    [(arrival [ns], the sample's index)], in time order; a sample taken at an instant itself starts
    the step. Samples are indexed as sent (send_ns increasing)."""
    arrive = np.where(lost, np.iinfo(np.int64).max, send_ns + delay_ns)
    order = np.argsort(arrive, kind="stable")
    best, p, out = -1, 0, []
    for k in range(len(t_ns) - 1):
        t, t1 = int(t_ns[k]), int(t_ns[k + 1])
        while p < len(order) and arrive[order[p]] <= t:   # arrived by t_k: the newest sent is held
            best = max(best, int(order[p]))
            p += 1
        inside = []
        while p < len(order) and arrive[order[p]] < t1:
            j = int(order[p])
            if j > best:
                # (two arrivals at one instant: the newest sent of them is taken there)
                if inside and inside[-1][0] == int(arrive[j]):
                    inside[-1] = (int(arrive[j]), j)
                else:
                    inside.append((int(arrive[j]), j))
                best = j
            p += 1
        out.append(inside)
    return out


def timing_facts(log: RunLog) -> dict[str, float]:
    """Each timed line's measured timing [s]: its delays' range, mean and std over the samples that
    arrived, the share lost, the number of samples sent (`<line>_delay_min_s`, ...)."""
    out: dict[str, float] = {}
    prefix = LC.TIMING + "/"
    for topic in sorted(log.signals):
        if not topic.startswith(prefix):
            continue
        draws = line_draws(log, topic[len(prefix):])
        if draws is None:
            continue
        line = topic[len(prefix):]
        _, d, lost = draws
        came = d[~lost] * 1e-9
        out[f"{line}_samples"] = float(len(d))
        out[f"{line}_lost"] = float(lost.mean())
        data = log.signals[topic].fields["data"]
        if data.shape[1] >= 4 and np.any(data[:, 2]):  # the sender's compute time (an overrun model)
            out[f"{line}_compute_max_s"] = float(data[:, 2].max())
            out[f"{line}_overruns"] = float(np.count_nonzero(data[:, 3]))
        if len(came):
            out.update({f"{line}_delay_min_s": float(came.min()), f"{line}_delay_max_s": float(came.max()),
                        f"{line}_delay_mean_s": float(came.mean()), f"{line}_delay_std_s": float(came.std())})
    return out
