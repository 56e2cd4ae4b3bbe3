"""A batch's summary: DIR/summary.csv (a row per run) and DIR/report.md with figures (PNG):
a stability map over two swept keys coloured by verdict (with the delay margin predicted for
the linearised loop when the keys are a latency and omega), a metric against the swept
values, and the pass count of every check."""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from .scenario import parse_duration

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
        out.append(r)
    return header, out


def write_summary(batch, jobs, summaries, out_dir: Path) -> tuple[Path, Path]:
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
          f"Rows: `summary.csv`.", ""]
    try:
        os.environ.setdefault("MPLBACKEND", "Agg")
        md += _figures(batch, jobs, table, out_dir)
    except Exception as exc:  # a figure must never lose the summary
        md += [f"(figures skipped: {type(exc).__name__}: {exc})", ""]
    md += ["| run | status | passed | failing checks |", "|---|---|---|---|"]
    for r in table:
        failing = [k.split(":", 1)[1] for k, v in r.items() if k.startswith("check:") and v == "fail"]
        md.append(f"| {r['id']} | {r['status']} | {r.get('passed', '')} | {', '.join(failing)} |")
    from .validate import md_cell

    results = sweep_claims(batch, table)
    if results:
        md += ["## Sweep claims", "", "| claim | verdict | detail |", "|---|---|---|"]
        md += [f"| {md_cell(text)} | {'pass' if ok else '**FAIL**'} | {md_cell(detail)} |" for text, ok, detail in results]
        md.append("")
    md_path = out_dir / "report.md"
    md_path.write_text("\n".join(md) + "\n")
    return csv_path, md_path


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
        groups = {}
        for r in table:
            other = tuple((k, str(r[k])) for k in keys if k != c.decreases_with) + (("base", r["base"]),)
            groups.setdefault(other, []).append(r)
        ok, details = True, []
        for other, rs in groups.items():
            pts = sorted((_num(r[c.decreases_with]), r) for r in rs)
            vals = []
            for x, r in pts:
                v = r.get(c.metric)
                if r["status"] != "completed" or v in ("", None):
                    ok = False
                    details.append(f"{r['id']}: {r['status']}, no {c.metric}")
                    continue
                vals.append((x, float(v)))
            for (x0, v0), (x1, v1) in zip(vals, vals[1:]):
                if not v1 < v0:
                    ok = False
                    details.append(f"{c.metric} = {v1:.3g} at {c.decreases_with} = {x1:g}, not below {v0:.3g} at {x0:g}")
            if vals:
                details.append(" -> ".join(f"{v:.3g}" for _, v in vals) + f" ({', '.join(f'{x:g}' for x, _ in vals)})")
        out.append((text, ok, "; ".join(details)))
    return out


def _ct_loop(jobs, base_name: str):
    """(xi, period [s]) when the base runs a computed-torque law with one xi, else None: the
    only loop whose delay margin margins.py predicts."""
    from .scenario import Scenario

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


def _figures(batch, jobs, table, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .margins import sampled_delay_margin

    md = []
    keys = list(dict.fromkeys(k for j in jobs for k in j.swept))
    bases = list(dict.fromkeys(r["base"] for r in table))
    spec = batch.report
    check = spec.check
    # 1. stability map
    pair = spec.map or (tuple(keys[:2]) if len(keys) >= 2 else None)
    if pair and all(k in keys for k in pair):
        fig, axes = plt.subplots(1, len(bases), figsize=(5 * len(bases), 4), squeeze=False)
        for ax, base in zip(axes[0], bases):
            for r in (x for x in table if x["base"] == base):
                xv, yv = _num(r[pair[0]]), _num(r[pair[1]])
                if xv is None or yv is None:
                    continue
                ok = (r.get(f"check:{check}") == "pass") if check else (r.get("passed") is True)
                status = r["status"]
                color = "tab:green" if ok else ("tab:red" if status == "completed" else "black")
                marker = "o" if status == "completed" else "x"
                ax.scatter(xv, yv, c=color, marker=marker, s=80)
            ct = _ct_loop(jobs, base)  # (xi, h) of a computed-torque base, else None
            if ct is not None and "latency" in pair[0] and pair[1] == "controller.omega":
                xi, h = ct
                xs = [_num(r[pair[0]]) for r in table if r["base"] == base and _num(r[pair[0]]) is not None]
                oms = [_num(r[pair[1]]) for r in table if r["base"] == base and _num(r[pair[1]]) is not None]
                om = np.linspace(max(1e-3, min(oms)), max(oms), 60)
                ax.plot([1e3 * sampled_delay_margin(w * w, 2 * xi * w, h) for w in om], om, "b--",
                        label=f"delay margin of the sampled loop (xi = {xi:g}, h = {1e3 * h:g} ms)")
                ax.set_xlim(min(xs) - 0.05 * (max(xs) - min(xs) + 1), max(xs) + 0.05 * (max(xs) - min(xs) + 1))
                ax.legend(fontsize=8)
            ax.set_xlabel(pair[0] + (" [ms]" if "latency" in pair[0] or "period" in pair[0] else ""))
            ax.set_ylabel(pair[1])
            ax.set_title(f"{base}: {check or 'all checks'}\n(green pass, red fail, x ended early)", fontsize=9)
        fig.tight_layout()
        fig.savefig(out_dir / "stability_map.png", dpi=90)
        plt.close(fig)
        md += ["## Stability map", "", "![stability map](stability_map.png)", ""]
    # 2. the metric against the first swept key
    if keys:
        k0 = keys[0]
        fig, ax = plt.subplots(figsize=(6, 4))
        groups = {}
        for r in table:
            other = tuple((k, r[k]) for k in keys[1:2])
            groups.setdefault((r["base"], other), []).append(r)
        for (base, other), rs in groups.items():
            pts = sorted((_num(r[k0]), r.get(spec.metric)) for r in rs
                         if _num(r[k0]) is not None and r.get(spec.metric) not in ("", None))
            if pts:
                label = base + "".join(f" {k.split('.')[-1]}={v}" for k, v in other)
                ax.plot([p[0] for p in pts], [float(p[1]) for p in pts], "o-", label=label)
        ax.set_xlabel(k0)
        ax.set_ylabel(spec.metric)
        ax.set_yscale("symlog", linthresh=1e-6)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(out_dir / "metric.png", dpi=90)
        plt.close(fig)
        md += [f"## {spec.metric} against {k0}", "", "![metric](metric.png)", ""]
    # 3. pass counts per check
    checks = sorted({k.split(":", 1)[1] for r in table for k in r if k.startswith("check:")})
    if checks:
        fig, ax = plt.subplots(figsize=(max(5, len(checks)), 3.5))
        passes = [sum(1 for r in table if r.get(f"check:{c}") == "pass") for c in checks]
        fails = [sum(1 for r in table if r.get(f"check:{c}") == "fail") for c in checks]
        x = np.arange(len(checks))
        ax.bar(x, passes, color="tab:green", label="pass")
        ax.bar(x, fails, bottom=passes, color="tab:red", label="fail")
        ax.set_xticks(x, checks, rotation=30, ha="right", fontsize=8)
        ax.legend()
        fig.tight_layout()
        fig.savefig(out_dir / "checks.png", dpi=90)
        plt.close(fig)
        md += ["## Checks", "", "![checks](checks.png)", ""]
    return md
