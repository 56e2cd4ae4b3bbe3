"""`mocosim`: a thin shell over functions the tests call directly.

Exit codes: 0 done, 1 a run ended early (or a check failed), 2 bad input (never a traceback).
"""
from __future__ import annotations

import os
import statistics
import sys
from pathlib import Path

import click


from .errors import UserError


def echo(message="", **kwargs):
    """click.echo of text that may hold a file's contents (a log's scenario name, a reason): its
    control characters escaped, so that a log cannot drive the terminal."""
    from .errors import printable

    click.echo(printable(str(message), keep_newlines=True), **kwargs)


def _fail_user(exc: UserError):
    echo(f"error: {exc}", err=True)
    sys.exit(2)


class _Group(click.Group):
    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except UserError as exc:
            _fail_user(exc)



def _out_dir(ctx, param, value):
    """An output folder: created if missing; refused (exit 2, before anything runs) when it is a
    file, a dangling link or not writable."""
    if value is None:
        return value
    p = Path(value)
    if p.exists() and not p.is_dir():
        raise click.BadParameter(f"{value} exists and is not a folder", ctx, param)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise click.BadParameter(f"cannot create the folder {value} ({exc.strerror or exc})", ctx, param) from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise click.BadParameter(f"the folder {value} is not writable", ctx, param)
    return value


def _out_file(ctx, param, value):
    """An output file: its folder created if missing; refused (exit 2, before anything runs)
    when it is a folder or cannot be written."""
    if value is None or (value == "-" and param.name in ("json_file", "junit_file", "md_file")):
        return value  # '-': standard output
    p = Path(value)
    if p.is_dir():
        raise click.BadParameter(f"{value} is a folder, not a file", ctx, param)
    _out_dir(ctx, param, str(p.parent))
    if p.exists() and not os.access(p, os.W_OK):
        raise click.BadParameter(f"{value} is not writable", ctx, param)
    return value


def write_atomic(path: Path, text: str) -> None:
    """Write a report whole or not at all (a reader never sees half of it), never through a symlink."""
    from .outputs import write_new

    write_new(path, text)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(None, "-V", "--version", package_name="mocosim", prog_name="mocosim")  # looked up when asked
def main():
    """Robot motion-control laws as FMI co-simulation units: run, record, validate, view."""


@main.command(short_help="Run a scenario and record its log.")
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option("-o", "--out", "out_dir", default="logs", show_default=True, callback=_out_dir,
              help="Directory for the log.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario key, e.g. --set latency.actuator=2ms (repeatable).")
@click.option("--checkpoint-every", default=None, metavar="DURATION",
              help="Save every unit's state next to the log at this interval (e.g. 10s).")
@click.option("--resume", "resume_file", default=None, type=click.Path(dir_okay=False),
              help="Continue from a checkpoint (<log>.ckpt.json) into a new log.")
@click.option("--no-validate", is_flag=True, help="Do not check the claims on the log (mocosim validate does it later).")
def run(scenario, out_dir, overrides, checkpoint_every, resume_file, no_validate):
    """Run one SCENARIO.yaml, then check its claims on the log (a summary on stderr); the only line
    on stdout is the log's path. Exit 0 when every check holds, 1 when a check fails or the run
    ended early."""
    from .run import run_scenario
    from .scenario.expand import Scenario

    sc = Scenario.load(scenario, list(overrides))
    every = None if checkpoint_every is None else _checkpoint_interval(checkpoint_every, sc.typed.period)
    resume = None if not resume_file else _checkpoint(resume_file)
    path, result = run_scenario(sc, out_dir, checkpoint_every_ns=every, resume=resume)
    steps = result.steps - (int(resume["k"]) if resume else 0)  # the steps this run made
    if result.completed:
        echo(f"completed {steps} steps in {result.wall_s:.2f} s "
                   f"({steps / max(result.wall_s, 1e-9):.0f} steps/s)" + (f": {result.reason}" if result.reason else ""),
                   err=True)
    else:
        echo(f"{result.status} at t = {result.t_end_ns / 1e9:.6g} s: {result.reason}", err=True)
    from .cosim.master import exit_code

    code = exit_code(result)
    if not no_validate and code in (0, 1) and path.is_file():  # (an interrupted run or a bug: no verdict)
        code = code or _verdict_code(path)  # a run with no claim judged is not a failure of `run` (validate says so)
    echo(str(path))  # the only line on stdout: LOG=$(mocosim run ...)
    _prune_cache()
    sys.exit(code)


def _checkpoint_interval(text: str, period_ns: int) -> int:
    """--checkpoint-every as a positive multiple of the period [ns]."""
    from .scenario.schema import parse_duration

    try:
        every = parse_duration(text)
    except ValueError as exc:
        raise UserError(str(exc), key="--checkpoint-every") from None
    if every <= 0 or every % period_ns:
        raise UserError("expected a positive multiple of the scenario's period", key="--checkpoint-every")
    return every


def _checkpoint(resume_file: str) -> dict:
    """--resume's checkpoint, with its step."""
    from .cosim.checkpoint import load

    resume = load(Path(resume_file))
    try:
        int(resume["k"])
    except (KeyError, TypeError, ValueError):
        raise UserError("not a readable checkpoint", file=resume_file) from None
    return resume


def _verdict_code(path: Path) -> int:
    """The log's claims judged, their summary on stderr: 1 when one fails or could not run, else 0."""
    from .validation import validate as V

    try:
        report = V.validate_log(path)
    except UserError as exc:  # a generic system with no law and no claims: nothing to check
        echo(f"not validated: {exc.detail}", err=True)
        return 0
    echo(V.summary(report), err=True)
    return int(bool(report.error) or any(c.passed is False for c in report.results))


@main.command(short_help="Describe a log: run, channels, scenario, files.")
@click.argument("log", type=click.Path(dir_okay=False))
def info(log):
    """Duration, channels and message counts, the scenario, complete or truncated."""
    from .inspect_log import describe
    from .log.logreader import read_log

    echo(describe(read_log(log, allow_corrupt=True)))


@main.command(short_help="Show a log in rerun (or write an .rrd).")
@click.argument("log", type=click.Path(dir_okay=False))
@click.option("--save", type=click.Path(dir_okay=False), callback=_out_file,
              help="Write an .rrd file instead of opening a viewer.")
@click.option("--no-spawn", is_flag=True, help="Send to an already running viewer instead of spawning one.")
@click.option("--meshes", type=click.Choice(["visual", "collision", "none"]), default="visual", show_default=True,
              help="The robot's geometry: what it looks like, the light collision shapes, or none.")
@click.option("--map", "map_file", type=click.Path(dir_okay=False), default=None,
              help="A ROS 2 bag mocosim did not write: MAP.yaml says its topics, joints, robot and claims.")
def view(log, save, no_spawn, meshes, map_file):
    """Open LOG.mcap in rerun: the 3D robot, every signal, the validation's derived signals."""
    from .log.logreader import read_log
    from .view import view as show

    from .validation.validate import validate_log
    from .view import ViewerError

    if map_file:
        from .foreign import foreign_log

        run_log = foreign_log(Path(log), Path(map_file))
    else:
        run_log = read_log(log)
    try:
        report = validate_log(log, run_log)
    except UserError:  # a log the validator cannot judge is still shown
        report = None
    try:
        show(run_log, report.derived if report else {}, save=Path(save) if save else None, spawn=not no_spawn,
             results=report.results if report else None, meshes=meshes)
    except ViewerError as exc:  # no display, no viewer: the user's setting (exit 2, one error style)
        raise UserError(str(exc), key="view") from None
    if save:
        echo(save)


@main.command(short_help="Re-run a log's scenario; compare bit for bit.")
@click.argument("log", type=click.Path(dir_okay=False))
@click.option("-o", "--out", "out_dir", default=None, callback=_out_dir,
              help="Directory for the new log (default: a temporary one).")
def replay(log, out_dir):
    """Re-run the scenario stored in LOG.mcap and say whether the signals are bit-identical."""
    from .inspect_log import replay as do_replay

    new_path, diffs = do_replay(Path(log), Path(out_dir) if out_dir else None)
    if diffs:
        echo(f"DIFFERENT from {log}:")
        for d in diffs:
            echo(f"  {d}")
    else:
        echo(f"bit-identical: every signal of {log} was reproduced")
    if out_dir:
        echo(str(new_path))
    else:  # the re-run was only for the comparison: nothing is left behind
        import shutil

        shutil.rmtree(new_path.parent, ignore_errors=True)
        echo("(the re-run's log is not kept: give -o DIR to keep it)", err=True)
    sys.exit(1 if diffs else 0)


def _logs_of(paths) -> list[Path]:
    """The logs named, a folder standing for every .mcap in it (sorted)."""
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.glob("*.mcap"))
            if not found:
                raise UserError("no .mcap log in this folder", file=str(p))
            out += found
        else:
            out.append(p)
    return out


@main.command(short_help="Check the chapter's claims on logs.")
@click.argument("logs", nargs=-1, required=True, type=click.Path())
@click.option("--json", "json_file", type=click.Path(dir_okay=False), callback=_out_file,
              help="Write the report as JSON.")
@click.option("--junit", "junit_file", type=click.Path(dir_okay=False), callback=_out_file,
              help="Write JUnit XML: a testcase per log and check; <failure> = the claim failed, <skipped> = not "
                   "judged.")
@click.option("--markdown", "md_file", type=click.Path(dir_okay=False), callback=_out_file,
              help="Write a Markdown table.")
@click.option("--map", "map_file", type=click.Path(dir_okay=False), default=None,
              help="A ROS 2 bag mocosim did not write: MAP.yaml says its topics, joints, robot and claims.")
@click.option("--set", "overrides", multiple=True, metavar="checks.CHECK[.SETTING]=VALUE",
              help="Judge again with other settings, e.g. --set checks.converges.eps=1e-4 or --set "
                   "checks.passivity=false (repeatable; over the scenario's checks:).")
def validate(logs, json_file, junit_file, md_file, map_file, overrides):
    """Check the chapter's claims on LOG.mcap files; exit 1 when any check fails or a run ended early."""
    from .validation import validate as V

    rejudge = _rejudged(overrides)
    if map_file:
        from .foreign import foreign_log

        reports = [V.validate_log(p, foreign_log(p, Path(map_file)), rejudge) for p in _logs_of(logs)]
    else:
        reports = [V.validate_log(p, rejudge=rejudge) for p in _logs_of(logs)]
    to_stdout = "-" in (json_file, junit_file, md_file)
    if not to_stdout:
        echo(V.table(reports))
    for path, text in ((json_file, V.to_json), (junit_file, V.to_junit), (md_file, V.to_markdown)):
        if path == "-":
            echo(text(reports))
        elif path:
            write_atomic(Path(path), text(reports))
    failed = [r for r in reports if not r.passed]
    unjudged = sum(not r.judged for r in reports)
    echo(f"{len(reports) - len(failed)} of {len(reports)} runs hold every check"
               + (f" ({unjudged} with no claim judged)" if unjudged else ""), err=to_stdout)
    sys.exit(1 if failed else 0)


def _rejudged(overrides) -> dict:
    """validate --set: {check[.setting]: value}, only checks.* (a log's run is fixed)."""
    from .scenario.load import split_override

    rejudge = {}
    for text in overrides:
        key, value = split_override(text)
        if not key.startswith("checks.") or key == "checks.":
            raise UserError(f"expected checks.<check>[.<setting>]=VALUE, got {key[:80]!r} (a log's run is fixed: "
                            "change the run with mocosim run --set)", key="--set")
        rejudge[key.removeprefix("checks.")] = value
    return rejudge


@main.command(short_help="Run a suite; fail on unexpected verdicts.")
@click.argument("suite", type=click.Path(dir_okay=False))
@click.option("-o", "--out", "out_dir", default="logs/gate", show_default=True, callback=_out_dir,
              help="Directory for the logs.")
@click.option("-j", "--jobs", "n_jobs", default=1, show_default=True, type=click.IntRange(1, 256),
              help="Runs in parallel (worker processes).")
@click.option("--junit", "junit_file", type=click.Path(dir_okay=False), callback=_out_file,
              help="Write JUnit XML: a testcase per run and check, failing when the verdict differs from its "
                   "expectation (an expected failure that fails passes).")
@click.option("--markdown", "md_file", type=click.Path(dir_okay=False), callback=_out_file,
              help="Write a Markdown summary (e.g. $GITHUB_STEP_SUMMARY).")
@click.option("--rrd", "rrd_dir", type=click.Path(file_okay=False), callback=_out_dir,
              help="Write an .rrd here for each run not as expected (collision meshes: small CI artifacts).")
@click.option("--rrd-all", is_flag=True, help="With --rrd: a recording of every run, not only the unexpected ones.")
def gate(suite, out_dir, n_jobs, junit_file, md_file, rrd_dir, rrd_all):
    """Run SUITE.yaml, validate every run, exit 1 when a verdict differs from its expectation."""
    from .batch import gate as G

    def show(o):
        echo(f"{'ok  ' if o.ok else 'DIFF'} {o.name}")
        for m in o.mismatches:
            echo(f"     {m}")

    outcomes = G.run_suite(Path(suite), Path(out_dir), progress=show, jobs=n_jobs)
    for path, text in ((junit_file, G.to_junit), (md_file, G.to_markdown)):
        if path:
            write_atomic(Path(path), text(outcomes))
    if rrd_dir:
        from .log.logreader import read_log
        from .validation.validate import validate_log
        from .view import view as show_rrd

        for o in outcomes:  # the runs to look at: those not as expected (or all)
            if (rrd_all or not o.ok) and o.log is not None and o.report is not None:
                report = validate_log(o.log)  # again, for its derived signals (the run's process kept its verdicts)
                show_rrd(read_log(o.log), report.derived, save=Path(rrd_dir) / f"{o.name}.rrd",
                         results=report.results, meshes="collision")
    bad = [o for o in outcomes if not o.ok]
    echo(f"{len(outcomes) - len(bad)} of {len(outcomes)} runs as expected")
    _prune_cache()
    sys.exit(1 if bad else 0)


@main.command(short_help="Find where a claim flips along a key.")
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option("--vary", "key", required=True, metavar="KEY",
              help="The scalar scenario key to vary, e.g. latency.actuator, controller.omega, period.")
@click.option("--claim", required=True, metavar="CHECK", help="The check whose verdict flips, e.g. converges.")
@click.option("--lo", default=None, help="Lower end (durations: 0ms by default).")
@click.option("--hi", default=None, help="Upper end (durations: 100ms by default).")
@click.option("--resolution", default=None, help="Stop when the interval is this narrow (durations: 0.5ms).")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a scenario key.")
@click.option("-o", "--out", "out_dir", default="logs/margin", show_default=True, callback=_out_dir,
              help="Directory for the runs.")
@click.option("--seeds", default=1, show_default=True, type=click.IntRange(1, 1000),
              help="Bisect once per run seed 0..N-1 (a timing drawn per sample): the boundary's spread over seeds.")
def margin(scenario, key, claim, lo, hi, resolution, overrides, out_dir, seeds):
    """Bisect KEY for the value where CLAIM flips; print it beside the analytic prediction."""
    from .batch.margin import find_margins

    def show(p, label):
        echo(f"  {key} = {label:>10}: {p.claim if hasattr(p, 'claim') else claim} {p.verdict}", err=True)

    found = find_margins(Path(scenario), key, claim, lo, hi, resolution, list(overrides), Path(out_dir), seeds,
                         progress=show)
    if seeds > 1:
        _margins_over_seeds(found, key, claim, out_dir)
        return
    r = found[0]
    if not r.flipped:
        echo(f"{claim} is {r.verdict_lo} at both ends ({r.fmt(r.lo)} and {r.fmt(r.hi)}): no boundary inside")
        sys.exit(1)
    echo(f"{claim}: {r.verdict_lo} at {key} = {r.fmt(r.lo)}, {r.verdict_hi} at {r.fmt(r.hi)}: "
               f"boundary {r.fmt(r.boundary)} +- {r.fmt((r.hi - r.lo) / 2)} ({len(r.probes)} runs in {out_dir})")
    _echo_prediction(r, lambda pred: f"empirical - predicted = {r.fmt(r.boundary - pred)}")


def _echo_prediction(r, comparison) -> None:
    """The analytic prediction of a margin's result `r` beside its `comparison(predicted)` with the
    runs, or why there is none."""
    if r.predicted is not None:
        echo(f"predicted: {r.fmt(r.predicted)} ({r.predicted_how}); {comparison(r.predicted)}")
    else:
        echo(f"predicted: {r.predicted_how or 'no analytic prediction for this law and key'}")


def _margins_over_seeds(found, key, claim, out_dir) -> None:
    """Each seed's boundary, then their median and range beside the prediction (exit 1 when a seed
    has no boundary inside [lo, hi])."""
    r0 = found[0]
    for k, r in enumerate(found):
        echo(f"seed {k}: " + (f"boundary {r0.fmt(r.boundary)} +- {r0.fmt((r.hi - r.lo) / 2)}" if r.flipped else
                              f"{claim} is {r.verdict_lo} at both ends: no boundary inside"))
    flipped = [r.boundary for r in found if r.flipped]
    if flipped:
        med = float(statistics.median(flipped))
        echo(f"{claim} along {key} over {len(found)} seeds: median boundary {r0.fmt(med)} (from {r0.fmt(min(flipped))} "
             f"to {r0.fmt(max(flipped))}; {sum(len(r.probes) for r in found)} runs in {out_dir})")
        _echo_prediction(r0, lambda pred: f"median / predicted = {med / pred:.4f}")
    if len(flipped) < len(found):
        sys.exit(1)


@main.command(short_help="Run a sweep in parallel; summary and figures.")
@click.argument("batch_file", type=click.Path(dir_okay=False))
@click.option("-j", "--jobs", "n_jobs", default=1, show_default=True, type=click.IntRange(1, 256),
              help="Runs in parallel (worker processes, or LocalCluster workers).")
@click.option("-o", "--out", "out_dir", default=None, callback=_out_dir,
              help="Directory for logs and summary (default logs/<batch name>).")
@click.option("--scheduler", default=None, metavar="ADDRESS", help="Run on an existing Dask cluster.")
@click.option("--local-cluster", is_flag=True, help="Start a Dask LocalCluster with -j workers.")
@click.option("--force", is_flag=True, help="Run again even the runs whose logs are complete.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar.")
@click.option("--explore", is_flag=True, help="A sweep made to find where the claims break: exit 0 when every run "
                                              "ran (a crash still exits 1), whatever the verdicts.")
@click.option("--compare", "other", default=None, metavar="OTHER_DIR", type=click.Path(file_okay=False),
              help="Then put this sweep beside another batch's (its output folder): compare.md, compare_map.png.")
def batch(batch_file, n_jobs, out_dir, scheduler, local_cluster, force, quiet, explore, other):
    """Run every run of BATCH.yaml in parallel, validate each, write summary.csv, report.md and the results
    store (results/*.parquet); exit 1 when a run fails a check or a sweep claim (with --explore: only when
    a run did not run). Runs already done in the folder are not run again."""
    from .batch.batch import run_batch
    from .batch.sweep import load_batch

    if scheduler and local_cluster:
        raise UserError("give --scheduler or --local-cluster, not both", key="--scheduler")
    b = load_batch(Path(batch_file))
    from .run import safe_name

    out = Path(out_dir) if out_dir else Path("logs") / safe_name(b.name or Path(batch_file).stem)
    try:
        _, jobs, summaries = run_batch(Path(batch_file), out, n_jobs, force, scheduler, local_cluster, quiet=quiet)
    except KeyboardInterrupt:
        from .batch.batch import INTERRUPTED

        echo(f"interrupted: finished runs and the summary are in {out}", err=True)
        sys.exit(128 + (INTERRUPTED[0] or 2))
    code = _batch_verdict(b, jobs, summaries, out, explore)
    if other:
        _echo_comparison(b, jobs, out, Path(other))
    echo(str(out))
    _prune_cache()
    sys.exit(code)


def _echo_comparison(b, jobs, out: Path, other: Path) -> None:
    """`batch --compare`: each claim's passes in both sweeps on stdout, compare.md written."""
    from .batch.compare import compare

    keys = list(dict.fromkeys(k for j in jobs for k in j.swept))
    pair = b.report.map or (tuple(keys[:2]) if len(keys) >= 2 else None)
    path, table, differ = compare(out, other, pair)
    for r in table:
        echo(f"compare {r['claim']}: {r['a_pass']}/{r['a_judged']} pass here, {r['b_pass']}/{r['b_judged']} in "
             f"{other} ({r['a_only']} pass only here, {r['b_only']} only there)")
    echo(f"{differ} matched runs differ in a verdict: {path}")


def _batch_verdict(b, jobs, summaries, out: Path, explore: bool) -> int:
    """The sweep claims and the counts on stdout; the batch's exit code: 1 when a run did not run,
    crashed, fails a check or a sweep claim (with --explore: only when a run did not run or crashed)."""
    from .batch.batch import batch_claims

    bad = [s for s in summaries if not s.get("passed")]
    claims = batch_claims(b, jobs, summaries)
    for text, ok, detail in claims:
        echo(f"{'holds' if ok else 'FAIL '} sweep claim: {text}: {detail}")
    echo(f"{len(summaries)} of {len(jobs)} runs finished, {len(summaries) - len(bad)} hold every check; "
         f"summary: {out / 'summary.csv'}, report: {out / 'report.md'}")
    if explore:
        return int(len(summaries) < len(jobs) or any(s.get("status") in ("crashed", "error") for s in summaries))
    return int(bool(bad) or len(summaries) < len(jobs) or not all(ok for _, ok, _ in claims))


@main.command(short_help="Export a scenario's system as SSP or OSP, or one unit as an FMU.")
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option("--format", "fmt", type=click.Choice(["ssp", "osp", "fmu"]), required=True,
              help="ssp: an SSP 1.0 package; osp: an OpenSimulationPlatform configuration (libcosim); fmu: the "
                   "unit --unit as a standalone FMU, the scenario's values as its start values.")
@click.option("--unit", "unit", default=None, help="With --format fmu: the unit to export (plant, controller, ...).")
@click.option("-o", "--out", "out_dir", required=True, callback=_out_dir,
              help="Directory for the package or the config and FMUs.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a scenario key.")
@click.option("--allow-python-fmus", "allow_python", is_flag=True,
              help="Export Python (pythonfmu) FMUs too: the receiving tool then needs Python with numpy, pin and mocosim.")
def export(scenario, fmt, out_dir, overrides, allow_python, unit):
    """Write SCENARIO's system (FMUs, parameters, connections, step) as SSP or an OSP config, or
    one of its units as an FMU for other tools."""
    from .export import export_fmu, export_osp, export_ssp
    from .scenario.expand import Scenario
    from .cosim.system import default_cache_dir

    if (fmt == "fmu") != (unit is not None):
        raise UserError("--unit names the unit to export with --format fmu (and only then)", key="--unit")
    sc = Scenario.load(scenario, list(overrides))
    system = sc.to_system(default_cache_dir())
    if fmt == "fmu":
        path = export_fmu(system, unit, Path(out_dir), allow_python)
    else:
        path = (export_osp(system, Path(out_dir), allow_python) if fmt == "osp"
                else export_ssp(system, Path(out_dir), sc.name, allow_python))
    echo(str(path))


@main.command(short_help="Build the native (C++) units once, ahead of time.")
def build():
    """Compile the native plant, laws and trajectories into the FMU cache (a minute or more the
    first time; nothing when they are built); exit 2 with the reason when they cannot be."""
    from mocosim.fmus.native import NativeUnavailable, build_all

    from .cosim.system import default_cache_dir

    from .cosim import fastloop

    try:
        for lib in build_all(default_cache_dir()):
            echo(str(lib))
        if fastloop.library(default_cache_dir()) is None:  # the master's hot path: optional (a C compiler)
            echo("the master's compiled loop is not available here (no C compiler?): the Python loop runs",
                       err=True)
    except NativeUnavailable as exc:
        raise UserError(f"the native units cannot be built here: {exc}", key="build") from None


def _prune_cache() -> None:
    """At the end of a run, a batch or a gate: the cache back under $MOCOSIM_CACHE_MAX (a notice
    when something was removed)."""
    from . import cache as K
    from .cosim.system import default_cache_dir

    root = default_cache_dir()
    gone = K.prune_after_run(root)
    if gone:
        echo(f"notice: the FMU cache {root} was above its limit: removed the {len(gone)} least recently used entries "
             f"({K.human(sum(e.size for e in gone))}; `mocosim cache` shows it)", err=True)


@main.command(short_help="The FMU cache: what it holds, its size; pruning.")
@click.option("--prune", is_flag=True, help="Remove the least recently used entries down to --max-size (never one "
                                            "used in the last hour, nor a build in progress).")
@click.option("--max-size", default="10GB", show_default=True, metavar="SIZE",
              help="With --prune: the size to prune down to (e.g. 2GB, 500MB). Runs prune to $MOCOSIM_CACHE_MAX "
                   "(default 10GB) at their end.")
def cache(prune, max_size):
    """The FMU cache ($MOCOSIM_CACHE, else ~/.cache/mocosim): its entries by kind with their size and
    last use; with --prune, the least recently used removed down to --max-size."""
    from . import cache as K
    from .cosim.system import default_cache_dir

    root = default_cache_dir()
    if prune:
        limit = K.parse_size(max_size)
        gone = K.prune(root, limit)
        echo(f"removed {len(gone)} entries ({K.human(sum(e.size for e in gone))}), least recently used first")
    echo(K.summary(root))


@main.command(name="list", short_help="List robots, laws and trajectories (or describe one).")
@click.argument("name", required=False)
def list_cmd(name):
    """The built-in robots, the laws (built-in and those of installed packages) and trajectories;
    with NAME, that law's (trajectory's, plant's) equations, ports, parameters with their units and
    defaults, and its claims with the chapter's conditions."""
    from mocosim.controllers.registry import LAWS, PLANTS, TRAJECTORIES
    from mocosim.controllers.robots import BUILTIN_ROBOTS

    if name is not None:
        return _describe_block(name)

    echo("robots:")
    for name, (_, text) in BUILTIN_ROBOTS.items():
        echo(f"  {name:<30} {text}")
    from mocosim.fmus.native import NATIVE_BLOCKS

    def native(kind, name):  # a C++ twin: what `backend: auto` (the default) runs
        return " [native]" if name in NATIVE_BLOCKS.get(kind, ()) or kind == "plant" else ""

    echo("laws:")
    for name, cls in LAWS.items():
        origin = "" if LAWS.origin[name] == "mocosim" else f" (from {LAWS.origin[name]})"
        echo(f"  {name:<30} {cls.title} {cls.equations}{native('law', name)}{origin}")
    for error in LAWS.errors:
        echo(f"  an installed law could not be taken: {error}", err=True)
    echo("trajectories:")
    for name, cls in TRAJECTORIES.items():
        echo(f"  {name:<30} {cls.title}{native('trajectory', name)}")
    echo("plants:")
    for name, cls in PLANTS.items():
        echo(f"  {name:<30} {cls.title} {cls.equations}{native('plant', name)}")
    echo("[native]: a C++ twin, run by default (backend: auto; `mocosim build` builds them ahead)")


def _describe_block(name: str) -> None:
    """`mocosim list NAME`: the block's reference, then its claims with the chapter's conditions."""
    from mocosim.controllers.registry import LAWS, PLANTS, TRAJECTORIES

    from .errors import did_you_mean
    from .reference import block_text
    from .validation.claims import BOUNDED, chapter_claim

    table = next((t for t in (LAWS, TRAJECTORIES, PLANTS) if name in t), None)
    if table is None:
        raise UserError(f"no law, trajectory or plant named {name!r}"
                        f"{did_you_mean(name, [*LAWS, *TRAJECTORIES, *PLANTS])}", key="list")
    cls = table[name]
    echo("\n".join(block_text(cls)).rstrip())
    claims: dict = {}  # the chapter's claim -> the checks that stand for it
    for check in (*getattr(cls, "claims", ()), *(("bounded",) if table is LAWS else ())):
        claims.setdefault(BOUNDED if check == "bounded" else chapter_claim(name, check), []).append(check)
    if claims:
        echo("\nclaims:")
    for c, checks in claims.items():
        what = f"{c.where} {c.says}; needs: {c.conditions}" if c else f"the law's own claim ({LAWS.origin[name]})"
        echo(f"- {', '.join(dict.fromkeys(checks))}: {what}")


def entry():
    """The `mocosim` program. It leaves without the interpreter's teardown once everything is
    written: pythonfmu's native libraries occasionally corrupt the heap while the interpreter
    shuts down (seen with four pythonfmu units in one process), after every file was closed."""
    try:
        main.main(standalone_mode=False)
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except click.exceptions.Abort:
        echo("Aborted!", err=True)
        code = 1
    except click.ClickException as exc:
        exc.show()
        code = 2
    except KeyboardInterrupt:
        code = 130
    except MemoryError:  # resource exhaustion is no bug of the input: one line, exit 1
        echo("error: out of memory", err=True)
        code = 1
    except ImportError as exc:  # a library that cannot be mapped (out of memory) or is not installed
        echo(f"error: cannot load {exc.name or 'a library'} ({str(exc)[:160]}): out of memory, or an incomplete "
             "install (`make install` installs everything)", err=True)
        code = 1
    except OSError as exc:  # a full disk, a file-size limit, a file the system refuses
        echo(f"error: {exc.strerror or exc}{f': {exc.filename}' if exc.filename else ''}", err=True)
        code = 1
    except Exception as exc:  # a bug in mocosim, not the user's mistake nor a fault of a run
        import traceback

        echo(f"internal error (a bug in mocosim; please report it with what follows): {type(exc).__name__}: {exc}",
             err=True)
        echo(traceback.format_exc(), err=True)
        from .cosim.master import INTERNAL_ERROR

        code = INTERNAL_ERROR
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except OSError:
        pass
    os._exit(code)


if __name__ == "__main__":
    entry()
