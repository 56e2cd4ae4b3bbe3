"""Batch execution: every run of a sweep in a worker process (or on Dask), validated as it
finishes, with a progress bar, resumable, and a summary.

Local workers are forked processes, at most `jobs` at a time, each given a chunk of the runs
(chunk_size) that it runs one after another, keeping what they load and build. A run writes its
log as `DIR/<id>.mcap.part` and renames it when done (or removes it: `record: metrics`, `failing`),
then its summary `DIR/<id>.json`, which the batch adds to its results store (`DIR/results`,
store.py); a worker that dies (even by SIGKILL) leaves a truncated log that stays readable, the run
is recorded as `crashed` and the runs it had not begun go to the next worker. Re-running a batch
skips runs whose summary says completed or ended_early (a deterministic fault); crashed,
interrupted and missing runs are run again (`--force`: all). On Dask the worker returns the log
bytes and the summary; the client writes them.
"""
from __future__ import annotations

import contextlib
import json
from dataclasses import dataclass
from typing import Any
import multiprocessing as mp
import multiprocessing.connection
import os
import tempfile
import time
import traceback
from collections import deque
from pathlib import Path
import ctypes
import signal

from ..errors import MocosimError, UserError
from .store import ResultStore
from .sweep import Job, expand

DONE = ("completed", "ended_early")


def summarize(job: Job, report, result=None) -> dict:
    """A run's summary row (what summary.csv and report.md are made of)."""
    row = {"id": job.id, "base": job.base.name, "swept": {k: _plain(v) for k, v in job.swept.items()},
           "status": report.status, "passed": report.passed,
           "checks": {r.check: r.verdict for r in report.results},
           "margins": {r.check: (None if r.margin != r.margin else float(r.margin)) for r in report.results},
           "why": {r.check: " ".join(r.detail.splitlines())[:300] for r in report.results if r.passed is False},
           "first": {r.check: r.t_first for r in report.results if r.passed is False},  # its first violation [s]
           "metrics": dict(report.metrics)}
    if result is not None:
        row["reason"] = result.reason
        row["wall_s"] = result.wall_s
    return row


def _plain(v):
    return v if isinstance(v, (int, float, str, bool)) or v is None else json.loads(json.dumps(v, default=str))


def run_job(job: Job, out_dir: Path, cache_dir: Path | None = None, keep_report: bool = False) -> dict:
    """Run, record, validate one job into out_dir; return its summary (also written as JSON);
    keep_report: the whole validation report too, as <id>.report.json (for the gate's cases)."""
    from ..run import run_scenario
    from ..scenario.expand import Scenario
    from ..validation.reports import report_dict
    from ..validation.validate import validate_log

    out_dir = Path(out_dir)
    part = out_dir / f"{job.id}.mcap.part"
    final = out_dir / f"{job.id}.mcap"
    report = None
    try:
        sc = Scenario.load(job.base, dict(job.overrides))
        _, result = run_scenario(sc, out_dir, log_path=part, cache_dir=cache_dir)
        t0 = time.perf_counter()
        report = validate_log(part)
        took = time.perf_counter() - t0
        report.path = str(final)
        summary = summarize(job, report, result)
        if result.status == "interrupted":
            summary["status"] = "interrupted"
    except MocosimError as exc:
        summary = {"id": job.id, "base": job.base.name, "swept": {k: _plain(v) for k, v in job.swept.items()},
                   "status": "error", "passed": False, "checks": {}, "margins": {}, "metrics": {},
                   "reason": str(exc)}
    if part.exists():
        if summary["status"] in DONE and not job.keeps_log(bool(summary.get("passed"))):
            part.unlink()  # the batch's `record: metrics` (or `failing`, and the run passed): verdicts and metrics only
            final.unlink(missing_ok=True)
        else:
            part.replace(final)
    summary["log_kept"] = final.is_file()
    if keep_report and report is not None:  # the gate's cases read it (they validated the log once more)
        _write_json(out_dir / f"{job.id}.report.json", {**report_dict(report), "validate_s": took})
    _write_json(out_dir / f"{job.id}.json", summary)
    return summary


def _write_json(path: Path, data: dict):
    tmp = path.with_suffix(".json.part")
    tmp.write_text(json.dumps(data, indent=1, default=float))
    tmp.replace(path)


def _die_with_parent(parent: int) -> None:
    """Linux: SIGTERM this worker when the batch process dies (however it dies); the worker
    then ends its run like Ctrl-C, its log finished."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the call
        os.kill(os.getpid(), signal.SIGTERM)


def _worker(jobs: list[Job], out_dir: str, cache_dir: str | None, parent: int | None, keep_report: bool, conn):
    """A worker process: its jobs one after another (what they load, build and import kept for the next),
    each announced on `conn` as ("start", id) and reported as ("done", id) once its summary is written; it
    ends after a run that was interrupted, and at a crash (exit code 3: the parent records that run)."""
    if parent is not None:
        _die_with_parent(parent)
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        for job in jobs:
            conn.send(("start", job.id))
            summary = run_job(job, Path(out_dir), Path(cache_dir) if cache_dir else None, keep_report)
            conn.send(("done", job.id))
            if summary.get("status") == "interrupted":
                break
    except KeyboardInterrupt:
        os._exit(130)
    except BaseException:  # a crash inside the worker: the parent records it
        traceback.print_exc()
        os._exit(3)
    os._exit(0)


def load_summary(out_dir: Path, job_id: str) -> dict | None:
    """The summary a finished run of the batch left in out_dir (None: not there or not readable)."""
    p = Path(out_dir) / f"{job_id}.json"
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return None


def is_done(out_dir: Path, job: Job, summary: dict | None = None) -> bool:
    """Whether the job finished (completed or ended) and its log is there if the batch keeps it (`summary`:
    its summary, else the one in out_dir): a re-run skips it."""
    s = summary if summary is not None else load_summary(out_dir, job.id)
    return (bool(s) and s.get("status") in DONE
            and ((Path(out_dir) / f"{job.id}.mcap").is_file() or not job.keeps_log(bool(s.get("passed")))))


def _crashed(out_dir: Path, job: Job, exitcode: int) -> dict:
    part, final = out_dir / f"{job.id}.mcap.part", out_dir / f"{job.id}.mcap"
    if part.exists():
        part.replace(final)  # truncated, and readable up to its last complete chunk
    reason = f"worker died (exit code {exitcode}" + (f", signal {-exitcode})" if exitcode < 0 else ")")
    summary = {"id": job.id, "base": job.base.name, "swept": {k: _plain(v) for k, v in job.swept.items()},
               "status": "crashed", "passed": False, "checks": {}, "margins": {}, "metrics": {}, "reason": reason}
    _write_json(out_dir / f"{job.id}.json", summary)
    return summary


class Progress:
    """tqdm bar with done / failed / running counts (or nothing when quiet)."""

    def __init__(self, total: int, initial: int, quiet: bool):
        self.bar = None
        if not quiet:
            from tqdm import tqdm
            self.bar = tqdm(total=total, initial=initial, unit="run", dynamic_ncols=True, disable=None, mininterval=0.5)
        self.done, self.failed, self.running = initial, 0, 0

    def update(self, summary: dict | None = None, running: int | None = None):
        if summary is not None:
            self.done += 1
            self.failed += not summary.get("passed", False)
            if self.bar:
                self.bar.update(1)
        if running is not None:
            self.running = running
        if self.bar:
            self.bar.set_postfix(done=self.done, failed=self.failed, running=self.running, refresh=True)

    def close(self):
        if self.bar:
            self.bar.close()


def _preload() -> None:
    """Import here what every run imports (the scenario, the master, the FMU builder, the compiled loop, the
    recorder, the validator, mcap's reader and their libraries) and read the package versions a log
    records: each forked run inherits them instead of importing and reading them again (about 0.5 s a
    run for the imports, 0.1 s for those a first run imports lazily; tests/test_batch.py lists them)."""
    import mcap.data_stream  # noqa: F401  (the log reader's, imported when a log is first read)
    import mcap.stream_reader  # noqa: F401

    from ...fmus import build, declared, files, names, native, units  # noqa: F401  (build imports the others lazily)
    from ..cosim import fastloop, fmi  # noqa: F401
    from ..run import run_scenario, versions  # noqa: F401
    from ..scenario.expand import Scenario  # noqa: F401
    from ..validation.reports import report_dict  # noqa: F401
    from ..validation.validate import validate_log  # noqa: F401

    fmi.preload()
    versions()


CHUNK_MAX = 16  # runs handed to a worker at a time, at most


def chunk_size(pending: int, n_jobs: int) -> int:
    """How many of the pending runs a new worker takes: a share that leaves work for the others to the
    end (a worker takes at most half of its share of what is left), at least 1, at most CHUNK_MAX."""
    return max(1, min(CHUNK_MAX, pending // (2 * n_jobs)))


@dataclass
class _Slot:
    """A worker and its runs: `started` of them begun, `done` of them reported."""
    process: Any
    conn: Any
    jobs: list[Job]
    started: int = 0
    done: int = 0


def run_local(jobs: list[Job], out_dir: Path, n_jobs: int, cache_dir: Path | None, progress: Progress,
              keep_reports: bool = False, on_done=None) -> list[dict]:
    """Forked worker processes, at most n_jobs at a time, each given a chunk of the runs (chunk_size) and
    done when they are; a worker that dies ends the run it was in (crashed), its other runs go to the
    next worker (keep_reports: run_job's keep_report; on_done: called with each finished run's summary)."""
    _preload()
    ctx = mp.get_context("fork")
    pending: deque[Job] = deque(jobs)
    running: dict[Any, _Slot] = {}
    results: list[dict] = []
    caught = []

    def stop(signum, frame):  # SIGTERM, SIGHUP: like Ctrl-C, but only this process got it
        caught.append(signum)
        raise KeyboardInterrupt

    def report(summary: dict) -> None:
        results.append(summary)
        if on_done:
            on_done(summary)
        progress.update(summary, running=len(running))

    previous = {sg: signal.signal(sg, stop) for sg in (signal.SIGTERM, signal.SIGHUP)}
    try:
        while pending or running:
            while pending and len(running) < n_jobs:
                chunk = [pending.popleft() for _ in range(chunk_size(len(pending), n_jobs))]
                w = _start(ctx, chunk, out_dir, cache_dir, keep_reports)
                running[w.process.sentinel] = w
            progress.update(running=len(running))
            pending.extendleft(reversed(_wait(running, out_dir, report)))
    except KeyboardInterrupt:
        INTERRUPTED[0] = caught[0] if caught else int(signal.SIGINT)
        ended = _wind_down(out_dir, list(running.values()), bool(caught))
        for summary in ended if on_done else ():
            on_done(summary)
        results += ended
        raise
    finally:
        for sg, h in previous.items():
            signal.signal(sg, h)
    return results


def _wait(running: dict[Any, _Slot], out_dir: Path, report) -> list[Job]:
    """Up to half a second of the workers: their messages reported, the ones that ended removed; the runs
    those had not begun."""
    ready = mp.connection.wait([*running, *(w.conn for w in running.values())], timeout=0.5)
    for w in running.values():
        if w.conn in ready:
            _messages(w, out_dir, report)
    left: list[Job] = []
    for sentinel in [r for r in ready if r in running]:
        left += _ended(running.pop(sentinel), out_dir, report)
    return left


def _start(ctx, chunk: list[Job], out_dir: Path, cache_dir: Path | None, keep_reports: bool) -> _Slot:
    """A worker process started on a chunk of runs."""
    recv, send = ctx.Pipe(duplex=False)
    p = ctx.Process(target=_worker, args=(chunk, str(out_dir), str(cache_dir) if cache_dir else None, os.getpid(),
                                          keep_reports, send), daemon=False)
    p.start()
    send.close()  # (the worker's end: its death is an EOF here)
    return _Slot(p, recv, chunk)


def _ended(w: _Slot, out_dir: Path, report) -> list[Job]:
    """A worker that ended: its last messages, the run it was in reported (crashed where it wrote no
    summary); the runs it did not begin."""
    _messages(w, out_dir, report)
    w.process.join()
    if w.started > w.done:  # the run it was in when it ended
        report(_finished(out_dir, w.jobs[w.done], w.process.exitcode))
        w.done += 1
    w.conn.close()
    return w.jobs[w.done:]


def _messages(w: _Slot, out_dir: Path, report) -> None:
    """A worker's messages so far: each run it reports done, reported with the summary it wrote."""
    try:
        while w.conn.poll():
            what, job_id = w.conn.recv()
            if what == "start":
                w.started += 1
            elif what == "done" and job_id == w.jobs[w.done].id:
                report(_finished(out_dir, w.jobs[w.done], 0))
                w.done += 1
    except (EOFError, OSError):  # it died: what it did not report is its sentinel's to settle
        pass


def _finished(out_dir: Path, job: Job, exitcode) -> dict:
    """A finished run's summary: the one its worker wrote, or a crash's where it wrote none (or its worker
    exited with an error without saying why)."""
    summary = load_summary(out_dir, job.id)
    if summary is None or exitcode not in (0, None):
        if summary is None or summary.get("status") not in DONE + ("error", "interrupted"):
            summary = _crashed(out_dir, job, exitcode)
    return summary


def _wind_down(out_dir: Path, running: list[_Slot], forward: bool) -> list[dict]:
    """The runs still going at an interrupt: Ctrl-C reached them too (a SIGTERM or SIGHUP is passed
    on: `forward`), each left to finish its log; the summaries they wrote."""
    if forward:
        for w in running:
            w.process.terminate()
    results = []
    for w in running:
        w.process.join(timeout=10)
        if w.process.is_alive():
            w.process.terminate()
            w.process.join()
        _messages(w, out_dir, results.append)
        if w.started > w.done:  # the run it was in
            s = load_summary(out_dir, w.jobs[w.done].id)
            if s is not None:
                results.append(s)
    return results


INTERRUPTED = [0]  # the signal that interrupted the last local batch


def run_dask(jobs: list[Job], out_dir: Path, client, progress: Progress, on_done=None) -> list[dict]:
    """Submit every run to a Dask cluster; write the returned log bytes and summaries here (on_done: called
    with each finished run's summary, after it is written)."""
    from .batch_dask import as_completed_results

    results = []
    for job, payload, error in as_completed_results(client, dask_job, jobs):
        if error is not None:
            summary = {"id": job.id, "base": job.base.name, "swept": {k: _plain(v) for k, v in job.swept.items()},
                       "status": "crashed", "passed": False, "checks": {}, "margins": {}, "metrics": {},
                       "reason": error}
        else:
            log_bytes, summary = payload
            if log_bytes is not None:
                (out_dir / f"{job.id}.mcap").write_bytes(log_bytes)
        _write_json(out_dir / f"{job.id}.json", summary)
        results.append(summary)
        if on_done:
            on_done(summary)
        progress.update(summary)
    return results


def dask_job(job: Job):
    """What a Dask worker runs: the job in a private temporary folder; log bytes come back."""
    with tempfile.TemporaryDirectory(prefix="mocosim-dask-") as tmp:
        summary = run_job(job, Path(tmp))
        log = Path(tmp) / f"{job.id}.mcap"
        return (log.read_bytes() if log.exists() else None), summary


def run_batch(batch_file: Path, out_dir: Path, n_jobs: int = 1, force: bool = False, scheduler: str | None = None,
              local_cluster: bool = False, cache_dir: Path | None = None, quiet: bool = False):
    """Expand, run what is missing, validate, summarise. Returns (batch, jobs, summaries)."""
    batch, jobs = expand(batch_file)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with folder_lock(out_dir):
        return _run_batch(batch, jobs, out_dir, n_jobs, force, scheduler, local_cluster, cache_dir, quiet)


@contextlib.contextmanager
def folder_lock(out_dir: Path):
    """One batch or gate writes a folder at a time: a second is refused (exit 2) while the first, or a
    worker it left behind, holds `.mocosim-batch.lock` (flock: released when they exit)."""
    import fcntl

    lock = out_dir / ".mocosim-batch.lock"
    if lock.is_symlink():
        raise UserError("a symlink is at the lock file's name: refused", file=str(lock))
    f = open(lock, "a+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise UserError("another batch or gate (or a worker it left running) is writing to this folder; wait "
                        "for it to end", file=str(out_dir)) from None
    try:
        yield
    finally:
        fcntl.flock(f, fcntl.LOCK_UN)
        f.close()


def _stored(store: ResultStore, out_dir: Path, jobs: list[Job], force: bool) -> dict[str, dict]:
    """The store's summaries by id, topped up with the finished runs whose summaries (DIR/<id>.json) are
    not in it (a batch stopped before it wrote them there); with `force`, the store emptied first."""
    if force:
        store.clear()
        return {}
    known = store.summaries()
    for j in jobs:
        if j.id not in known:
            s = load_summary(out_dir, j.id)
            if s is not None and s.get("id") == j.id:
                store.add(s)
                known[j.id] = s
    store.flush()
    return known


def _run_batch(batch, jobs, out_dir, n_jobs, force, scheduler, local_cluster, cache_dir, quiet):
    from .report import write_summary

    store = ResultStore(out_dir)
    known = _stored(store, out_dir, jobs, force)
    todo = [j for j in jobs if force or not is_done(out_dir, j, known.get(j.id))]
    progress = Progress(len(jobs), len(jobs) - len(todo), quiet)
    try:
        if scheduler or local_cluster:
            from .batch_dask import open_client

            with open_client(scheduler, n_jobs if local_cluster else None) as client:
                run_dask(todo, out_dir, client, progress, on_done=store.add)
        else:
            run_local(todo, out_dir, max(1, n_jobs), cache_dir, progress, on_done=store.add)
    finally:
        progress.close()
        store.flush()
        store.compact()
        stored = store.summaries()
        summaries = [stored[j.id] for j in jobs if j.id in stored]
        write_summary(batch, jobs, summaries, out_dir)
    return batch, jobs, summaries


def batch_claims(batch, jobs, summaries):
    """The batch's sweep claims over what ran: [(claim, holds, detail)]."""
    from .report import rows, sweep_claims

    return sweep_claims(batch, rows(jobs, summaries)[1])
