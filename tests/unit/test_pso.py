"""The particle-swarm optimiser: known minima, reproducibility, resume, bad input."""

import json
import math
import re

import numpy as np
import pytest

from orchestrator.tuning.pso import PsoError, PsoOptions, TuningInterrupted, load_checkpoint, minimize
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


def test_a_stop_asked_during_a_swarm_lets_it_finish_and_be_checkpointed(tmp_path):
    """The one stop behaviour of every swarm: a stop asked while swarm 4 is evaluated (the 5th
    evaluation, counting the start) lets it finish; its iteration is checkpointed; the next swarm
    does not start; resuming gives the uninterrupted run's result."""
    options = PsoOptions(particles=6, iterations=8, seed=7)
    reference = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, options)
    checkpoint = tmp_path / "checkpoint.json"
    calls = {"n": 0, "stop": False}

    def evaluate(x):
        calls["n"] += 1
        if calls["n"] == 5:
            calls["stop"] = True  # asked for while this swarm is under way
        return sphere(x)

    with pytest.raises(TuningInterrupted, match=r"^tuning interrupted; the checkpoint .* holds the last whole"):
        minimize(
            evaluate,
            ["a", "b", "c"],
            [-5] * 3,
            [5] * 3,
            options,
            checkpoint=checkpoint,
            stop_requested=lambda: calls["stop"],
            stopped_as="tuning",
        )
    assert calls["n"] == 5 and json.loads(checkpoint.read_text())["iteration"] == 4
    resumed = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, options, checkpoint=checkpoint, resume=True)
    assert np.array_equal(resumed.best_position, reference.best_position)
    assert resumed.history == reference.history


def test_a_stop_before_the_first_swarm_says_nothing_was_done(tmp_path):
    with pytest.raises(TuningInterrupted, match="no iteration was finished yet"):
        minimize(sphere, ["a"], [-1], [1], checkpoint=tmp_path / "c.json", stop_requested=lambda: True)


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


# -- what the mutation run (tools/mutation.py) found untested -------------------------------------
def test_the_defaults_are_the_thesis_swarm():
    """Sec. 3.2 and Appendix C-1: 10 particles, 10 iterations, w from 0.8 to 0.2, c1 = c2 = 1.4."""
    assert PsoOptions() == PsoOptions(particles=10, iterations=10, w_max=0.8, w_min=0.2, c1=1.4, c2=1.4, seed=0)


@pytest.mark.parametrize(
    "options, valid",
    [
        (PsoOptions(particles=1, iterations=1), True),
        (PsoOptions(particles=0, iterations=5), False),
        (PsoOptions(particles=5, iterations=0), False),
        (PsoOptions(w_min=0.0, w_max=0.8), True),
        (PsoOptions(w_min=-0.1), False),
        (PsoOptions(w_min=0.9, w_max=0.8), False),
        (PsoOptions(w_min=0.5, w_max=0.5), True),
    ],
)
def test_the_options_bounds(options, valid):
    if valid:
        options.validate()
    else:
        with pytest.raises(PsoError):
            options.validate()


def _recording(log, function=sphere):
    def evaluate(x):
        log.append(x.copy())
        return function(x)

    return evaluate


def test_every_evaluated_position_lies_in_the_box_and_starts_uniformly_inside_it():
    log = []
    low, high = np.array([-5.0, 0.0, 10.0]), np.array([5.0, 1.0, 11.0])
    minimize(_recording(log), ["a", "b", "c"], low, high, PsoOptions(particles=400, iterations=5, seed=4))
    for x in log:
        assert np.all(x >= low) and np.all(x <= high)
    first = log[0]
    assert np.allclose(first.mean(axis=0), (low + high) / 2, atol=0.1 * (high - low))
    assert np.allclose(first.min(axis=0), low, atol=0.02 * (high - low))


def _saved_at_the_start(tmp_path, options):
    """The checkpoint of a swarm interrupted during its first iteration: its start, evaluated."""
    checkpoint = tmp_path / "start.json"
    calls = []

    def stop_after_the_start(x):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return sphere(x)

    with pytest.raises(KeyboardInterrupt):
        minimize(stop_after_the_start, ["a", "b", "c"], [-5] * 3, [5] * 3, options, checkpoint=checkpoint)
    return checkpoint


def test_the_initial_velocities_are_a_tenth_of_the_box_width(tmp_path):
    """The swarm saved after its first evaluation: velocities of mean 0 and spread 0.1 x width."""
    checkpoint = _saved_at_the_start(tmp_path, PsoOptions(particles=3000, seed=1))
    velocities = np.array(json.loads(checkpoint.read_text())["velocities"])
    assert np.allclose(velocities.mean(axis=0), 0.0, atol=0.05)
    assert np.allclose(velocities.std(axis=0), 0.1 * 10.0, rtol=0.05)


def test_initial_positions_replace_the_first_particles_and_must_fit_the_space():
    log = []

    def bowl(x):
        return np.sum(x**2, axis=1)

    minimize(
        _recording(log, bowl),
        ["a", "b"],
        [-5] * 2,
        [5] * 2,
        PsoOptions(particles=4, iterations=1, seed=0),
        initial=[[1.0, 2.0]],
    )
    assert log[0][0].tolist() == [1.0, 2.0]
    for wrong in ([[1.0, 2.0, 3.0]], [[1.0]]):
        with pytest.raises(PsoError, match=f"initial positions have {len(wrong[0])} values, the space 2"):
            minimize(bowl, ["a", "b"], [-5] * 2, [5] * 2, PsoOptions(particles=4, iterations=1), initial=wrong)


def test_each_personal_best_is_the_best_that_particle_found(tmp_path):
    log = []
    checkpoint = tmp_path / "end.json"
    minimize(
        _recording(log),
        ["a", "b", "c"],
        [-5] * 3,
        [5] * 3,
        PsoOptions(particles=6, iterations=6, seed=5),
        checkpoint=checkpoint,
    )
    fitness = np.array([sphere(x) for x in log])  # evaluation x particle
    saved = json.loads(checkpoint.read_text())
    assert np.array_equal(saved["personal_best_fitness"], fitness.min(axis=0))
    assert saved["global_best_fitness"] == fitness.min()


def test_the_history_and_the_progress_reports_count_every_iteration_in_order():
    reports = []
    result = minimize(
        sphere,
        ["a", "b", "c"],
        [-5] * 3,
        [5] * 3,
        PsoOptions(particles=5, iterations=4, seed=0),
        on_iteration=reports.append,
    )
    assert [h["iteration"] for h in result.history] == [0, 1, 2, 3, 4]
    assert reports == result.history
    log = []
    minimize(_recording(log), ["a", "b", "c"], [-5] * 3, [5] * 3, PsoOptions(particles=5, iterations=4, seed=0))
    for entry, x in zip(result.history, log, strict=True):
        assert entry["mean_fitness"] == pytest.approx(sphere(x).mean())


def test_resume_without_a_checkpoint_starts_afresh_and_a_finished_swarm_is_not_stepped_further(tmp_path):
    fresh = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, PsoOptions(particles=4, iterations=2), resume=True)
    assert fresh.evaluations == 12
    checkpoint = tmp_path / "done.json"
    minimize(
        sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, PsoOptions(particles=4, iterations=5, seed=2), checkpoint=checkpoint
    )
    again = minimize(
        sphere,
        ["a", "b", "c"],
        [-5] * 3,
        [5] * 3,
        PsoOptions(particles=4, iterations=3, seed=2),
        checkpoint=checkpoint,
        resume=True,
    )
    assert again.evaluations == 0 and len(again.history) == 6


def _saved(tmp_path, **changes):
    options, checkpoint = _half_done(tmp_path, None)
    raw = json.loads(checkpoint.read_text())
    raw.update(changes)
    checkpoint.write_text(json.dumps(raw))
    return options, checkpoint


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"made_by": ["not", "a", "record"]}, "does not say what it was made with"),
        ({"iteration": -1}, "iteration -1 is negative"),
        ({"positions": [[0.0, 0.0, float("nan")]] * 4}, "positions lie outside the bounds"),
        ({"positions": [[0.0, 0.0, 5.0 + 1e-3]] * 4}, "positions lie outside the bounds"),
        ({"positions": [[0.0, -5.0 - 1e-3, 0.0]] * 4}, "positions lie outside the bounds"),
        ({"personal_best_fitness": [float("nan"), 1.0, 1.0, 1.0]}, "a fitness or velocity is not a number"),
        ({"positions": [[0.0, 0.0, 0.0]] * 3}, r"holds a swarm of shape \(3, 3\), this run needs \(4, 3\)"),
        ({"positions": [[0.0, 0.0, 0.0]] * 5}, r"holds a swarm of shape \(5, 3\), this run needs \(4, 3\)"),
    ],
)
def test_a_checkpoint_that_this_search_cannot_have_made_is_refused(tmp_path, changes, message):
    options, checkpoint = _saved(tmp_path, **changes)
    with pytest.raises(PsoError, match=message):
        minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, options, checkpoint=checkpoint, resume=True)


def test_a_checkpoint_on_its_bounds_within_rounding_is_resumed(tmp_path):
    options, checkpoint = _saved(tmp_path, positions=[[5.0 + 1e-9, -5.0 - 1e-9, 0.0]] * 4)
    result = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, options, checkpoint=checkpoint, resume=True)
    assert result.evaluations == 4 * 4


def test_a_checkpoint_is_read_without_bounds_when_none_are_given(tmp_path):
    options, checkpoint = _half_done(tmp_path, None)
    state = load_checkpoint(checkpoint, 3, options, low=np.array([-5.0] * 3), high=None)
    assert state.iteration == 2


def test_options_and_results_are_frozen_records():
    result = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, PsoOptions(particles=2, iterations=1))
    for record, field_name in ((PsoOptions(), "seed"), (result, "best_fitness")):
        with pytest.raises(AttributeError):
            setattr(record, field_name, 1)


def test_bounds_with_low_above_high_are_rejected():
    with pytest.raises(PsoError, match="the lower bound 3.0 must be below the upper bound 1.0"):
        minimize(sphere, ["a", "b", "c"], [-5, 3, -5], [5, 1, 5], PsoOptions(particles=2, iterations=1))


def test_a_swarm_saved_before_its_first_iteration_resumes(tmp_path):
    options = PsoOptions(particles=4, iterations=3, seed=6)
    checkpoint = _saved_at_the_start(tmp_path, options)
    assert json.loads(checkpoint.read_text())["iteration"] == 0
    resumed = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, options, checkpoint=checkpoint, resume=True)
    reference = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, options)
    assert resumed.best_fitness == reference.best_fitness and resumed.evaluations == 4 * 3


def test_a_particle_put_back_on_a_bound_turns_inward(tmp_path):
    """The minimum lies beyond the upper bound: particles that reach it sit on it with their
    velocity reversed, pointing back into the box."""
    checkpoint = tmp_path / "end.json"

    def beyond(x):
        return -np.sum(x, axis=1)

    minimize(
        beyond,
        ["a", "b"],
        [0.0, 0.0],
        [1.0, 1.0],
        PsoOptions(particles=20, iterations=3, seed=0),
        checkpoint=checkpoint,
    )
    saved = json.loads(checkpoint.read_text())
    positions, velocities = np.array(saved["positions"]), np.array(saved["velocities"])
    on_bound = positions == 1.0
    assert on_bound.sum() >= 5
    assert np.all(velocities[on_bound] < 0.0)


@pytest.mark.parametrize(
    "names, low, high",
    [
        (["a", "b"], [0, 0, 0], [1, 1, 1]),
        (["a", "b", "c"], [0, 0, 0], [1, 1]),
        (["a", "b", "c"], [0, 0], [1, 1]),
        (["a", "b", "c"], [0, 0, 0], [1, 1, 1, 1]),
    ],
)
def test_names_and_bounds_of_different_lengths_are_rejected(names, low, high):
    with pytest.raises(PsoError, match="names but"):
        minimize(sphere, names, low, high, PsoOptions(particles=2, iterations=1))


@pytest.mark.parametrize("low, high", [([-math.inf, 0, 0], [1, 1, 1]), ([0, 0, 0], [1, math.inf, 1])])
def test_infinite_bounds_are_rejected(low, high):
    with pytest.raises(PsoError, match="must be below the upper bound"):
        minimize(sphere, ["a", "b", "c"], low, high, PsoOptions(particles=2, iterations=1))


@pytest.mark.parametrize("extra", [-1, 1])
def test_an_evaluation_returning_the_wrong_number_of_values_is_named(extra):
    with pytest.raises(PsoError, match=re.escape(f"evaluate returned ({4 + extra},) values for 4 particles")):
        minimize(lambda x: np.zeros(len(x) + extra), ["a"], [0], [1], PsoOptions(particles=4, iterations=1))


def test_a_checkpoint_made_with_other_acceleration_coefficients_is_not_resumed(tmp_path):
    options, checkpoint = _half_done(tmp_path, None)
    other = PsoOptions(particles=4, iterations=6, seed=2, c1=2.0)
    with pytest.raises(PsoError, match="made with options"):
        minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, other, checkpoint=checkpoint, resume=True)


def test_without_resume_an_existing_checkpoint_is_not_read_but_replaced(tmp_path):
    options, checkpoint = _half_done(tmp_path, None)
    fresh = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, options, checkpoint=checkpoint)
    assert fresh.evaluations == 4 * 7 and json.loads(checkpoint.read_text())["iteration"] == 6


def test_two_iterations_take_the_inertia_from_w_max_to_w_min():
    result = minimize(sphere, ["a", "b", "c"], [-5] * 3, [5] * 3, PsoOptions(particles=3, iterations=2))
    assert [h["inertia"] for h in result.history[1:]] == [pytest.approx(0.8), pytest.approx(0.2)]


def test_a_worker_without_the_fmu_folder_builds_its_own_in_a_private_temporary_folder(monkeypatch):
    from pathlib import Path

    from orchestrator.tuning import fitness

    built = []
    monkeypatch.setattr(fitness, "ensure_built", built.append)
    monkeypatch.setattr(fitness, "_OWN_BUILD", None)
    setup = fitness.FitnessSetup("pi", fmu_dir="/no/such/folder")
    first, second = fitness.fmu_folder(setup), fitness.fmu_folder(setup)
    assert first == second and built == [first, first]
    assert first.name.startswith("fchev-fmus-") and first.name != f"fchev-fmus-{__import__('os').getpid()}"
    assert (first.stat().st_mode & 0o777) == 0o700
    assert fitness.fmu_folder(fitness.FitnessSetup("pi", fmu_dir=str(first))) == Path(first)
    first.rmdir()
