"""Running tasks serially or on Dask: a local cluster (one single-threaded worker process per core:
the FMUs run Python and hold the GIL, so threads would not help) or an existing scheduler. A task
is a picklable function and its arguments; this module knows nothing of what they compute (the
tuners' candidate evaluators are :mod:`orchestrator.tuning.evaluators`)."""

from __future__ import annotations

import logging


class ClusterError(RuntimeError):
    """The Dask cluster cannot be started or reached."""


def run_tasks(
    tasks: list[tuple],
    workers: int | None,
    scheduler: str | None = None,
    done=None,
    stop_requested=None,
    failed=None,
) -> list:
    """Each ``function(*arguments)`` of ``tasks`` (pairs), the results in the order given: the one
    way this project runs many cases. Here, one after another, when ``workers`` is 0 and no
    scheduler is given; else as Dask tasks on a local cluster of ``workers`` single-threaded
    processes (None: one per core) or on the cluster at ``scheduler``.

    At most one task per worker thread is in flight, so that once ``stop_requested()`` turns true
    no further task starts while those under way finish; the list then holds None for the tasks not
    run. ``done(k, result)`` is called as task ``k`` ends. A task that raises, or whose workers all
    died (Dask reruns a task whose worker dies, up to its ``allowed-failures``), gives
    ``failed(k, exception)`` when ``failed`` is given, else raises."""
    results: list = [None] * len(tasks)
    stopped = stop_requested or (lambda: False)

    def finish(k, outcome):
        try:
            value = outcome()
        except Exception as exc:  # the task raised, or killed every worker it was given to
            if failed is None:
                raise
            value = failed(k, exc)
        results[k] = value
        if done:
            done(k, value)

    if scheduler is None and workers == 0:
        for k, (function, arguments) in enumerate(tasks):
            if stopped():
                break
            finish(k, lambda: function(*arguments))  # noqa: B023 (called at once)
        return results
    from distributed import as_completed

    client = connect(workers, scheduler)
    try:
        queue = list(enumerate(tasks))[::-1]
        keys: dict = {}
        running = as_completed()

        def fill() -> None:  # one task per worker thread the cluster has now
            threads = sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values())
            while queue and len(keys) < max(1, threads) and not stopped():
                k, (function, arguments) = queue.pop()
                future = client.submit(function, *arguments, pure=False)
                keys[future.key] = k
                running.add(future)

        fill()
        for future in running:
            finish(keys.pop(future.key), future.result)
            fill()
        return results
    finally:
        close_client(client)


def connect(workers: int | None = None, scheduler: str | None = None, timeout_s: float = 10.0):
    """A Dask client: on a local cluster of ``workers`` processes, or on ``scheduler``."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError) as exc:
            raise ClusterError(
                f"cannot reach the Dask scheduler at {scheduler} within {timeout_s:g} s ({type(exc).__name__}: {exc})"
            ) from None
    # a task's own failure is reported by the caller (run_tasks' ``failed``), not logged by the workers
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",  # a port the system picks: a dashboard already on 8787 is no matter
        silence_logs=logging.CRITICAL,
    )
    return Client(cluster)


def close_client(client) -> None:
    """Close a client and the local cluster it started (an existing scheduler is left running; a
    command interrupted while it closes ends the cluster's processes itself: ``cli._end_children``)."""
    cluster = client.cluster
    client.close()
    if cluster is not None:
        cluster.close()
