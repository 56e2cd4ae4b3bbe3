"""A validation's record (Report) and its writers: the terminal table and one-screen summary, JSON
(and back), JUnit XML as CI servers read it, GitHub-flavoured Markdown."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from xml.sax.saxutils import escape as _escape, quoteattr as _quoteattr

import numpy as np


from . import checks as C
from ..errors import printable

@dataclass
class Report:
    """The validation of one log: the run's status, a result per check, derived signals and metrics,
    and an error when a check could not run."""
    run: str
    path: str
    status: str
    results: list[C.CheckResult] = field(default_factory=list)
    derived: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    scenario: str = ""          # the scenario file the run came from
    overrides: dict = field(default_factory=dict)  # --set / batch / gate overrides of the run
    error: str = ""             # a check that could not run: a validator error (exit 1), never a skip
    facts: dict = field(default_factory=dict)  # a foreign log's timing: sample period, jitter, gaps, latency [s]

    @property
    def judged(self) -> int:
        """How many claims were judged (passed or failed): `bounded`, the model's condition, not counted."""
        return sum(r.passed is not None for r in self.results if r.check not in ("bounded", "run_completed"))

    @property
    def passed(self) -> bool:
        """Every check holds or is not judged, at least one claim was judged, the run completed and
        no check failed to run."""
        return (self.status == "completed" and not self.error and self.judged > 0
                and all(r.passed is not False for r in self.results))


def facts_text(facts: dict) -> str:
    """The facts of a run's timing in one line: a foreign log's sampling, each timed line's delays."""
    parts = []
    if "sample_period_s" in facts:
        text = (f"sample period {1e3 * facts['sample_period_s']:.4g} ms, jitter {1e3 * facts['jitter_std_s']:.3g} ms "
                f"(std; largest {1e3 * facts['jitter_max_s']:.3g} ms), {int(facts['gaps'])} gap(s)"
                + (f" (longest {1e3 * facts['longest_gap_s']:.4g} ms)" if facts["gaps"] else ""))
        if "command_latency_s" in facts:
            lat = facts["command_latency_s"]
            text += (f", command-to-state latency ~ {1e3 * lat:.3g} ms" if lat == lat else
                     ", command-to-state latency not measurable (no command, or no effort that follows it)")
        parts.append(text)
    for line in sorted(k.removesuffix("_samples") for k in facts if k.endswith("_samples")):
        text = f"{line} delay "
        if f"{line}_delay_min_s" in facts:
            text += (f"{1e3 * facts[f'{line}_delay_min_s']:.4g} to {1e3 * facts[f'{line}_delay_max_s']:.4g} ms (mean "
                     f"{1e3 * facts[f'{line}_delay_mean_s']:.4g}, std {1e3 * facts[f'{line}_delay_std_s']:.3g})")
        else:
            text += "none arrived"
        text += f", {100 * facts[f'{line}_lost']:.3g}% of {int(facts[f'{line}_samples'])} samples lost"
        if f"{line}_overruns" in facts:
            text += (f", {int(facts[f'{line}_overruns'])} overrun(s) of the sender's deadline (compute time up to "
                     f"{1e3 * facts[f'{line}_compute_max_s']:.4g} ms)")
        parts.append(text)
    return "; ".join(parts)


def _margin(c) -> str:
    if c.margin != c.margin:
        return ""
    return f"{c.margin:.3g}" + (f" {c.unit}" if c.unit else "")


def _verdict(c) -> str:
    return "FAIL" if c.passed is False else c.verdict


def _header(r: Report) -> str:
    ov = ", ".join(f"{k}={v}" for k, v in r.overrides.items()) or "none"
    return (f"{r.run}: log {r.path}; scenario {r.scenario or '?'}; overrides {ov}; run {r.status}"
            + (f"; {facts_text(r.facts)}" if r.facts else "") + ("" if r.judged else f"; {NO_CLAIM}"))


NO_CLAIM = "no claim judged (each was not applicable, not exercised or not judged): not a pass"


def table(reports: list[Report]) -> str:
    """Plain text for the terminal: a header per log, a row per check."""
    out = []
    for r in reports:
        rows = [("check", "claim", "verdict", "margin", "first violation", "worst at", "detail")]
        for c in r.results:
            rows.append((c.check, c.source, _verdict(c), _margin(c), "" if c.t_first is None else f"t={c.t_first:.4g}s",
                         "" if c.t_worst is None else f"t={c.t_worst:.4g}s", " ".join(c.detail.splitlines())))
        widths = [max(len(row[i]) for row in rows) for i in range(6)]
        out.append(_header(r))
        out += ["  " + "  ".join(row[i].ljust(widths[i]) for i in range(6)) + "  " + row[6] for row in rows]
    return "\n".join(out)


def summary(r: Report, width: int = 100) -> str:
    """One screen for `mocosim run`: a line per check (verdict, check, margin, the first violation)
    and the verdict of the run; details cut to `width` characters (`mocosim validate` has them whole)."""
    out = [f"validation of {r.path}:"]
    for c in r.results:
        where = "" if c.t_first is None else f" from t = {c.t_first:.4g} s"
        line = f"  {_verdict(c):<14} {c.check:<24} {_margin(c):>14}{where}"
        if c.passed is not True:
            detail = " ".join(c.detail.splitlines()).removeprefix("FAIL: ")
            line += "  " + (detail if len(detail) <= width else detail[:width - 3] + "...")
        out.append(line.rstrip())
    failed = [c.check for c in r.results if c.passed is False]
    if failed:
        out.append(f"{len(failed)} of {len(r.results)} checks FAIL: {', '.join(failed)}"
                   + ("" if r.status == "completed" else f" (the run {r.status})"))
    elif r.status != "completed":
        out.append(f"the run {r.status}: not a pass")
    elif not r.judged:
        out.append(NO_CLAIM)
    else:
        out.append("every check holds" if r.passed else f"not a pass: {r.error}")
    return "\n".join(out)


def report_dict(r: Report) -> dict:
    """A report as the JSON object `validate --format json` writes for it (its derived signals left out)."""
    return {"run": r.run, "log": r.path, "scenario": r.scenario, "overrides": r.overrides,
            "status": r.status, "passed": r.passed, "judged": r.judged, "error": r.error, "metrics": r.metrics,
            "facts": r.facts,
            "checks": [{"check": c.check, "verdict": c.verdict, "margin": None if np.isnan(c.margin)
                        else c.margin, "margin_unit": c.unit, "provenance": c.source,
                        "t_worst": c.t_worst, "t_first": c.t_first,
                        "detail": c.detail, **{k: v for k, v in c.values.items() if np.isscalar(v)}}
                       for c in r.results]}


_CHECK_KEYS = ("check", "verdict", "margin", "margin_unit", "provenance", "t_worst", "t_first", "detail")


def report_from_dict(d: dict) -> Report:
    """The Report of report_dict's object (its derived signals empty); KeyError, TypeError or
    ValueError for an object that is not one."""
    passed = {"pass": True, "fail": False, "skip": None}
    results = [C.CheckResult(str(c["check"]), passed[c["verdict"]],
                             float("nan") if c["margin"] is None else float(c["margin"]),
                             c["t_worst"], str(c["detail"]), {k: v for k, v in c.items() if k not in _CHECK_KEYS},
                             str(c["margin_unit"]), c["t_first"], str(c["provenance"]))
               for c in d["checks"]]
    return Report(str(d["run"]), str(d["log"]), str(d["status"]), results, {}, dict(d["metrics"]),
                  str(d["scenario"]), dict(d["overrides"]), str(d["error"]), dict(d.get("facts", {})))


def to_json(reports: list[Report]) -> str:
    """The reports as JSON (a list, one object per log)."""
    return json.dumps([report_dict(r) for r in reports], indent=2, default=float)


def to_junit(reports: list[Report], suite: str = "mocosim.validate") -> str:
    """JUnit XML for `validate`: a testsuite per log (properties: log, scenario, overrides), a
    testcase per check; a <failure> is a claim that failed, <skipped> one not judged."""
    def quoteattr(text):  # XML 1.0 allows no control character but tab and newline, not even as a reference
        return _quoteattr(printable(text, keep_newlines=True))

    def escape(text):
        return _escape(printable(text, keep_newlines=True))

    parts, total, fails_all = [], 0, 0
    for r in reports:
        unjudged = 0 if r.judged else 1  # a testcase for the exit code's reason, as a CI server counts it
        fails = sum(c.passed is False for c in r.results) + unjudged
        skips = sum(c.passed is None for c in r.results)
        tests = len(r.results) + unjudged
        name = f"{suite}.{r.run}"
        parts += [f"  <testsuite name={quoteattr(name)} tests=\"{tests}\" failures=\"{fails}\" errors=\"0\" "
                  f"skipped=\"{skips}\">", "    <properties>"]
        props = [("log", r.path), ("scenario", r.scenario), ("overrides", json.dumps(r.overrides, default=str))]
        props += [(f"fact.{k}", v) for k, v in r.facts.items()]
        for k, v in props:
            parts.append(f"      <property name={quoteattr(k)} value={quoteattr(str(v))}/>")
        parts.append("    </properties>")
        for c in r.results:
            head = f"    <testcase classname={quoteattr(name)} name={quoteattr(c.check)}"
            if c.passed is False:
                parts.append(head + f"><failure message={quoteattr(c.detail[:300])} type=\"claim failed\">"
                             f"{escape(c.detail)}</failure></testcase>")
            elif c.passed is None:
                parts.append(head + f"><skipped message={quoteattr(c.detail[:300])}/></testcase>")
            else:
                parts.append(head + "/>")
        if unjudged:
            parts.append(f"    <testcase classname={quoteattr(name)} name=\"claims_judged\"><failure "
                         f"message={quoteattr(NO_CLAIM)} type=\"no claim judged\"/></testcase>")
        parts.append("  </testsuite>")
        total += tests
        fails_all += fails
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<testsuites name={quoteattr(suite)} tests="{total}" '
            f'failures="{fails_all}" errors="0">\n' + "\n".join(parts) + "\n</testsuites>\n")


def md_cell(text) -> str:
    """A GFM table cell: pipes escaped, no line breaks, control characters as escapes."""
    text = str(text).replace("\\", "\\\\").replace("|", "\\|").replace("\r", " ").replace("\n", " ")
    return printable(text)


def to_markdown(reports: list[Report]) -> str:
    """The reports as GitHub-flavoured Markdown: a heading and a table per log."""
    lines = []
    for r in reports:
        ov = ", ".join(f"`{k}={v}`" for k, v in r.overrides.items()) or "none"
        verdict = "holds every check" if r.passed else "**FAIL**" if r.judged else f"**{NO_CLAIM}**"
        lines += [f"### {md_cell(r.run)}: {verdict}", "",
                  f"log `{md_cell(r.path)}`, scenario `{md_cell(r.scenario or '?')}`, overrides {md_cell(ov)}, "
                  f"run {r.status}" + (f"; {md_cell(facts_text(r.facts))}" if r.facts else ""), "",
                  "| check | claim | verdict | margin | first violation | worst at | detail |",
                  "|---|---|---|---|---|---|---|"]
        for c in r.results:
            lines.append("| " + " | ".join(md_cell(x) for x in (
                c.check, c.source, "**FAIL**" if c.passed is False else c.verdict, _margin(c),
                "" if c.t_first is None else f"{c.t_first:.4g} s", "" if c.t_worst is None else f"{c.t_worst:.4g} s",
                c.detail)) + " |")
        lines.append("")
    return "\n".join(lines)
