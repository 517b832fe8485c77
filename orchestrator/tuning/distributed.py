"""Evaluating a swarm serially or on Dask: a local cluster (one single-threaded worker process per
core: pythonfmu FMUs hold the GIL, so threads would not help) or an existing scheduler."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from orchestrator.tuning.fitness import FitnessSetup, evaluate_candidate
from orchestrator.tuning.spaces import Space


class ClusterError(RuntimeError):
    """The Dask cluster cannot be started or reached."""


def serial_evaluator(setup: FitnessSetup, space: Space) -> Callable[[np.ndarray], list[float]]:
    def evaluate(positions: np.ndarray) -> list[float]:
        return [evaluate_candidate(setup, space.preset(p)) for p in positions]
    return evaluate


def connect(workers: int | None = None, scheduler: str | None = None, timeout_s: float = 10.0):
    """A Dask client: on a local cluster of ``workers`` processes, or on ``scheduler``."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError) as exc:
            raise ClusterError(f"cannot reach the Dask scheduler at {scheduler} within {timeout_s:g} s "
                               f"({type(exc).__name__}: {exc})") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    return Client(cluster)


def dask_evaluator(client, setup: FitnessSetup, space: Space) -> Callable[[np.ndarray], list[float]]:
    def evaluate(positions: np.ndarray) -> list[float]:
        futures = client.map(evaluate_candidate, [setup] * len(positions),
                             [space.preset(p) for p in positions], pure=False)
        values = client.gather(futures)
        return [v if v is not None else math.inf for v in values]
    return evaluate
