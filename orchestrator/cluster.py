"""Running cases serially, in local processes or on Dask: a local cluster (one single-threaded worker process per
core: the FMUs run Python and hold the GIL, so threads would not help) or an existing scheduler.

Either way a candidate whose evaluation crashes its process costs that candidate (fitness inf),
not the run: serially the candidates are evaluated in one child process that is replaced when it
dies; on Dask a worker that dies is replaced by the cluster, and a candidate that keeps killing
workers is given up on."""

from __future__ import annotations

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


def map_in_processes(function, argument_tuples: list[tuple], workers: int, done=None) -> list:
    """``function(*arguments)`` for each tuple, in ``workers`` spawned processes (0: here, one after
    another), results in the order given; ``done(arguments, result)`` is called as each arrives."""
    if workers <= 0:
        results = []
        for arguments in argument_tuples:
            results.append(function(*arguments))
            if done:
                done(arguments, results[-1])
        return results
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(function, *arguments) for arguments in argument_tuples]
        results = []
        for arguments, future in zip(argument_tuples, futures, strict=True):
            results.append(future.result())
            if done:
                done(arguments, results[-1])
        return results


def run_tasks(tasks: list[tuple], workers: int, scheduler: str | None = None):
    """Each ``function(*arguments)`` of ``tasks`` (pairs), yielded in the order given: as Dask
    tasks on a local cluster of ``workers`` processes or on ``scheduler``, or here, one after
    another, when ``workers`` is 0 and no scheduler is given."""
    if scheduler is None and workers == 0:
        for function, arguments in tasks:
            yield function(*arguments)
        return
    client = connect(workers, scheduler)
    try:
        futures = [client.submit(function, *arguments, pure=False) for function, arguments in tasks]
        for future in futures:
            yield future.result()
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
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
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
