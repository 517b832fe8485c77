"""The EMS: low-pass filtered load, a strategy for the FC power, the SOC supervision, and the
limits sent to the converters (thesis Sec. 4.7).

Strategies (``EMS.strategy``), each a module that registers itself
(:mod:`components.ems.registry`):

* ``flc``: the Mamdani fuzzy controller of Table IV-13 on (battery SOC, filtered load power)
  (:mod:`components.ems.fuzzy`);
* ``rule``: a thermostat baseline (:mod:`components.ems.rule`);
* ``ann``: the feed-forward network trained from ``flc`` (:mod:`components.ems.ann`), on the same
  inputs;
* ``ecms``: the equivalent consumption minimisation with SOC feedback (:mod:`components.ems.ecms`)
  on the same inputs.

Outputs: ``p_fc_ref_w`` (bus-side FC power), ``i_fc_max_a = p_fc_ref_w / (v_fc_v * 0.88)`` capped
at the FC rating, and the battery's discharge and charge limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..parameters import (
    ParameterError,
    data_files,
    dataclass_from_table,
    load_table,
    require_count,
    require_in_range,
    require_non_negative,
    require_positive,
)
from .ann import SHIPPED_WEIGHTS_FILE
from .fuzzy import FuzzySurface
from .registry import strategy_modules, strategy_names
from .supervisor import MODE_FULL, MODE_NORMAL, MODE_RECHARGING, next_mode

DATA_FILE = "ems.toml"
ANN_WEIGHTS_FILE = SHIPPED_WEIGHTS_FILE
"""The shipped network, trained from flc by ``python -m orchestrator train-ann``."""
NAMED_NETWORKS = {"": ANN_WEIGHTS_FILE, "thesis": "ann_ems_thesis.json", "calibrated": "ann_ems_calibrated.json"}
"""``ann_weights_file`` values that name a shipped network: the default small one, the
thesis-sized (80, 60, 30) network (Sec. 4.7.4) trained over the SOC band 60-90 % (docs/tuning.md),
and the network trained from the calibrated fuzzy system (docs/flc-calibration.md)."""
NAMED_POLICIES = {"": "ems_learned.json"}
"""``learned_policy_file`` values that name a shipped policy: the one ``train-policy`` made on UDDS and
WLTC (docs/predictive-and-learning.md)."""
NAMED_RULES = {"": "ems_fuzzy.toml", "calibrated": "ems_fuzzy_calibrated.toml"}
"""``fuzzy_rules_file`` values that name a shipped fuzzy system: the default design (the sets
derived from Sec. 4.7.2, which keeps the claims with the least hydrogen) and the sets calibrated to
the thesis's published operating points (``python -m orchestrator calibrate-flc``, docs/flc-calibration.md)."""
STRATEGIES = strategy_names()
"""Every registered strategy's name (:mod:`components.ems.registry`)."""


def shipped_file(value: str, named: dict[str, str], data_dir=None):
    """The file a ``fuzzy_rules_file`` or ``ann_weights_file`` value selects: a shipped one by its
    name (from ``data_dir``, default the package's data) or the value itself as a path."""
    from pathlib import Path

    if value in named:
        return (Path(data_dir) if data_dir is not None else data_files()) / named[value]
    return Path(value)


@dataclass(frozen=True)
class EmsParameters:
    load_filter_time_constant_s: float
    soc_min: float
    soc_recharge_on: float
    soc_nominal: float
    soc_max: float
    charging_power_w: float
    converter_efficiency: float
    p_fc_max_w: float
    i_fc_limit_a: float
    i_bat_discharge_max_a: float
    i_bat_charge_max_a: float
    rule_soc_on: float
    rule_soc_off: float
    rule_p_on_w: float
    ecms_equivalence_factor: float
    ecms_soc_gain: float
    ecms_soc_target: float
    ecms_points: int
    ecms_v_bat_nominal_v: float
    ecms_wear_weight_g_per_usd: float
    ecms_stack_usd: float
    ecms_pack_usd: float
    ecms_wear_horizon_s: float
    mpc_horizon_s: float
    mpc_step_s: float
    mpc_points: int
    mpc_slew_w_per_s: float
    mpc_predictor_time_constant_s: float
    mpc_mean_time_constant_s: float
    mpc_wear_weight_g_per_usd: float
    mpc_soc_integral_gain_per_s: float

    @classmethod
    def default(cls, **overrides) -> EmsParameters:
        return dataclass_from_table(cls, load_table(DATA_FILE), **overrides)

    def validate(self) -> None:
        require_positive("load_filter_time_constant_s", self.load_filter_time_constant_s)
        for name in ("soc_min", "soc_recharge_on", "soc_nominal", "soc_max", "rule_soc_on", "rule_soc_off"):
            require_in_range(name, getattr(self, name), 0.0, 1.0)
        if not self.soc_min < self.soc_nominal < self.soc_max:
            raise ParameterError(
                "soc_nominal",
                f"must satisfy soc_min {self.soc_min} < soc_nominal {self.soc_nominal} < soc_max {self.soc_max}",
            )
        if not self.soc_min <= self.soc_recharge_on < self.soc_nominal:
            raise ParameterError(
                "soc_recharge_on",
                f"must satisfy soc_min {self.soc_min} <= soc_recharge_on {self.soc_recharge_on} "
                f"< soc_nominal {self.soc_nominal}",
            )
        if not self.rule_soc_on < self.rule_soc_off:
            raise ParameterError("rule_soc_off", f"must exceed rule_soc_on {self.rule_soc_on}")
        require_in_range("converter_efficiency", self.converter_efficiency, 1e-3, 1.0)
        require_positive("p_fc_max_w", self.p_fc_max_w)
        for name in ("charging_power_w", "i_fc_limit_a", "i_bat_discharge_max_a", "i_bat_charge_max_a", "rule_p_on_w"):
            require_non_negative(name, getattr(self, name))
        if self.rule_p_on_w > self.p_fc_max_w:
            raise ParameterError("rule_p_on_w", f"exceeds p_fc_max_w {self.p_fc_max_w}")
        require_positive("ecms_equivalence_factor", self.ecms_equivalence_factor)
        require_non_negative("ecms_soc_gain", self.ecms_soc_gain)
        require_in_range("ecms_soc_target", self.ecms_soc_target, 0.0, 1.0)
        require_count("ecms_points", self.ecms_points)
        if self.ecms_points < 2:
            raise ParameterError("ecms_points", f"must be at least 2, got {self.ecms_points}")
        require_positive("ecms_v_bat_nominal_v", self.ecms_v_bat_nominal_v)
        for name in ("ecms_wear_weight_g_per_usd", "ecms_stack_usd", "ecms_pack_usd"):
            require_non_negative(name, getattr(self, name))
        require_positive("ecms_wear_horizon_s", self.ecms_wear_horizon_s)
        for name in ("mpc_horizon_s", "mpc_step_s", "mpc_predictor_time_constant_s", "mpc_mean_time_constant_s"):
            require_positive(name, getattr(self, name))
        if self.mpc_step_s > self.mpc_horizon_s:
            raise ParameterError(
                "mpc_step_s", f"{self.mpc_step_s:g} s is longer than mpc_horizon_s {self.mpc_horizon_s:g} s"
            )
        if self.mpc_horizon_s / self.mpc_step_s > 3600:
            raise ParameterError(
                "mpc_horizon_s", f"{self.mpc_horizon_s:g} s of {self.mpc_step_s:g} s stages: at most 3600 stages"
            )
        require_count("mpc_points", self.mpc_points)
        if not 2 <= self.mpc_points <= 201:
            raise ParameterError("mpc_points", f"must be between 2 and 201, got {self.mpc_points}")
        for name in ("mpc_slew_w_per_s", "mpc_wear_weight_g_per_usd", "mpc_soc_integral_gain_per_s"):
            require_non_negative(name, getattr(self, name))


@dataclass(slots=True)
class EmsState:
    p_load_filtered_w: float = 0.0
    mode: int = MODE_NORMAL
    rule_on: int = 0
    p_fc_previous_w: float = 0.0
    """The FC reference given last (the health-aware ECMS's start and load-change terms)."""
    time_s: float = 0.0
    """Time since the start of the run (the preview predictor's clock, the plans' schedule)."""
    p_load_mean_w: float = 0.0
    """The load's long-run mean (``mpc_mean_time_constant_s``), the exponential predictor's end."""
    p_load_rate_w_per_s: float = 0.0
    """The filtered load's rate of change, itself filtered (the trend predictor)."""
    plan_p_fc_w: float = 0.0
    """The MPC's first move, held until its next plan."""
    plan_next_s: float = 0.0
    """When the MPC plans next."""
    decisions: int = 0
    """Plans made so far."""
    soc_error_integral_s: float = 0.0
    """The MPC's integral of (SOC target - SOC) over time (its value of charge's integral term)."""
    p_fc_request_w: float = 0.0
    """The FC bus power asked for from outside (the ``external`` strategy's input)."""
    p_load_w: float = 0.0
    """The load power of the last step (the ``learned`` strategy's feature)."""
    v_bus_v: float = 300.0
    """The bus voltage of the last step (the ``learned`` strategy's feature)."""


@dataclass(slots=True)
class EmsOutputs:
    p_fc_ref_w: float
    i_fc_max_a: float
    i_bat_max_a: float
    i_bat_chg_max_a: float
    p_load_filtered_w: float
    supervisor_mode: int


class EnergyManager:
    def __init__(
        self,
        params: EmsParameters | None = None,
        strategy: str = "flc",
        surface: FuzzySurface | None = None,
        network=None,
        **options,
    ):
        """``options``: what the strategy's ``make`` takes beside its parameters (the MPC's
        ``predictor`` and ``preview``)."""
        self.params = params or EmsParameters.default()
        self.params.validate()
        registered = strategy_modules()
        if strategy not in registered:
            raise ParameterError("strategy", f"unknown strategy '{strategy}'; valid: {', '.join(registered)}")
        self.strategy = strategy
        self.decide = registered[strategy].make(self.params, surface=surface, network=network, **options)
        """The strategy's decision: (state, battery SOC) -> FC bus power before the supervision."""

    def initial_state(self, p_load_w: float, soc_bat: float) -> EmsState:
        p = self.params
        mode = next_mode(MODE_NORMAL, soc_bat, p.soc_recharge_on, p.soc_nominal, p.soc_max)
        rule_on = int(soc_bat < 0.5 * (p.rule_soc_on + p.rule_soc_off))
        return EmsState(
            p_load_filtered_w=p_load_w, mode=mode, rule_on=rule_on, p_load_mean_w=p_load_w, p_load_w=p_load_w
        )

    def fc_power_w(self, state: EmsState, soc_bat: float) -> float:
        """The strategy's FC power before the supervision."""
        return self.decide(state, soc_bat)

    def step(self, state: EmsState, p_load_w: float, soc_bat: float, dt_s: float) -> None:
        """Advance the load filter and the latched modes over ``dt_s`` with the inputs held."""
        p = self.params
        k = -math.expm1(-dt_s / p.load_filter_time_constant_s)
        before = state.p_load_filtered_w
        state.p_load_filtered_w += (p_load_w - before) * k
        state.p_load_w = p_load_w
        state.time_s += dt_s
        state.p_load_mean_w += (p_load_w - state.p_load_mean_w) * -math.expm1(-dt_s / p.mpc_mean_time_constant_s)
        if dt_s > 0:
            rate = (state.p_load_filtered_w - before) / dt_s
            k_rate = -math.expm1(-dt_s / p.mpc_predictor_time_constant_s)
            state.p_load_rate_w_per_s += (rate - state.p_load_rate_w_per_s) * k_rate
        state.mode = next_mode(state.mode, soc_bat, p.soc_recharge_on, p.soc_nominal, p.soc_max)
        if soc_bat < p.rule_soc_on:
            state.rule_on = 1
        elif soc_bat > p.rule_soc_off:
            state.rule_on = 0

    def outputs(self, state: EmsState, soc_bat: float, v_fc_v: float) -> EmsOutputs:
        p = self.params
        p_fc = self.fc_power_w(state, soc_bat)
        if state.mode == MODE_RECHARGING:
            p_fc += p.charging_power_w
        p_fc = min(max(p_fc, 0.0), p.p_fc_max_w)
        # a stack voltage that is not up yet (a master starting its inputs at 0) allows no FC current
        i_fc_max = min(p_fc / (v_fc_v * p.converter_efficiency), p.i_fc_limit_a) if v_fc_v > 0 else 0.0
        charge_limit = 0.0 if state.mode == MODE_FULL else p.i_bat_charge_max_a
        return EmsOutputs(
            p_fc_ref_w=p_fc,
            i_fc_max_a=i_fc_max,
            i_bat_max_a=p.i_bat_discharge_max_a,
            i_bat_chg_max_a=charge_limit,
            p_load_filtered_w=state.p_load_filtered_w,
            supervisor_mode=state.mode,
        )
