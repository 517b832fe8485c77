"""Equivalent consumption minimisation (ECMS) with SOC feedback: the adaptive ECMS of Paganelli et
al. (2002) in the P-controller form of Onori, Serrao & Rizzoni, *Hybrid Electric Vehicles: Energy
Management Strategies* (Springer 2016, ch. 5).

At each evaluation the FC bus power ``P_fc`` is chosen from a grid between 0 and the EMS's cap to
minimise the equivalent power

    P_eq(P_fc) = P_H2(P_fc) + s(SOC) * P_bat,term(P_demand - P_fc)

where ``P_H2`` is the hydrogen power (LHV) the stack draws to put ``P_fc`` on the bus (its
polarisation curve, the regulator's supplied hydrogen and the FC converter's efficiency), the
battery's terminal power is its bus share through the converter (``/eta`` discharging, ``*eta``
charging), and the equivalence factor follows the SOC:

    s(SOC) = s_0 + k_p * (SOC_target - SOC).

``P_demand`` is the filtered load power, as the other strategies see it (the FC takes the slow part
of the load; the battery and the UC the rest). Decisions whose battery share would exceed the EMS's
battery current limits at the nominal pack voltage are skipped. The stack model is the shipped HyPM
HD12 datasheet (:class:`components.fuel_cell.FuelCell`): the ECMS's own model of the FC, as in a
vehicle controller; a stack given other parameters in its FMU leaves it as it is.
"""

from __future__ import annotations

from ..constants import H2_LHV_J_PER_MOL, H2_MOLAR_MASS_G_PER_MOL
from ..fuel_cell import FuelCell


def hydrogen_power_table(p_fc_bus_w: list[float], converter_efficiency: float, fuel_cell: FuelCell | None = None):
    """Hydrogen power (W, LHV) the stack draws at each bus-side FC power, settled."""
    fc = fuel_cell or FuelCell()
    per_a_w = fc.h2_supplied_g_per_a_s / H2_MOLAR_MASS_G_PER_MOL * H2_LHV_J_PER_MOL
    return (per_a_w * fc.current_for_bus_power_a(p_fc_bus_w, converter_efficiency)).tolist()


class EquivalentConsumption:
    """The ECMS decision: ``__call__(soc, p_demand_w)`` gives the FC bus power (W)."""

    def __init__(
        self,
        p_fc_max_w: float,
        converter_efficiency: float,
        equivalence_factor: float,
        soc_gain: float,
        soc_target: float,
        points: int,
        v_bat_nominal_v: float,
        i_bat_discharge_max_a: float,
        i_bat_charge_max_a: float,
    ):
        self.candidates_w = [p_fc_max_w * k / (points - 1) for k in range(points)]
        self.h2_power_w = hydrogen_power_table(self.candidates_w, converter_efficiency)
        self.eta = converter_efficiency
        self.s0, self.k_p, self.soc_target = equivalence_factor, soc_gain, soc_target
        self.p_bat_bus_max_w = converter_efficiency * v_bat_nominal_v * i_bat_discharge_max_a
        self.p_bat_bus_min_w = -v_bat_nominal_v * i_bat_charge_max_a / converter_efficiency

    def equivalence_factor(self, soc: float) -> float:
        return self.s0 + self.k_p * (self.soc_target - soc)

    def __call__(self, soc: float, p_demand_w: float) -> float:
        s = self.equivalence_factor(soc)
        eta, lo, hi = self.eta, self.p_bat_bus_min_w, self.p_bat_bus_max_w
        best_p, best_cost, fallback = 0.0, None, None
        for p, h2 in zip(self.candidates_w, self.h2_power_w, strict=True):
            p_bat = p_demand_w - p
            if not lo <= p_bat <= hi:
                # the decision nearest the battery's limits, should none be within them
                miss = lo - p_bat if p_bat < lo else p_bat - hi
                if fallback is None or miss < fallback[0]:
                    fallback = (miss, p)
                continue
            cost = h2 + s * (p_bat / eta if p_bat >= 0 else p_bat * eta)
            if best_cost is None or cost < best_cost:
                best_p, best_cost = p, cost
        return best_p if best_cost is not None else fallback[1]
