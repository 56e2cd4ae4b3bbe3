"""`mocosim gate`: run a suite of scenarios, validate each, compare with the expected verdicts.

    runs:
      - scenario: panda_pd_gravity.yaml        # relative to the suite file
        name: panda_pd_gravity_latency_4.5ms   # optional (default: the scenario's name)
        set: {latency.actuator: 4.5ms}         # optional overrides
        expect: {lyapunov_nonincreasing: fail, run: completed}
        strict: true                           # unlisted checks must pass or skip (default)
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from .errors import UserError, did_you_mean
from .scenario import read_yaml_mapping, validated


class GateRun(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)
    scenario: str
    name: str | None = None
    overrides: dict[str, object] = Field(default_factory=dict, alias="set")
    expect: dict[str, Literal["pass", "fail", "skip", "completed", "ended_early"]] = Field(default_factory=dict)
    strict: bool = True


class Suite(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    runs: list[GateRun]


@dataclass
class GateOutcome:
    name: str
    log: Path | None
    mismatches: list[str]
    report: object = None

    @property
    def ok(self) -> bool:
        return not self.mismatches


def load_suite(path: Path) -> Suite:
    suite = validated(Suite, read_yaml_mapping(path, "suite file"), path)
    if not suite.runs:
        raise UserError("the suite has no runs", file=str(path), key="runs")
    return suite


def compare(report, expect: dict, strict: bool) -> list[str]:
    from .validate import CHECKS

    out = []
    verdicts = {r.check: r.verdict for r in report.results}
    for key, want in expect.items():
        if key == "run":
            got = report.status
            if got != want:
                out.append(f"run: expected {want}, got {got}")
            continue
        if key not in CHECKS:
            raise UserError(f"unknown check {key!r}{did_you_mean(key, list(CHECKS) + ['run'])}", key=f"expect.{key}")
        got = verdicts.get(key, "not run")
        if got != want:
            detail = next((r.detail for r in report.results if r.check == key), "")
            out.append(f"{key}: expected {want}, got {got} ({detail})")
    if strict:
        if "run" not in expect and report.status != "completed":
            out.append(f"run: expected completed, got {report.status}")
        for r in report.results:
            if r.check not in expect and r.check != "run_completed" and r.verdict == "fail":
                out.append(f"{r.check}: expected pass, got fail ({r.detail})")
    return out


def run_suite(path: Path, out_dir: Path, cache_dir: Path | None = None, progress=None) -> list[GateOutcome]:
    from .run import run_scenario
    from .scenario import Scenario
    from .validate import validate_log

    path = Path(path)
    suite = load_suite(path)
    outcomes = []
    for k, entry in enumerate(suite.runs):
        scen = (path.parent / entry.scenario) if not Path(entry.scenario).is_absolute() else Path(entry.scenario)
        overrides = dict(entry.overrides)
        if entry.name:
            overrides["name"] = entry.name
        sc = Scenario.load(scen, overrides)
        log, _ = run_scenario(sc, out_dir, log_path=Path(out_dir) / f"{sc.name}.mcap", cache_dir=cache_dir)
        report = validate_log(log)
        outcome = GateOutcome(sc.name, log, compare(report, entry.expect, entry.strict), report)
        outcomes.append(outcome)
        if progress:
            progress(outcome)
    return outcomes
