"""A feed-forward network for the ANN EMS (thesis Sec. 4.7.4): inputs (battery SOC, filtered load
power), output the FC power, trained from the fuzzy EMS by Levenberg-Marquardt.

The network: inputs scaled to [-1, 1] by fixed ranges, tanh hidden layers, a linear output scaled
back to watts; this module holds it and evaluates it with the standard library (the EMS FMU needs no
numpy). Training (:func:`orchestrator.tuning.network_fit.train`) splits the samples 70/15/15 at random
(seeded) into training, validation and test sets, fits the weights to the training set by
Levenberg-Marquardt, and reports the mean squared error on each set. The thesis' network (80, 60, 30
hidden neurons) has some 7,000 weights; a network of two hidden layers of 10 neurons already follows
the fuzzy surface within a few watts on the operating points of the drive cycles.

Weights are data: JSON with the layer sizes, the scaling, the weights and the training record.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..parameters import ParameterError

SOC_RANGE = (0.0, 1.0)
LOAD_RANGE_W = (-12000.0, 12000.0)
OUTPUT_RANGE_W = (0.0, 9000.0)


@dataclass(frozen=True)
class FeedForwardNetwork:
    sizes: tuple[int, ...]
    """Layer sizes, inputs first: (2, h1, ..., 1)."""
    weights: tuple[tuple[tuple[float, ...], ...], ...]
    """One matrix per layer, (outputs, inputs), as rows of floats (a numpy array is taken too)."""
    biases: tuple[tuple[float, ...], ...]
    record: dict = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "weights", tuple(tuple(tuple(map(float, row)) for row in w) for w in self.weights))
        object.__setattr__(self, "biases", tuple(tuple(map(float, b)) for b in self.biases))
        if self.sizes[0] != 2 or self.sizes[-1] != 1:
            raise ParameterError("ann_weights_file", f"the EMS network maps 2 inputs to 1 output, got {self.sizes}")
        if not len(self.weights) == len(self.biases) == len(self.sizes) - 1:
            raise ParameterError(
                "ann_weights_file",
                f"{len(self.weights)} weight and {len(self.biases)} bias layers for sizes {self.sizes}",
            )
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            shape = (len(w), *{len(row) for row in w})
            if shape != (self.sizes[k + 1], self.sizes[k]) or len(b) != self.sizes[k + 1]:
                raise ParameterError(
                    "ann_weights_file",
                    f"layer {k + 1} has weights {shape} and biases ({len(b)},) for sizes {self.sizes}",
                )
            if not all(math.isfinite(x) for row in (*w, b) for x in row):
                raise ParameterError("ann_weights_file", f"layer {k + 1} has non-finite weights")

    @staticmethod
    def scale_inputs(soc, load_w):
        """The network's inputs for arrays of SOC and load (numpy, for training and tables)."""
        import numpy as np

        s = 2 * (np.asarray(soc) - SOC_RANGE[0]) / (SOC_RANGE[1] - SOC_RANGE[0]) - 1
        p = 2 * (np.asarray(load_w) - LOAD_RANGE_W[0]) / (LOAD_RANGE_W[1] - LOAD_RANGE_W[0]) - 1
        return np.stack([s, p], axis=-1)

    @staticmethod
    def unscale_output(y):
        """Watts from the network's output (a float or a numpy array)."""
        return OUTPUT_RANGE_W[0] + (y + 1) / 2 * (OUTPUT_RANGE_W[1] - OUTPUT_RANGE_W[0])

    def predict(self, soc, load_w):
        """The network over arrays of SOC and load (numpy)."""
        import numpy as np

        a = self.scale_inputs(soc, load_w)
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            a = a @ np.asarray(w).T + np.asarray(b)
            if k < len(self.weights) - 1:
                a = np.tanh(a)
        return self.unscale_output(a[..., 0])

    def __call__(self, soc: float, load_w: float) -> float:
        """One evaluation in plain Python (the EMS calls this every step)."""
        x = [
            2 * (soc - SOC_RANGE[0]) / (SOC_RANGE[1] - SOC_RANGE[0]) - 1,
            2 * (load_w - LOAD_RANGE_W[0]) / (LOAD_RANGE_W[1] - LOAD_RANGE_W[0]) - 1,
        ]
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = [sum(wi * xi for wi, xi in zip(row, x, strict=True)) + bi for row, bi in zip(w, b, strict=True)]
            if k < last:
                x = [math.tanh(v) for v in x]
        return float(self.unscale_output(x[0]))

    # -- data ---------------------------------------------------------------------------------
    def to_json(self) -> dict:
        return {
            "sizes": list(self.sizes),
            "weights": [[list(row) for row in w] for w in self.weights],
            "biases": [list(b) for b in self.biases],
            "record": self.record,
            "scaling": {"soc": SOC_RANGE, "p_load_w": LOAD_RANGE_W, "p_fc_w": OUTPUT_RANGE_W},
        }

    @classmethod
    def from_json(cls, raw: dict) -> FeedForwardNetwork:
        """A network from its file's dict: every key is read, an unknown one refused, and the input
        and output scaling must be the one this code applies (a network trained on other ranges
        would be fed wrongly scaled inputs)."""
        if not isinstance(raw, dict):
            raise ValueError("the file holds no JSON object")
        unknown = sorted(set(raw) - NETWORK_KEYS)
        if unknown:
            raise ValueError(f"unknown key '{unknown[0]}'; a network file has {', '.join(sorted(NETWORK_KEYS))}")
        scaling = raw.get("scaling")
        expected = {"soc": list(SOC_RANGE), "p_load_w": list(LOAD_RANGE_W), "p_fc_w": list(OUTPUT_RANGE_W)}
        if scaling is not None and {k: list(v) for k, v in dict(scaling).items()} != expected:
            raise ValueError(f"its scaling {scaling} is not this EMS's {expected}")
        return cls(
            tuple(raw["sizes"]),
            tuple(raw["weights"]),
            tuple(raw["biases"]),
            raw.get("record", {}),
        )

    def save(self, path: Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), indent=1))


NETWORK_KEYS = {"sizes", "weights", "biases", "record", "scaling"}
"""What a network file holds (:meth:`FeedForwardNetwork.to_json`)."""


def load_network(path: str | Path) -> FeedForwardNetwork:
    path = Path(path)
    if not path.is_file():
        raise ParameterError(
            "ann_weights_file", f"no network weights at {path}; train them with python -m orchestrator train-ann"
        )
    try:
        return FeedForwardNetwork.from_json(json.loads(path.read_text()))
    except (ValueError, KeyError, TypeError) as exc:
        raise ParameterError("ann_weights_file", f"{path} is not a network file ({exc})") from None


STRATEGY = "ann"
"""The feed-forward network trained from ``flc``, on the same inputs."""
SHIPPED_WEIGHTS_FILE = "ann_ems.json"


def make(params, surface=None, network=None):
    """The network strategy over ``network`` (None: the shipped weights)."""
    from ..parameters import data_files

    chosen = network if network is not None else load_network(data_files().joinpath(SHIPPED_WEIGHTS_FILE))

    def decide(state, soc_bat: float) -> float:
        return chosen(soc_bat, state.p_load_filtered_w)

    decide.network = chosen
    return decide
