"""Ultracapacitor module: the MathWorks "Supercapacitor" block, Stern model (Appendix A-2).

With the stored charge Q_T (C) and the terminal current i (A, positive when discharging):

    V = alpha*Q_T + beta*asinh(lambda*Q_T) - R*i
    alpha  = Ns*r / (Np*Nc*eps*Ai)                 (Helmholtz layer)
    beta   = 2*Ns*Nc*R*T / (F*Np)                  (Gouy-Chapman diffuse layer)
    lambda = 1 / (Nc^2 * Ai * sqrt(8*R*T*eps*c)),  c = 1 / (8*N_A*r^3)

The interfacial area Ai is set so that the Helmholtz capacitance of the module equals its rated
capacitance, ``Ai = Ns*r*C / (Np*Nc*eps)``. The initial charge is found by inverting V(Q_T) at the
initial open-circuit voltage (not C*V, which would overstate it by the diffuse-layer voltage).

Self-discharge acts only while the module is at rest (``|i| <= rest_current_a``): the charge
then leaks at ``C*rate_k`` through a first-order lag of time constant R*C, where the voltage
rate rate_k depends on the time since the current stopped (three stages, eq. A.11).

The module sits directly on the DC bus and closes its node: ``i = i_load - i_fc_bus - i_bat_bus``.
SOC is reported as Q_T / (C * V_max).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .constants import (
    AVOGADRO_PER_MOL,
    FARADAY_C_PER_MOL,
    GAS_CONSTANT_J_PER_MOL_K,
    ZERO_CELSIUS_K,
)
from .numerics import bracketed_root
from .parameters import (
    ParameterError,
    dataclass_from_table,
    load_table,
    require_count,
    require_non_negative,
    require_positive,
)

DATA_FILE = "ultracapacitor_bcap1200.toml"


@dataclass(frozen=True)
class UltracapacitorDatasheet:
    c_rated_f: float
    esr_ohm: float
    v_rated_v: float
    v_max_v: float
    v_surge_v: float
    n_series: int
    n_parallel: int
    temperature_c: float
    n_layers: int
    molecular_radius_m: float
    permittivity_f_per_m: float
    leakage_rate_1_v_per_s: float
    leakage_rate_2_v_per_s: float
    leakage_rate_3_v_per_s: float
    leakage_stage_1_end_s: float
    leakage_stage_2_end_s: float
    rest_current_a: float
    v_init_v: float

    @classmethod
    def default(cls, **overrides) -> UltracapacitorDatasheet:
        return dataclass_from_table(cls, load_table(DATA_FILE), **overrides)


@dataclass(frozen=True)
class UltracapacitorConstants:
    area_m2: float
    alpha_v_per_c: float
    beta_v: float
    lambda_per_c: float
    q_init_c: float


def _validate(ds: UltracapacitorDatasheet) -> None:
    for name in ("c_rated_f", "v_rated_v", "v_max_v", "molecular_radius_m", "permittivity_f_per_m"):
        require_positive(name, getattr(ds, name))
    for name in ("n_series", "n_parallel", "n_layers"):
        require_count(name, getattr(ds, name))
    for name in (
        "esr_ohm",
        "leakage_rate_1_v_per_s",
        "leakage_rate_2_v_per_s",
        "leakage_rate_3_v_per_s",
        "leakage_stage_1_end_s",
        "rest_current_a",
        "v_init_v",
    ):
        require_non_negative(name, getattr(ds, name))
    if ds.leakage_stage_2_end_s < ds.leakage_stage_1_end_s:
        raise ParameterError("leakage_stage_2_end_s", "must not be before leakage_stage_1_end_s")
    if ds.temperature_c + ZERO_CELSIUS_K <= 0:
        raise ParameterError("temperature_c", f"below absolute zero: {ds.temperature_c}")
    if ds.v_init_v > ds.v_max_v:
        raise ParameterError("v_init_v", f"{ds.v_init_v} V exceeds v_max_v {ds.v_max_v} V")
    if ds.v_surge_v < ds.v_max_v:
        raise ParameterError("v_surge_v", f"{ds.v_surge_v} V is below v_max_v {ds.v_max_v} V")


def extract_constants(ds: UltracapacitorDatasheet) -> UltracapacitorConstants:
    _validate(ds)
    r, f = GAS_CONSTANT_J_PER_MOL_K, FARADAY_C_PER_MOL
    t_k = ds.temperature_c + ZERO_CELSIUS_K
    eps, rad = ds.permittivity_f_per_m, ds.molecular_radius_m
    area = ds.n_series * rad * ds.c_rated_f / (ds.n_parallel * ds.n_layers * eps)
    alpha = ds.n_series * rad / (ds.n_parallel * ds.n_layers * eps * area)
    beta = 2 * ds.n_series * ds.n_layers * r * t_k / (f * ds.n_parallel)
    concentration = 1.0 / (8 * AVOGADRO_PER_MOL * rad**3)
    lam = 1.0 / (ds.n_layers**2 * area * math.sqrt(8 * r * t_k * eps * concentration))
    constants = UltracapacitorConstants(area, alpha, beta, lam, 0.0)
    q_init = charge_at_voltage(constants, ds.v_init_v)
    return UltracapacitorConstants(area, alpha, beta, lam, q_init)


def open_circuit_voltage(c: UltracapacitorConstants, q_c: float) -> float:
    return c.alpha_v_per_c * q_c + c.beta_v * math.asinh(c.lambda_per_c * q_c)


def stored_energy_j(c: UltracapacitorConstants, q_c: float) -> float:
    """Energy stored at charge ``q_c``: the integral of V(Q) dQ from 0, in closed form,
    alpha*Q^2/2 + beta*(Q*asinh(lambda*Q) - (sqrt(1 + (lambda*Q)^2) - 1)/lambda)."""
    x = c.lambda_per_c * q_c
    return 0.5 * c.alpha_v_per_c * q_c * q_c + c.beta_v * (
        q_c * math.asinh(x) - (math.sqrt(1.0 + x * x) - 1.0) / c.lambda_per_c
    )


def charge_at_voltage(c: UltracapacitorConstants, v_oc_v: float) -> float:
    """Invert the (strictly increasing) open-circuit voltage V(Q_T)."""
    if v_oc_v <= 0:
        return 0.0
    upper = v_oc_v / c.alpha_v_per_c
    return bracketed_root(lambda q: open_circuit_voltage(c, q) - v_oc_v, 0.0, upper, xtol=1e-10)


@dataclass(slots=True)
class UltracapacitorState:
    q_c: float = 0.0
    rest_time_s: float = 0.0
    """Time since the current stopped (0 while current flows)."""
    i_leak_a: float = 0.0
    """Self-discharge current after its R*C lag."""
    e_terminal_j: float = 0.0
    """Energy delivered at the terminals so far (the open-circuit voltage at the step's mean of the
    charge's two ends, less the ESR drop, times the current held over each step)."""
    e_loss_j: float = 0.0
    """ESR and self-discharge loss so far."""


@dataclass(slots=True)
class UltracapacitorOutputs:
    v_bus_v: float
    i_uc_a: float
    soc: float
    v_oc_v: float
    p_uc_w: float
    limit_active: bool = False
    e_stored_j: float = 0.0
    """Energy stored, the integral of the open-circuit voltage over the charge."""
    p_loss_w: float = 0.0
    """Loss in the ESR (ESR*i^2) plus the self-discharge (V_oc*i_leak)."""
    e_terminal_j: float = 0.0
    e_loss_j: float = 0.0
    """Empty and discharged further, or at its surge voltage and charged further: the charge stays
    at its bound and the current that still flows is not stored."""


class Ultracapacitor:
    def __init__(self, datasheet: UltracapacitorDatasheet | None = None):
        self.datasheet = datasheet or UltracapacitorDatasheet.default()
        self.constants = extract_constants(self.datasheet)
        self._tau_leak_s = max(self.datasheet.esr_ohm * self.datasheet.c_rated_f, 1e-12)
        self._q_full_c = self.datasheet.c_rated_f * self.datasheet.v_max_v
        self._q_surge_c = charge_at_voltage(self.constants, self.datasheet.v_surge_v)

    def initial_state(self, v_init_v: float | None = None) -> UltracapacitorState:
        if v_init_v is None:
            return UltracapacitorState(q_c=self.constants.q_init_c)
        require_non_negative("v_init_v", v_init_v)
        return UltracapacitorState(q_c=charge_at_voltage(self.constants, v_init_v))

    @staticmethod
    def node_current(i_load_a: float, i_fc_bus_a: float, i_bat_bus_a: float) -> float:
        """Kirchhoff's current law at the bus: what the converters do not supply, the UC does."""
        return i_load_a - i_fc_bus_a - i_bat_bus_a

    def _leak_rate_v_per_s(self, rest_time_s: float) -> float:
        ds = self.datasheet
        if rest_time_s <= ds.leakage_stage_1_end_s:
            return ds.leakage_rate_1_v_per_s
        if rest_time_s <= ds.leakage_stage_2_end_s:
            return ds.leakage_rate_2_v_per_s
        return ds.leakage_rate_3_v_per_s

    def step(self, state: UltracapacitorState, i_uc_a: float, dt_s: float) -> None:
        """Advance over ``dt_s`` with the terminal current (positive discharging) held."""
        if abs(i_uc_a) <= self.datasheet.rest_current_a:
            target = self.datasheet.c_rated_f * self._leak_rate_v_per_s(state.rest_time_s)
            state.i_leak_a += (target - state.i_leak_a) * -math.expm1(-dt_s / self._tau_leak_s)
            state.rest_time_s += dt_s
            drain = i_uc_a + state.i_leak_a
        else:
            state.rest_time_s = 0.0
            state.i_leak_a = 0.0
            drain = i_uc_a
        q_before = state.q_c
        state.q_c = min(max(state.q_c - drain * dt_s, 0.0), self._q_surge_c)
        v_mean = 0.5 * (
            open_circuit_voltage(self.constants, q_before) + open_circuit_voltage(self.constants, state.q_c)
        )
        esr = self.datasheet.esr_ohm
        state.e_terminal_j += (v_mean - esr * i_uc_a) * i_uc_a * dt_s
        state.e_loss_j += (esr * i_uc_a * i_uc_a + v_mean * (drain - i_uc_a)) * dt_s

    def outputs(self, state: UltracapacitorState, i_uc_a: float) -> UltracapacitorOutputs:
        v_oc = open_circuit_voltage(self.constants, state.q_c)
        v = v_oc - self.datasheet.esr_ohm * i_uc_a
        at_limit = (state.q_c <= 0.0 and i_uc_a > 0.0) or (state.q_c >= self._q_surge_c and i_uc_a < 0.0)
        return UltracapacitorOutputs(
            v_bus_v=v,
            i_uc_a=i_uc_a,
            soc=state.q_c / self._q_full_c,
            v_oc_v=v_oc,
            p_uc_w=v * i_uc_a,
            limit_active=at_limit,
            e_stored_j=stored_energy_j(self.constants, state.q_c),
            p_loss_w=self.datasheet.esr_ohm * i_uc_a * i_uc_a + v_oc * state.i_leak_a,
            e_terminal_j=state.e_terminal_j,
            e_loss_j=state.e_loss_j,
        )
