"""The feed-forward network of the ANN EMS and its Levenberg-Marquardt training."""

import numpy as np
import pytest

from components.ems.ann import FeedForwardNetwork, load_network
from components.ems.strategies import EnergyManager
from orchestrator.tuning.network_fit import train


def smooth(soc, load):
    return 3000.0 + 1500.0 * np.tanh(load / 3000.0) + 800.0 * (0.7 - soc)


@pytest.fixture(scope="module")
def fitted():
    rng = np.random.default_rng(0)
    soc, load = rng.uniform(0.5, 0.9, 1500), rng.uniform(-3000, 9000, 1500)
    return train(soc, load, smooth(soc, load), hidden=(8,), seed=1), soc, load


def test_the_network_fits_a_known_smooth_function(fitted):
    net, _, _ = fitted
    mse = net.record["mse_w2"]
    assert set(mse) == {"train", "validation", "test"}
    assert mse["test"] < 25.0 and mse["validation"] < 25.0  # RMS under 5 W on a 4.6 kW span
    assert net.record["samples"] == {"train": 1050, "validation": 225, "test": 225}


def test_plain_python_evaluation_equals_the_vectorised_one(fitted):
    net, soc, load = fitted
    vectorised = net.predict(soc[:50], load[:50])
    assert np.allclose([net(s, p) for s, p in zip(soc[:50], load[:50], strict=True)], vectorised)


def test_weights_round_trip_through_their_file(fitted, tmp_path):
    net, soc, load = fitted
    net.save(tmp_path / "w.json")
    again = load_network(tmp_path / "w.json")
    assert np.array_equal(again.predict(soc, load), net.predict(soc, load))


def test_too_few_samples_for_the_weights_is_an_error():
    from components.parameters import ParameterError

    with pytest.raises(ParameterError, match="at least as many samples as weights"):
        train(np.full(20, 0.7), np.linspace(0, 1000, 20), np.linspace(0, 1000, 20), hidden=(10, 10))


def test_the_shipped_ann_ems_follows_the_fuzzy_ems_on_the_cycles_operating_points():
    ann, flc = EnergyManager(strategy="ann"), EnergyManager(strategy="flc")
    domain = ann.decide.network.record["domain"]
    rng = np.random.default_rng(2)
    soc = rng.uniform(*domain["soc"], 300)
    load = rng.uniform(max(domain["p_load_w"][0], -500), domain["p_load_w"][1], 300)
    diff = [ann.decide.network(s, p) - flc.decide.surface(s, p) for s, p in zip(soc, load, strict=True)]
    assert np.sqrt(np.mean(np.square(diff))) < 150.0
    assert isinstance(ann.decide.network, FeedForwardNetwork)


def test_levenberg_marquardt_on_the_normal_equations_finds_a_known_minimum():
    from orchestrator.tuning.network_fit import levenberg_marquardt

    # Rosenbrock as least squares: r = (10 (y - x^2), 1 - x), minimum at (1, 1)
    def residual(p):
        return np.array([10.0 * (p[1] - p[0] ** 2), 1.0 - p[0]])

    def jacobian(p):
        return np.array([[-20.0 * p[0], 10.0], [-1.0, 0.0]])

    fit = levenberg_marquardt(residual, jacobian, np.array([-1.2, 1.0]), max_iterations=200)
    assert fit["x"] == pytest.approx([1.0, 1.0], abs=1e-6) and fit["cost"] < 1e-12


def test_a_large_network_is_fitted_on_the_normal_equations(monkeypatch):
    import orchestrator.tuning.network_fit as ann

    monkeypatch.setattr(ann, "NORMAL_EQUATIONS_ABOVE", 10)  # a small network takes the large networks' path
    rng = np.random.default_rng(1)
    soc, load = rng.uniform(0.6, 0.9, 600), rng.uniform(-4000.0, 10000.0, 600)
    target = 2000.0 + 0.4 * load * (1.2 - soc)
    net = ann.train(soc, load, target, hidden=(6,), max_iterations=80)
    assert net.record["method"].startswith("Levenberg-Marquardt on the normal equations")
    assert np.sqrt(net.record["mse_w2"]["test"]) < 60.0  # W, on a 0-6 kW target


def test_a_fit_continues_from_a_network_and_does_not_get_worse(monkeypatch, fitted):
    import orchestrator.tuning.network_fit as ann

    net, soc, load = fitted
    target = smooth(soc, load)
    monkeypatch.setattr(ann, "NORMAL_EQUATIONS_ABOVE", 10)
    again = ann.train(soc, load, target, hidden=(8,), seed=1, max_iterations=3, initial=net)
    assert again.record["mse_w2"]["train"] <= net.record["mse_w2"]["train"] * (1 + 1e-9)
    with pytest.raises(ann.ParameterError, match="cannot start a fit"):
        ann.train(soc, load, target, hidden=(9,), initial=net)
