"""`mocosim gate`: run a suite of scenarios, validate each, compare with the expected verdicts.

    runs:
      - scenario: panda_pd_gravity.yaml        # relative to the suite file
        name: panda_pd_gravity_latency_4.5ms   # optional (default: the scenario's name)
        set: {latency.actuator: 4.5ms}         # optional overrides
        expect: {lyapunov_nonincreasing: fail, run: completed}   # claims: none (no claim judged; default: judged)
        strict: true                           # unlisted checks must pass or skip (default)
        initial_states: {count: 5, seed: 1, spread: 0.5}   # a global claim: from seeded q0 too

The gate's JUnit follows the convention CI systems read: a testcase per (run, check) passes
when the verdict matches its expectation (an expected failure that fails is a pass); a
mismatch is a <failure> naming expected, got and the check's detail. A testsuite per run
carries the log, the scenario and the overrides as properties.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal
from xml.sax.saxutils import escape as _escape, quoteattr as _quoteattr
import multiprocessing as mp

from pydantic import BaseModel, ConfigDict, Field

from ..errors import UserError, printable
from ..scenario.load import read_yaml_mapping, validated


def quoteattr(text) -> str:
    """An XML attribute value of any text: control characters but tab and newline as escapes (XML
    1.0 allows no other, not even as a reference)."""
    return _quoteattr(printable(text, keep_newlines=True))


def escape(text) -> str:
    """XML character data of any text: control characters as escapes, newlines kept."""
    return _escape(printable(text, keep_newlines=True))


class InitialStates(BaseModel):
    """A seeded set of initial joint positions for a global claim: q0 = the scenario's q0 plus a
    uniform draw in [-spread, spread] per joint, clipped to the joint limits."""
    model_config = ConfigDict(extra="forbid", frozen=True)
    count: int = Field(gt=0, le=100)
    seed: int = 0
    spread: float = Field(gt=0)   # [rad]


class GateRun(BaseModel):
    """One run of a suite: the scenario, overrides and the expected verdicts."""
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)
    scenario: str
    name: str | None = None
    initial_states: InitialStates | None = None
    overrides: dict[str, object] = Field(default_factory=dict, alias="set")
    expect: dict[str, Literal["pass", "fail", "skip", "completed", "ended_early", "judged", "none"]] = \
        Field(default_factory=dict)
    strict: bool = True


class Suite(BaseModel):
    """A gate suite file: its runs."""
    model_config = ConfigDict(extra="forbid", frozen=True)
    runs: list[GateRun]


@dataclass
class Case:
    """One testcase of the gate: a check (or the run's status) of one run."""
    name: str
    expected: str
    got: str
    detail: str = ""

    @property
    def ok(self) -> bool:
        """Whether the verdict is the expected one."""
        return self.expected == self.got


@dataclass
class GateOutcome:
    """One run's outcome in the gate: its log and the mismatches with what was expected."""
    name: str
    log: Path | None
    mismatches: list[str]
    report: object = None
    cases: list[Case] = field(default_factory=list)
    time_s: float = 0.0
    scenario: str = ""
    overrides: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether the run is as expected."""
        return not self.mismatches


def load_suite(path: Path) -> Suite:
    """A suite file, checked (UserError naming the file and the key)."""
    suite = validated(Suite, read_yaml_mapping(path, "suite file"), path)
    if not suite.runs:
        raise UserError("the suite has no runs", file=str(path), key="runs")
    from ..validation.adapters import known_check

    for k, entry in enumerate(suite.runs):
        for key, want in entry.expect.items():
            where = f"runs[{k}].expect.{key}"
            if key not in ("run", "claims"):
                known_check(key, str(path), where)
            ok = {"run": ("completed", "ended_early"), "claims": ("judged", "none")}.get(key, ("pass", "fail", "skip"))
            if want not in ok:
                raise UserError(f"expected one of {', '.join(ok)}, got {want!r}", file=str(path), key=where)
    return suite


def _check_cases(report, expect: dict, strict: bool) -> list[Case]:
    """A testcase per expected check, then (strict) per other check that ran: pass, or a skip
    where the check could not judge the run."""
    out = []
    verdicts = {r.check: r for r in report.results if r.check != "run_completed"}
    for key, want in expect.items():
        if key in ("run", "claims"):
            continue
        r = verdicts.get(key)
        out.append(Case(key, want, r.verdict if r else "not run", r.detail if r else "the check did not run"))
    if strict:
        for name, r in verdicts.items():
            if name not in expect:
                not_judged = r.verdict == "skip" and not r.detail.startswith("not applicable")
                out.append(Case(name, "skip" if not_judged else "pass", r.verdict, r.detail))
    return out


def cases(report, expect: dict, strict: bool) -> list[Case]:
    """Every testcase of one run: the run's status, each expected check, and (strict) every
    other check that ran, expected to pass (a skip is accepted there when the check could not
    judge the run; a chapter claim "not applicable" because the run violates its conditions is
    not: an unlisted claim must meet them, or the suite says `skip`)."""
    out = []
    want_run = expect.get("run", "completed" if strict else None)
    if want_run is not None:
        reason = next((r.detail for r in report.results if r.check == "run_completed"), "")
        out.append(Case("run", want_run, report.status, reason))
    want_claims = expect.get("claims", "judged" if strict else None)
    if want_claims is not None:  # a run where no claim could be judged is no pass (validate's rule)
        out.append(Case("claims", want_claims, "judged" if report.judged else "none",
                        f"{report.judged} claim(s) judged"))
    out += _check_cases(report, expect, strict)
    if getattr(report, "error", ""):
        out.append(Case("validator", "no error", "error", report.error))
    return out


def mismatches(cs: list[Case]) -> list[str]:
    """The cases that are not as expected, one line each."""
    return [f"{c.name}: expected {c.expected}, got {c.got}" + (f" ({c.detail})" if c.detail else "")
            for c in cs if not c.ok]


def _entries(path: Path, suite: Suite):
    """(entry, scenario path, overrides, unique file-safe name) per run of the suite."""
    from ..run import safe_name
    from ..scenario.expand import Scenario

    seen = {}
    out = []
    for k, entry in enumerate(suite.runs):
        scen = (path.parent / entry.scenario) if not Path(entry.scenario).is_absolute() else Path(entry.scenario)
        overrides = dict(entry.overrides)
        if entry.name:
            overrides["name"] = entry.name
        sc = Scenario.load(scen, overrides)  # checked here: a bad entry stops the gate before any run
        variants = [(safe_name(sc.name), overrides)]
        if entry.initial_states is not None:
            variants = [(f"{safe_name(sc.name)}__q0_{j}", {**overrides, "plant.q0": q0, "name": f"{sc.name}__q0_{j}"})
                        for j, q0 in enumerate(_initial_states(sc, entry.initial_states, path, k))]
        for name, ov in variants:
            if name in seen:
                raise UserError(f"two runs are named {name!r} (runs[{seen[name]}] and runs[{k}]): give each a name",
                                file=str(path), key=f"runs[{k}].name")
            seen[name] = k
            out.append((entry, scen, ov, name))
    return out


def _initial_states(sc, spec: InitialStates, path: Path, k: int) -> list[list[float]]:
    import numpy as np

    from mocosim.controllers.model import RobotModel

    if sc.generic:
        raise UserError("initial_states needs a high-level scenario", file=str(path), key=f"runs[{k}].initial_states")
    model = RobotModel(sc.spec).model
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.inf)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.inf)
    q0 = np.asarray(sc.resolved["plant"]["q0"], float)
    rng = np.random.default_rng(spec.seed)
    return [np.clip(q0 + rng.uniform(-spec.spread, spec.spread, q0.shape), lo, hi).round(6).tolist()
            for _ in range(spec.count)]


def run_suite(path: Path, out_dir: Path, cache_dir: Path | None = None, progress=None, jobs: int = 1) -> list[GateOutcome]:
    """Run every entry (in `jobs` worker processes), validate each log, compare."""
    from .batch import folder_lock

    path = Path(path)
    suite = load_suite(path)
    entries = _entries(path, suite)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with folder_lock(out_dir):  # one gate (or batch) writes a folder at a time
        return _run_suite(entries, out_dir, cache_dir, progress, jobs)


def _start_afresh(out_dir: Path, todo) -> None:
    """A gate always runs afresh: each run's earlier summary, log and report removed."""
    for j in todo:
        for suffix in (".json", ".mcap", ".report.json"):
            (out_dir / f"{j.id}{suffix}").unlink(missing_ok=True)


def _run_suite(entries, out_dir: Path, cache_dir, progress, jobs: int) -> list[GateOutcome]:
    from .batch import Progress, load_summary, run_local
    from .sweep import Job

    todo = [Job(name, scen, {}, overrides) for _, scen, overrides, name in entries]
    _start_afresh(out_dir, todo)
    bar = Progress(len(todo), 0, quiet=True)
    run_local(todo, out_dir, max(1, jobs), cache_dir, bar, keep_reports=True)
    summaries = [load_summary(out_dir, name) or {} for _, _, _, name in entries]
    logs = [out_dir / f"{name}.mcap" for _, _, _, name in entries]
    ran = [lg.is_file() and sm.get("status") not in ("error", "crashed") for lg, sm in zip(logs, summaries)]
    validated = _reports(out_dir, [name for *_, name in entries], logs, ran, jobs)
    outcomes = []
    for (entry, scen, overrides, name), log, summary, (report, took) in zip(entries, logs, summaries, validated):
        outcome = _outcome(entry, scen, overrides, name, log, summary, report, took)
        outcomes.append(outcome)
        if progress:
            progress(outcome)
    return outcomes


def _reports(out_dir: Path, names: list[str], logs: list[Path], ran: list[bool], jobs: int) -> list[tuple]:
    """(report, seconds) per run: its validation made where it ran; a log without one (or with one
    that cannot be read) is validated here; (None, 0) without a log."""
    validated = [_run_report(out_dir / f"{name}.report.json", log) if ok else (None, 0.0)
                 for name, log, ok in zip(names, logs, ran)]
    again = _validate_all([log if ok and rep is None else None for log, ok, (rep, _) in zip(logs, ran, validated)], jobs)
    return [v if v[0] is not None else w for v, w in zip(validated, again)]


def _outcome(entry, scen, overrides, name: str, log: Path, summary: dict, report, took: float) -> GateOutcome:
    """One suite entry's outcome: its testcases from its report (without one: the run's status only)."""
    if report is not None:
        cs = cases(report, entry.expect, entry.strict)
    else:
        cs = [Case("run", entry.expect.get("run", "completed"), summary.get("status", "crashed"),
                   summary.get("reason", "no log"))]
    wall = float(summary.get("wall_s") or 0.0) + took
    return GateOutcome(name, log if log.is_file() else None, mismatches(cs), report, cs, wall, str(scen), overrides)


def _run_report(path: Path, log: Path):
    """(the report the run's process made of its log, the seconds it took), or (None, 0) when there
    is none that reads as one of this log."""
    from ..validation.reports import report_from_dict

    try:
        d = json.loads(path.read_text())
        report = report_from_dict(d)
        took = float(d["validate_s"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None, 0.0
    return (report, took) if report.path == str(log) else (None, 0.0)


def _validated(log: Path | None):
    """(the log's validation report, the seconds it took), or (None, 0) without a log."""
    if log is None:
        return None, 0.0
    from ..validation.validate import validate_log

    t0 = time.perf_counter()
    report = validate_log(log)
    return report, time.perf_counter() - t0


def _validate_all(logs: list, jobs: int) -> list:
    """_validated of every log, in `jobs` forked processes side by side (the runs were; the logs
    are validated once more here for the gate's cases, which took a sixth of a -j 2 gate when done
    one after the other)."""
    if jobs <= 1 or sum(lg is not None for lg in logs) <= 1:
        return [_validated(lg) for lg in logs]

    with mp.get_context("fork").Pool(min(jobs, len(logs))) as pool:
        return pool.map(_validated, logs, chunksize=1)


def to_junit(outcomes: list[GateOutcome], suite: str = "mocosim.gate") -> str:
    """JUnit XML: testsuites > a testsuite per run (properties: log, scenario, overrides) > a
    testcase per check; a testcase fails when the verdict differs from its expectation."""
    parts, total_t, total_f, total = [], 0, 0, 0
    for o in outcomes:
        fails = sum(not c.ok for c in o.cases)
        n = max(len(o.cases), 1)
        each = o.time_s / n
        props = [("log", str(o.log or "")), ("scenario", o.scenario),
                 ("overrides", json.dumps(o.overrides, default=str, sort_keys=True))]
        lines = [f'  <testsuite name={quoteattr(f"{suite}.{o.name}")} tests="{len(o.cases)}" failures="{fails}" '
                 f'errors="0" skipped="0" time="{o.time_s:.3f}">', "    <properties>"]
        lines += [f"      <property name={quoteattr(k)} value={quoteattr(v)}/>" for k, v in props]
        lines.append("    </properties>")
        for c in o.cases:
            head = (f'    <testcase classname={quoteattr(f"{suite}.{o.name}")} '
                    f'name={quoteattr(f"{c.name} (expect {c.expected})")} time="{each:.3f}"')
            if c.ok:
                lines.append(head + "/>")
            else:
                msg = f"expected {c.expected}, got {c.got}"
                lines.append(head + f"><failure message={quoteattr(msg)} type=\"verdict mismatch\">"
                             f"{escape(msg + chr(10) + c.detail + chr(10) + 'log: ' + str(o.log or ''))}</failure></testcase>")
        lines.append("  </testsuite>")
        parts += lines
        total_t += o.time_s
        total_f += fails
        total += len(o.cases)
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<testsuites name={quoteattr(suite)} tests="{total}" '
            f'failures="{total_f}" errors="0" time="{total_t:.3f}">\n' + "\n".join(parts) + "\n</testsuites>\n")


def to_markdown(outcomes: list[GateOutcome]) -> str:
    """A GitHub step summary: one row per run, the mismatches spelled out."""
    from ..validation.reports import md_cell

    ok = sum(o.ok for o in outcomes)
    lines = [f"**mocosim gate: {ok} of {len(outcomes)} runs as expected**", "",
             "| run | as expected | testcases | mismatches | log | overrides |", "|---|---|---|---|---|---|"]
    for o in outcomes:
        lines.append("| " + " | ".join(md_cell(x) for x in (
            o.name, "yes" if o.ok else "**NO**", f"{sum(c.ok for c in o.cases)}/{len(o.cases)}",
            "; ".join(o.mismatches) or "-", str(o.log or "-"),
            json.dumps(o.overrides, default=str, sort_keys=True) if o.overrides else "-")) + " |")
    return "\n".join(lines) + "\n"
