"""A batch's summary: DIR/summary.csv (a row per run) and DIR/report.md with figures (PNG):
a stability map over two swept keys coloured by verdict (with the delay margin predicted for
the linearised loop when the keys are a latency and omega), a metric against the swept
values, and the pass count of every check."""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from ..scenario.schema import parse_duration

METRICS = ("max_error_after_half", "worst_V_increase", "rms_torque", "wall_s")


def _num(v):
    """A swept value as a number for plotting (durations in ms, numbers as they are)."""
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, (int, float)):
        return float(v)
    try:
        return parse_duration(v) / 1e6
    except (ValueError, TypeError):
        return None


def rows(jobs, summaries) -> tuple[list[str], list[dict]]:
    """The summary table of a batch: its header and a row per run (swept values, status, verdicts,
    metrics)."""
    by_id = {s["id"]: s for s in summaries}
    keys = list(dict.fromkeys(k for j in jobs for k in j.swept))
    checks = sorted({c for s in summaries for c in s.get("checks", {})})
    header = ["id", "base"] + keys + ["status", "passed"] + [f"check:{c}" for c in checks] + list(METRICS) + ["reason"]
    out = []
    for j in jobs:
        s = by_id.get(j.id)
        if s is None:
            out.append({"id": j.id, "base": j.base.name, **{k: j.swept.get(k) for k in keys}, "status": "not run",
                        "passed": ""})
            continue
        r = {"id": j.id, "base": j.base.name, **{k: j.swept.get(k) for k in keys}, "status": s.get("status"),
             "passed": s.get("passed")}
        for c in checks:
            r[f"check:{c}"] = s.get("checks", {}).get(c, "")
        for m in METRICS:
            v = s.get("metrics", {}).get(m, s.get(m))
            r[m] = "" if v is None else v
        r["reason"] = s.get("reason", "")
        r["why"] = s.get("why", {})  # failing check -> its detail (report.md only)
        r["first"] = s.get("first", {})  # failing check -> its first violation [s] (report.md only)
        out.append(r)
    return header, out


def write_summary(batch, jobs, summaries, out_dir: Path) -> tuple[Path, Path]:
    """out_dir/summary.csv and out_dir/report.md (with figures), written atomically; their paths."""
    out_dir = Path(out_dir)
    header, table = rows(jobs, summaries)
    csv_path = out_dir / "summary.csv"
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=header, extrasaction="ignore")
        w.writeheader()
        for r in table:
            w.writerow(r)
    md = [f"# Batch {batch.name or ''}".rstrip(), "",
          f"{sum(1 for r in table if r['status'] != 'not run')} of {len(table)} runs finished, "
          f"{sum(1 for r in table if r.get('passed') is True)} hold every check, "
          f"{sum(1 for r in table if r['status'] in ('crashed', 'error'))} crashed or errored. "
          f"Rows: `summary.csv`.", ""] + check_counts(table)
    try:
        os.environ.setdefault("MPLBACKEND", "Agg")
        md += _figures(batch, jobs, table, out_dir)
    except Exception as exc:  # a figure must never lose the summary
        md += [f"(figures skipped: {type(exc).__name__}: {exc})", ""]
    md += _run_lines(table) + _claim_lines(batch, table)
    md_path = out_dir / "report.md"
    md_path.write_text("\n".join(md) + "\n")
    return csv_path, md_path


def _run_lines(table) -> list[str]:
    """report.md's table of runs: each with its first failing check and why, the others by name."""
    from ..validation.reports import md_cell

    md = ["| run | status | passed | first failing check (why) | also failing | run end |", "|---|---|---|---|---|---|"]
    limited = torque_limited(table)
    for r in table:
        failing = first_failing(r)
        why = ""
        if failing:
            c = failing[0]
            detail = TORQUE_NOTE if r["id"] in limited and c == "bounded" else r.get("why", {}).get(c, "")
            why = f"**{c}**: {detail}".rstrip(": ")
        end = r.get("reason", "") if r["status"] != "completed" else ""
        md.append(f"| {r['id']} | {r['status']} | {r.get('passed', '')} | {md_cell(why)} | "
                  f"{md_cell(', '.join(failing[1:]))} | {md_cell(end)} |")
    return md


def _claim_lines(batch, table) -> list[str]:
    """report.md's section of the batch's sweep claims (none without claims)."""
    from ..validation.reports import md_cell

    results = sweep_claims(batch, table)
    if not results:
        return []
    return (["## Sweep claims", "", "| claim | verdict | detail |", "|---|---|---|"]
            + [f"| {md_cell(text)} | {'pass' if ok else '**FAIL**'} | {md_cell(detail)} |" for text, ok, detail in results]
            + [""])


def first_failing(r: dict) -> list[str]:
    """A run's failing checks, the first violated first (by their first violation's time; those
    without one after, in the table's order)."""
    failing = [k.split(":", 1)[1] for k, v in r.items() if k.startswith("check:") and v == "fail"]
    first = r.get("first", {})
    return sorted(failing, key=lambda c: (first.get(c) is None, first.get(c) or 0.0))


TORQUE_NOTE = "the commanded torque above the robot's limits (see above)"


def torque_limited(table) -> set[str]:
    """The runs whose `bounded` fails on the torque limits (its detail names |tau commanded| / limit)."""
    return {r["id"] for r in table if r.get("check:bounded") == "fail"
            and "|tau commanded| / limit" in r.get("why", {}).get("bounded", "")}


def check_counts(table) -> list[str]:
    """report.md's headline table: per check, how many runs it held in, failed in, and did not judge;
    then, once, why `bounded` fails where the commanded torque passes the robot's limits."""
    checks = sorted({k.split(":", 1)[1] for r in table for k in r if k.startswith("check:")})
    if not checks:
        return []
    out = ["| check | pass | fail | not judged |", "|---|---|---|---|"]
    for c in checks:
        v = [r.get(f"check:{c}", "") for r in table if r["status"] != "not run"]
        out.append(f"| {c} | {v.count('pass')} | {v.count('fail')} | {sum(x not in ('pass', 'fail') for x in v)} |")
    limited = torque_limited(table)
    if limited:
        out += ["", f"`bounded` fails in {len(limited)} run(s) because the law commands more torque than the robot's "
                "limits (or `plant.tau_max`): the chapter's model [14.1] has no saturation, so its claims do not apply "
                "as such there; the table below says it once per run as \"" + TORQUE_NOTE + "\"."]
    return out + [""]


def sweep_claims(batch, table) -> list[tuple[str, bool, str]]:
    """Each of the batch's `claims:` over its runs: within every group of runs that differ only
    in the claim's key, the metric strictly decreases as the key grows (runs that did not
    complete break the claim)."""
    out = []
    keys = [k for k in table[0] if k not in ("id", "base", "status", "passed", "reason") and not k.startswith("check:")
            and k not in METRICS] if table else []
    for c in batch.claims:
        text = f"{c.metric} decreases with {c.decreases_with}" + (f" ({c.why})" if c.why else "")
        if c.metric not in METRICS:
            out.append((text, False, f"unknown metric {c.metric!r} (one of {', '.join(METRICS)})"))
            continue
        if c.decreases_with not in keys:
            out.append((text, False, f"{c.decreases_with!r} is not swept"))
            continue
        ok, details = True, []
        for rs in _groups(table, keys, c.decreases_with):
            ok_g, details_g = _decreasing(rs, c.metric, c.decreases_with)
            ok, details = ok and ok_g, details + details_g
        out.append((text, ok, "; ".join(details)))
    return out


def _groups(table, keys: list[str], key: str) -> list[list[dict]]:
    """The runs grouped by every swept value but `key`'s (and their base scenario)."""
    groups: dict[tuple, list[dict]] = {}
    for r in table:
        other = tuple((k, str(r[k])) for k in keys if k != key) + (("base", r["base"]),)
        groups.setdefault(other, []).append(r)
    return list(groups.values())


def _decreasing(rs: list[dict], metric: str, key: str) -> tuple[bool, list[str]]:
    """Whether `metric` strictly decreases as `key` grows over one group of runs (a run that did
    not complete breaks it), with what was seen."""
    ok, details, vals = True, [], []
    for x, r in sorted(((_num(r[key]), r) for r in rs), key=lambda p: p[0]):
        v = r.get(metric)
        if r["status"] != "completed" or v in ("", None):
            ok = False
            details.append(f"{r['id']}: {r['status']}, no {metric}")
            continue
        vals.append((x, float(v)))
    for (x0, v0), (x1, v1) in zip(vals, vals[1:]):
        if not v1 < v0:
            ok = False
            details.append(f"{metric} = {v1:.3g} at {key} = {x1:g}, not below {v0:.3g} at {x0:g}")
    if vals:
        details.append(" -> ".join(f"{v:.3g}" for _, v in vals) + f" ({', '.join(f'{x:g}' for x, _ in vals)})")
    return ok, details


def _ct_loop(jobs, base_name: str):
    """(xi, period [s]) when the base runs a computed-torque law with one xi, else None: the
    only loop whose delay margin margins.py predicts."""
    from ..scenario.expand import Scenario

    job = next((j for j in jobs if j.base.name == base_name), None)
    if job is None:
        return None
    try:
        sc = Scenario.load(job.base, dict(job.overrides))
    except Exception:
        return None
    if sc.law not in ("computed_torque", "computed_torque_predictive"):
        return None
    xi = np.unique(np.atleast_1d(sc.resolved["controller"]["xi"]))
    return (float(xi[0]), sc.typed.period * 1e-9) if len(xi) == 1 else None


UNITS = {"omega": "rad/s", "mass": "kg", "Kp": "N m/rad", "Kd": "N m s/rad", "Ki": "N m/(rad s)",
         "max_error_after_half": "rad", "worst_V_increase": "J", "rms_torque": "N m", "wall_s": "s"}
DPI = 150
FIXED_LATENCIES = ("latency.actuator", "latency.sensor")  # the keys the fixed-delay margin curve is drawn along


def _is_duration(table, key) -> bool:
    return any(isinstance(r.get(key), str) and _num(r[key]) is not None for r in table)


def axis_label(table, key: str) -> str:
    """A swept key or metric with its unit: durations are plotted in ms."""
    unit = "ms" if _is_duration(table, key) else UNITS.get(key.split(".")[-1], "")
    return f"{key} [{unit}]" if unit else key


def _scale(ax, axis: str, values) -> None:
    """log when the values are positive and span a decade or more, linear otherwise; symlog
    with its linear range set by the smallest nonzero magnitude when signs mix."""
    v = np.abs(np.asarray([x for x in values if x is not None and np.isfinite(x)], float))
    if not len(v) or not v.max():
        return
    setter = ax.set_xscale if axis == "x" else ax.set_yscale
    nonzero = v[v > 0]
    if min(values) > 0 and v.max() / v.min() >= 10:
        setter("log")
    elif min(values) < 0 < max(values) or (min(values) == 0 and len(nonzero) and v.max() / nonzero.min() >= 100):
        setter("symlog", linthresh=float(nonzero.min()))


def _figures(batch, jobs, table, out_dir: Path) -> list[str]:
    """The batch's figures (stability map, the metric, each check's verdicts) and their Markdown."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(dict.fromkeys(k for j in jobs for k in j.swept))
    bases = list(dict.fromkeys(r["base"] for r in table))
    spec = batch.report
    pair = spec.map or (tuple(keys[:2]) if len(keys) >= 2 else None)
    md = []
    if pair and all(k in keys for k in pair):
        md += _stability_map(plt, jobs, table, bases, pair, spec.check, out_dir)
    if keys:
        md += _metric_figure(plt, table, bases, keys, spec.metric, out_dir)
    checks = sorted({k.split(":", 1)[1] for r in table for k in r if k.startswith("check:")})
    if checks:
        md += _checks_figure(plt, table, bases, checks, out_dir)
    return md


def _stability_map(plt, jobs, table, bases, pair, check, out_dir: Path) -> list[str]:
    """1. The verdict over the two swept keys, one panel per base (with the sampled loop's delay
    margin where a computed-torque base is swept over latency and omega)."""
    fig, axes = plt.subplots(1, len(bases), figsize=(5 * len(bases), 4), squeeze=False)
    for ax, base in zip(axes[0], bases):
        _stability_panel(ax, jobs, [r for r in table if r["base"] == base], base, pair, check)
        ax.set_xlabel(axis_label(table, pair[0]))
        ax.set_ylabel(axis_label(table, pair[1]))
    fig.tight_layout()
    fig.savefig(out_dir / "stability_map.png", dpi=DPI)
    plt.close(fig)
    return ["## Stability map", "", "![stability map](stability_map.png)", ""]


def _run_points(ax, mine, pair, check) -> None:
    """A marker per run at its two swept values: green pass, red fail, a black x ended early."""
    for r in mine:
        xv, yv = _num(r[pair[0]]), _num(r[pair[1]])
        if xv is None or yv is None:
            continue
        ok = (r.get(f"check:{check}") == "pass") if check else (r.get("passed") is True)
        completed = r["status"] == "completed"
        color = "tab:green" if ok else ("tab:red" if completed else "black")
        ax.scatter(xv, yv, c=color, marker="o" if completed else "x", s=80)


def _margin_curve(ax, jobs, base, pair, ys) -> None:
    """The sampled loop's delay margin over omega, where the base is computed torque swept over
    a latency and controller.omega."""
    from ..validation.margins import sampled_delay_margin

    ct = _ct_loop(jobs, base)  # (xi, h) of a computed-torque base, else None
    if ct is None or pair[0] not in FIXED_LATENCIES or pair[1] != "controller.omega" or not ys:
        return
    xi, h = ct
    om = np.geomspace(max(1e-3, min(ys)), max(ys), 60) if min(ys) > 0 else np.linspace(1e-3, max(ys), 60)
    ax.plot([1e3 * sampled_delay_margin(w * w, 2 * xi * w, h) for w in om], om, "b--",
            label=f"delay margin of the sampled loop (xi = {xi:g}, h = {1e3 * h:g} ms)")
    ax.legend(fontsize=8)


JITTER_MAPS = (("latency.actuator.high", "latency.loss.actuator"), ("latency.actuator.low", "latency.actuator.high"))


def _jitter_curves(ax, jobs, base, pair, xs, ys) -> None:
    """The mean-square and almost-sure boundaries of computed torque's error equation
    (validation/jitter.py) where the base is computed torque with one omega and xi and its actuator's
    delays are uniform over [low, high] (margin._jitter_unpredictable: nothing else timed): over the
    highest delay against the loss probability (delays from `low`), or over the lowest delay against
    the highest (the mean delay and the jitter, high - low, together)."""
    from ..scenario.expand import Scenario
    from ..validation.jitter import almost_sure_jitter_margin, mean_square_jitter_margin
    from .margin import _jitter_unpredictable

    if tuple(pair) not in JITTER_MAPS or not xs or not ys or _ct_loop(jobs, base) is None:
        return
    job = next(j for j in jobs if j.base.name == base)
    sc = Scenario.load(job.base, dict(job.overrides))
    g = sc.resolved["controller"]
    w, xi = (np.unique(np.atleast_1d(g[k])) for k in ("omega", "xi"))
    if _jitter_unpredictable(sc) or len(w) != 1 or len(xi) != 1:
        return
    Kp, Kd, h = float(w[0]) ** 2, 2 * float(xi[0]) * float(w[0]), sc.typed.period * 1e-9

    def edges(low: float, p: float) -> tuple[float, float]:  # [ms] the highest delay each boundary allows
        return (1e3 * (low + mean_square_jitter_margin(Kp, Kd, h, low, h / 200, p)),
                1e3 * (low + almost_sure_jitter_margin(Kp, Kd, h, low, h / 200, p, steps=10_000)))

    if tuple(pair) == JITTER_MAPS[0]:
        low = sc.typed.latency.actuator.low * 1e-9
        ys_ = np.linspace(min(ys), max(ys), 9)
        ms, a_s = zip(*(edges(low, float(p)) for p in ys_))
        xs_ms, xs_as, y_ms, y_as = ms, a_s, ys_, ys_
    else:
        lows = np.linspace(min(xs), min(max(xs), 1e3 * h * 0.9), 9)  # [ms]
        ms, a_s = zip(*(edges(float(lo) * 1e-3, 0.0) for lo in lows))
        xs_ms, xs_as, y_ms, y_as = lows, lows, ms, a_s
    ax.plot(xs_ms, y_ms, "b--", label="mean-square boundary (i.i.d. delays and losses)")
    ax.plot(xs_as, y_as, "m:", label="almost-sure boundary (every run)")
    ax.legend(fontsize=8)


def _stability_panel(ax, jobs, mine, base, pair, check) -> None:
    xs = [_num(r[pair[0]]) for r in mine if _num(r[pair[0]]) is not None]
    ys = [_num(r[pair[1]]) for r in mine if _num(r[pair[1]]) is not None]
    _run_points(ax, mine, pair, check)
    _margin_curve(ax, jobs, base, pair, ys)
    _jitter_curves(ax, jobs, base, pair, xs, ys)
    if xs:  # the data's range: the margin curve does not stretch the axis
        pad = 0.05 * (max(xs) - min(xs) or 1.0)
        ax.set_xlim(min(xs) - pad, max(xs) + pad)
    _scale(ax, "y", ys)
    ax.set_title(f"{base}: {check or 'all checks'}\n(green pass, red fail, x ended early)", fontsize=9)


def _metric_lines(plt, ax, table, bases, keys, metric) -> tuple[list, list]:
    """A line of the metric against the first key per base and value of the second key, one colour
    map per base; (every value drawn, the ended-early runs' points)."""
    k0 = keys[0]
    maps = ["Blues", "Oranges", "Greens", "Purples", "Reds", "Greys"]
    groups: dict = {}
    for r in table:
        groups.setdefault((r["base"], tuple((k, r[k]) for k in keys[1:2])), []).append(r)
    values, early = [], []
    for b_index, base in enumerate(bases):
        mine = [(o, rs) for (b, o), rs in groups.items() if b == base]
        cmap = plt.get_cmap(maps[b_index % len(maps)])
        for i, (other, rs) in enumerate(mine):
            pts = _metric_points(rs, k0, metric)
            if not pts:
                continue
            label = base + "".join(f" {k.split('.')[-1]}={v}" for k, v in other)
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", color=cmap(0.45 + 0.5 * (i + 1) / len(mine)),
                    label=label)
            values += [p[1] for p in pts]
            early += [(p[0], p[1]) for p in pts if p[2] != "completed"]
    return values, early


def _metric_points(rs, key: str, metric: str) -> list[tuple]:
    """(the key's value, the metric, the status) of the runs that have both, sorted."""
    return sorted((_num(r[key]), float(r[metric]), r["status"]) for r in rs
                  if _num(r[key]) is not None and r.get(metric) not in ("", None))


def _metric_figure(plt, table, bases, keys, metric, out_dir: Path) -> list[str]:
    """2. The metric against the first swept key: one colour map per base, a line per value of the
    second key, ended-early runs marked."""
    k0 = keys[0]
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    values, early = _metric_lines(plt, ax, table, bases, keys, metric)
    if early:
        ax.scatter([p[0] for p in early], [p[1] for p in early], marker="x", c="black", s=90, zorder=3,
                   label="ended early (metric up to the end)")
    ax.set_xlabel(axis_label(table, k0))
    ax.set_ylabel(axis_label(table, metric))
    if values:
        _scale(ax, "y", values)
    ax.set_title(f"{metric} against {k0}", fontsize=10)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out_dir / "metric.png", dpi=DPI)
    plt.close(fig)
    return [f"## {metric} against {k0}", "", "![metric](metric.png)", ""]


def _checks_figure(plt, table, bases, checks, out_dir: Path) -> list[str]:
    """3. Verdicts per check, per base: pass, fail, not judged."""
    fig, axes = plt.subplots(1, len(bases), figsize=(max(5, 0.9 * len(checks)) * len(bases), 3.8), squeeze=False)
    x = np.arange(len(checks))
    for ax, base in zip(axes[0], bases):
        mine = [r for r in table if r["base"] == base]
        bottom = np.zeros(len(checks))
        for verdict, colour, label in (("pass", "tab:green", "pass"), ("fail", "tab:red", "fail"),
                                       ("skip", "tab:gray", "not judged")):
            n = np.array([sum(1 for r in mine if r.get(f"check:{c}") == verdict) for c in checks])
            ax.bar(x, n, bottom=bottom, color=colour, label=label)
            bottom += n
        ax.set_xticks(x, checks, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel("runs")
        ax.set_title(f"{base}: verdict of each check over {len(mine)} runs", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_dir / "checks.png", dpi=DPI)
    plt.close(fig)
    return ["## Checks", "", "![checks](checks.png)", ""]
