"""`mocosim batch A.yaml --compare DIR_B`: two sweeps side by side, from their results stores. The
counts are checked against the runs' own summaries (DIR/<id>.json, the workers' files); the runs are
matched by their swept values; a folder without a store, or sweeps with no run in common, exit 2."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from mocosim.pipeline.batch.compare import compare
from mocosim.pipeline.cli import main

ROOT = Path(__file__).resolve().parent.parent
PD = str(ROOT / "scenarios" / "panda_pd_gravity_tuned.yaml")
SWEEP = {"grid": {"latency.actuator": ["0ms", "4.5ms"], "controller.omega": [10, 20]}}


@pytest.fixture(scope="module")
def two(tmp_path_factory, cache):
    """Batch A (no sensor latency) and batch B (3 ms of it), the same sweep, their folders."""
    from mocosim.pipeline.batch.batch import run_batch

    tmp = tmp_path_factory.mktemp("compare")
    out = {}
    for name, sets in (("a", {}), ("b", {"latency.sensor": "3ms"})):
        p = tmp / f"{name}.yaml"
        p.write_text(yaml.safe_dump({"name": name, "base": PD, "set": {"duration": 0.1, "checks": {"converges": False},
                                                                       **sets},
                                     "sweep": SWEEP, "report": {"map": ["latency.actuator", "controller.omega"]}}))
        run_batch(p, tmp / name, n_jobs=2, cache_dir=cache, quiet=True)
        out[name] = (p, tmp / name)
    return out


def _journal(folder: Path) -> dict:
    """The runs' own summaries, by their swept values."""
    out = {}
    for f in folder.glob("*.json"):
        s = json.loads(f.read_text())
        out[json.dumps(s["swept"], sort_keys=True)] = s
    return out


def test_the_claims_counts_are_the_runs_own_verdicts(two):
    (_, dir_a), (_, dir_b) = two["a"], two["b"]
    path, table, differ = compare(dir_a, dir_b, ("latency.actuator", "controller.omega"))
    ja, jb = _journal(dir_a), _journal(dir_b)
    assert set(ja) == set(jb) and len(ja) == 4
    for r in table:
        c = r["claim"]
        va = [ja[k]["checks"].get(c) for k in ja]
        vb = [jb[k]["checks"].get(c) for k in ja]
        assert (r["a_pass"], r["b_pass"]) == (va.count("pass"), vb.count("pass"))
        assert r["a_only"] == sum(x == "pass" and y == "fail" for x, y in zip(va, vb))
        assert r["b_only"] == sum(x == "fail" and y == "pass" for x, y in zip(va, vb))
    assert differ == sum(ja[k]["checks"] != jb[k]["checks"] for k in ja)
    assert differ >= 1  # 3 ms of sensor latency changes a verdict of this loop
    text = path.read_text()
    assert "4 runs at the same swept values" in text and "![A and B](compare_map.png)" in text
    assert (dir_a / "compare_map.png").stat().st_size > 1000
    lyap = next(r for r in table if r["claim"] == "lyapunov_nonincreasing")
    assert lyap["a_pass"] > lyap["b_pass"]


def test_the_cli_compares_after_the_batch_and_runs_nothing_again(two):
    (p_a, dir_a), (_, dir_b) = two["a"], two["b"]
    before = {f: f.stat().st_mtime_ns for f in dir_a.glob("*.mcap")}
    res = CliRunner().invoke(main, ["batch", str(p_a), "-o", str(dir_a), "-q", "--compare", str(dir_b)])
    assert res.exit_code in (0, 1), res.output
    assert "compare lyapunov_nonincreasing:" in res.output and str(dir_a / "compare.md") in res.output
    assert {f: f.stat().st_mtime_ns for f in dir_a.glob("*.mcap")} == before


def test_a_folder_without_a_store_or_with_no_run_in_common_is_exit_2(two, tmp_path):
    (p_a, dir_a), _ = two["a"], two["b"]
    res = CliRunner().invoke(main, ["batch", str(p_a), "-o", str(dir_a), "-q", "--compare", str(tmp_path)])
    assert res.exit_code == 2 and "no results store" in res.output
    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump({"base": PD, "set": {"duration": 0.05}, "sweep": {"grid": {"controller.omega": [15]}}}))
    res = CliRunner().invoke(main, ["batch", str(other), "-o", str(tmp_path / "o"), "-q", "--compare", str(dir_a)])
    assert res.exit_code == 2 and "nothing to compare" in res.output
