"""Battery SOC supervision (thesis Sec. 4.7.2, Figure IV-16).

Keeps the battery between SOC_min and SOC_max with two latched modes:

* recharging: entered below ``soc_recharge_on`` (62 %: 2 points above the thesis's SOC_min of 60 %,
  so that the SOC's undershoot while the FC's extra power takes hold stays inside the band), left
  at SOC_nominal (85 %); the FC adds the charging power (1100 W = 20 A x 55 V) to its reference so
  that its surplus recharges the battery;
* full: entered at SOC_max (90 %), left below SOC_nominal; the battery's charge limit is zero
  (charging stops).
"""

from __future__ import annotations

MODE_NORMAL, MODE_RECHARGING, MODE_FULL = 0, 1, 2


def next_mode(mode: int, soc: float, soc_recharge_on: float, soc_nominal: float, soc_max: float) -> int:
    if mode == MODE_RECHARGING:
        return MODE_NORMAL if soc >= soc_nominal else MODE_RECHARGING
    if mode == MODE_FULL:
        return MODE_NORMAL if soc < soc_nominal else MODE_FULL
    if soc < soc_recharge_on:
        return MODE_RECHARGING
    if soc >= soc_max:
        return MODE_FULL
    return MODE_NORMAL
