"""Model-predictive EMS: at each plan, the FC bus powers over a receding horizon that minimise the
hydrogen, the value of the charge the battery gives or takes, and (with a wear weight) the stack's
and the pack's wear, from a predicted load; the first move is applied until the next plan.

The horizon is ``mpc_horizon_s`` in stages of ``mpc_step_s`` (the plan period too); each stage
chooses ``P_fc`` from ``mpc_points`` bus powers between 0 and the EMS's cap. The stage cost (J of
hydrogen power, LHV) is

    [ P_H2(P_fc) + s(SOC_0) * P_bat,term(L_k - P_fc) + wear ] * dt

with the ECMS's hydrogen table, battery terminal power and value of charge ``s(SOC) = s_0 + k_p
(SOC_target - SOC)`` (:mod:`components.ems.ecms`, its ``ecms_*`` parameters: one value of charge
for both strategies). That value is the terminal SOC cost's slope at the present SOC: the SOC a
horizon of tens of seconds moves (at most ``80 A * 20 s / 40 Ah``, 1.1 points) is too small for
its curvature to matter, so the SOC is not a state of the plan. What couples the stages is what
the FC's history costs: the slew limit ``mpc_slew_w_per_s`` (the most the bus power may change per
second; 0: none) and, with ``mpc_wear_weight_g_per_usd`` > 0, the stack's start-stop and
load-change wear, one-off costs charged whole, beside its regime and the pack's throughput rates
(:class:`components.ems.ecms.WearPower`). The plan is a dynamic program over the stages with the
previous stage's power as its state: ``N * points^2`` stage costs, a few milliseconds.

Without the slew limit and the wear the stages decouple, and the first move is the ECMS's decision
on the first stage's predicted load: the horizon then changes nothing, which the docs' tables show.

Predictors (``mpc_predictor``), from what the EMS sees online or, for the bound, the cycle itself:

* ``constant``: the filtered load held over the horizon;
* ``exponential``: the filtered load relaxing to its long-run mean with the time constant
  ``mpc_predictor_time_constant_s`` (the exponentially varying demand of Borhan et al., IEEE TCST
  20(3), 2012, with the mean as its end);
* ``trend``: the filtered load extrapolated at its present rate of change (the constant-acceleration
  predictor applied to the load), the rate itself filtered;
* ``preview``: the load the drive cycle will draw (``preview``, a function of the interval), the
  perfect-preview bound.
"""

from __future__ import annotations

import math
import time

from .ecms import WearPower, hydrogen_power_table

STRATEGY = "mpc"
PREDICTORS = ("constant", "exponential", "trend", "preview")
DEFAULT_PREDICTOR = "exponential"
MISS_PENALTY = 100.0
"""W of hydrogen power a plan is charged per W of battery share beyond the pack's limits."""


class HorizonPlanner:
    """One plan: ``first_move(loads_w, soc, p_previous_w)`` gives the first stage's FC bus power."""

    def __init__(self, params, wear: WearPower | None = None):
        p = params
        self.dt = p.mpc_step_s
        self.stages = max(1, round(p.mpc_horizon_s / p.mpc_step_s))
        self.candidates_w = [p.p_fc_max_w * k / (p.mpc_points - 1) for k in range(p.mpc_points)]
        self.h2_w = hydrogen_power_table(self.candidates_w, p.converter_efficiency)
        self.eta = p.converter_efficiency
        self.s0, self.k_p, self.soc_target = p.ecms_equivalence_factor, p.ecms_soc_gain, p.ecms_soc_target
        self.k_i = p.mpc_soc_integral_gain_per_s
        self.lo = -p.ecms_v_bat_nominal_v * p.i_bat_charge_max_a / p.converter_efficiency
        self.hi = p.converter_efficiency * p.ecms_v_bat_nominal_v * p.i_bat_discharge_max_a
        self.slew_w = p.mpc_slew_w_per_s * p.mpc_step_s if p.mpc_slew_w_per_s > 0 else math.inf
        self.wear = wear
        n = len(self.candidates_w)
        spacing = self.candidates_w[1] - self.candidates_w[0]
        # which moves a stage may make from each power of the stage before (the slew limit, with
        # half a grid spacing of slack so that a limit between two powers keeps the nearer one)
        self.moves = [
            [i for i in range(n) if abs(self.candidates_w[i] - self.candidates_w[j]) <= self.slew_w + 0.5 * spacing]
            for j in range(n)
        ]
        # the stack's wear of a move, charged whole: a start-stop cycle (when the stack stops, as
        # the ECMS charges it) and the load change
        self.move_j = [[self._move_j(self.candidates_w[j], self.candidates_w[i]) for i in range(n)] for j in range(n)]

    def _move_j(self, p_before_w: float, p_w: float) -> float:
        return self.wear.move_j(p_before_w, p_w) if self.wear is not None else 0.0

    def stage_costs(self, load_w: float, s: float) -> list[float]:
        """Each power's cost on a stage of load ``load_w`` (J). A battery share beyond the pack's
        limits is charged at its nearest limit plus :data:`MISS_PENALTY` times the power missed
        (which the UC and the bus protection would have to take), so that a plan always exists and
        moves towards the powers the pack can take."""
        eta, lo, hi, dt, wear = self.eta, self.lo, self.hi, self.dt, self.wear
        costs = []
        for p, h2 in zip(self.candidates_w, self.h2_w, strict=True):
            wanted = load_w - p
            p_bat = min(max(wanted, lo), hi)
            p_term = p_bat / eta if p_bat >= 0 else p_bat * eta
            cost = h2 + s * p_term + MISS_PENALTY * abs(wanted - p_bat)
            if wear is not None:
                cost += wear.regime_w(p) + wear.pack_w(p_term)
            costs.append(cost * dt)
        return costs

    def value_of_charge(self, soc: float, soc_error_integral_s: float = 0.0) -> float:
        """``s = s_0 + k_p (SOC_target - SOC) + k_i * integral of (SOC_target - SOC) dt``, the
        integral term within half of ``s_0`` either way (it cannot wind up beyond what a cycle's
        charge balance needs)."""
        integral = min(max(self.k_i * soc_error_integral_s, -0.5 * self.s0), 0.5 * self.s0)
        return self.s0 + self.k_p * (self.soc_target - soc) + integral

    def first_move(
        self, loads_w: list[float], soc: float, p_previous_w: float, soc_error_integral_s: float = 0.0
    ) -> float:
        """The plan's first stage: dynamic programming backwards over the stages (loads ``loads_w``,
        one per stage), the previous stage's power the state, from the EMS's last reference."""
        s = self.value_of_charge(soc, soc_error_integral_s)
        n = len(self.candidates_w)
        moves, move_j = self.moves, self.move_j
        value = [0.0] * n  # cost-to-go after the last stage
        for k in range(len(loads_w) - 1, 0, -1):
            stage = self.stage_costs(loads_w[k], s)
            after = [stage[i] + value[i] for i in range(n)]
            value = [min(after[i] + move_j[j][i] for i in moves[j]) for j in range(n)]
        stage = self.stage_costs(loads_w[0], s)
        best, best_cost = 0, math.inf
        for i, p in enumerate(self.candidates_w):
            if abs(p - p_previous_w) > self.slew_w + 0.5 * (self.candidates_w[1] - self.candidates_w[0]):
                continue
            cost = stage[i] + value[i] + self._move_j(p_previous_w, p)
            if cost < best_cost:
                best, best_cost = i, cost
        move = self.candidates_w[best]
        return min(max(move, p_previous_w - self.slew_w), p_previous_w + self.slew_w)


def predicted_loads(params, state, predictor: str, preview=None) -> list[float]:
    """The load (W) on each stage of the horizon that starts at ``state.time_s``."""
    dt = params.mpc_step_s
    n = max(1, round(params.mpc_horizon_s / dt))
    now = state.p_load_filtered_w
    if predictor == "constant":
        return [now] * n
    if predictor == "exponential":
        tau, mean = params.mpc_predictor_time_constant_s, state.p_load_mean_w
        return [mean + (now - mean) * math.exp(-(k + 0.5) * dt / tau) for k in range(n)]
    if predictor == "trend":
        return [now + state.p_load_rate_w_per_s * (k + 0.5) * dt for k in range(n)]
    t = state.time_s
    return [preview(t + k * dt, t + (k + 1) * dt) for k in range(n)]


def make(params, surface=None, network=None, predictor: str = DEFAULT_PREDICTOR, preview=None):
    """The MPC of the EMS's ``mpc_*`` parameters with ``predictor`` (``preview``: the load's mean
    over an interval, ``preview(t0, t1)``, for the ``preview`` predictor)."""
    from ..parameters import ParameterError

    if predictor not in PREDICTORS:
        raise ParameterError("mpc_predictor", f"unknown predictor '{predictor}'; valid: {', '.join(PREDICTORS)}")
    if predictor == "preview" and preview is None:
        raise ParameterError("preview_cycle", "the preview predictor needs the cycle the EMS is given ('' gives none)")
    p = params
    planner = HorizonPlanner(p, WearPower.of(p, p.mpc_wear_weight_g_per_usd))

    def decide(state, soc_bat: float) -> float:
        if state.time_s + 1e-9 >= state.plan_next_s:
            started = time.perf_counter()
            loads = predicted_loads(p, state, predictor, preview)
            if state.decisions:  # the SOC error since the last plan, held over its period
                state.soc_error_integral_s += (p.ecms_soc_target - soc_bat) * p.mpc_step_s
            state.plan_p_fc_w = planner.first_move(loads, soc_bat, state.p_fc_previous_w, state.soc_error_integral_s)
            state.plan_next_s = state.time_s + p.mpc_step_s
            state.decisions += 1
            decide.last_wall_time_s = time.perf_counter() - started
        return state.plan_p_fc_w

    decide.last_wall_time_s = 0.0
    decide.planner = planner
    return decide
