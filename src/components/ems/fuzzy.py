"""Mamdani fuzzy inference with trapezoidal membership functions (thesis Sec. 3.7, 4.7.3).

AND is the minimum, implication clips the output set at the rule's firing strength, aggregation is
the maximum, and the crisp output is the centroid of the aggregated set on the output range. The
sets and the rules are data (``components/data/ems_fuzzy.toml``).

Two evaluations of the same system:

* :meth:`MamdaniSystem.evaluate`: the direct computation, the centroid taken on a 1 W output grid;
* :class:`FuzzySurface`: the same outputs tabulated once on an input grid that contains every
  membership breakpoint, then interpolated bilinearly: a few microseconds per call, which is what
  the EMS uses every step. The tests bound its difference to the direct computation.

Tabulating and the direct computation use numpy; reading a tabulated surface (the ``.surface.npz``
beside a rules file, which the FMU build writes for the shipped ones) and evaluating it take the
standard library alone, so the EMS FMU runs without numpy.
"""

from __future__ import annotations

import ast
import bisect
import functools
import hashlib
import io
import math
import struct
import sys
import tomllib
import zipfile
from array import array
from dataclasses import dataclass
from pathlib import Path

from ..parameters import ParameterError, data_files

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
            raise ParameterError(
                "membership", f"trapezoid breakpoints must not decrease: {(self.a, self.b, self.c, self.d)}"
            )

    def __call__(self, x: float) -> float:
        if x < self.a or x > self.d:
            return 0.0
        if x < self.b:
            return (x - self.a) / (self.b - self.a)
        if x <= self.c:
            return 1.0
        return (self.d - x) / (self.d - self.c) if self.d > self.c else 1.0

    def array(self, x):
        """The membership of a numpy array of values."""
        import numpy as np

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

    def __post_init__(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ParameterError(
                "membership", f"'{self.name}': range [{self.low}, {self.high}] is not a finite interval"
            )
        if not self.terms:
            raise ParameterError("membership", f"'{self.name}' has no sets")
        for term, set_ in self.terms.items():
            if set_.a < self.low or set_.d > self.high:
                raise ParameterError(
                    "membership",
                    f"'{self.name}': set {term} {set_.breakpoints} reaches beyond the range [{self.low}, {self.high}]",
                )

    def check_covered(self) -> None:
        """Every value of an input's range in some set (else no rule fires there and the controller
        has no output)."""
        width = self.high - self.low
        points = {self.low + width * k / 2000 for k in range(2000)} | {self.high}
        points.update(p for s in self.terms.values() for p in s.breakpoints)
        gap = [x for x in sorted(points) if not any(s(x) > 0 for s in self.terms.values())]
        if gap:
            raise ParameterError("membership", f"'{self.name}': no set covers {gap[0]:g} to {gap[-1]:g} of its range")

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
        if not self.rules:
            raise ParameterError("rules", "the rule table is empty: the controller would give no output")
        self.input1.check_covered()
        self.input2.check_covered()
        for k, (t1, t2, out) in enumerate(self.rules, 1):
            for term, var in ((t1, self.input1), (t2, self.input2), (out, self.output)):
                if term not in var.terms:
                    raise ParameterError(
                        "rules", f"rule {k}: '{term}' is not a term of '{var.name}' ({', '.join(var.terms)})"
                    )
        object.__setattr__(self, "_out_terms", tuple(self.output.terms))

    @functools.cached_property
    def _output_grid(self):
        """(the 1 W output grid, each output term's membership on it), numpy arrays."""
        import numpy as np

        grid = np.arange(self.output.low, self.output.high + OUTPUT_RESOLUTION_W / 2, OUTPUT_RESOLUTION_W)
        return grid, np.array([t.array(grid) for t in self.output.terms.values()])

    def output_strengths(self, x1: float, x2: float) -> dict[str, float]:
        """Firing strength of each output term: max over its rules of min(mu1, mu2)."""
        x1, x2 = self.input1.clip(x1), self.input2.clip(x2)
        strengths = dict.fromkeys(self.output.terms, 0.0)
        for t1, t2, out in self.rules:
            w = min(self.input1.terms[t1](x1), self.input2.terms[t2](x2))
            if w > strengths[out]:
                strengths[out] = w
        return strengths

    def centroid(self, strengths, decimate: int = 1):
        """Centroid for rows of output-term strengths (shape (n, terms)), on the 1 W output grid
        or every ``decimate``-th point of it (numpy arrays)."""
        import numpy as np

        strengths = np.atleast_2d(strengths)
        grid, out_mu = self._output_grid
        mu, y = out_mu[:, ::decimate], grid[::decimate]
        agg = np.max(np.minimum(strengths[:, :, None], mu[None, :, :]), axis=1)
        area = agg.sum(axis=1)
        moment = agg @ y
        with np.errstate(invalid="ignore", divide="ignore"):
            value = np.where(area > 0, moment / np.where(area > 0, area, 1.0), self.output.low)
        return value

    def evaluate(self, x1: float, x2: float) -> float:
        """The direct Mamdani computation (no rule fires: the output range's lower end)."""
        s = self.output_strengths(x1, x2)
        return float(self.centroid([[s[t] for t in self._out_terms]])[0])


GRID_SOC, GRID_LOAD_W, GRID_OUTPUT_W = 0.01, 5.0, 2
"""The surface's grid: SOC step (1), load step (W), centroid output step (W)."""
SURFACE_FORMAT = 1


def _trapezoids(section: dict) -> dict[str, Trapezoid]:
    return {name: Trapezoid(*map(float, points)) for name, points in section.items() if name != "range"}


def _system_text(path: str | Path | None) -> str:
    if path is None:
        return data_files().joinpath(DATA_FILE).read_text(encoding="utf-8")
    try:
        return Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError(
            "fuzzy_rules_file",
            f"cannot read the fuzzy system {path} "
            f"({exc.strerror or exc}); give '' (the shipped design), "
            "'calibrated' or an existing rules file",
        ) from None


def load_system(path: str | Path | None = None, text: str | None = None) -> MamdaniSystem:
    """The EMS fuzzy system from its data file (default: the shipped ``ems_fuzzy.toml``)."""
    where = path if path is not None else "the fuzzy system"
    try:
        raw = tomllib.loads(text if text is not None else _system_text(path))
        soc, load = raw["inputs"]["soc"], raw["inputs"]["p_load_w"]
        out = raw["output"]["p_fc_w"]
        return MamdaniSystem(
            input1=FuzzyVariable("soc", *soc["range"], _trapezoids(soc)),
            input2=FuzzyVariable("p_load_w", *load["range"], _trapezoids(load)),
            output=FuzzyVariable("p_fc_w", *out["range"], _trapezoids(out)),
            rules=tuple(tuple(rule) for rule in raw["rules"]["table"]),
        )
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError("fuzzy_rules_file", f"{where} is not TOML ({exc})") from None
    except KeyError as exc:
        raise ParameterError(
            "fuzzy_rules_file",
            f"{where} lacks {exc}: it needs [inputs.soc], [inputs.p_load_w], [output.p_fc_w] and [rules]",
        ) from None
    except ParameterError as exc:  # a set or the rule table the controller cannot be built from
        if exc.name == "fuzzy_rules_file":
            raise
        raise ParameterError("fuzzy_rules_file", f"{where}: {exc.reason}") from None
    except (TypeError, ValueError) as exc:
        raise ParameterError("fuzzy_rules_file", f"{where}: a set or range is malformed ({exc})") from None


def _axis(var: FuzzyVariable, step: float):
    """Grid nodes: a uniform grid plus every breakpoint; a vertical edge (crisp set) gets nodes
    just either side of it, so that interpolation does not smear the step."""
    import numpy as np

    points = set(np.arange(var.low, var.high + step / 2, step).round(9).tolist())
    for term in var.terms.values():
        points.update(p for p in term.breakpoints if var.low <= p <= var.high)
        for left, right in ((term.a, term.b), (term.c, term.d)):
            if left == right and var.low < left < var.high:
                points.update((math.nextafter(left, -math.inf), math.nextafter(left, math.inf)))
    return np.array(sorted(points))


class FuzzySurface:
    """The system's output tabulated on a grid and interpolated bilinearly.

    Building it is cheap because the rules see the inputs only through their membership degrees:
    grid points with the same degrees (the plateaus of the sets) share one centroid, so only the
    distinct pairs (membership row of input 1, membership row of input 2) are evaluated."""

    def __init__(
        self,
        system: MamdaniSystem,
        step1: float = GRID_SOC,
        step2: float = GRID_LOAD_W,
        output_step: int = GRID_OUTPUT_W,
        table: tuple[list[float], list[float], list[list[float]]] | None = None,
    ):
        self.system = system
        if table is not None:  # a surface tabulated before (see surface_cache_file)
            self.x1, self.x2, self.table = table
            self.unique_evaluations = 0
            self._lists()
            return
        import numpy as np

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
        values = np.concatenate([system.centroid(flat[k : k + 512], output_step) for k in range(0, len(flat), 512)])
        self.unique_evaluations = values.size
        self.table = values.reshape(len(rows1), len(rows2))[inv1.ravel()[:, None], inv2.ravel()[None, :]]
        self._lists()

    def _lists(self) -> None:
        self._x1 = [float(x) for x in self.x1]
        self._x2 = [float(x) for x in self.x2]
        self._rows = [[float(v) for v in row] for row in self.table]

    def __call__(self, x1: float, x2: float) -> float:
        xs, ys = self._x1, self._x2
        x1 = xs[0] if x1 < xs[0] else xs[-1] if x1 > xs[-1] else x1
        x2 = ys[0] if x2 < ys[0] else ys[-1] if x2 > ys[-1] else x2
        i = min(bisect.bisect_right(xs, x1) - 1, len(xs) - 2)
        j = min(bisect.bisect_right(ys, x2) - 1, len(ys) - 2)
        tx = (x1 - xs[i]) / (xs[i + 1] - xs[i])
        ty = (x2 - ys[j]) / (ys[j + 1] - ys[j])
        r0, r1 = self._rows[i], self._rows[i + 1]
        return (1 - tx) * ((1 - ty) * r0[j] + ty * r0[j + 1]) + tx * ((1 - ty) * r1[j] + ty * r1[j + 1])


def surface_key(text: str) -> str:
    """What a tabulated surface depends on: the sets and rules (the data file's text), the grid and
    this format's version."""
    grid = f"{SURFACE_FORMAT}|{GRID_SOC}|{GRID_LOAD_W}|{GRID_OUTPUT_W}|"
    return hashlib.sha256((grid + text).encode("utf-8")).hexdigest()


def surface_cache_file(rules_path: str | Path) -> Path:
    """Where the tabulated surface of a rules file is kept: beside it (the FMU build writes the one
    of the shipped rules into the FMU, so an EMS instance does not tabulate it again)."""
    path = Path(rules_path)
    return path.with_name(path.stem + ".surface.npz")


def write_surface_cache(rules_path: str | Path) -> Path:
    import numpy as np

    text = Path(rules_path).read_text(encoding="utf-8")
    surface = FuzzySurface(load_system(rules_path, text=text))
    target = surface_cache_file(rules_path)
    # an .npz written with fixed member dates, so that the same rules give the same bytes
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for name, values in (
            ("key", np.array(surface_key(text))),
            ("x1", surface.x1),
            ("x2", surface.x2),
            ("table", surface.table),
        ):
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.asarray(values), allow_pickle=False)
            z.writestr(
                zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0)),
                buffer.getvalue(),
                compress_type=zipfile.ZIP_DEFLATED,
            )
    return target


def _read_npy(data: bytes):
    """The value of one ``.npy`` member (numpy's format: magic, version, a header dict, raw data)
    for what a surface cache holds: a float64 array of one or two dimensions, as a list or a list
    of rows, or a text (a 0-d unicode array) as a string."""
    if data[:6] != b"\x93NUMPY":
        raise ValueError("not a .npy member")
    if data[6] == 1:
        (size,), start = struct.unpack("<H", data[8:10]), 10
    else:
        (size,), start = struct.unpack("<I", data[8:12]), 12
    header = ast.literal_eval(data[start : start + size].decode("latin1"))
    body, descr, shape = data[start + size :], header["descr"], tuple(header["shape"])
    if header["fortran_order"]:
        raise ValueError("a Fortran-ordered array")
    if descr[1:2] == "U" and shape == ():
        return body.decode("utf-32-le" if descr[0] in "<|" else "utf-32-be").rstrip("\0")
    if descr not in ("<f8", ">f8") or len(shape) not in (1, 2):
        raise ValueError(f"an array of {descr} {shape}")
    values = array("d")
    values.frombytes(body[: 8 * math.prod(shape)])
    if (descr[0] == "<") != (sys.byteorder == "little"):
        values.byteswap()
    flat = values.tolist()
    if len(flat) != math.prod(shape):
        raise ValueError("a truncated array")
    if len(shape) == 1:
        return flat
    return [flat[k : k + shape[1]] for k in range(0, len(flat), shape[1])]


def read_npz(path: str | Path) -> dict:
    """The members of a surface cache (:func:`write_surface_cache`), read with the standard library."""
    with zipfile.ZipFile(path) as z:
        return {name.removesuffix(".npy"): _read_npy(z.read(name)) for name in z.namelist()}


@functools.lru_cache(maxsize=8)
def _cached_surface(path: str | None) -> FuzzySurface:
    text = _system_text(path)
    system = load_system(path, text=text)
    if path is not None:
        cache = surface_cache_file(path)
        if cache.is_file():
            try:
                data = read_npz(cache)
                if data["key"] == surface_key(text):
                    return FuzzySurface(system, table=(data["x1"], data["x2"], data["table"]))
            except (OSError, KeyError, ValueError, zipfile.BadZipFile, struct.error, SyntaxError):
                pass  # a damaged cache is rebuilt below
    return FuzzySurface(system)


def default_surface(path: str | Path | None = None) -> FuzzySurface:
    """The tabulated EMS system, built once per process and data file."""
    return _cached_surface(None if path is None else str(path))


STRATEGY = "flc"
"""The Mamdani fuzzy controller of Table IV-13 on (battery SOC, filtered load power)."""


def make(params, surface=None, network=None):
    """The fuzzy strategy over ``surface`` (None: the shipped design's)."""
    chosen = surface if surface is not None else default_surface()

    def decide(state, soc_bat: float) -> float:
        return chosen(soc_bat, state.p_load_filtered_w)

    decide.surface = chosen
    return decide
