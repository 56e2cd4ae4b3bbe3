"""`mocosim info` and `mocosim replay`: what a log holds, and whether a re-run reproduces it."""
from __future__ import annotations

import tempfile
from pathlib import Path
import json

import numpy as np

from .log import log_contract as LC
from .errors import UserError, printable
from .log.logreader import RunLog, read_log


def _ms(ns) -> str:
    return f"{int(ns) / 1e6:g} ms"


def _timing(meta: dict) -> str:
    """The loop's timing as the run had it: the base period, the controller's own, the latencies."""
    parts = [f"period {_ms(meta.get('period_ns') or 0)}"]
    if str(meta.get("controller_period_ns") or "").strip():
        parts.append(f"controller every {_ms(meta['controller_period_ns'])}")
    timed = _timed_lines(meta)
    for k in ("actuator", "sensor"):
        v = str(meta.get(f"latency_{k}_ns") or "").strip()
        if k in timed:
            parts.append(f"{k} {timed.pop(k)}")
        else:
            parts.append(f"{k} latency {_ms(v) if v else '- (the generic form: per connection)'}")
    parts += [f"{line} {words}" for line, words in timed.items()]
    return ", ".join(parts)


def _timed_lines(meta: dict) -> dict[str, str]:
    """Each timed line's model in words (the run's metadata `timing`), by line."""
    try:
        models = json.loads(meta.get("timing") or "{}")
    except ValueError:
        return {}
    out = {}
    for line, m in (models if isinstance(models, dict) else {}).items():
        try:
            words = (f"delay {m['dist']} {_ms(m['min_ns'])} to {_ms(m['max_ns'])}" if m["max_ns"] != m["min_ns"]
                     else f"latency {_ms(m['min_ns'])}")
            if m["loss"] != "none":
                words += f", {m['loss']} losses (p {float(m['p']):g}" + (f", r {float(m['r']):g})" if m["loss"] ==
                                                                          "gilbert" else ")")
            if "clock_ppm" in m:
                words += f", the sender's clock {float(m['clock_ppm']):+g} ppm"
            if "compute_max_ns" in m:
                words += (f", the sender's compute time up to {_ms(m['compute_max_ns'])} (deadline "
                          f"{_ms(m['deadline_ns'])}, an overrun {m['policy']})")
        except (KeyError, TypeError, ValueError):
            words = "timed (model unreadable)"
        out[printable(str(line)[:64])] = printable(words)
    return out


def _overrides(meta: dict) -> str:
    """The --set overrides the run was made with (its scenario file's values otherwise)."""
    try:
        given = json.loads(meta.get("overrides") or "{}")
    except ValueError:
        return "unreadable"
    return ", ".join(f"{k}={v}" for k, v in given.items()) if isinstance(given, dict) and given else "none"


def _file_and_run(log: RunLog) -> list[str]:
    """The file's state, the run's end record and the simulated time the signals span."""
    state = "complete" if log.complete else "TRUNCATED (the writer stopped before finishing; data up to the last complete chunk)"
    if log.corrupted:
        state = "CORRUPTED: " + "; ".join(log.corrupted) + " (validate, view and replay refuse it)"
    lines = [f"file:      {state}"]
    run = log.run
    if run:
        extra = f": {run.get('reason')}" if run.get("reason") else ""
        lines.append(f"run:       {run.get('status')} after {int(run.get('steps', 0))} steps, "
                     f"t_end = {int(run.get('t_end_ns', 0)) / 1e9:g} s, wall {float(run.get('wall_s', 0)):.2f} s{extra}")
    else:
        lines.append("run:       no end record (the run did not finish writing)")
    times = [s.t_ns for s in log.signals.values() if len(s.t_ns)]
    if times:
        t0, t1 = min(t[0] for t in times), max(t[-1] for t in times)
        lines.append(f"duration:  {(t1 - t0) / 1e9:g} s of simulated time ({t0 / 1e9:g} .. {t1 / 1e9:g} s)")
    return lines


def _scenario(meta: dict) -> list[str]:
    """The scenario, its timing and overrides (a foreign log: how to read it)."""
    if not meta:
        return ["scenario:  none: not written by mocosim (a ROS 2 bag? `validate` and `view` read it with "
                "--map MAP.yaml)"]
    return [f"scenario:  {meta.get('scenario_name', '?')}  law={meta.get('law') or '-'}  "
            f"robot={meta.get('robot') or '-'}  period={int(meta.get('period_ns', 0)) / 1e6:g} ms  "
            f"seed={meta.get('seed', '?')}", "timing:    " + _timing(meta), "overrides: " + _overrides(meta)]


def _channels(log: RunLog, foreign: bool) -> list[str]:
    """A line per channel: its topic, message count and schema (a foreign log's: its timing by its stamps)."""
    lines = ["channels:"]
    width = max([len(t) for t in log.counts] + [10])
    for topic in sorted(log.counts):
        line = f"  {topic:<{width}}  {log.counts[topic]:>8}  {log.schemas.get(topic, '')}"
        sig = log.signals.get(topic)
        if foreign and sig is not None and sig.stamp_ns is not None and len(sig.stamp_ns) > 2 and np.any(sig.stamp_ns):
            from .foreign import facts
            from .validation.reports import facts_text

            f = facts(np.sort(sig.stamp_ns))
            f.pop("command_latency_s")
            line += f"  (by its stamps: {facts_text(f)})"
        lines.append(line)
    return lines


def _provenance(log: RunLog) -> list[str]:
    """The attachments, the libraries' versions, the FMUs with their backends, where the meshes are."""
    lines = ["attachments: " + ", ".join(sorted(log.attachments))]
    versions = log.metadata.get(LC.VERSIONS, {})
    if versions:
        lines.append("versions:  " + ", ".join(f"{k} {v}" for k, v in versions.items()))
    fmus = log.metadata.get(LC.FMUS, {})
    backends = log.metadata.get(LC.BACKENDS, {})
    for unit, sha in fmus.items():
        lines.append(f"fmu:       {unit:<12} {backends.get(unit, '?'):<7} sha256 {sha[:16]}...")
    urdf = log.attachments.get(LC.URDF, b"")
    if b"package://" in urdf:  # what `rerun LOG` and Foxglove need to find the meshes
        from .log.urdf_files import known_roots, package_path

        roots = known_roots()
        if roots:
            lines.append(f"meshes:    ROS_PACKAGE_PATH={package_path(roots)} rerun {log.path}")
    return lines


def describe(log: RunLog) -> str:
    """A human summary: file state, run status, duration, scenario, channels and counts."""
    meta = log.metadata.get(LC.RUN_INFO, {})
    return "\n".join([f"log:       {log.path}", *_file_and_run(log), *_scenario(meta), *_channels(log, not meta),
                      *_provenance(log)])


def compare_logs(a: RunLog, b: RunLog) -> list[str]:
    """Differences between the signals of two logs (empty: bit-identical)."""
    diffs = []
    for topic in sorted(set(a.signals) | set(b.signals)):
        if topic not in a.signals or topic not in b.signals:
            diffs.append(f"{topic}: only in one log")
            continue
        sa, sb = a.signals[topic], b.signals[topic]
        if not np.array_equal(sa.t_ns, sb.t_ns):
            diffs.append(f"{topic}: different time stamps ({len(sa.t_ns)} vs {len(sb.t_ns)} messages)")
            continue
        for f in sorted(set(sa.fields) | set(sb.fields)):
            x, y = sa.fields.get(f), sb.fields.get(f)
            if x is None or y is None or x.shape != y.shape:
                diffs.append(f"{topic}.{f}: different shape")
            elif not np.array_equal(x.view(np.uint64), y.view(np.uint64)):
                diffs.append(f"{topic}.{f}: max |diff| = {np.nanmax(np.abs(x - y)):.3g}")
    for topic in LC.STRING_TOPICS:
        if [d for _, d in a.strings.get(topic, [])] != [d for _, d in b.strings.get(topic, [])]:
            diffs.append(f"{topic}: different messages")
    return diffs


def trusted_units(sc, log: RunLog, file: str) -> None:
    """A log is data, and its scenario names what replay would run: only the built-in units, or
    an FMU file whose sha256 is the one the log recorded for that unit; a robot given as a URDF
    file only if it is the log's own robot.urdf (else UserError, naming the unit)."""
    from mocosim.controllers.robots import BUILTIN_ROBOTS

    from .cosim.fmi import file_sha256

    recorded = log.metadata.get(LC.FMUS, {})
    for unit, (k, path) in sc.fmu_files().items():
        sha = file_sha256(path)
        if recorded.get(unit) != sha:
            raise UserError(f"unit {unit!r}: {path} is not the FMU this log recorded (sha256 {sha[:16]}..., the "
                            f"log has {str(recorded.get(unit, 'none'))[:16]}...): replay runs only the FMUs the "
                            "log names by content", file=file, key=f"units[{k}].fmu")
    robot = sc.doc.get("robot")
    if sc.spec is not None and robot not in BUILTIN_ROBOTS and \
            sc.spec["urdf"].encode() != log.attachments.get(LC.URDF):
        raise UserError(f"the robot {str(robot)[:80]!r} is not the log's robot.urdf: replay reads no robot file "
                        "the log does not hold", file=file, key="robot")


def replay(log_path: Path, out_dir: Path | None = None, cache_dir: Path | None = None):
    """Re-run the scenario stored in a log; return (new log path, list of differences)."""
    from .run import run_scenario
    from .scenario.expand import Scenario

    log = read_log(log_path)
    if not log.metadata.get(LC.RUN_INFO):
        raise UserError("not a mocosim log (missing its mocosim metadata record): nothing to replay",
                        file=str(log_path))
    doc = log.scenario
    if not doc:
        raise UserError("the log holds no scenario (not written by mocosim?)", file=str(log_path))
    meta = log.metadata.get(LC.RUN_INFO, {})
    sc = Scenario(doc, meta.get("scenario_file", str(log_path)))
    trusted_units(sc, log, str(log_path))
    out = Path(out_dir) if out_dir else Path(tempfile.mkdtemp(prefix="mocosim-replay-"))
    from .run import default_log_path

    # a name of its own (the time to the microsecond), never one another replay or a planted link took
    name = default_log_path(sc, out).name.replace(".mcap", "")
    new_path, _ = run_scenario(sc, out, log_path=out / f"{Path(log_path).stem}-replay-{name[-22:]}.mcap",
                               cache_dir=cache_dir)
    return new_path, compare_logs(log, read_log(new_path))
