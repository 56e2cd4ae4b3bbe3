"""Two sweeps side by side (`mocosim batch A.yaml --compare DIR_B`): their runs matched by their swept
values (and base, where a batch has several), each claim's verdicts and margins in both, the runs
whose verdict differs, and the two stability maps on one figure. Read from the two results stores
(pipeline/batch/store.py); written to DIR_A/compare.md and DIR_A/compare_map.png."""
from __future__ import annotations

import json
import os
import statistics
from pathlib import Path

from ..errors import UserError
from .store import FOLDER, ResultStore


def _key(s: dict, by_base: bool) -> str:
    """A run's place in its sweep: its swept values (and its base when a sweep has several)."""
    swept = json.dumps(s.get("swept", {}), sort_keys=True, default=str)
    return f"{s.get('base')}|{swept}" if by_base else swept


def _runs(out_dir: Path) -> list[dict]:
    """A batch folder's runs from its store (UserError when it has none)."""
    if not (Path(out_dir) / FOLDER).is_dir():
        raise UserError("not a batch's folder: it has no results store (run the batch first)", file=str(out_dir))
    runs = list(ResultStore(out_dir).summaries().values())
    if not runs:
        raise UserError("the batch's results store holds no run", file=str(out_dir))
    return runs


def matched(a: list[dict], b: list[dict]) -> tuple[list[tuple[dict, dict]], list[dict], list[dict]]:
    """(pairs of runs at the same place, runs only in a, runs only in b)."""
    by_base = len({s.get("base") for s in a}) > 1 or len({s.get("base") for s in b}) > 1
    ka = {_key(s, by_base): s for s in a}
    kb = {_key(s, by_base): s for s in b}
    pairs = [(ka[k], kb[k]) for k in ka if k in kb]
    return pairs, [ka[k] for k in ka if k not in kb], [kb[k] for k in kb if k not in ka]


def _median(values) -> float | None:
    v = [x for x in values if x is not None]
    return statistics.median(v) if v else None


def claim_table(pairs: list[tuple[dict, dict]]) -> list[dict]:
    """Per claim over the matched runs: passes / judged in each, the runs that pass in one and fail in
    the other, the median margin in each."""
    out = []
    for c in sorted({c for a, b in pairs for c in (*a.get("checks", {}), *b.get("checks", {}))}):
        va = [a.get("checks", {}).get(c) for a, _ in pairs]
        vb = [b.get("checks", {}).get(c) for _, b in pairs]
        out.append({"claim": c,
                    "a_pass": va.count("pass"), "a_judged": sum(v in ("pass", "fail") for v in va),
                    "b_pass": vb.count("pass"), "b_judged": sum(v in ("pass", "fail") for v in vb),
                    "a_only": sum(x == "pass" and y == "fail" for x, y in zip(va, vb, strict=True)),
                    "b_only": sum(x == "fail" and y == "pass" for x, y in zip(va, vb, strict=True)),
                    "a_margin": _median(a.get("margins", {}).get(c) for a, _ in pairs),
                    "b_margin": _median(b.get("margins", {}).get(c) for _, b in pairs)})
    return out


def _fmt(v) -> str:
    return "" if v is None else f"{v:.3g}"


def compare(dir_a: Path, dir_b: Path, map_keys: tuple[str, str] | None = None) -> tuple[Path, list[dict], int]:
    """DIR_A/compare.md (and compare_map.png when `map_keys` are swept in both): (its path, the claim
    table, how many matched runs differ in at least one verdict)."""
    from ..validation.reports import md_cell

    a, b = _runs(dir_a), _runs(dir_b)
    pairs, only_a, only_b = matched(a, b)
    if not pairs:
        raise UserError("no run of this batch is at the swept values of a run of the other: nothing to compare",
                        file=str(dir_b))
    table = claim_table(pairs)
    differ = [(x, y) for x, y in pairs if x.get("checks") != y.get("checks")]
    md = [f"# Two sweeps side by side: A = `{dir_a}`, B = `{dir_b}`", "",
          f"{len(pairs)} runs at the same swept values; {len(only_a)} only in A, {len(only_b)} only in B; "
          f"{len(differ)} of the matched runs differ in a verdict.", "",
          "| claim | A pass / judged | B pass / judged | pass in A, fail in B | fail in A, pass in B | "
          "median margin A | median margin B |", "|---|---|---|---|---|---|---|"]
    md += [f"| {r['claim']} | {r['a_pass']} / {r['a_judged']} | {r['b_pass']} / {r['b_judged']} | {r['a_only']} | "
           f"{r['b_only']} | {_fmt(r['a_margin'])} | {_fmt(r['b_margin'])} |" for r in table]
    md += ["", "## Runs whose verdicts differ", "", "| swept values | claim | A | B |", "|---|---|---|---|"]
    for x, y in differ[:200]:
        where = ", ".join(f"{k}={v}" for k, v in x.get("swept", {}).items())
        for c in sorted(set(x.get("checks", {})) | set(y.get("checks", {}))):
            if x.get("checks", {}).get(c) != y.get("checks", {}).get(c):
                md.append(f"| {md_cell(where)} | {c} | {x['checks'].get(c, '')} | {y['checks'].get(c, '')} |")
    if len(differ) > 200:
        md.append(f"| ... {len(differ) - 200} more runs | | | |")
    if map_keys and _maps(pairs, map_keys, Path(dir_a)):
        md += ["", "## Stability maps", "", "![A and B](compare_map.png)", ""]
    path = Path(dir_a) / "compare.md"
    path.write_text("\n".join(md) + "\n")
    return path, table, len(differ)


def _maps(pairs, keys: tuple[str, str], out_dir: Path) -> bool:
    """compare_map.png: A's and B's verdicts (every claim) over the two keys, side by side; False when a
    key is not swept in the matched runs."""
    from .report import DPI, _num, axis_label

    points = [(_num(x["swept"].get(keys[0])), _num(x["swept"].get(keys[1])), x, y) for x, y in pairs]
    points = [p for p in points if p[0] is not None and p[1] is not None]
    if not points:
        return False
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [{k: x["swept"].get(k) for k in keys} for x, _ in pairs]  # (for the axes' units)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharex=True, sharey=True)
    for ax, side, title in ((axes[0], 2, "A"), (axes[1], 3, "B")):
        for p in points:
            run = p[side]
            ok, done = run.get("passed") is True, run.get("status") == "completed"
            ax.scatter(p[0], p[1], c="tab:green" if ok else ("tab:red" if done else "black"),
                       marker="o" if done else "x", s=70)
        ax.set_title(f"{title}: every claim (green pass, red fail, x ended early)", fontsize=9)
        ax.set_xlabel(axis_label(rows, keys[0]))
    axes[0].set_ylabel(axis_label(rows, keys[1]))
    fig.tight_layout()
    fig.savefig(out_dir / "compare_map.png", dpi=DPI)
    plt.close(fig)
    return True
