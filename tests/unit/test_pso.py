"""The particle-swarm optimiser: known minima, reproducibility, resume, bad input."""

import json

import numpy as np
import pytest

from orchestrator.tuning.pso import PsoError, PsoOptions, load_checkpoint, minimize
from orchestrator.tuning.spaces import RWNN_PI, WNN_PI, space_for

SHIFT = np.array([1.5, -2.0, 0.7])


def sphere(x):
    return np.sum((x - SHIFT) ** 2, axis=1)


def rastrigin(x):
    return 10 * x.shape[1] + np.sum(x**2 - 10 * np.cos(2 * np.pi * x), axis=1)


def test_finds_the_minimum_of_a_shifted_sphere():
    result = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, PsoOptions(particles=20, iterations=80, seed=1))
    assert np.allclose(result.best_position, SHIFT, atol=1e-4)
    assert result.best_fitness < 1e-8
    assert result.evaluations == 20 * 81


def test_finds_the_global_minimum_of_rastrigin_in_2d():
    result = minimize(rastrigin, ["a", "b"], [-5.12] * 2, [5.12] * 2, PsoOptions(particles=40, iterations=100, seed=3))
    assert np.allclose(result.best_position, 0.0, atol=1e-3) and result.best_fitness < 1e-4


def test_inertia_falls_linearly_from_0_8_to_0_2_and_best_never_worsens():
    result = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, PsoOptions(particles=5, iterations=7, seed=0))
    inertia = [h["inertia"] for h in result.history[1:]]
    assert inertia[0] == pytest.approx(0.8) and inertia[-1] == pytest.approx(0.2)
    assert np.allclose(np.diff(inertia), -0.1)
    best = [h["best_fitness"] for h in result.history]
    assert all(b2 <= b1 for b1, b2 in zip(best, best[1:], strict=False))


def test_same_seed_same_result():
    a = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, PsoOptions(particles=6, iterations=5, seed=42))
    b = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, PsoOptions(particles=6, iterations=5, seed=42))
    assert np.array_equal(a.best_position, b.best_position) and a.history == b.history


def test_an_interrupted_run_resumes_to_the_same_result(tmp_path):
    options = PsoOptions(particles=6, iterations=8, seed=7)
    reference = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, options)
    checkpoint = tmp_path / "checkpoint.json"
    calls = {"n": 0}

    def crashing(x):
        calls["n"] += 1
        if calls["n"] == 5:  # during iteration 4
            raise KeyboardInterrupt
        return sphere(x)

    with pytest.raises(KeyboardInterrupt):
        minimize(crashing, ["a", "b", "c"], [-5] * 3, [5] * 3, options, checkpoint=checkpoint)
    assert json.loads(checkpoint.read_text())["iteration"] == 3
    resumed = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, options, checkpoint=checkpoint, resume=True)
    assert np.array_equal(resumed.best_position, reference.best_position)
    assert resumed.history == reference.history


def test_bounds_with_low_not_below_high_are_rejected():
    with pytest.raises(PsoError, match="bounds of 'b'"):
        minimize(sphere, ["a", "b", "c"], [-5, 2, -5], [5, 2, 5])


def test_a_corrupted_checkpoint_is_reported(tmp_path):
    path = tmp_path / "checkpoint.json"
    path.write_text('{"iteration": 3, "positions": [[1')
    with pytest.raises(PsoError, match="unreadable or corrupted"):
        load_checkpoint(path, 3, PsoOptions())
    with pytest.raises(PsoError, match="unreadable or corrupted"):
        minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, checkpoint=path, resume=True)


def test_the_spaces_dimensions_and_preset_size():
    assert WNN_PI.dimension == 28 and RWNN_PI.dimension == 18
    with pytest.raises(PsoError, match="needs 18 values, got 17"):
        RWNN_PI.preset([1.0] * 17)
    with pytest.raises(PsoError, match="no tuning space for 'fuzzy'"):
        space_for("fuzzy")


def _half_done(tmp_path, context):
    options = PsoOptions(particles=4, iterations=6, seed=2)
    checkpoint = tmp_path / "checkpoint.json"
    minimize(
        sphere,
        ["a", "b", "c"],
        [-5] * 3,
        [5] * 3,
        PsoOptions(particles=4, iterations=2, seed=2),
        checkpoint=checkpoint,
        context=context,
    )
    return options, checkpoint


@pytest.mark.parametrize(
    "change, message",
    [
        ({"context": {"cycle": "ftp", "stop_time_s": None}}, "made with cycle = 'udds'"),
        ({"context": {"cycle": "udds", "stop_time_s": 300.0}}, "made with stop_time_s = None"),
        ({"high": [5, 5, 6]}, "made with high"),
        ({"seed": 3}, "made with options"),
    ],
)
def test_a_checkpoint_made_with_other_options_is_not_resumed(tmp_path, change, message):
    options, checkpoint = _half_done(tmp_path, {"cycle": "udds", "stop_time_s": None})
    if "seed" in change:
        options = PsoOptions(particles=4, iterations=6, seed=change["seed"])
    with pytest.raises(PsoError, match=message):
        minimize(
            sphere,
            ["a", "b", "c"],
            [-5] * 3,
            change.get("high", [5] * 3),
            options,
            checkpoint=checkpoint,
            resume=True,
            context=change.get("context", {"cycle": "udds", "stop_time_s": None}),
        )


def test_a_forged_checkpoint_outside_the_bounds_is_refused(tmp_path):
    options, checkpoint = _half_done(tmp_path, None)
    raw = json.loads(checkpoint.read_text())
    raw["global_best"] = [1e300, 0.0, 0.0]
    checkpoint.write_text(json.dumps(raw))
    with pytest.raises(PsoError, match="global_best lie outside the bounds"):
        minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, options, checkpoint=checkpoint, resume=True)
    del raw["made_by"]
    raw["global_best"] = [0.0, 0.0, 0.0]
    checkpoint.write_text(json.dumps(raw))
    with pytest.raises(PsoError, match="does not say what it was made with"):
        minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, options, checkpoint=checkpoint, resume=True)


def test_a_checkpoint_made_with_the_same_options_resumes(tmp_path):
    options, checkpoint = _half_done(tmp_path, {"cycle": "udds"})
    result = minimize(
        sphere,
        ["a", "b", "c"],
        [-5] * 3,
        [5] * 3,
        options,
        checkpoint=checkpoint,
        resume=True,
        context={"cycle": "udds"},
    )
    assert len(result.history) == 7 and result.evaluations == 4 * 4
