"""The figures of a vehicle run: the curves kept as per-pixel envelopes while the records are
read a chunk at a time, drawn in a child process while the run's files are written
(:class:`FigureDrawer`), each figure reading its signals by role."""

from __future__ import annotations

import os
import sys
import threading
import traceback
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.results.claims import REGULATION_BAND, V_BUS_REF_V
from orchestrator.results.demand import extend_stretches, unmet_demand_mask
from orchestrator.results.records import Records, as_records

FIGURE_NAMES = (
    "power_split.png",
    "bus_voltage.png",
    "duty_cycles.png",
    "soc.png",
    "fc_voltage_efficiency.png",
    "converter_currents.png",
    "hydrogen.png",
    "speed.png",
)


FIGURE_ROLES = (
    "load_power",
    "speed",
    "load_current",
    "bus_voltage",
    "uc_voltage",
    "uc_current",
    "uc_soc",
    "uc_power",
    "battery_soc",
    "battery_power",
    "fc_bus_current",
    "battery_bus_current",
    "fc_duty",
    "battery_boost_duty",
    "battery_buck_duty",
    "fc_current",
    "battery_current",
    "fc_voltage",
    "fc_efficiency",
    "h2_flow",
    "h2_used",
)


def figure_columns(roles) -> list[str]:
    """The outputs :func:`figures` draws in a topology, and its FMUs' ``limit_active`` flags (a long
    run's records are read back for these only)."""
    limits = [f"{roles[r].partition('.')[0]}.limit_active" for r in ("uc_soc", "battery_soc") if roles.has(r)]
    return list(dict.fromkeys([*roles.present(FIGURE_ROLES), *limits]))


def _vehicle_roles():
    from orchestrator.system import vehicle_roles

    return vehicle_roles()


FIGURE_COLUMNS = figure_columns(_vehicle_roles())
"""The vehicle's :func:`figure_columns`."""


STACK_ON_A = 0.5
"""Above this current the stack is drawn as on (its efficiency defined)."""
PLOT_BUCKETS = 2000
"""A curve longer than twice this is drawn as its minimum and maximum in this many equal runs of
samples: at the figures' 1,100 pixels' width that is the same picture, every peak kept, for a
24-hour run as for one cycle."""


def envelope(t: np.ndarray, y: np.ndarray, buckets: int = PLOT_BUCKETS) -> tuple[np.ndarray, np.ndarray]:
    """The samples to draw for ``y(t)``: all of them, or each bucket's minimum and maximum in the
    order they occur."""
    if len(y) // buckets < 2:
        return t, y
    curve = Envelope(len(y), buckets)
    curve.add(t, y)
    return curve.points()


class Envelope:
    """:func:`envelope` of a curve of ``n_rows`` samples given a chunk at a time: the buckets are
    runs of ``n_rows // buckets`` samples from the first, as if the curve were given at once."""

    def __init__(self, n_rows: int, buckets: int = PLOT_BUCKETS):
        self.size = n_rows // buckets
        self.buckets = buckets if self.size >= 2 else 0
        self.t, self.y = np.empty(0), np.empty(0)  # samples not yet in a finished bucket
        self.done = 0
        self.parts_t: list[np.ndarray] = []
        self.parts_y: list[np.ndarray] = []

    def add(self, t: np.ndarray, y: np.ndarray) -> None:
        t, y = np.concatenate([self.t, t]), np.concatenate([self.y, np.asarray(y, dtype=float)])
        whole = min(len(y) // self.size, self.buckets - self.done) if self.buckets else 0
        if whole:
            m = whole * self.size
            runs = y[:m].reshape(whole, self.size)
            gaps = np.isnan(runs)
            lo = np.argmin(np.where(gaps, np.inf, runs), axis=1)
            hi = np.argmax(np.where(gaps, -np.inf, runs), axis=1)
            first, second = np.minimum(lo, hi), np.maximum(lo, hi)
            index = ((np.arange(whole) * self.size)[:, None] + np.stack([first, second], axis=1)).ravel()
            self.parts_t.append(t[index])
            self.parts_y.append(y[index])
            self.done += whole
            t, y = t[m:], y[m:]
        if self.buckets and self.done == self.buckets:  # the samples after the last bucket: all of them
            self.parts_t.append(t)
            self.parts_y.append(y)
            t, y = t[:0], y[:0]
        self.t, self.y = t, y

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        return np.concatenate([*self.parts_t, self.t]), np.concatenate([*self.parts_y, self.y])


def _series(frame: pd.DataFrame, roles=None) -> dict[str, np.ndarray]:
    """The curves the figures draw, by name, from a chunk of the records: those whose roles the
    topology has (default: the vehicle's)."""
    roles = roles or _vehicle_roles()

    def has(*names):
        return roles.has(*names) and all(roles[n] in frame for n in names)

    def col(name):
        return frame[roles[name]]

    curves = {}
    v_bus = col("bus_voltage") if has("bus_voltage") else None
    recipes = {
        "load": (("load_power",), lambda: col("load_power") / 1e3),
        "FC (bus side)": (("fc_bus_current", "bus_voltage"), lambda: col("fc_bus_current") * v_bus / 1e3),
        "BAT (bus side)": (("battery_bus_current", "bus_voltage"), lambda: col("battery_bus_current") * v_bus / 1e3),
        "UC": (("uc_current", "uc_voltage"), lambda: col("uc_current") * col("uc_voltage") / 1e3),
        "bus": (("bus_voltage",), lambda: v_bus),
        "FC boost": (("fc_duty",), lambda: col("fc_duty")),
        "BAT boost d1": (("battery_boost_duty",), lambda: col("battery_boost_duty")),
        "BAT buck d2": (("battery_buck_duty",), lambda: col("battery_buck_duty")),
        "battery": (("battery_soc",), lambda: 100 * col("battery_soc")),
        "ultracapacitor": (("uc_soc",), lambda: 100 * col("uc_soc")),
        "stack voltage": (("fc_voltage",), lambda: col("fc_voltage")),
        # the efficiency of a stack that is off (no current) is not defined: a gap, not 0 %
        "stack efficiency": (
            ("fc_efficiency", "fc_current"),
            lambda: 100 * col("fc_efficiency").where(col("fc_current") > STACK_ON_A),
        ),
        "FC converter in": (("fc_current",), lambda: col("fc_current")),
        "FC converter out": (("fc_bus_current",), lambda: col("fc_bus_current")),
        "BAT converter in": (("battery_current",), lambda: col("battery_current")),
        "BAT converter out": (("battery_bus_current",), lambda: col("battery_bus_current")),
        "H2 flow": (("h2_flow",), lambda: col("h2_flow")),
        "H2 used": (("h2_used",), lambda: col("h2_used")),
        "speed": (("speed",), lambda: 3.6 * col("speed")),
    }
    if not has("battery_bus_current") and has("battery_power"):  # the battery on the bus: its terminals
        recipes["BAT (bus side)"] = (("battery_power",), lambda: col("battery_power") / 1e3)
    for name, (needs, curve) in recipes.items():
        if has(*needs):
            curves[name] = curve()
    return curves


FIGURE_SPECS = [
    # (file, title, panels); a panel: (axis label, curves, limit lines (value, label, colour)), one
    # quantity per panel, the panels of a figure one above the other on one time axis
    (
        "power_split.png",
        "Power split",
        [
            ("load (kW)", ["load"], []),
            ("FC, bus side (kW)", ["FC (bus side)"], []),
            ("battery, bus side (kW)", ["BAT (bus side)"], []),
            ("ultracapacitor (kW)", ["UC"], []),
        ],
    ),
    (
        "bus_voltage.png",
        "DC bus voltage",
        [
            (
                "voltage (V)",
                ["bus"],
                [
                    (290.0, "claim: 290 V", "r"),
                    (325.0, "claim: 325 V", "r"),
                    (V_BUS_REF_V * (1 - REGULATION_BAND), "300 V ± 2 %", "g"),
                    (V_BUS_REF_V * (1 + REGULATION_BAND), None, "g"),
                ],
            )
        ],
    ),
    (
        "duty_cycles.png",
        "Duty cycles",
        [("duty cycle (1)", ["FC boost", "BAT boost d1", "BAT buck d2"], [(0.9, "claim: duty ≤ 0.9", "r")])],
    ),
    (
        "soc.png",
        "State of charge",
        [
            ("battery SOC (%)", ["battery"], [(60.0, "claim: battery 60 %", "r"), (90.0, "claim: battery 90 %", "r")]),
            ("ultracapacitor SOC (%)", ["ultracapacitor"], []),
        ],
    ),
    (
        "fc_voltage_efficiency.png",
        "Fuel cell voltage and efficiency",
        [
            ("stack voltage (V)", ["stack voltage"], [(39.2, "claim: ≥ 39.2 V", "r")]),
            ("stack efficiency (%, LHV)", ["stack efficiency"], []),
        ],
    ),
    (
        "converter_currents.png",
        "Converter currents",
        [
            (
                "current (A)",
                ["FC converter in", "FC converter out", "BAT converter in", "BAT converter out"],
                [
                    (250.0, "claim: FC ≤ 250 A", "r"),
                    (80.0, "claim: BAT ≤ 80 A", "m"),
                    (-20.0, "claim: BAT ≥ −20 A", "m"),
                ],
            )
        ],
    ),
    (
        "hydrogen.png",
        "Hydrogen supplied to the stack",
        [
            ("H2 flow (l/min at stack T, p)", ["H2 flow"], []),
            ("H2 supplied (g)", ["H2 used"], []),
        ],
    ),
    ("speed.png", "Vehicle speed", [("speed (km/h)", ["speed"], [])]),
]


def _unmet_spans(chunk, roles) -> list[list[float]]:
    """The stretches [start, end] of a chunk's records in which the demand was not met."""
    from orchestrator.results.demand import _intervals
    from orchestrator.results.records import forward_steps

    frame, dt = forward_steps(chunk)
    if not len(frame):
        return []
    load = (roles["load_power"], roles["load_current"])
    mask = unmet_demand_mask(frame, roles["bus_voltage"], [roles["battery_power"], roles["uc_power"]], load)
    return _intervals(frame["time"].to_numpy(), dt, mask, most=len(mask))


def figures(records, out_dir: Path, title: str = "", roles=None) -> list[Path]:
    """The figures of thesis Figures IV-20...IV-44 for this run, as PNG: one quantity per panel
    (a figure of several quantities stacks their panels on one time axis), the claims' limits drawn
    where a panel has one,
    ``title`` (cycle, EMS, controller) after each figure's own. ``records`` (a DataFrame or
    :class:`~orchestrator.results.records.Records` of the output-interval records) are read a chunk
    at a time, each curve kept as its per-pixel envelope. ``roles``: the topology's (default the
    vehicle's); a curve whose quantity the topology lacks is left out, and a figure left with none."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    roles = roles or _vehicle_roles()
    records = as_records(records)
    n_rows = len(records)
    curves: dict[str, Envelope] = {}
    unmet: list[list[float]] = []
    unmet_roles = roles.has("bus_voltage", "battery_power", "uc_power")
    for chunk in records.chunks([c for c in figure_columns(roles) if c in records]):
        new = chunk.frame.iloc[chunk.new]
        t = new["time"].to_numpy()
        for name, values in _series(new, roles).items():
            curves.setdefault(name, Envelope(n_rows)).add(t, np.asarray(values))
        if unmet_roles:
            extend_stretches(unmet, _unmet_spans(chunk, roles))
    paths = []
    # one figure per number of panels, reused, fixed margins: laying out the text anew for each file
    # (tight_layout) and placing legends by "best" (a scan of every point) were most of the drawing
    # time; each panel's legend sits right of it, clear of the data
    made: dict[int, tuple] = {}
    for name, heading, panels in FIGURE_SPECS:
        panels = [(label, [c for c in shown if c in curves], limits) for label, shown, limits in panels]
        panels = [panel for panel in panels if panel[1]]
        if not panels:
            continue
        if len(panels) not in made:
            height = 4.0 if len(panels) == 1 else 1.2 + 1.9 * len(panels)
            fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(12, height), squeeze=False)
            fig.subplots_adjust(left=0.065, right=0.8, top=1 - 0.36 / height, bottom=0.48 / height, hspace=0.12)
            made[len(panels)] = (fig, [a for row in axes for a in row])
        fig, axes = made[len(panels)]
        for ax, (ylabel, series, limits) in zip(axes, panels, strict=True):
            ax.clear()
            handles = []
            for label in series:
                handles += ax.plot(*curves[label].points(), label=label, linewidth=0.8)
            for value, label, colour in limits:
                handles.append(ax.axhline(value, color=colour, linestyle="--", linewidth=0.8, label=label))
            if name == "speed.png" and unmet:
                for k, (start, end) in enumerate(unmet):
                    span = ax.axvspan(
                        start, end, color="r", alpha=0.25, linewidth=0, label="demand not met" if k == 0 else None
                    )
                    if k == 0:
                        handles.append(span)
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
            shown = [h for h in handles if h.get_label() and not h.get_label().startswith("_")]
            ax.legend(
                shown,
                [h.get_label() for h in shown],
                loc="upper left",
                bbox_to_anchor=(1.01, 1.0),
                fontsize=8,
                borderaxespad=0.0,
            )
        axes[0].set_title(f"{heading}: {title}" if title else heading)
        axes[-1].set_xlabel("time (s)")
        path = out_dir / name
        fig.savefig(path, dpi=110)
        paths.append(path)
    for fig, _ in made.values():
        plt.close(fig)
    assert [p.name for p in paths] == list(FIGURE_NAMES)
    return paths


class FigureDrawer:
    """The figures drawn by a child forked before the run: it imports matplotlib (half a second)
    while the run steps on the other core, then waits; :meth:`draw` has it read the run's
    ``timeseries.parquet`` and draw while this process writes the other outputs, :meth:`cancel`
    lets it go without drawing. If this process dies, the child reads end-of-file and leaves.
    Where ``fork`` is not available, or this process runs other threads (a Dask worker: a forked
    child could inherit a lock another thread holds), the figures are drawn here, in :meth:`draw`."""

    def __init__(self, out_dir: Path, roles=None):
        self.out_dir, self.roles = Path(out_dir), roles
        self.pid = None
        if not hasattr(os, "fork") or threading.active_count() > 1:
            return
        read_end, write_end = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the child leaves at once when done, running nothing of the parent's at exit
            os.close(write_end)
            code = 1
            try:
                import matplotlib

                matplotlib.use("Agg")
                import matplotlib.pyplot  # noqa: F401  (the import is the point)

                with os.fdopen(read_end, "rb") as command:
                    if command.read(4) == b"draw":
                        self._draw(command.read().decode())
                code = 0
            except BaseException:
                traceback.print_exc()
            finally:
                os._exit(code)
        os.close(read_end)
        self.pid, self._command = pid, os.fdopen(write_end, "wb")

    def _draw(self, title: str = "") -> list[Path]:
        return figures(Records(self.out_dir / "timeseries.parquet"), self.out_dir, title, self.roles)

    def draw(self, title: str = ""):
        """Start drawing from the output folder's ``timeseries.parquet`` (``title``: the cycle, EMS
        and controller, after each figure's own); returns a function that waits and gives the
        figures' paths (or raises if drawing failed)."""
        if self.pid is None:
            paths = self._draw(title)
            return lambda: paths
        self._command.write(b"draw" + title.encode())
        self._command.close()

        def wait() -> list[Path]:
            status = self._reap()
            if status != 0:
                raise RuntimeError(f"drawing the figures into {self.out_dir} failed (exit status {status})")
            return [self.out_dir / name for name in FIGURE_NAMES if (self.out_dir / name).is_file()]

        return wait

    def cancel(self) -> None:
        """No figures: the child leaves (a no-op once it has drawn)."""
        if self.pid is not None and not self._command.closed:
            self._command.close()
        self._reap()

    def _reap(self) -> int:
        if self.pid is None:
            return 0
        pid, self.pid = self.pid, None
        _, status = os.waitpid(pid, 0)
        return os.waitstatus_to_exitcode(status)
