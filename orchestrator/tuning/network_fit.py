"""Training the ANN EMS's network (:mod:`components.ems.ann`) from samples of the fuzzy EMS, by
Levenberg-Marquardt: MINPACK's through scipy for small networks, :func:`levenberg_marquardt` on the
normal equations for large ones. numpy and scipy are needed here only: the network itself, and the
EMS that evaluates it, are standard-library Python.
"""

from __future__ import annotations

import math

import numpy as np

from components.ems.ann import OUTPUT_RANGE_W, FeedForwardNetwork
from components.parameters import ParameterError


def _unpack(theta: np.ndarray, sizes: tuple[int, ...]):
    weights, biases, k = [], [], 0
    for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True):
        weights.append(theta[k : k + n_in * n_out].reshape(n_out, n_in))
        k += n_in * n_out
        biases.append(theta[k : k + n_out])
        k += n_out
    return weights, biases


def _forward(theta, sizes, a):
    weights, biases = _unpack(theta, sizes)
    for k, (w, b) in enumerate(zip(weights, biases, strict=True)):
        a = a @ w.T + b
        if k < len(weights) - 1:
            a = np.tanh(a)
    return a[:, 0]


def _jacobian(theta, sizes, a0):
    """d(output)/d(theta) for every sample, by back-propagation (columns in theta's order)."""
    weights, biases = _unpack(theta, sizes)
    activations = [a0]
    a = a0
    for k, (w, b) in enumerate(zip(weights, biases, strict=True)):
        a = a @ w.T + b
        if k < len(weights) - 1:
            a = np.tanh(a)
        activations.append(a)
    delta = np.ones((a0.shape[0], 1))
    blocks = []
    for k in range(len(weights) - 1, -1, -1):
        previous = activations[k]
        blocks.append(np.concatenate([np.einsum("ni,nj->nij", delta, previous).reshape(len(delta), -1), delta], axis=1))
        if k:
            delta = (delta @ weights[k]) * (1.0 - activations[k] ** 2)
    return np.concatenate(blocks[::-1], axis=1)


NORMAL_EQUATIONS_ABOVE = 1000
"""Networks with more weights than this are fitted by :func:`levenberg_marquardt` on the normal
equations rather than by MINPACK's QR (scipy's ``method='lm'``)."""


def levenberg_marquardt(
    residual, jacobian, theta0: np.ndarray, max_iterations: int = 100, damping: float = 1e-3, tolerance: float = 1e-9
) -> dict:
    """Minimise ``sum(residual(theta)**2)`` by Levenberg-Marquardt on the normal equations,
    ``(J^T J + mu * diag(J^T J)) step = -J^T r``, with the damping ``mu`` lowered tenfold after an
    accepted step and raised tenfold after a rejected one (Marquardt 1963; MATLAB's ``trainlm``
    adapts it alike). MINPACK's QR form costs ``m*n^2`` per Jacobian in one thread; the normal
    equations cost the same product in the BLAS on every core plus ``n^3/3`` for the Cholesky
    solve: for the thesis' (80, 60, 30) network's 6,961 weights, minutes instead of hours.
    Stops when an accepted step improves the cost by less than ``tolerance`` (relative), when the
    damping exceeds 1e10 or after ``max_iterations`` Jacobians."""
    from scipy.linalg import LinAlgError, cho_factor, cho_solve

    theta = np.array(theta0, dtype=float)
    r = residual(theta)
    cost = float(r @ r)
    mu, evaluations, iterations = damping, 1, 0
    message = "iteration limit"
    while iterations < max_iterations:
        jac = jacobian(theta)
        iterations += 1
        a = jac.T @ jac
        g = jac.T @ r
        scale = np.maximum(np.diag(a), 1e-12)
        improved = None
        while mu <= 1e10:
            try:
                factor = cho_factor(a + np.diag(mu * scale), check_finite=False)
            except LinAlgError:
                mu *= 10.0
                continue
            trial = theta - cho_solve(factor, g, check_finite=False)
            r_trial = residual(trial)
            evaluations += 1
            trial_cost = float(r_trial @ r_trial)
            if trial_cost < cost:
                improved = (cost - trial_cost) / cost if cost > 0 else 0.0
                theta, r, cost = trial, r_trial, trial_cost
                mu = max(mu / 10.0, 1e-15)
                break
            mu *= 10.0
        if improved is None:
            message = "damping above 1e10: no step reduces the cost"
            break
        if improved < tolerance:
            message = "relative improvement below the tolerance"
            break
    return {"x": theta, "cost": cost, "nfev": evaluations, "iterations": iterations, "message": message}


def split_indices(n: int, seed: int, fractions=(0.7, 0.15, 0.15)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    order = np.random.default_rng(seed).permutation(n)
    n_train = int(round(fractions[0] * n))
    n_val = int(round(fractions[1] * n))
    return order[:n_train], order[n_train : n_train + n_val], order[n_train + n_val :]


def train(
    soc: np.ndarray,
    load_w: np.ndarray,
    target_w: np.ndarray,
    hidden: tuple[int, ...] = (10, 10),
    seed: int = 0,
    max_evaluations: int = 2000,
    max_iterations: int = 60,
    initial: FeedForwardNetwork | None = None,
) -> FeedForwardNetwork:
    """Fit a network to (soc, load) -> FC power by Levenberg-Marquardt; MSE (W^2) per split in
    ``record``. Up to :data:`NORMAL_EQUATIONS_ABOVE` weights by MINPACK (at most
    ``max_evaluations`` evaluations), above by :func:`levenberg_marquardt` (at most
    ``max_iterations`` Jacobians). ``initial``: continue from that network's weights (same
    sizes) instead of a seeded random start."""
    from scipy.optimize import least_squares

    soc, load_w, target_w = (np.asarray(v, float) for v in (soc, load_w, target_w))
    sizes = (2, *hidden, 1)
    n_weights = sum((a + 1) * b for a, b in zip(sizes[:-1], sizes[1:], strict=True))
    train_idx, val_idx, test_idx = split_indices(soc.size, seed)
    if train_idx.size < n_weights:
        raise ParameterError(
            "samples",
            f"{train_idx.size} training samples for {n_weights} weights; "
            "Levenberg-Marquardt needs at least as many samples as weights",
        )
    x = FeedForwardNetwork.scale_inputs(soc, load_w)
    y = 2 * (target_w - OUTPUT_RANGE_W[0]) / (OUTPUT_RANGE_W[1] - OUTPUT_RANGE_W[0]) - 1
    rng = np.random.default_rng(seed)
    theta0 = np.concatenate(
        [
            np.concatenate([rng.normal(0, 1 / math.sqrt(a), a * b), np.zeros(b)])
            for a, b in zip(sizes[:-1], sizes[1:], strict=True)
        ]
    )
    if initial is not None:
        if tuple(initial.sizes) != sizes:
            raise ParameterError("initial", f"a network of sizes {tuple(initial.sizes)} cannot start a fit of {sizes}")
        theta0 = np.concatenate(
            [
                np.concatenate([np.asarray(w).ravel(), np.asarray(b)])
                for w, b in zip(initial.weights, initial.biases, strict=True)
            ]
        )
    x_train, y_train = x[train_idx], y[train_idx]
    residual = lambda th: _forward(th, sizes, x_train) - y_train  # noqa: E731
    jacobian = lambda th: _jacobian(th, sizes, x_train)  # noqa: E731
    if n_weights > NORMAL_EQUATIONS_ABOVE:
        fit = levenberg_marquardt(residual, jacobian, theta0, max_iterations=max_iterations)
        method = "Levenberg-Marquardt on the normal equations (orchestrator.tuning.network_fit.levenberg_marquardt)"
        theta, nfev, message = fit["x"], fit["nfev"], fit["message"]
    else:
        fit = least_squares(residual, theta0, method="lm", jac=jacobian, max_nfev=max_evaluations)
        method = "Levenberg-Marquardt (scipy least_squares, method='lm')"
        theta, nfev, message = fit.x, fit.nfev, fit.message
    weights, biases = _unpack(theta, sizes)
    net = FeedForwardNetwork(sizes, tuple(weights), tuple(biases))
    predicted = net.predict(soc, load_w)
    mse = {
        name: float(np.mean((predicted[idx] - target_w[idx]) ** 2))
        for name, idx in (("train", train_idx), ("validation", val_idx), ("test", test_idx))
    }
    record = {
        "method": method,
        "seed": seed,
        "weights": n_weights,
        "hidden": list(hidden),
        "samples": {"train": int(train_idx.size), "validation": int(val_idx.size), "test": int(test_idx.size)},
        "mse_w2": mse,
        "function_evaluations": int(nfev),
        "status": message,
        "domain": {"soc": [float(soc.min()), float(soc.max())], "p_load_w": [float(load_w.min()), float(load_w.max())]},
    }
    return FeedForwardNetwork(sizes, net.weights, net.biases, record)
