"""Drive cycles: the speed trace type, its readers and its statistics (thesis Table IV-1).

A :class:`DriveCycle` is a speed trace sampled at increasing times, with a key-on flag per sample
(a key-off soak is standing time that does not count as idle). Readers:

* CSV with a time column ``time_s`` and one speed column whose name carries the unit:
  ``speed_mps``, ``speed_kmh`` or ``speed_mph``;
* ADVISOR ``.mat`` cycle files (variable ``cyc_mph``: time in s, speed in mph);
* US EPA dynamometer schedule ``.txt`` files (header lines, then seconds and mph per line).

Named cycles: ``udds`` (shipped in ``cycles/udds.csv``), ``ftp`` (built from UDDS the ADVISOR way)
and ``occ`` (ADVISOR's ``CYC_OCC.mat``, which the project cannot ship: it is looked up on a search
path, see :func:`cycle_search_path`).

Statistics follow ADVISOR: distance = sum of speed x sample interval, average speed = mean of all
samples, accelerations from successive samples, idle time = zero-speed key-on sample time, stops =
returns to zero speed.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path

MPH_MPS = 0.44704
KMH_MPS = 1 / 3.6
FT_M = 0.3048
MILE_M = 1609.344
SPEED_UNITS = {"speed_mps": 1.0, "speed_kmh": KMH_MPS, "speed_mph": MPH_MPS}
KNOWN_CYCLES = ("udds", "ftp", "occ", "wltc3b", "us06", "hwfet")
THESIS_CYCLES = KNOWN_CYCLES[:3]
"""The thesis's three cycles (its Table IV-1), the studies' default."""
"""The thesis's three cycles and the ones users of vehicle tools expect beside them (cycles/README.md)."""
CYCLE_PATH_ENV = "FCHEV_CYCLE_PATH"
"""Environment variable: folders (os.pathsep-separated) searched for cycle files such as
ADVISOR's ``CYC_OCC.mat``."""

# ADVISOR's FTP-75 composite: UDDS 0-1369 s, zero speed 1370-1972 s (3 s idle, then a 600 s key-off
# soak from 1373 s to 1973 s inclusive), then UDDS seconds 1-505 at 1973-2477 s.
FTP_SOAK_START_S = 1373.0
FTP_SOAK_END_S = 1973.0
FTP_HOT_START_S = 1973.0
FTP_REPEATED_UDDS_S = 505


class CycleError(ValueError):
    """A drive cycle that cannot be read or is not physical; the message names the source."""


@dataclass(frozen=True)
class CycleStatistics:
    duration_s: float
    distance_mi: float
    max_speed_mph: float
    average_speed_mph: float
    max_accel_ftps2: float
    max_decel_ftps2: float
    idle_time_s: float
    stops: int

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


def _floats(where: str, name: str, values) -> tuple[float, ...]:
    """A trace column as a tuple of floats (from any sequence of numbers, a numpy array included)."""
    try:
        return tuple(float(x) for x in values)
    except (TypeError, ValueError):
        raise CycleError(f"{where}: {name} must be a 1-D sequence of numbers") from None


@dataclass(frozen=True)
class DriveCycle:
    """A trace as tuples of floats: the FMUs read and step through cycles with the standard library
    alone (analysis code takes ``numpy.asarray`` of a column where it computes on whole traces)."""

    name: str
    time_s: tuple[float, ...]
    speed_mps: tuple[float, ...]
    key_on: tuple[bool, ...] | None = None
    """Engine on per sample (default: always)."""
    source: str = ""
    load_w: tuple[float, ...] | None = None
    """A load trace instead of a drive: the power drawn from the bus on each interval (W, one value
    per sample, the last unused; not scaled by the vehicle), for disturbance tests. None: the load
    follows from the speed trace and the vehicle."""

    def __post_init__(self):
        where = f"cycle '{self.name}'" + (f" ({self.source})" if self.source else "")
        t = _floats(where, "time", self.time_s)
        v = _floats(where, "speed", self.speed_mps)
        key = (True,) * len(t) if self.key_on is None else tuple(bool(k) for k in self.key_on)
        _validate_trace(where, t, v)
        if len(key) != len(t):
            raise CycleError(f"cycle '{self.name}': key_on has {len(key)} samples, time {len(t)}")
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "speed_mps", v)
        object.__setattr__(self, "key_on", key)
        if self.load_w is not None:
            load = _floats(where, "the load trace", self.load_w)
            if len(load) != len(t) or not all(math.isfinite(p) for p in load):
                raise CycleError(f"cycle '{self.name}': the load trace needs one finite power per sample")
            object.__setattr__(self, "load_w", load)

    @property
    def duration_s(self) -> float:
        return self.time_s[-1] - self.time_s[0]

    def sample_intervals_s(self) -> tuple[float, ...]:
        """Time each sample stands for: the interval to the next sample (the last repeats the one
        before), 1 s everywhere for a 1 Hz trace."""
        t = self.time_s
        dt = tuple(t[k + 1] - t[k] for k in range(len(t) - 1))
        return (*dt, dt[-1])

    def statistics(self) -> CycleStatistics:
        t, v = self.time_s, self.speed_mps
        dt = self.sample_intervals_s()
        accel_ftps2 = [(v[k + 1] - v[k]) / (t[k + 1] - t[k]) / FT_M for k in range(len(t) - 1)]
        stopped = [x == 0 for x in v]
        return CycleStatistics(
            duration_s=self.duration_s,
            distance_mi=math.fsum(x * d for x, d in zip(v, dt, strict=True)) / MILE_M,
            max_speed_mph=max(v) / MPH_MPS,
            average_speed_mph=math.fsum(x / MPH_MPS for x in v) / len(v),
            max_accel_ftps2=max(accel_ftps2),
            max_decel_ftps2=min(accel_ftps2),
            idle_time_s=math.fsum(d for d, s, k in zip(dt, stopped, self.key_on, strict=True) if s and k),
            stops=sum(1 for k in range(1, len(v)) if stopped[k] and not stopped[k - 1]),
        )


MAX_PLAUSIBLE_SPEED_MPS = 70.0
"""252 km/h: above any road drive cycle (the fastest shipped, WLTC class 3b, reaches 131 km/h) and
the top speed of any car of this class; a trace beyond it is in other units or corrupt."""
MAX_PLAUSIBLE_ACCELERATION_MPS2 = 10.0
"""About 1 g, the most road tyres transmit (US06, the most aggressive shipped cycle, peaks at
3.8 m/s²); a trace beyond it is corrupt or sampled in other units."""


def _first(flags) -> int | None:
    """The index of the first true flag, None if there is none."""
    return next((k for k, flag in enumerate(flags) if flag), None)


def _validate_trace(where: str, t: tuple[float, ...], v: tuple[float, ...]) -> None:
    if len(t) != len(v):
        raise CycleError(f"{where}: time and speed must be 1-D of equal length")
    if len(t) < 2:
        raise CycleError(f"{where}: needs at least two samples, got {len(t)}")
    k = _first(not math.isfinite(x) for x in t)
    if k is not None:
        raise CycleError(f"{where}: time is not finite at sample {k}")
    if t[0] != 0.0:
        raise CycleError(
            f"{where}: the trace starts at t = {t[0]:g} s; a drive cycle must start at t = 0 s (shift its time column)"
        )
    dt = [t[j + 1] - t[j] for j in range(len(t) - 1)]
    k = _first(d == 0 for d in dt)
    if k is not None:
        raise CycleError(f"{where}: time {t[k + 1]:g} s is duplicated (sample {k + 1})")
    k = _first(d < 0 for d in dt)
    if k is not None:
        raise CycleError(f"{where}: time is not increasing at sample {k + 1} ({t[k]:g} s then {t[k + 1]:g} s)")
    k = _first(not math.isfinite(x) or x < 0 for x in v)
    if k is not None:
        raise CycleError(f"{where}: speed {v[k]!r} at t = {t[k]:g} s (sample {k}) is not a finite, non-negative number")
    k = _first(x > MAX_PLAUSIBLE_SPEED_MPS for x in v)
    if k is not None:
        raise CycleError(
            f"{where}: speed {v[k]:g} m/s ({3.6 * v[k]:g} km/h) at t = {t[k]:g} s (sample {k}) is "
            f"beyond a plausible {MAX_PLAUSIBLE_SPEED_MPS:g} m/s: is the speed column in the unit "
            "its name says?"
        )
    accel = [(v[j + 1] - v[j]) / dt[j] for j in range(len(dt))]
    k = _first(abs(a) > MAX_PLAUSIBLE_ACCELERATION_MPS2 for a in accel)
    if k is not None:
        raise CycleError(
            f"{where}: acceleration {accel[k]:.4g} m/s² from t = {t[k]:g} s to {t[k + 1]:g} s "
            f"(samples {k}-{k + 1}) is beyond a plausible ±{MAX_PLAUSIBLE_ACCELERATION_MPS2:g} m/s²"
        )


# -- readers -------------------------------------------------------------------------------------


def read_csv_cycle(path: str | Path, name: str | None = None) -> DriveCycle:
    """CSV with ``time_s`` and one of ``speed_mps``, ``speed_kmh``, ``speed_mph``; or, for a load
    trace, ``time_s`` and ``p_load_w`` (the power drawn from the bus from each sample to the next)."""
    path = Path(path)
    name = name or path.stem
    with path.open(newline="", encoding="utf-8") as handle:
        reader = csv.reader(row for row in handle if not row.lstrip().startswith("#"))
        try:
            header = [h.strip() for h in next(reader)]
            rows = [r for r in reader if any(cell.strip() for cell in r)]
        except StopIteration:
            raise CycleError(f"{path}: the file is empty") from None
        except csv.Error as exc:  # a field beyond the csv module's limit, a NUL byte
            raise CycleError(f"{path}: line {reader.line_num}: {exc}") from None
        except UnicodeDecodeError as exc:
            raise CycleError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    if "time_s" not in header:
        raise CycleError(
            f"{path}: no 'time_s' column (columns: {', '.join(header)}); a cycle CSV "
            f"needs 'time_s' and one of {', '.join(SPEED_UNITS)}"
        )
    if "p_load_w" in header and not any(h in SPEED_UNITS for h in header):
        it, ip = header.index("time_s"), header.index("p_load_w")
        try:
            t = [float(r[it]) for r in rows]
            p = [float(r[ip]) for r in rows]
        except (ValueError, IndexError) as exc:
            raise CycleError(f"{path}: unreadable number ({exc})") from None
        return DriveCycle(name, t, [0.0] * len(t), source=str(path), load_w=p)
    speed_columns = [h for h in header if h in SPEED_UNITS]
    if len(speed_columns) != 1:
        unknown = [h for h in header if h.startswith("speed")]
        what = (
            f"unknown speed unit in {', '.join(unknown)}"
            if unknown and not speed_columns
            else f"found {speed_columns or 'none'}"
        )
        raise CycleError(f"{path}: needs exactly one speed column of {', '.join(SPEED_UNITS)} ({what})")
    it, iv = header.index("time_s"), header.index(speed_columns[0])
    try:
        unit = SPEED_UNITS[speed_columns[0]]
        t = [float(r[it]) for r in rows]
        v = [float(r[iv]) * unit for r in rows]
    except (ValueError, IndexError) as exc:
        raise CycleError(f"{path}: unreadable number ({exc})") from None
    return DriveCycle(name, t, v, source=str(path))


def read_advisor_mat(path: str | Path, name: str | None = None) -> DriveCycle:
    """ADVISOR cycle file: variable ``cyc_mph`` with columns time (s) and speed (mph). Reading it
    needs scipy (an FMU reads the shipped cycles, which are CSV, with the standard library)."""
    import numpy as np
    from scipy.io import loadmat

    path = Path(path)
    try:
        data = loadmat(str(path))
    except Exception as exc:
        raise CycleError(f"{path}: not a readable MATLAB file ({exc})") from None
    if "cyc_mph" not in data:
        names = [k for k in data if not k.startswith("__")]
        raise CycleError(f"{path}: no variable 'cyc_mph' (variables: {', '.join(names)})")
    raw = np.asarray(data["cyc_mph"])
    if raw.dtype.kind not in "iuf":
        kind = {"c": "complex", "U": "text", "S": "text", "O": "a cell or struct"}.get(raw.dtype.kind, str(raw.dtype))
        raise CycleError(f"{path}: 'cyc_mph' is {kind}; it must be a real numeric matrix (time s, speed mph)")
    table = raw.astype(float)
    if table.ndim == 2 and table.shape[0] == 2 and table.shape[1] > 2:
        raise CycleError(
            f"{path}: 'cyc_mph' is 2 x {table.shape[1]}: its rows look like time and speed; an ADVISOR "
            "cycle holds them as two columns (transpose it)"
        )
    if table.ndim != 2 or table.shape[1] < 2:
        raise CycleError(f"{path}: 'cyc_mph' must have two columns (time s, speed mph)")
    return DriveCycle(
        name or path.stem.removeprefix("CYC_").lower(), table[:, 0], table[:, 1] * MPH_MPS, source=str(path)
    )


def read_epa_txt(path: str | Path, name: str | None = None) -> DriveCycle:
    """EPA dynamometer schedule: header lines, then 'seconds<TAB>mph' per line."""
    path = Path(path)
    times: list[float] = []
    speeds: list[float] = []
    for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        fields = line.split()
        if not fields:
            continue
        try:
            t, v = float(fields[0]), float(fields[1])
        except (ValueError, IndexError):
            if times:
                raise CycleError(f"{path}: line {number} is not 'seconds mph': {line!r}") from None
            continue  # header line
        times.append(t)
        speeds.append(v)
    if not times:
        raise CycleError(f"{path}: no 'seconds mph' lines found")
    return DriveCycle(name or path.stem.lower(), times, [v * MPH_MPS for v in speeds], source=str(path))


READERS = {".csv": read_csv_cycle, ".mat": read_advisor_mat, ".txt": read_epa_txt}


def read_cycle_file(path: str | Path, name: str | None = None) -> DriveCycle:
    path = Path(path)
    if not path.is_file():
        raise CycleError(f"cycle file {path} does not exist")
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise CycleError(f"{path}: unknown cycle file type '{path.suffix}'; known: {', '.join(READERS)}")
    return reader(path, name)


# -- named cycles --------------------------------------------------------------------------------


def ftp_from_udds(udds: DriveCycle) -> DriveCycle:
    """ADVISOR's FTP-75 composite built from a 1 Hz UDDS (0-1369 s)."""
    if len(udds.time_s) != 1370 or any(abs(t - k) > 1e-8 + 1e-5 * k for k, t in enumerate(udds.time_s)):
        raise CycleError("FTP is built from the 1 Hz UDDS of 1370 samples (0-1369 s)")
    time_s = [float(k) for k in range(2478)]
    speed = [*udds.speed_mps, *[0.0] * 603, *udds.speed_mps[1 : FTP_REPEATED_UDDS_S + 1]]
    key_on = [not FTP_SOAK_START_S <= t <= FTP_SOAK_END_S for t in time_s]
    return DriveCycle("ftp", time_s, speed, key_on, source=f"built from {udds.source}")


def cycle_search_path(extra: list[str | Path] | None = None) -> list[Path]:
    """Folders searched for named cycle files: ``extra``, then ``$FCHEV_CYCLE_PATH``, then the
    package's ``cycles/`` (installed as ``components/cycles``, in a checkout the repository's)."""
    folders = [Path(p) for p in (extra or [])]
    folders += [Path(p) for p in os.environ.get(CYCLE_PATH_ENV, "").split(os.pathsep) if p]
    here = Path(__file__).resolve().parent
    folders.append(here / "cycles")  # an installed package: its data
    folders.append(here.parents[1] / "cycles")  # the repository's folder
    return [f for k, f in enumerate(folders) if f not in folders[:k]]


_NAMED_FILES = {
    "udds": ("udds.csv",),
    "occ": ("occ.csv", "CYC_OCC.mat"),
    "wltc3b": ("wltc3b.csv",),
    "us06": ("us06.csv",),
    "hwfet": ("hwfet.csv",),
}
"""The files a named cycle is read from, in order of preference within a folder (OCC is shipped as
``occ.csv``, converted from ADVISOR's ``CYC_OCC.mat``, which is read where it is found first)."""


def _find(filenames: tuple[str, ...], folders: list[Path]) -> Path | None:
    for folder in folders:
        for filename in filenames:
            if (folder / filename).is_file():
                return folder / filename
    return None


def load_cycle(cycle: str | Path, search: list[str | Path] | None = None) -> DriveCycle:
    """A named cycle (``udds``, ``ftp``, ``occ``) or a cycle file (``.csv``, ``.mat``, ``.txt``)."""
    key = str(cycle).strip()
    if not key:
        raise CycleError(f"cycle {str(cycle)!r}: no cycle named; give one of {', '.join(KNOWN_CYCLES)} or a cycle file")
    folders = cycle_search_path(search)
    if key.lower() in KNOWN_CYCLES:
        key = key.lower()
        filenames = _NAMED_FILES["udds" if key == "ftp" else key]
        path = _find(filenames, folders)
        if path is None:
            raise CycleError(
                f"cycle '{key}': {' or '.join(filenames)} not found in "
                f"{', '.join(map(str, folders))} (the package ships it in its cycles folder: "
                "reinstall it, or pass the path of a cycle file)"
            )
        loaded = read_cycle_file(path, "udds" if key == "ftp" else key)
        return ftp_from_udds(loaded) if key == "ftp" else loaded
    path = Path(key)
    if path.suffix.lower() in READERS or path.exists():
        return read_cycle_file(path)
    raise CycleError(
        f"unknown cycle '{key}': known cycles are {', '.join(KNOWN_CYCLES)}; or pass "
        f"the path of a cycle file ({', '.join(READERS)})"
    )
