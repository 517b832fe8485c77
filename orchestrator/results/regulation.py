"""How well a run holds the bus, and what it costs: the figures the controller study compares.

All from the per-step records (``Recorder.steps``), each value held over the step that ends at its
time, against the 300 V reference:

- ``ise_v2s``, ``iae_vs``: integral of the squared and of the absolute bus-voltage error;
- ``max_deviation_v``: the largest |v_bus - 300 V|;
- ``outside_1pct_s``, ``outside_2pct_s``: time with the bus outside 300 V +/- 1 % (3 V) and +/- 2 %;
- ``recovery_s``: after each of the :data:`LOAD_STEPS` largest rises of the load power within one
  step, the time until the bus is back within +/- :data:`RECOVERY_BAND` of 300 V and stays there
  for :data:`RECOVERY_HOLD_S`; zero when it never left the band; the mean over those steps;
- ``ripple_v``: RMS of the bus voltage about its :data:`RIPPLE_WINDOW_S` moving mean. The
  converters are averaged models, so this is the fluctuation the control leaves at the step
  rate and above, not switching ripple;
- ``h2_used_g``, ``h2_soc_corrected_g`` (:func:`orchestrator.results.economy.soc_corrected_hydrogen`),
  ``final_soc_pct``, ``soc_swing_pp``;
- ``bat_at_limit_s``: time the battery controller's output sits on its saturation (the current
  reference at the controller's limits, or at the EMS's charge and discharge limits), and
  ``ise_at_limit_share``: the share of the bus ISE that accumulates meanwhile (what no shape of
  battery controller can change).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from orchestrator.results.economy import soc_corrected_hydrogen
from orchestrator.roles import Roles
from orchestrator.system import vehicle_roles

V_REF = 300.0
LOAD_STEPS = 5
RECOVERY_BAND = 0.005
RECOVERY_HOLD_S = 2.0
RIPPLE_WINDOW_S = 5.0
AT_LIMIT_A = 0.05
"""A current reference within 50 mA of a limit counts as saturated."""


def saturated(steps: pd.DataFrame, limits_a: tuple[float, float], roles: Roles | None = None) -> np.ndarray:
    """Per step (held over the step that ends at its time): the battery controller's output on a
    limit, its own saturation ``limits_a`` or the EMS's charge and discharge limits; the columns
    those of ``roles`` (default the vehicle's)."""
    roles = roles or vehicle_roles()
    ref = steps[roles["battery_current_ref"]].to_numpy()[1:]
    low, high = limits_a
    at = (ref >= high - AT_LIMIT_A) | (ref <= low + AT_LIMIT_A)
    if roles["battery_discharge_max"] in steps and roles["battery_charge_max"] in steps:
        at |= ref >= steps[roles["battery_discharge_max"]].to_numpy()[1:] - AT_LIMIT_A
        at |= ref <= -steps[roles["battery_charge_max"]].to_numpy()[1:] + AT_LIMIT_A
    return at


def recovery_times(t: np.ndarray, error_v: np.ndarray, p_load_w: np.ndarray, n: int = LOAD_STEPS) -> list[float]:
    """Recovery after each of the ``n`` largest one-step rises of the load (see the module text)."""
    band = RECOVERY_BAND * V_REF
    outside = np.abs(error_v) > band
    # next_out[i]: the first sample at or after i outside the band (len(t): none)
    positions = np.where(outside, np.arange(len(t)), len(t))
    next_out = np.minimum.accumulate(positions[::-1])[::-1]
    t_end = np.append(t, np.inf)
    rises = np.diff(p_load_w)
    times = []
    for k in np.argsort(rises)[::-1][:n]:
        if rises[k] <= 0:
            break
        i = k + 1
        if t_end[next_out[i]] - t[i] > RECOVERY_HOLD_S:
            times.append(0.0)  # it did not leave the band
            continue
        while i < len(t):
            if outside[i]:
                i += 1
            elif t_end[next_out[i]] - t[i] > RECOVERY_HOLD_S:
                break
            else:
                i = next_out[i]
        times.append(float(t[min(i, len(t) - 1)] - t[k]))
    return times


def regulation_metrics(
    steps: pd.DataFrame,
    bat_limits_a: tuple[float, float] | None = None,
    balances: list[dict] | None = None,
    roles: Roles | None = None,
) -> dict[str, float]:
    """The measures of the module text; ``balances``: the run's first-law audit when computed;
    the columns those of ``roles`` (default the vehicle's)."""
    roles = roles or vehicle_roles()
    t = steps["time"].to_numpy()
    dt = np.diff(t)
    v = steps[roles["bus_voltage"]].to_numpy()
    e = v - V_REF
    e1 = e[1:]
    outside = np.abs(e1)
    window = max(1, int(round(RIPPLE_WINDOW_S / np.median(dt)))) if len(dt) else 1
    mean = pd.Series(v).rolling(window, center=True, min_periods=1).mean().to_numpy()
    soc = 100.0 * steps[roles["battery_soc"]].to_numpy()
    metrics = {
        "ise_v2s": float(np.sum(e1**2 * dt)),
        "iae_vs": float(np.sum(np.abs(e1) * dt)),
        "max_deviation_v": float(np.max(np.abs(e))),
        "outside_1pct_s": float(np.sum(dt[outside > 0.01 * V_REF])),
        "outside_2pct_s": float(np.sum(dt[outside > 0.02 * V_REF])),
        "recovery_s": float(np.mean(recovery_times(t, e, steps[roles["load_power"]].to_numpy()) or [0.0])),
        "ripple_v": float(np.sqrt(np.mean((v - mean) ** 2))),
        "h2_used_g": float(steps[roles["h2_used"]].iloc[-1]),
        "h2_soc_corrected_g": soc_corrected_hydrogen(steps, balances, roles)["h2_soc_corrected_g"],
        "final_soc_pct": float(soc[-1]),
        "soc_swing_pp": float(soc.max() - soc.min()),
        "bat_at_limit_s": float("nan"),
        "ise_at_limit_share": float("nan"),
    }
    if roles["battery_current_ref"] in steps and bat_limits_a is not None:
        at = saturated(steps, bat_limits_a, roles)
        metrics["bat_at_limit_s"] = float(np.sum(dt[at]))
        squared = e1**2 * dt
        metrics["ise_at_limit_share"] = float(np.sum(squared[at]) / np.sum(squared)) if np.sum(squared) > 0 else 0.0
    return metrics
