"""A Dask cluster started the way users start one: a `dask scheduler` process and worker
processes (`dask worker`), each its own process group, all stopped on exit. Used by the test of
`mocosim batch --scheduler` and by benchmarks/dask_sweep.py."""
from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DASK = Path(sys.executable).parent / "dask"
WORKER_ARGS: list[str] = []  # the last cluster's `dask worker` command line (to start another worker)


@contextlib.contextmanager
def dask_cluster(n_workers: int = 2, timeout_s: float = 120.0, env: dict | None = None, procs: list | None = None):
    """The scheduler's address, once `n_workers` single-threaded workers have joined it (`procs`: a list
    the processes are added to, the scheduler first; a process added to it later is stopped too)."""
    from distributed import Client

    env = {**os.environ, **(env or {})}
    procs = [] if procs is None else procs
    with tempfile.TemporaryDirectory(prefix="mocosim-dask-cluster-") as tmp:
        sched_file = Path(tmp) / "scheduler.json"
        logs = [open(Path(tmp) / f"{name}.log", "wb") for name in ["scheduler"] + [f"worker{i}" for i in range(n_workers)]]
        try:
            procs.append(subprocess.Popen(
                [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                 "--scheduler-file", str(sched_file)], stdout=logs[0], stderr=subprocess.STDOUT, env=env,
                start_new_session=True))
            deadline = time.monotonic() + timeout_s
            while not sched_file.is_file() or not sched_file.read_text().strip():
                if time.monotonic() > deadline or procs[0].poll() is not None:
                    raise RuntimeError("the dask scheduler did not start: " + (Path(tmp) / "scheduler.log").read_text())
                time.sleep(0.1)
            time.sleep(0.2)  # the file is written whole before the address is announced
            address = json.loads(sched_file.read_text())["address"]
            for i in range(n_workers):
                procs.append(subprocess.Popen(
                    [str(DASK), "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                     "--local-directory", tmp, "--name", f"w{i}"], stdout=logs[i + 1], stderr=subprocess.STDOUT,
                    env=env, start_new_session=True))
            WORKER_ARGS[:] = [str(DASK), "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                              "--local-directory", tmp]
            with Client(address, timeout=timeout_s) as client:
                client.wait_for_workers(n_workers, timeout=timeout_s)
            yield address
        finally:
            for p in reversed(procs):
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGTERM)
            for p in procs:
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(p.pid, signal.SIGKILL)
                    p.wait()
            for f in logs:
                f.close()
