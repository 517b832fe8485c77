"""Mamdani fuzzy inference with trapezoidal membership functions (thesis Sec. 3.7, 4.7.3).

AND is the minimum, implication clips the output set at the rule's firing strength, aggregation is
the maximum, and the crisp output is the centroid of the aggregated set on the output range. The
sets and the rules are data (``components/data/ems_fuzzy.toml``).

Two evaluations of the same system:

* :meth:`MamdaniSystem.evaluate`: the direct computation, the centroid taken on a 1 W output grid;
* :class:`FuzzySurface`: the same outputs tabulated once on an input grid that contains every
  membership breakpoint, then interpolated bilinearly: a few microseconds per call, which is what
  the EMS uses every step. The tests bound its difference to the direct computation.
"""

from __future__ import annotations

import bisect
import functools
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from components.parameters import ParameterError

DATA_FILE = "ems_fuzzy.toml"
OUTPUT_RESOLUTION_W = 1.0


@dataclass(frozen=True)
class Trapezoid:
    """Membership rising from a to b, 1 from b to c, falling from c to d (a <= b <= c <= d)."""

    a: float
    b: float
    c: float
    d: float

    def __post_init__(self):
        if not self.a <= self.b <= self.c <= self.d:
            raise ParameterError("membership", f"trapezoid breakpoints must not decrease: "
                                               f"{(self.a, self.b, self.c, self.d)}")

    def __call__(self, x: float) -> float:
        if x < self.a or x > self.d:
            return 0.0
        if x < self.b:
            return (x - self.a) / (self.b - self.a)
        if x <= self.c:
            return 1.0
        return (self.d - x) / (self.d - self.c) if self.d > self.c else 1.0

    def array(self, x: np.ndarray) -> np.ndarray:
        rise = np.ones_like(x) if self.b == self.a else (x - self.a) / (self.b - self.a)
        fall = np.ones_like(x) if self.d == self.c else (self.d - x) / (self.d - self.c)
        mu = np.clip(np.minimum(rise, fall), 0.0, 1.0)
        mu[(x < self.a) | (x > self.d)] = 0.0
        return mu

    @property
    def breakpoints(self) -> tuple[float, ...]:
        return (self.a, self.b, self.c, self.d)


@dataclass(frozen=True)
class FuzzyVariable:
    name: str
    low: float
    high: float
    terms: dict[str, Trapezoid]

    def clip(self, x: float) -> float:
        return self.low if x < self.low else self.high if x > self.high else x


@dataclass(frozen=True)
class MamdaniSystem:
    """Two inputs, one output, rules as (term of input 1, term of input 2, output term)."""

    input1: FuzzyVariable
    input2: FuzzyVariable
    output: FuzzyVariable
    rules: tuple[tuple[str, str, str], ...]

    def __post_init__(self):
        for k, (t1, t2, out) in enumerate(self.rules, 1):
            for term, var in ((t1, self.input1), (t2, self.input2), (out, self.output)):
                if term not in var.terms:
                    raise ParameterError("rules", f"rule {k}: '{term}' is not a term of "
                                                  f"'{var.name}' ({', '.join(var.terms)})")
        grid = np.arange(self.output.low, self.output.high + OUTPUT_RESOLUTION_W / 2,
                         OUTPUT_RESOLUTION_W)
        object.__setattr__(self, "_y", grid)
        object.__setattr__(self, "_out_terms", tuple(self.output.terms))
        object.__setattr__(self, "_out_mu", np.array([t.array(grid) for t in
                                                      self.output.terms.values()]))

    def output_strengths(self, x1: float, x2: float) -> dict[str, float]:
        """Firing strength of each output term: max over its rules of min(mu1, mu2)."""
        x1, x2 = self.input1.clip(x1), self.input2.clip(x2)
        strengths = dict.fromkeys(self.output.terms, 0.0)
        for t1, t2, out in self.rules:
            w = min(self.input1.terms[t1](x1), self.input2.terms[t2](x2))
            if w > strengths[out]:
                strengths[out] = w
        return strengths

    def centroid(self, strengths: np.ndarray, decimate: int = 1) -> np.ndarray:
        """Centroid for rows of output-term strengths (shape (n, terms)), on the 1 W output grid
        or every ``decimate``-th point of it."""
        strengths = np.atleast_2d(strengths)
        mu, y = self._out_mu[:, ::decimate], self._y[::decimate]
        agg = np.max(np.minimum(strengths[:, :, None], mu[None, :, :]), axis=1)
        area = agg.sum(axis=1)
        moment = agg @ y
        with np.errstate(invalid="ignore", divide="ignore"):
            value = np.where(area > 0, moment / np.where(area > 0, area, 1.0), self.output.low)
        return value

    def evaluate(self, x1: float, x2: float) -> float:
        """The direct Mamdani computation (no rule fires: the output range's lower end)."""
        s = self.output_strengths(x1, x2)
        return float(self.centroid(np.array([[s[t] for t in self._out_terms]]))[0])


def _trapezoids(section: dict) -> dict[str, Trapezoid]:
    return {name: Trapezoid(*map(float, points)) for name, points in section.items()
            if name != "range"}


def load_system(path: str | Path | None = None) -> MamdaniSystem:
    """The EMS fuzzy system from its data file (default: the shipped ``ems_fuzzy.toml``)."""
    if path is None:
        text = resources.files("components.data").joinpath(DATA_FILE).read_text(encoding="utf-8")
    else:
        text = Path(path).read_text(encoding="utf-8")
    raw = tomllib.loads(text)
    soc, load = raw["inputs"]["soc"], raw["inputs"]["p_load_w"]
    out = raw["output"]["p_fc_w"]
    return MamdaniSystem(
        input1=FuzzyVariable("soc", *soc["range"], _trapezoids(soc)),
        input2=FuzzyVariable("p_load_w", *load["range"], _trapezoids(load)),
        output=FuzzyVariable("p_fc_w", *out["range"], _trapezoids(out)),
        rules=tuple(tuple(rule) for rule in raw["rules"]["table"]),
    )


def _axis(var: FuzzyVariable, step: float) -> np.ndarray:
    """Grid nodes: a uniform grid plus every breakpoint; a vertical edge (crisp set) gets nodes
    just either side of it, so that interpolation does not smear the step."""
    points = set(np.arange(var.low, var.high + step / 2, step).round(9).tolist())
    for term in var.terms.values():
        points.update(p for p in term.breakpoints if var.low <= p <= var.high)
        for left, right in ((term.a, term.b), (term.c, term.d)):
            if left == right and var.low < left < var.high:
                points.update((float(np.nextafter(left, -np.inf)), float(np.nextafter(left, np.inf))))
    return np.array(sorted(points))


class FuzzySurface:
    """The system's output tabulated on a grid and interpolated bilinearly.

    Building it is cheap because the rules see the inputs only through their membership degrees:
    grid points with the same degrees (the plateaus of the sets) share one centroid, so only the
    distinct pairs (membership row of input 1, membership row of input 2) are evaluated."""

    def __init__(self, system: MamdaniSystem, step1: float = 0.01, step2: float = 5.0,
                 output_step: int = 2):
        self.system = system
        self.x1 = _axis(system.input1, step1)
        self.x2 = _axis(system.input2, step2)
        names1, names2 = list(system.input1.terms), list(system.input2.terms)
        mu1 = np.array([system.input1.terms[n].array(self.x1) for n in names1]).T
        mu2 = np.array([system.input2.terms[n].array(self.x2) for n in names2]).T
        rows1, inv1 = np.unique(mu1.round(12), axis=0, return_inverse=True)
        rows2, inv2 = np.unique(mu2.round(12), axis=0, return_inverse=True)
        out_terms = list(system.output.terms)
        strengths = np.zeros((len(rows1), len(rows2), len(out_terms)))
        for t1, t2, o in system.rules:
            k = out_terms.index(o)
            fired = np.minimum(rows1[:, names1.index(t1)][:, None], rows2[:, names2.index(t2)][None, :])
            np.maximum(strengths[:, :, k], fired, out=strengths[:, :, k])
        flat = strengths.reshape(-1, len(out_terms))
        values = np.concatenate([system.centroid(flat[k:k + 512], output_step)
                                 for k in range(0, len(flat), 512)])
        self.unique_evaluations = values.size
        self.table = values.reshape(len(rows1), len(rows2))[inv1.ravel()[:, None], inv2.ravel()[None, :]]
        self._x1 = self.x1.tolist()
        self._x2 = self.x2.tolist()
        self._rows = self.table.tolist()

    def __call__(self, x1: float, x2: float) -> float:
        xs, ys = self._x1, self._x2
        x1 = xs[0] if x1 < xs[0] else xs[-1] if x1 > xs[-1] else x1
        x2 = ys[0] if x2 < ys[0] else ys[-1] if x2 > ys[-1] else x2
        i = min(bisect.bisect_right(xs, x1) - 1, len(xs) - 2)
        j = min(bisect.bisect_right(ys, x2) - 1, len(ys) - 2)
        tx = (x1 - xs[i]) / (xs[i + 1] - xs[i])
        ty = (x2 - ys[j]) / (ys[j + 1] - ys[j])
        r0, r1 = self._rows[i], self._rows[i + 1]
        return ((1 - tx) * ((1 - ty) * r0[j] + ty * r0[j + 1])
                + tx * ((1 - ty) * r1[j] + ty * r1[j + 1]))


@functools.lru_cache(maxsize=8)
def _cached_surface(path: str | None) -> FuzzySurface:
    return FuzzySurface(load_system(path))


def default_surface(path: str | Path | None = None) -> FuzzySurface:
    """The tabulated EMS system, built once per process and data file."""
    return _cached_surface(None if path is None else str(path))
