"""Dask distributed execution (the only module that imports dask): an existing cluster by
address, or a LocalCluster for trying it out. Workers need no shared file system: each task
returns its log's bytes and its summary."""
from __future__ import annotations

import contextlib


@contextlib.contextmanager
def open_client(scheduler: str | None, n_workers: int | None):
    """A Dask client of the scheduler at `scheduler`, or of a local cluster of n_workers."""
    from distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    cluster = LocalCluster(n_workers=n_workers or 1, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=40)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def as_completed_results(client, task, jobs):
    """(job, task(job) or None, error text or None) as the runs finish on the cluster (`task`:
    what a worker runs for one job, an importable function)."""
    from distributed import as_completed

    futures = {client.submit(task, job, key=f"mocosim-{job.id}", pure=False, retries=0): job for job in jobs}
    for fut in as_completed(futures):
        job = futures[fut]
        try:
            yield job, fut.result(), None
        except Exception as exc:  # KilledWorker, a crash inside the task
            yield job, None, f"{type(exc).__name__}: {exc}"
