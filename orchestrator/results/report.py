"""What a run writes: ``timeseries.csv`` (and Parquet), ``summary.json``, the figures and
``report.md`` with the rows of the thesis' result tables beside this run's values."""

from __future__ import annotations

import json
import math
import os
import sys
import tomllib
import traceback
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

ROWS = (  # key, label, unit, how it is computed
    ("v_bus_v", "DC link voltage", "V", "range"),
    ("v_bus_mean_v", "DC link voltage, mean", "V", "mean"),
    ("v_fc_v", "FC voltage", "V", "range"),
    ("i_fc_max_a", "Max input current to the FC converter", "A", "max"),
    ("i_fc_bus_max_a", "Max output current from the FC converter", "A", "max"),
    ("d_fc", "Duty cycle of the FC converter (conducting)", "", "range"),
    ("v_bat_v", "Battery voltage", "V", "range"),
    ("i_bat_max_a", "Max input current to the BAT converter", "A", "max"),
    ("i_bat_bus_max_a", "Max output current from the BAT converter", "A", "max"),
    ("d_bat_boost", "Duty cycle of the BAT converter, boost mode", "", "range"),
    ("d_bat_buck", "Duty cycle of the BAT converter, buck mode", "", "range"),
    ("soc_bat_pct", "Battery SOC", "%", "range"),
    ("soc_uc_pct", "UC SOC", "%", "range"),
    ("fc_efficiency_mean_pct", "Average FC stack efficiency (while conducting)", "%", "mean"),
    ("h2_flow_max_lpm", "Maximum H2 flow", "l/min", "max"),
    ("h2_flow_mean_lpm", "Mean H2 flow", "l/min", "mean"),
    ("h2_used_g", "H2 used", "g", "max"),
)


def table_values(steps: pd.DataFrame) -> dict[str, float | list[float]]:
    """This run's values of the thesis' table rows, from every step."""
    def rng(series: pd.Series) -> list[float]:
        return [float(series.min()), float(series.max())] if len(series) else [math.nan, math.nan]

    conducting = steps["converters.i_fc_a"] > 0
    d_fc = steps.loc[conducting, "converters.d_fc"]
    boost = steps["converters.d_bat_boost"][steps["converters.d_bat_boost"] > 0]
    buck = steps["converters.d_bat_buck"][steps["converters.d_bat_buck"] > 0]
    efficiency = steps.loc[conducting, "fuel_cell.efficiency"]
    return {
        "v_bus_v": rng(steps["ultracapacitor.v_bus_v"]),
        "v_bus_mean_v": float(steps["ultracapacitor.v_bus_v"].mean()),
        "v_fc_v": rng(steps["fuel_cell.v_fc_v"]),
        "i_fc_max_a": float(steps["converters.i_fc_a"].max()),
        "i_fc_bus_max_a": float(steps["converters.i_fc_bus_a"].max()),
        "d_fc": rng(d_fc),
        "v_bat_v": rng(steps["battery.v_bat_v"]),
        "i_bat_max_a": float(steps["converters.i_bat_a"].max()),
        "i_bat_bus_max_a": float(steps["converters.i_bat_bus_a"].max()),
        "d_bat_boost": rng(boost),
        "d_bat_buck": rng(buck),
        "soc_bat_pct": rng(100 * steps["battery.soc"]),
        "soc_uc_pct": rng(100 * steps["ultracapacitor.soc"]),
        "fc_efficiency_mean_pct": float(100 * efficiency.mean()) if len(efficiency) else math.nan,
        "h2_flow_max_lpm": float(steps["fuel_cell.h2_flow_lpm"].max()),
        "h2_flow_mean_lpm": float(steps["fuel_cell.h2_flow_lpm"].mean()),
        "h2_used_g": float(steps["fuel_cell.h2_used_g"].iloc[-1]),
    }


def thesis_values(ems: str, battery_control: str, cycle: str) -> dict | None:
    raw = tomllib.loads(resources.files("orchestrator.data").joinpath("thesis_results.toml").read_text())
    return raw.get(ems, {}).get(battery_control, {}).get(cycle)


def _fmt(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, list):
        return "—" if any(math.isnan(v) for v in value) else f"{value[0]:.4g} – {value[1]:.4g}"
    return "—" if math.isnan(value) else f"{value:.4g}"


def table_markdown(values: dict, thesis: dict | None) -> str:
    lines = ["| quantity | unit | this run | thesis |", "|---|---|---|---|"]
    for key, label, unit, _ in ROWS:
        lines.append(f"| {label} | {unit} | {_fmt(values.get(key))} | "
                     f"{_fmt(thesis.get(key)) if thesis else '—'} |")
    return "\n".join(lines)


FIGURE_NAMES = ("power_split.png", "bus_voltage.png", "duty_cycles.png", "soc.png", "fc_voltage_efficiency.png",
                "converter_currents.png", "hydrogen.png")


FIGURE_COLUMNS = [f"{instance}.{variable}" for instance, variables in {
    "drive_cycle": ["p_load_w"], "ultracapacitor": ["v_bus_v", "i_uc_a", "soc"], "battery": ["soc"],
    "converters": ["i_fc_bus_a", "i_bat_bus_a", "d_fc", "d_bat_boost", "d_bat_buck", "i_fc_a", "i_bat_a"],
    "fuel_cell": ["v_fc_v", "efficiency", "h2_flow_lpm", "h2_used_g"]}.items() for variable in variables]
"""The outputs :func:`figures` draws (a long run's records are read back for these only)."""


PLOT_BUCKETS = 2000
"""A curve longer than twice this is drawn as its minimum and maximum in this many equal runs of
samples: at the figures' 1,100 pixels' width that is the same picture, every peak kept, for a
24-hour run as for one cycle."""


def envelope(t: np.ndarray, y: np.ndarray, buckets: int = PLOT_BUCKETS) -> tuple[np.ndarray, np.ndarray]:
    """The samples to draw for ``y(t)``: all of them, or each bucket's minimum and maximum in the
    order they occur."""
    n = len(y) // buckets
    if n < 2:
        return t, y
    m = n * buckets
    runs = y[:m].reshape(buckets, n)
    gaps = np.isnan(runs)
    lo = np.argmin(np.where(gaps, np.inf, runs), axis=1)
    hi = np.argmax(np.where(gaps, -np.inf, runs), axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    index = (np.arange(buckets) * n)[:, None] + np.stack([first, second], axis=1)
    index = np.concatenate([index.ravel(), np.arange(m, len(y))])
    return t[index], y[index]


def figures(frame: pd.DataFrame, out_dir: Path) -> list[Path]:
    """The figures of thesis Figures IV-20...IV-44 for this run, as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = frame["time"]
    v_bus = frame["ultracapacitor.v_bus_v"]
    specs = [
        ("power_split.png", "Power split", "power (kW)", [
            ("load", frame["drive_cycle.p_load_w"] / 1e3),
            ("FC (bus side)", frame["converters.i_fc_bus_a"] * v_bus / 1e3),
            ("BAT (bus side)", frame["converters.i_bat_bus_a"] * v_bus / 1e3),
            ("UC", frame["ultracapacitor.i_uc_a"] * v_bus / 1e3)]),
        ("bus_voltage.png", "DC bus voltage", "voltage (V)", [("bus", v_bus)]),
        ("duty_cycles.png", "Duty cycles", "duty cycle", [
            ("FC boost", frame["converters.d_fc"]), ("BAT boost d1", frame["converters.d_bat_boost"]),
            ("BAT buck d2", frame["converters.d_bat_buck"])]),
        ("soc.png", "State of charge", "SOC (%)", [
            ("battery", 100 * frame["battery.soc"]), ("ultracapacitor", 100 * frame["ultracapacitor.soc"])]),
        ("fc_voltage_efficiency.png", "Fuel cell voltage and efficiency", "V  /  %", [
            ("stack voltage (V)", frame["fuel_cell.v_fc_v"]),
            ("stack efficiency (%)", 100 * frame["fuel_cell.efficiency"])]),
        ("converter_currents.png", "Converter currents", "current (A)", [
            ("FC converter in", frame["converters.i_fc_a"]), ("FC converter out", frame["converters.i_fc_bus_a"]),
            ("BAT converter in", frame["converters.i_bat_a"]),
            ("BAT converter out", frame["converters.i_bat_bus_a"])]),
        ("hydrogen.png", "Hydrogen", "l/min  /  g", [
            ("H2 flow (l/min)", frame["fuel_cell.h2_flow_lpm"]),
            ("H2 used (g)", frame["fuel_cell.h2_used_g"])]),
    ]
    paths = []
    # one figure reused, fixed margins: laying out the text anew for each file (tight_layout) and
    # placing legends by "best" (a scan of every point) were most of the drawing time
    fig, ax = plt.subplots(figsize=(10, 4))
    fig.subplots_adjust(left=0.07, right=0.985, top=0.91, bottom=0.12)
    for name, title, ylabel, series in specs:
        ax.clear()
        for label, values in series:
            ax.plot(*envelope(t.to_numpy(), np.asarray(values)), label=label, linewidth=0.8)
        ax.set_title(title)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
        path = out_dir / name
        fig.savefig(path, dpi=110)
        paths.append(path)
    plt.close(fig)
    assert [p.name for p in paths] == list(FIGURE_NAMES)
    return paths


def start_figures(frame: pd.DataFrame, out_dir: Path):
    """Draw the figures in a forked child process while this one writes the other outputs.

    Returns a function that waits for the child and gives the figures' paths (or raises if drawing
    failed). Where ``fork`` is not available the figures are drawn here, before returning."""
    if not hasattr(os, "fork"):
        paths = figures(frame, out_dir)
        return lambda: paths
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child draws and leaves at once, running nothing of the parent's at exit
        code = 1
        try:
            figures(frame, out_dir)
            code = 0
        except BaseException:
            traceback.print_exc()
        finally:
            os._exit(code)

    def wait() -> list[Path]:
        _, status = os.waitpid(pid, 0)
        if os.waitstatus_to_exitcode(status) != 0:
            raise RuntimeError(f"drawing the figures into {out_dir} failed (exit status {status})")
        return [out_dir / name for name in FIGURE_NAMES]

    return wait


def write_summary(out_dir: Path, summary: dict) -> Path:
    path = out_dir / "summary.json"

    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        if isinstance(x, np.generic):
            return clean(x.item())
        return x

    path.write_text(json.dumps(clean(summary), indent=2))
    return path


def report_markdown(summary: dict, thesis: dict | None, figure_names: list[str]) -> str:
    cfg = summary["config"]
    lines = [f"# Co-simulation report: {cfg['cycle']}, EMS {cfg['ems']}, battery control "
             f"{cfg['battery_control']}", ""]
    status = "completed" if summary["completed"] else f"**stopped**: {summary['error']}"
    lines += [f"- run {status}; {summary['simulated_time_s']:.1f} s simulated at a {cfg['step_s'] * 1e3:g} ms "
              f"communication step ({cfg['algorithm']}) in {summary['wall_time_s']:.1f} s "
              f"(real-time factor {summary['real_time_factor']:.0f})", ""]
    lines += ["## The thesis' claims", "", "| claim | holds | extreme | at (s) |", "|---|---|---|---|"]
    for c in summary["claims"]:
        at = "" if c["time_s"] is None or (isinstance(c["time_s"], float) and math.isnan(c["time_s"])) \
            else f"{c['time_s']:.2f}"
        value = c["value"] if c["value"] is not None else float("nan")
        lines.append(f"| {c['name']} | {'yes' if c['holds'] else '**no**'} | {value:.6g} | {at} |")
    a = summary["energy_audit"]
    lines += ["", "## Energy audit", "",
              f"Sources at their terminals: FC {a['fc_stack_j'] / 3.6e3:.2f} Wh, battery "
              f"{a['battery_j'] / 3.6e3:.2f} Wh, UC {a['ultracapacitor_j'] / 3.6e3:.2f} Wh; load "
              f"{a['load_j'] / 3.6e3:.2f} Wh; converter losses {a['converter_losses_j'] / 3.6e3:.2f} Wh. "
              f"Residual {a['residual_j']:.3g} J = {100 * a['residual_fraction_of_traction']:.2g} % of the "
              f"traction energy ({a['traction_energy_j'] / 3.6e3:.2f} Wh): "
              f"{'closes' if a['closes'] else '**does not close**'} (tolerance 0.5 %). H2 used "
              f"{a['h2_used_g']:.2f} g ({a['h2_lhv_energy_j'] / 3.6e3:.1f} Wh LHV).", ""]
    limits = summary.get("limits", [])
    lines += ["## Physical limits", ""]
    if limits:
        lines += ["| limit | first active at | active in all |", "|---|---|---|"]
        lines += [f"| {h['limit']} | {h['first_time_s']:.1f} s | {h['duration_s']:.1f} s |" for h in limits]
    else:
        lines.append("No source reached a physical limit (battery full or empty, ultracapacitor empty or at "
                     "its surge voltage, stack above its maximum current).")
    lines.append("")
    table = thesis["table"] if thesis else "no thesis table for this combination"
    lines += [f"## Results beside the thesis (Table {table})", "",
              table_markdown(summary["table"], thesis), ""]
    if "reference_error" in summary:
        r = summary["reference_error"]
        lines += ["## Error against the in-process reference", "",
                  f"Bus voltage: max {r['v_bus_max_v']:.3g} V, RMS {r['v_bus_rms_v']:.3g} V; battery SOC: max "
                  f"{r['soc_bat_max_pp']:.3g} percentage points; H2: {100 * r['h2_relative']:.3g} %; "
                  f"reference step {r['reference_step_s'] * 1e3:g} ms. Energy differences: FC "
                  f"{r['fc_stack_energy_error_wh']:.3g} Wh, battery {r['battery_energy_error_wh']:.3g} Wh, "
                  f"UC {r['ultracapacitor_energy_error_wh']:.3g} Wh, load {r['load_energy_error_wh']:.3g} Wh.", ""]
    lines += ["## Figures", ""] + [f"![{n}]({n})" for n in figure_names] + [""]
    return "\n".join(lines)
