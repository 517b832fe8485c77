"""Wavelet neural networks: the feed-forward WNN (thesis eq. 3.8-3.9) and the recurrent RWNN
(eq. 3.12-3.15), with the three mother wavelets of eq. 3.25-3.27.

Feed-forward:  y = sum_n w_n * psi((x - b_n)/a_n)

Recurrent, one sample per call of :meth:`RecurrentWaveletNetwork.sample`:

    u(k)   = x(k) + r * y(k-1)                       (output feedback, one-sample delay; eq. 3.15
                                                      with D_i = 0, D_o = 1)
    u_n(k) = u(k) + phi_n * psi_n(k-1)               (self-feedback of each wavelon; eq. 3.13)
    psi_n(k) = psi((u_n(k) - b_n)/a_n)               (eq. 3.12)
    y(k)   = sum_n w_n * psi_n(k)                    (eq. 3.14)

The mother wavelets are bounded (|psi| <= 1), so the recurrence is bounded for any weights.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from ..parameters import ParameterError, require_finite

DEFAULT_MORLET_FREQUENCY = 1.75
"""Frequency w of the Morlet wavelet cos(w*x)*exp(-x^2/2); 1.75 is the value used in the wavelet
network literature (Zhang and Benveniste, 1992) for an admissible, low-oscillation wavelet."""


def mexican_hat(x: float) -> float:
    """Eq. 3.25: (1 - x^2) * exp(-x^2/2)."""
    x2 = x * x
    return (1.0 - x2) * math.exp(-0.5 * x2)


def mexican_hat_derivative(x: float) -> float:
    """Eq. 3.26, the first-derivative wavelet: -x * exp(-x^2/2)."""
    return -x * math.exp(-0.5 * x * x)


def make_morlet(frequency: float = DEFAULT_MORLET_FREQUENCY) -> Callable[[float], float]:
    """Eq. 3.27: cos(w*x) * exp(-x^2/2)."""

    def morlet(x: float) -> float:
        return math.cos(frequency * x) * math.exp(-0.5 * x * x)

    return morlet


MOTHER_WAVELETS = ("mexican_hat", "mexican_hat_derivative", "morlet")


def mother_wavelet(name: str, morlet_frequency: float = DEFAULT_MORLET_FREQUENCY):
    if name == "mexican_hat":
        return mexican_hat
    if name == "mexican_hat_derivative":
        return mexican_hat_derivative
    if name == "morlet":
        return make_morlet(morlet_frequency)
    raise ParameterError("mother_wavelet", f"unknown mother wavelet '{name}'; valid: {', '.join(MOTHER_WAVELETS)}")


def _check(prefix: str, a: Sequence[float], b: Sequence[float], w: Sequence[float]) -> None:
    if not (len(a) == len(b) == len(w)) or len(a) == 0:
        raise ParameterError(
            f"{prefix}_a",
            f"dilations, translations and weights must have the same non-zero length, got {len(a)}, {len(b)}, {len(w)}",
        )
    for name, values in (("a", a), ("b", b), ("w", w)):
        for k, value in enumerate(values, 1):
            require_finite(f"{prefix}_{name}_{k}", value)
    for k, value in enumerate(a, 1):
        if value == 0:
            raise ParameterError(f"{prefix}_a_{k}", "a dilation must not be zero")


@dataclass(frozen=True)
class WaveletNetwork:
    """Feed-forward (radial-basis) wavelet network with one input."""

    dilations: tuple[float, ...]
    translations: tuple[float, ...]
    weights: tuple[float, ...]
    wavelet: str = "mexican_hat"
    morlet_frequency: float = DEFAULT_MORLET_FREQUENCY
    _psi: Callable[[float], float] = field(init=False, repr=False, compare=False)
    _terms: tuple[tuple[float, float, float], ...] = field(init=False, repr=False, compare=False)
    """(weight, translation, 1/dilation) of each wavelon."""

    def __post_init__(self):
        _check("wnn", self.dilations, self.translations, self.weights)
        object.__setattr__(self, "_psi", mother_wavelet(self.wavelet, self.morlet_frequency))
        object.__setattr__(
            self, "_terms", tuple(zip(self.weights, self.translations, [1.0 / a for a in self.dilations], strict=True))
        )

    def __call__(self, x: float) -> float:
        psi = self._psi
        return sum(w * psi((x - b) * inv_a) for w, b, inv_a in self._terms)


@dataclass(frozen=True)
class RecurrentWaveletNetwork:
    """Recurrent wavelet network: wavelon self-feedback ``phi`` and output feedback ``r``."""

    dilations: tuple[float, ...]
    translations: tuple[float, ...]
    weights: tuple[float, ...]
    self_feedback: tuple[float, ...]
    output_feedback: float
    wavelet: str = "mexican_hat"
    morlet_frequency: float = DEFAULT_MORLET_FREQUENCY
    _psi: Callable[[float], float] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        _check("rwnn", self.dilations, self.translations, self.weights)
        if len(self.self_feedback) != len(self.dilations):
            raise ParameterError("rwnn_phi_1", "one self-feedback weight per wavelon is needed")
        for k, value in enumerate(self.self_feedback, 1):
            require_finite(f"rwnn_phi_{k}", value)
        require_finite("rwnn_r", self.output_feedback)
        object.__setattr__(self, "_psi", mother_wavelet(self.wavelet, self.morlet_frequency))

    def rest_state(self, samples: int = 500) -> tuple[list[float], float]:
        """(wavelon outputs, network output) the recurrence settles to with a zero input."""
        memory, y = [0.0] * len(self.dilations), 0.0
        for _ in range(samples):
            y = self.sample(0.0, memory, y)
        return memory, y

    def sample(self, x: float, wavelon_memory: list[float], previous_output: float) -> float:
        """One recurrent sample; updates ``wavelon_memory`` in place and returns y(k)."""
        psi = self._psi
        u = x + self.output_feedback * previous_output
        y = 0.0
        for n, (a, b, w, phi) in enumerate(
            zip(self.dilations, self.translations, self.weights, self.self_feedback, strict=True)
        ):
            value = psi((u + phi * wavelon_memory[n] - b) / a)
            wavelon_memory[n] = value
            y += w * value
        return y
