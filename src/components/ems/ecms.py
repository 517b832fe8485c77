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

With a wear weight ``w`` (g of hydrogen per USD; 0 is the ECMS above) the equivalent power also
carries the money the decision wears off the stack and the pack (:mod:`components.wear`, the
shipped datasheets' coefficients), as hydrogen power at ``w``:

    P_eq += w * LHV_g * [ stack_usd(P_prev, P_fc) / T_w + pack_usd_rate(P_bat,term) ]

where the stack's wear of a start-stop cycle, charged when the stack would stop (``P_prev`` on,
``P_fc`` off: a stop commits the stack to a start later, which an instantaneous minimisation
cannot see coming), and of the power's change ``|P_fc - P_prev|`` are one-off costs spread over
the wear horizon ``T_w``, and its low- and
high-power regimes and the pack's severity-weighted throughput are rates. ``P_prev`` is the
reference the EMS gave last.

``P_demand`` is the filtered load power, as the other strategies see it (the FC takes the slow part
of the load; the battery and the UC the rest). Decisions whose battery share would exceed the EMS's
battery current limits at the nominal pack voltage are skipped. The stack model is the shipped HyPM
HD12 datasheet (:class:`components.fuel_cell.FuelCell`): the ECMS's own model of the FC, as in a
vehicle controller; a stack given other parameters in its FMU leaves it as it is.
"""

from __future__ import annotations

import math

from ..constants import H2_LHV_J_PER_MOL, H2_MOLAR_MASS_G_PER_MOL
from ..fuel_cell import FuelCell


def hydrogen_power_table(p_fc_bus_w: list[float], converter_efficiency: float, fuel_cell: FuelCell | None = None):
    """Hydrogen power (W, LHV) the stack draws at each bus-side FC power, settled."""
    fc = fuel_cell or FuelCell()
    per_a_w = fc.h2_supplied_g_per_a_s / H2_MOLAR_MASS_G_PER_MOL * H2_LHV_J_PER_MOL
    return [per_a_w * fc.settled_current_for_bus_power_a(p, converter_efficiency) for p in p_fc_bus_w]


class WearPower:
    """The wear of the stack and the pack as hydrogen power (W, LHV) at a weight in g/USD."""

    def __init__(
        self,
        weight_g_per_usd: float,
        stack_usd: float,
        pack_usd: float,
        horizon_s: float,
        converter_efficiency: float,
        v_bat_nominal_v: float,
    ):
        from ..battery import BatteryDatasheet
        from ..wear import shipped_wear_models

        self.stack, self.pack = shipped_wear_models(FuelCell().datasheet, BatteryDatasheet.default().pack().q_rated_ah)
        w_per_usd = weight_g_per_usd * H2_LHV_J_PER_MOL / H2_MOLAR_MASS_G_PER_MOL
        per_pct = w_per_usd * stack_usd / self.stack.datasheet.end_of_life_decay_pct
        self.start_j = per_pct * self.stack.per_start_pct
        self.per_change_w = per_pct * self.stack.per_cycle_pct / self.stack.cycle_w / horizon_s
        self.low_w = per_pct * self.stack.per_low_s_pct
        self.high_w = per_pct * self.stack.per_high_s_pct
        self.horizon_s = horizon_s
        self.eta = converter_efficiency
        self.pack_w_per_a = w_per_usd * pack_usd / self.pack.eol_effective_ah * self.pack.cell_per_pack / 3600.0
        self.v_bat_v = v_bat_nominal_v

    @classmethod
    def of(cls, params, weight_g_per_usd: float) -> WearPower | None:
        """The wear priced at ``weight_g_per_usd`` with the EMS's prices, horizon, converter and pack
        voltage (``params``: its parameters); None at a weight of 0, a strategy on hydrogen alone."""
        if not weight_g_per_usd > 0:
            return None
        p = params
        return cls(
            weight_g_per_usd,
            p.ecms_stack_usd,
            p.ecms_pack_usd,
            p.ecms_wear_horizon_s,
            p.converter_efficiency,
            p.ecms_v_bat_nominal_v,
        )

    def stops(self, p_previous_bus_w: float, p_bus_w: float) -> bool:
        """The move stops the stack (on before, off after): a start-stop cycle."""
        on_w = self.stack.on_w
        return p_previous_bus_w / self.eta > on_w and not p_bus_w / self.eta > on_w

    def regime_w(self, p_bus_w: float) -> float:
        """The stack's wear rate in its power regime at ``p_bus_w``: low power, high power, or none."""
        s = self.stack
        now = p_bus_w / self.eta
        if now > s.on_w and now < s.low_w:
            return self.low_w
        return self.high_w if now > s.high_w else 0.0

    def move_j(self, p_previous_bus_w: float, p_bus_w: float) -> float:
        """The one-off wear of a move, whole: its load change and, when it stops the stack, a start."""
        cost = self.per_change_w * self.horizon_s * abs(p_bus_w / self.eta - p_previous_bus_w / self.eta)
        if self.stops(p_previous_bus_w, p_bus_w):
            cost += self.start_j
        return cost

    def stack_w(self, p_previous_bus_w: float, p_bus_w: float) -> float:
        """The stack's wear of a decision as a power: the move's one-off wear spread over the wear
        horizon, and the regime's rate."""
        cost = self.per_change_w * abs(p_bus_w / self.eta - p_previous_bus_w / self.eta)
        if self.stops(p_previous_bus_w, p_bus_w):
            cost += self.start_j / self.horizon_s
        return cost + self.regime_w(p_bus_w)

    def pack_w(self, p_bat_terminal_w: float) -> float:
        current = abs(p_bat_terminal_w) / self.v_bat_v
        sigma = math.exp(self.pack.sigma_per_c_rate * current / self.pack.pack_capacity_ah)
        return self.pack_w_per_a * sigma * current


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
        wear: WearPower | None = None,
    ):
        self.wear = wear
        self.candidates_w = [p_fc_max_w * k / (points - 1) for k in range(points)]
        self.h2_power_w = hydrogen_power_table(self.candidates_w, converter_efficiency)
        self.eta = converter_efficiency
        self.s0, self.k_p, self.soc_target = equivalence_factor, soc_gain, soc_target
        self.p_bat_bus_max_w = converter_efficiency * v_bat_nominal_v * i_bat_discharge_max_a
        self.p_bat_bus_min_w = -v_bat_nominal_v * i_bat_charge_max_a / converter_efficiency

    def equivalence_factor(self, soc: float) -> float:
        return self.s0 + self.k_p * (self.soc_target - soc)

    def __call__(self, soc: float, p_demand_w: float, p_previous_w: float = 0.0) -> float:
        s = self.equivalence_factor(soc)
        wear = self.wear
        eta, lo, hi = self.eta, self.p_bat_bus_min_w, self.p_bat_bus_max_w
        best_p, best_cost, fallback = 0.0, None, None
        for p, h2 in zip(self.candidates_w, self.h2_power_w, strict=True):
            p_bat = p_demand_w - p
            if not lo <= p_bat <= hi:
                # the decision nearest the battery's limits, should none be within them (with the
                # wear weighed in watts beside the watts missed: braking beyond the pack's charge
                # limit does not stop a stack the stop would cost more than the UC's extra charge)
                miss = lo - p_bat if p_bat < lo else p_bat - hi
                if wear is not None:
                    miss += wear.stack_w(p_previous_w, p)
                if fallback is None or miss < fallback[0]:
                    fallback = (miss, p)
                continue
            p_term = p_bat / eta if p_bat >= 0 else p_bat * eta
            cost = h2 + s * p_term
            if wear is not None:
                cost += wear.stack_w(p_previous_w, p) + wear.pack_w(p_term)
            if best_cost is None or cost < best_cost:
                best_p, best_cost = p, cost
        return best_p if best_cost is not None else fallback[1]


STRATEGY = "ecms"


def make(params, surface=None, network=None):
    """The ECMS of the EMS's ``ecms_*`` parameters (health-aware when its wear weight is positive)."""
    p = params
    wear = WearPower.of(p, p.ecms_wear_weight_g_per_usd)
    ecms = EquivalentConsumption(
        p.p_fc_max_w,
        p.converter_efficiency,
        p.ecms_equivalence_factor,
        p.ecms_soc_gain,
        p.ecms_soc_target,
        p.ecms_points,
        p.ecms_v_bat_nominal_v,
        p.i_bat_discharge_max_a,
        p.i_bat_charge_max_a,
        wear,
    )

    def decide(state, soc_bat: float) -> float:
        return ecms(soc_bat, state.p_load_filtered_w, state.p_fc_previous_w)

    decide.ecms = ecms
    return decide
