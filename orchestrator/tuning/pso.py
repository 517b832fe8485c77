"""Particle-swarm optimisation as in the thesis (Sec. 3.2, eq. 3.5-3.7, Appendix C-1).

    v <- w v + c1 R1 (pbest - x) + c2 R2 (gbest - x),   x <- x + v

with the inertia weight falling linearly from w_max = 0.8 to w_min = 0.2 over the iterations,
c1 = c2 = 1.4, fresh uniform R1, R2 per particle, dimension and iteration. Positions are kept within
the bounds (a particle that leaves them is put back on the bound and its velocity along that axis
reversed); velocities are limited to the width of the bounds.

Every iteration evaluates the whole swarm at once through ``evaluate(positions) -> fitnesses``, so
the evaluations can run in parallel. After each iteration the state, the random generator's state
included, is written to a checkpoint; a run resumed from it ends with exactly the result of an
uninterrupted run.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


class TuningInterrupted(RuntimeError):
    """A stop was asked for: the swarm under way was finished, and the checkpoint of the last whole
    iteration is kept for --resume."""


class PsoError(ValueError):
    """Bad bounds or options, or a checkpoint that cannot be used."""


@dataclass(frozen=True)
class PsoOptions:
    particles: int = 10
    iterations: int = 10
    w_max: float = 0.8
    w_min: float = 0.2
    c1: float = 1.4
    c2: float = 1.4
    seed: int = 0

    def validate(self) -> None:
        if self.particles < 1 or self.iterations < 1:
            raise PsoError(f"particles ({self.particles}) and iterations ({self.iterations}) must be >= 1")
        if not 0 <= self.w_min <= self.w_max:
            raise PsoError(f"inertia weights must satisfy 0 <= w_min <= w_max, got {self.w_min}, {self.w_max}")


@dataclass
class PsoState:
    iteration: int
    positions: np.ndarray
    velocities: np.ndarray
    personal_best: np.ndarray
    personal_best_fitness: np.ndarray
    global_best: np.ndarray
    global_best_fitness: float
    rng_state: dict
    history: list[dict] = field(default_factory=list)

    def to_json(self) -> dict:
        return {
            "iteration": self.iteration,
            "positions": self.positions.tolist(),
            "velocities": self.velocities.tolist(),
            "personal_best": self.personal_best.tolist(),
            "personal_best_fitness": self.personal_best_fitness.tolist(),
            "global_best": self.global_best.tolist(),
            "global_best_fitness": self.global_best_fitness,
            "rng_state": self.rng_state,
            "history": self.history,
        }

    @classmethod
    def from_json(cls, raw: dict) -> PsoState:
        return cls(
            iteration=int(raw["iteration"]),
            positions=np.array(raw["positions"], float),
            velocities=np.array(raw["velocities"], float),
            personal_best=np.array(raw["personal_best"], float),
            personal_best_fitness=np.array(raw["personal_best_fitness"], float),
            global_best=np.array(raw["global_best"], float),
            global_best_fitness=float(raw["global_best_fitness"]),
            rng_state=raw["rng_state"],
            history=list(raw["history"]),
        )


@dataclass(frozen=True)
class PsoResult:
    best_position: np.ndarray
    best_fitness: float
    history: list[dict]
    evaluations: int


def check_bounds(names: Sequence[str], low: Sequence[float], high: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    low, high = np.asarray(low, float), np.asarray(high, float)
    if not (len(names) == low.size == high.size):
        raise PsoError(f"{len(names)} names but {low.size} lower and {high.size} upper bounds")
    for name, lo, hi in zip(names, low, high, strict=True):
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
            raise PsoError(f"bounds of '{name}': the lower bound {lo} must be below the upper bound {hi}")
    return low, high


def _fitness_array(values, n: int) -> np.ndarray:
    values = np.asarray(values, float)
    if values.shape != (n,):
        raise PsoError(f"evaluate returned {values.shape} values for {n} particles")
    return np.where(np.isfinite(values), values, np.inf)


def _save(state: PsoState, path: Path, made_by: dict | None = None) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps({**state.to_json(), "made_by": made_by or {}}))
    os.replace(tmp, path)  # atomic: an interruption never leaves half a checkpoint


def made_by(names: Sequence[str], low: np.ndarray, high: np.ndarray, options: PsoOptions, context: dict | None) -> dict:
    """What a checkpoint must have been made with to be resumed: the space (names and bounds), the
    swarm's options (all but the number of iterations: a swarm may be continued for more) and the
    caller's context (cycle, stop time, step, ...)."""
    swarm = {k: getattr(options, k) for k in options.__dataclass_fields__ if k != "iterations"}
    return {
        "names": list(names),
        "low": [float(x) for x in low],
        "high": [float(x) for x in high],
        "options": swarm,
        **(context or {}),
    }


def load_checkpoint(
    path: Path,
    dimension: int,
    options: PsoOptions,
    expected: dict | None = None,
    low: np.ndarray | None = None,
    high: np.ndarray | None = None,
) -> PsoState:
    """The swarm saved at ``path``, refused when it was made with other options than ``expected``
    (see :func:`made_by`) or holds values outside the bounds or not finite."""
    try:
        raw = json.loads(Path(path).read_text())
        state = PsoState.from_json(raw)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise PsoError(f"checkpoint {path} is unreadable or corrupted ({type(exc).__name__}: {exc})") from None
    if state.positions.shape != (options.particles, dimension):
        raise PsoError(
            f"checkpoint {path} holds a swarm of shape {state.positions.shape}, this run needs "
            f"({options.particles}, {dimension})"
        )
    if expected is not None:
        saved = raw.get("made_by") if isinstance(raw, dict) else None
        if not isinstance(saved, dict) or not saved:
            raise PsoError(f"checkpoint {path} does not say what it was made with; start without --resume")
        for key, value in expected.items():
            if json.loads(json.dumps(saved.get(key))) != json.loads(json.dumps(value)):
                raise PsoError(
                    f"checkpoint {path} was made with {key} = {saved.get(key)!r}, this run has "
                    f"{value!r}; resume with the same options or start without --resume"
                )
    if state.iteration < 0:
        raise PsoError(f"checkpoint {path}: iteration {state.iteration} is negative")
    if low is not None and high is not None:
        slack = 1e-9 * (high - low)
        for name, values in (
            ("positions", state.positions),
            ("personal_best", state.personal_best),
            ("global_best", state.global_best[None, :]),
        ):
            if not np.all(np.isfinite(values)) or np.any(values < low - slack) or np.any(values > high + slack):
                raise PsoError(
                    f"checkpoint {path}: its {name} lie outside the bounds of the space (or are not "
                    "finite): it was not made by this search"
                )
        fits = np.append(state.personal_best_fitness, state.global_best_fitness)
        if np.any(np.isnan(fits)) or not np.all(np.isfinite(state.velocities)):
            raise PsoError(f"checkpoint {path}: a fitness or velocity is not a number")
    return state


def minimize(
    evaluate: Callable[[np.ndarray], Sequence[float]],
    names: Sequence[str],
    low,
    high,
    options: PsoOptions = PsoOptions(),
    checkpoint: Path | None = None,
    resume: bool = False,
    on_iteration: Callable[[dict], None] | None = None,
    initial=None,
    context: dict | None = None,
    stop_requested: Callable[[], bool] | None = None,
    stopped_as: str = "the swarm",
) -> PsoResult:
    """Minimise ``evaluate`` over the box [low, high]. ``initial``: positions (rows) that replace
    the first particles of the random start (a known design the swarm should not do worse than).
    ``context``: what else the fitness depends on (cycle, stop time, step, ...), saved in the
    checkpoint; a checkpoint made with other options, bounds or context is not resumed.

    The one stop behaviour of every swarm here: ``stop_requested()`` is asked before each swarm is
    evaluated, so a stop asked for while one is under way lets it finish and be checkpointed, and
    then raises :class:`TuningInterrupted` (its message begins with ``stopped_as``)."""

    def evaluate_unless_stopped(positions):
        if stop_requested is not None and stop_requested():
            kept = (
                f"the checkpoint {checkpoint} holds the last whole iteration: continue with --resume"
                if checkpoint is not None and Path(checkpoint).exists()
                else "no iteration was finished yet"
            )
            raise TuningInterrupted(f"{stopped_as} interrupted; {kept}")
        return evaluate(positions)

    options.validate()
    low, high = check_bounds(names, low, high)
    provenance = made_by(names, low, high, options, context)
    n, dim = options.particles, low.size
    width = high - low
    evaluations = 0
    if resume and checkpoint is not None and Path(checkpoint).exists():
        state = load_checkpoint(Path(checkpoint), dim, options, provenance, low, high)
        rng = np.random.default_rng()
        rng.bit_generator.state = state.rng_state
    else:
        rng = np.random.default_rng(options.seed)
        positions = low + rng.random((n, dim)) * width
        if initial is not None:
            seeds = np.atleast_2d(np.asarray(initial, dtype=float))
            if seeds.shape[1] != dim:
                raise PsoError(f"initial positions have {seeds.shape[1]} values, the space {dim}")
            seeds = np.clip(seeds, low, high)[:n]
            positions[: len(seeds)] = seeds
        velocities = 0.1 * width * rng.standard_normal((n, dim))
        fitness = _fitness_array(evaluate_unless_stopped(positions), n)
        evaluations += n
        best = int(np.argmin(fitness))
        state = PsoState(
            0,
            positions,
            velocities,
            positions.copy(),
            fitness.copy(),
            positions[best].copy(),
            float(fitness[best]),
            rng.bit_generator.state,
            [
                {
                    "iteration": 0,
                    "best_fitness": float(fitness[best]),
                    "mean_fitness": float(np.mean(fitness[np.isfinite(fitness)]))
                    if np.isfinite(fitness).any()
                    else math.inf,
                }
            ],
        )
        if checkpoint is not None:
            _save(state, Path(checkpoint), provenance)
        if on_iteration:
            on_iteration(state.history[-1])
    while state.iteration < options.iterations:
        k = state.iteration
        w = options.w_max - (options.w_max - options.w_min) * k / max(options.iterations - 1, 1)
        r1, r2 = rng.random((n, dim)), rng.random((n, dim))
        v = (
            w * state.velocities
            + options.c1 * r1 * (state.personal_best - state.positions)
            + options.c2 * r2 * (state.global_best - state.positions)
        )
        v = np.clip(v, -width, width)
        x = state.positions + v
        below, above = x < low, x > high
        x = np.where(below, low, np.where(above, high, x))
        v = np.where(below | above, -v, v)
        fitness = _fitness_array(evaluate_unless_stopped(x), n)
        evaluations += n
        improved = fitness < state.personal_best_fitness
        state.personal_best[improved] = x[improved]
        state.personal_best_fitness[improved] = fitness[improved]
        best = int(np.argmin(state.personal_best_fitness))
        if state.personal_best_fitness[best] < state.global_best_fitness:
            state.global_best = state.personal_best[best].copy()
            state.global_best_fitness = float(state.personal_best_fitness[best])
        state.positions, state.velocities = x, v
        state.iteration = k + 1
        state.rng_state = rng.bit_generator.state
        finite = fitness[np.isfinite(fitness)]
        state.history.append(
            {
                "iteration": k + 1,
                "best_fitness": state.global_best_fitness,
                "mean_fitness": float(finite.mean()) if finite.size else math.inf,
                "inertia": w,
            }
        )
        if checkpoint is not None:
            _save(state, Path(checkpoint), provenance)
        if on_iteration:
            on_iteration(state.history[-1])
    return PsoResult(state.global_best.copy(), state.global_best_fitness, state.history, evaluations)
