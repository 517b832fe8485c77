"""Running cases serially, in local processes or on Dask: a local cluster (one single-threaded worker process per
core: the FMUs run Python and hold the GIL, so threads would not help) or an existing scheduler.

Either way a candidate whose evaluation crashes its process costs that candidate (fitness inf),
not the run: serially the candidates are evaluated in one child process that is replaced when it
dies; on Dask a worker that dies is replaced by the cluster, and a candidate that keeps killing
workers is given up on."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np

from orchestrator.tuning.fitness import FitnessSetup, evaluate_candidate
from orchestrator.tuning.spaces import Space


class ClusterError(RuntimeError):
    """The Dask cluster cannot be started or reached."""


class SerialEvaluator:
    """Candidates one after another in a child process (``spawn``: it starts clean), replaced when
    a candidate crashes it. Call :meth:`close` at the end."""

    def __init__(self, setup: FitnessSetup, space: Space, evaluate=evaluate_candidate):
        self.setup, self.space, self.evaluate = setup, space, evaluate
        self._pool = None
        self.crashes = 0

    def _executor(self):
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
        return self._pool

    def __call__(self, positions: np.ndarray) -> list[float]:
        from concurrent.futures.process import BrokenProcessPool

        values = []
        for p in positions:
            try:
                values.append(self._executor().submit(self.evaluate, self.setup, self.space.preset(p)).result())
            except BrokenProcessPool:
                self.crashes += 1
                self._pool = None
                values.append(math.inf)
        return values

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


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


def serial_evaluator(setup, space: Space, evaluate=evaluate_candidate) -> SerialEvaluator:
    """``evaluate(setup, parameters) -> fitness``: a picklable function (default: the tuner's)."""
    return SerialEvaluator(setup, space, evaluate)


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
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
    )
    return Client(cluster)


def close_client(client) -> None:
    """Close a client and the local cluster it started (an existing scheduler is left running)."""
    cluster = client.cluster
    client.close()
    if cluster is not None:
        cluster.close()


def release(evaluator, client) -> None:
    """Stop a serial evaluator's child process, or close the Dask client (None: nothing to close)."""
    if hasattr(evaluator, "close"):
        evaluator.close()
    if client is not None:
        close_client(client)


def dask_evaluator(client, setup, space: Space, function=evaluate_candidate) -> Callable[[np.ndarray], list[float]]:
    def evaluate(positions: np.ndarray) -> list[float]:
        futures = client.map(function, [setup] * len(positions), [space.preset(p) for p in positions], pure=False)
        values = []
        for future in futures:
            try:
                value = future.result()
            except Exception:  # KilledWorker: the candidate crashed every worker it was given to
                value = None
            values.append(value if value is not None else math.inf)
        return values

    return evaluate
