"""Li-ion battery: the MathWorks "Battery" block, lithium-ion type (Tremblay-Dessaint; Appendix A-3).

With the extracted charge ``it`` (Ah), the filtered current ``i*`` (A) and the terminal current
``i`` (A, positive when discharging):

    discharge (i* >= 0):  V = E0 - K*Q/(Q-it)*i*       - K*Q/(Q-it)*it + A*exp(-B*it) - R*i
    charge    (i* <  0):  V = E0 - K*Q/(it+0.1*Q)*i*   - K*Q/(Q-it)*it + A*exp(-B*it) - R*i

(the thesis swaps the two labels and drops the -R*i term). SOC = 1 - it/Q.

Parameter extraction, the MathWorks way, from the datasheet points of Table IV-3:
``B = 3/Q_exp``; E0, K, A from the linear system through the fully charged point (where the
block's polarisation term K*Q/(Q-it)*it vanishes and the resistive term is evaluated as -R*i,
without the K*i* term), the end of the exponential zone and the nominal point, all at the nominal
discharge current; the maximum capacity ``Q = lambda * Q_rated`` with lambda the smallest value
on a 0.001 grid for which the voltage at the rated capacity (nominal current) is still at or
above the cut-off ``cutoff_fraction * V_nom``.

The "response time" T_r of the datasheet is the 95 % settling time of the voltage after a current
step: the current filter is first order with time constant T_r/3.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .numerics import bracketed_root, solve_linear
from .parameters import (
    ParameterError,
    dataclass_from_table,
    load_table,
    require_in_range,
    require_non_negative,
    require_positive,
)

DATA_FILE = "battery_valence_u1_12xp.toml"
DATASHEET_MODULES = 4
"""The pack the datasheet values describe: 4 modules in series (48 V, Table IV-3)."""
_LAMBDA_GRID = 1000.0
_MAX_EXTRACTED_FRACTION = 0.9999


@dataclass(frozen=True)
class BatteryDatasheet:
    """Datasheet values of the pack (Table IV-3, Appendix B-2)."""

    v_nom_v: float
    q_rated_ah: float
    r_internal_ohm: float
    v_full_v: float
    i_nom_a: float
    q_nom_ah: float
    v_exp_v: float
    q_exp_ah: float
    response_time_s: float
    cutoff_fraction: float
    i_discharge_max_a: float
    i_discharge_peak_a: float
    i_discharge_peak_duration_s: float
    i_charge_max_a: float
    soc_init: float
    modules_in_series: int = DATASHEET_MODULES
    """U1-12XP modules in series: the voltages and the resistance above are those of the
    datasheet's pack of :data:`DATASHEET_MODULES` and scale with the count (a series string keeps
    the capacity and the currents)."""
    printed_equations: int = 0
    """1: the thesis's printed A.12/A.13 instead of the block's equations: the charge and discharge
    polarisation branches swapped and no -R*i term (docs/deviations.md gives its effect); 0: the
    block's."""

    @classmethod
    def default(cls, **overrides) -> BatteryDatasheet:
        return dataclass_from_table(cls, load_table(DATA_FILE), **overrides)

    def pack(self) -> BatteryDatasheet:
        """The datasheet of the string of ``modules_in_series`` modules."""
        if not (
            isinstance(self.modules_in_series, int | float)
            and self.modules_in_series >= 1
            and float(self.modules_in_series).is_integer()
        ):
            raise ParameterError("modules_in_series", f"a whole number of modules >= 1, got {self.modules_in_series!r}")
        if self.modules_in_series == DATASHEET_MODULES:
            return self
        k = self.modules_in_series / DATASHEET_MODULES
        return dataclasses.replace(
            self,
            v_nom_v=self.v_nom_v * k,
            v_full_v=self.v_full_v * k,
            v_exp_v=self.v_exp_v * k,
            r_internal_ohm=self.r_internal_ohm * k,
            modules_in_series=DATASHEET_MODULES,
        )


@dataclass(frozen=True)
class BatteryConstants:
    e0_v: float
    k_ohm: float
    """Polarisation constant K (V/Ah, written Ohm by the block)."""
    a_v: float
    b_per_ah: float
    q_max_ah: float
    capacity_factor: float
    """lambda = Q_max / Q_rated."""
    v_cutoff_v: float


def _validate(ds: BatteryDatasheet) -> None:
    for name in (
        "v_nom_v",
        "q_rated_ah",
        "v_full_v",
        "i_nom_a",
        "q_nom_ah",
        "v_exp_v",
        "q_exp_ah",
        "response_time_s",
        "i_discharge_max_a",
        "i_discharge_peak_a",
        "i_discharge_peak_duration_s",
    ):
        require_positive(name, getattr(ds, name))
    require_non_negative("r_internal_ohm", ds.r_internal_ohm)
    require_non_negative("i_charge_max_a", ds.i_charge_max_a)
    require_in_range("cutoff_fraction", ds.cutoff_fraction, 1e-3, 0.999)
    require_in_range("soc_init", ds.soc_init, 0.0, 1.0)
    if not ds.q_exp_ah < ds.q_nom_ah < ds.q_rated_ah:
        raise ParameterError(
            "q_nom_ah", f"must satisfy q_exp_ah {ds.q_exp_ah} < q_nom_ah {ds.q_nom_ah} < q_rated_ah {ds.q_rated_ah}"
        )
    if not ds.v_full_v > ds.v_exp_v > ds.v_nom_v > ds.cutoff_fraction * ds.v_nom_v:
        raise ParameterError(
            "v_exp_v", f"must satisfy v_full_v {ds.v_full_v} > v_exp_v {ds.v_exp_v} > v_nom_v {ds.v_nom_v}"
        )
    if ds.i_discharge_peak_a < ds.i_discharge_max_a:
        raise ParameterError(
            "i_discharge_peak_a", f"{ds.i_discharge_peak_a} A is below the continuous limit {ds.i_discharge_max_a} A"
        )


def _fit_e0_k_a(ds: BatteryDatasheet, q_max: float, b: float) -> tuple[float, float, float]:
    """Solve for E0, K, A through the full, exponential and nominal points at capacity q_max."""
    i, r = ds.i_nom_a, ds.r_internal_ohm
    rows, rhs = [[1.0, 0.0, 1.0]], [ds.v_full_v + r * i]
    for it, v in ((ds.q_exp_ah, ds.v_exp_v), (ds.q_nom_ah, ds.v_nom_v)):
        rows.append([1.0, -q_max / (q_max - it) * (it + i), math.exp(-b * it)])
        rhs.append(v + r * i)
    e0, k, a = solve_linear(rows, rhs)
    return float(e0), float(k), float(a)


def _discharge_voltage(e0, k, a, b, q, r, it, i) -> float:
    return e0 - k * q / (q - it) * (it + i) + a * math.exp(-b * it) - r * i


def extract_constants(ds: BatteryDatasheet) -> BatteryConstants:
    """Extract E0, K, A, B and the maximum capacity, or raise ParameterError."""
    _validate(ds)
    b = 3.0 / ds.q_exp_ah
    v_cut = ds.cutoff_fraction * ds.v_nom_v

    def margin(lam: float) -> float:
        q = lam * ds.q_rated_ah
        e0, k, a = _fit_e0_k_a(ds, q, b)
        return _discharge_voltage(e0, k, a, b, q, ds.r_internal_ohm, ds.q_rated_ah, ds.i_nom_a) - v_cut

    lam_low, lam_high = 1.0 + 1e-6, 3.0
    try:
        if not (margin(lam_low) < 0 < margin(lam_high)):
            raise ValueError
        lam_exact = bracketed_root(margin, lam_low, lam_high, xtol=1e-10)
    except ValueError:
        raise ParameterError(
            "q_rated_ah",
            "no maximum capacity between 1x and 3x the rated "
            f"capacity brings the voltage at {ds.q_rated_ah} Ah down to the "
            f"cut-off {v_cut:.2f} V; check the datasheet points",
        ) from None
    lam = math.ceil(lam_exact * _LAMBDA_GRID - 1e-9) / _LAMBDA_GRID
    q_max = lam * ds.q_rated_ah
    e0, k, a = _fit_e0_k_a(ds, q_max, b)
    if not (k > 0 and a > 0):
        raise ParameterError("v_exp_v", f"the datasheet points give K = {k:.4g}, A = {a:.4g}; both must be positive")
    return BatteryConstants(e0_v=e0, k_ohm=k, a_v=a, b_per_ah=b, q_max_ah=q_max, capacity_factor=lam, v_cutoff_v=v_cut)


@dataclass(slots=True)
class BatteryState:
    it_ah: float = 0.0
    """Extracted charge."""
    i_filtered_a: float = 0.0
    """The current seen through the response-time filter (i*)."""
    peak_time_s: float = 0.0
    """Time spent above the continuous discharge limit in the present episode."""


@dataclass(slots=True)
class BatteryOutputs:
    v_bat_v: float
    p_bat_w: float
    soc: float
    it_ah: float
    i_filtered_a: float
    within_limits: bool
    limit_active: bool = False
    v_oc_v: float = 0.0
    """Equilibrium open-circuit voltage at the extracted charge, E0 - K*Q/(Q-it)*it + A*exp(-B*it)
    (the voltage with no current and the filter settled)."""
    p_ohmic_w: float = 0.0
    """Loss in the internal resistance, R*i^2."""
    p_polarisation_w: float = 0.0
    """Power of the polarisation term: its drop K*Q/(Q-it)*i* (on charge K*Q/(it+0.1*Q)*i*) times
    the current, the branch's net energy rate (negative while the lagging filtered current makes it
    give energy back). With the ohmic loss it closes the pack's balance, v_oc*i = v_bat*i + R*i^2 +
    this."""
    """Full and charged further, or empty and discharged further: the extracted charge stays at its
    bound (the pack takes no more charge, gives no more), and the current that still flows is
    not stored."""


class Battery:
    def __init__(self, datasheet: BatteryDatasheet | None = None):
        self.datasheet = (datasheet or BatteryDatasheet.default()).pack()
        self.constants = extract_constants(self.datasheet)
        self._tau_s = self.datasheet.response_time_s / 3.0
        if self.datasheet.printed_equations not in (0, 1):
            raise ParameterError(
                "printed_equations",
                f"0 (the block's equations) or 1 (the thesis's printed ones), got {self.datasheet.printed_equations!r}",
            )
        self._r_terminal_ohm = 0.0 if self.datasheet.printed_equations == 1 else self.datasheet.r_internal_ohm
        """The resistance of the terminal equation's -R*i term (the printed form has none)."""

    def initial_state(self, soc: float | None = None) -> BatteryState:
        soc = self.datasheet.soc_init if soc is None else soc
        require_in_range("soc_init", soc, 0.0, 1.0)
        return BatteryState(it_ah=(1.0 - soc) * self.constants.q_max_ah)

    def polarisation_drop(self, it_ah: float, i_filtered_a: float) -> float:
        """The polarisation term's voltage drop (V): K*Q/(Q-it)*i* discharging, K*Q/(it+0.1*Q)*i*
        charging (the Simscape block's charge branch)."""
        c = self.constants
        q = c.q_max_ah
        it = min(max(it_ah, 0.0), _MAX_EXTRACTED_FRACTION * q)
        if (i_filtered_a >= 0) != (self.datasheet.printed_equations == 1):  # the printed form swaps them
            return c.k_ohm * q / (q - it) * i_filtered_a
        return c.k_ohm * q / (it + 0.1 * q) * i_filtered_a

    def voltage(self, it_ah: float, i_filtered_a: float, i_a: float) -> float:
        """Terminal voltage (V, never below zero) at extracted charge, filtered and actual current."""
        c = self.constants
        q = c.q_max_ah
        it = min(max(it_ah, 0.0), _MAX_EXTRACTED_FRACTION * q)
        v = (
            c.e0_v
            - self.polarisation_drop(it_ah, i_filtered_a)
            - c.k_ohm * q / (q - it) * it
            + c.a_v * math.exp(-c.b_per_ah * it)
            - self._r_terminal_ohm * i_a
        )
        return v if v > 0 else 0.0

    def open_circuit_voltage(self, it_ah: float) -> float:
        """Equilibrium voltage at an extracted charge (no current, filter settled)."""
        return self.voltage(it_ah, 0.0, 0.0)

    def steady_state_voltage(self, it_ah: float, i_a: float) -> float:
        """Voltage with the filter settled (i* = i)."""
        return self.voltage(it_ah, i_a, i_a)

    def step(self, state: BatteryState, i_bat_a: float, dt_s: float) -> None:
        """Advance over ``dt_s`` with the terminal current (positive discharging) held."""
        k = -math.expm1(-dt_s / self._tau_s)
        filtered_before = state.i_filtered_a
        state.i_filtered_a += (i_bat_a - filtered_before) * k
        state.it_ah = min(
            max(state.it_ah + i_bat_a * dt_s / 3600.0, 0.0), _MAX_EXTRACTED_FRACTION * self.constants.q_max_ah
        )
        if i_bat_a > self.datasheet.i_discharge_max_a:
            state.peak_time_s += dt_s
        else:
            state.peak_time_s = 0.0

    def within_limits(self, state: BatteryState, i_bat_a: float) -> bool:
        """Whether the current respects the datasheet's continuous, peak and charge limits."""
        ds = self.datasheet
        if i_bat_a < -ds.i_charge_max_a or i_bat_a > ds.i_discharge_peak_a:
            return False
        return state.peak_time_s <= ds.i_discharge_peak_duration_s

    def outputs(self, state: BatteryState, i_bat_a: float) -> BatteryOutputs:
        v = self.voltage(state.it_ah, state.i_filtered_a, i_bat_a)
        empty_ah = _MAX_EXTRACTED_FRACTION * self.constants.q_max_ah
        at_limit = (state.it_ah <= 0.0 and i_bat_a < 0.0) or (state.it_ah >= empty_ah and i_bat_a > 0.0)
        return BatteryOutputs(
            v_bat_v=v,
            p_bat_w=v * i_bat_a,
            v_oc_v=self.open_circuit_voltage(state.it_ah),
            p_ohmic_w=self._r_terminal_ohm * i_bat_a * i_bat_a,
            p_polarisation_w=self.polarisation_drop(state.it_ah, state.i_filtered_a) * i_bat_a,
            soc=1.0 - state.it_ah / self.constants.q_max_ah,
            it_ah=state.it_ah,
            i_filtered_a=state.i_filtered_a,
            within_limits=self.within_limits(state, i_bat_a),
            limit_active=at_limit,
        )
