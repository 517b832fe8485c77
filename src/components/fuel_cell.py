"""PEM fuel cell stack: the MathWorks "Fuel Cell Stack" detailed model (thesis Appendix A-1).

The stack voltage is

    V = E_oc - N*A*ln(i/i0) [first-order lag, time constant T_d/3] - R_ohm*i,   E_oc = K_c*E_n

with the Nernst voltage E_n from the partial pressures of H2 and O2, which follow the reactant
utilisations (eq. A.3, A.4 with P in Pa and x, y as fractions: thesis transcription errors noted
in the design reference). Parameters are extracted from datasheet points (Table IV-2):

* Tafel slope from the points at 1 A, nominal and maximum current,
  ``N*A = [(E1-Vnom)(Imax-1) - (E1-Vmax)(Inom-1)] / [ln(Inom)(Imax-1) - ln(Imax)(Inom-1)]``;
* ``R_ohm = (E1 - Vnom - N*A*ln(Inom)) / (Inom - 1)`` and ``i0 = exp((E1 - E0 + R_ohm)/(N*A))``;
* the charge-transfer coefficient ``alpha = R*T / (z*A*F)``;
* nominal utilisations: ``U_H2 = eta*dh0*N / (z*F*Vnom)`` and U_O2 from the nominal air flow;
* ``K_c = E0 / E_n,nom``; the activation energy Delta G from i0 at the nominal pressures; the
  per-cell undershoot gain ``K_u = V_u / (K_c*(U_O2,peak - U_O2,nom))``.

At run time a fuel/air flow regulator (thesis Figure IV-8) supplies the flows that give the
nominal utilisations at the present current, optionally through a first-order lag; with a lag the
utilisations leave their nominal values during transients, the partial pressures and i0 move, and
the O2-starvation undershoot ``-K_u*(U_O2 - U_O2,nom)`` appears while U_O2 is above nominal.
The stack conducts in one direction only (its diode): the current is clamped at zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .constants import (
    ATM_PA,
    FARADAY_C_PER_MOL,
    GAS_CONSTANT_J_PER_MOL_K,
    H2_LHV_J_PER_MOL,
    H2_MOLAR_MASS_G_PER_MOL,
    LPM_PER_M3_PER_S,
    NORMAL_MOLAR_VOLUME_L_PER_MOL,
    ZERO_CELSIUS_K,
)
from .parameters import (
    ParameterError,
    dataclass_from_table,
    load_table,
    require_count,
    require_in_range,
    require_non_negative,
    require_positive,
)

DATA_FILE = "fuel_cell_hypm_hd12.toml"
ELECTRONS_PER_H2 = 2
BOLTZMANN_J_PER_K = 1.380649e-23
PLANCK_J_S = 6.62607015e-34
_MAX_UTILISATION = 0.999
_MIN_PARTIAL_PRESSURE_ATM = 1e-6


@dataclass(frozen=True)
class FuelCellDatasheet:
    """Datasheet values of the stack (Table IV-2); see the data file for each source."""

    n_cells: int
    v_0a_v: float
    v_1a_v: float
    i_nom_a: float
    v_nom_v: float
    i_max_a: float
    v_at_i_max_v: float
    temperature_c: float
    efficiency_nom: float
    air_flow_nom_lpm: float
    x_h2: float
    y_o2: float
    w_h2o: float
    p_fuel_atm: float
    p_air_atm: float
    v_undershoot_v: float
    u_o2_peak: float
    response_time_s: float
    flow_regulator_time_constant_s: float

    @classmethod
    def default(cls, **overrides) -> FuelCellDatasheet:
        return dataclass_from_table(cls, load_table(DATA_FILE), **overrides)


@dataclass(frozen=True)
class FuelCellConstants:
    """Model constants extracted from the datasheet."""

    temperature_k: float
    tafel_slope_stack_v: float
    """N*A: the stack's Tafel slope (V per e-fold of current)."""
    tafel_slope_cell_v: float
    r_ohm: float
    i0_a: float
    alpha: float
    u_h2_nom: float
    u_o2_nom: float
    p_h2_nom_atm: float
    p_o2_nom_atm: float
    e_nernst_nom_v: float
    k_c: float
    k_u_v: float
    delta_g_j_per_mol: float
    fuel_flow_per_a_lpm: float
    """Fuel flow per ampere that gives the nominal H2 utilisation."""
    air_flow_per_a_lpm: float
    """Air flow per ampere that gives the nominal O2 utilisation."""


def _nernst_voltage(temperature_k: float, p_h2_atm: float, p_o2_atm: float) -> float:
    """Cell Nernst voltage for T <= 100 degC (liquid water product), pressures in atm."""
    zf = ELECTRONS_PER_H2 * FARADAY_C_PER_MOL
    return (
        1.229
        + (temperature_k - 298.0) * (-44.43 / zf)
        + GAS_CONSTANT_J_PER_MOL_K * temperature_k / zf * math.log(p_h2_atm * math.sqrt(p_o2_atm))
    )


CELL_OPEN_CIRCUIT_RANGE_V = (0.6, 1.23)
"""Where a PEM cell's voltage at no load lies: above the 0.6 V a loaded cell falls to, below the
1.23 V reversible potential of hydrogen and oxygen."""


def _validate(ds: FuelCellDatasheet) -> None:
    require_count("n_cells", ds.n_cells)
    for name in (
        "v_0a_v",
        "v_1a_v",
        "i_nom_a",
        "v_nom_v",
        "i_max_a",
        "v_at_i_max_v",
        "efficiency_nom",
        "air_flow_nom_lpm",
        "p_fuel_atm",
        "p_air_atm",
    ):
        require_positive(name, getattr(ds, name))
    require_in_range("x_h2", ds.x_h2, 1e-6, 1.0)
    require_in_range("y_o2", ds.y_o2, 1e-6, 1.0)
    require_in_range("w_h2o", ds.w_h2o, 0.0, 1.0)
    require_in_range("u_o2_peak", ds.u_o2_peak, 1e-6, 1.0)
    require_non_negative("v_undershoot_v", ds.v_undershoot_v)
    require_positive("response_time_s", ds.response_time_s)
    require_non_negative("flow_regulator_time_constant_s", ds.flow_regulator_time_constant_s)
    if ds.temperature_c + ZERO_CELSIUS_K <= 0 or ds.temperature_c >= 100:
        raise ParameterError("temperature_c", f"must lie in (-273.15, 100) degC, got {ds.temperature_c}")
    if not 1.0 < ds.i_nom_a < ds.i_max_a:
        raise ParameterError(
            "i_nom_a", f"must satisfy 1 A < i_nom_a < i_max_a, got {ds.i_nom_a} and i_max_a = {ds.i_max_a}"
        )
    per_cell = ds.v_0a_v / ds.n_cells
    if not CELL_OPEN_CIRCUIT_RANGE_V[0] <= per_cell <= CELL_OPEN_CIRCUIT_RANGE_V[1]:
        # the stack voltages come from the datasheet's stack-level points, so n_cells enters only
        # the utilisations and the per-cell undershoot; a count that does not fit those points
        # would give a plausible voltage with impossible utilisations
        raise ParameterError(
            "n_cells",
            f"{ds.n_cells} cells give {per_cell:.3f} V per cell at 0 A (v_0a_v "
            f"{ds.v_0a_v} V); a PEM cell's open-circuit voltage lies in "
            f"{CELL_OPEN_CIRCUIT_RANGE_V[0]}-{CELL_OPEN_CIRCUIT_RANGE_V[1]} V",
        )
    if not ds.v_0a_v > ds.v_1a_v > ds.v_nom_v > ds.v_at_i_max_v:
        raise ParameterError(
            "v_nom_v",
            "the polarisation points must fall with current: "
            f"v_0a_v {ds.v_0a_v} > v_1a_v {ds.v_1a_v} > v_nom_v {ds.v_nom_v} "
            f"> v_at_i_max_v {ds.v_at_i_max_v}",
        )


def extract_constants(ds: FuelCellDatasheet) -> FuelCellConstants:
    """Extract the detailed-model constants from the datasheet, or raise ParameterError."""
    _validate(ds)
    r, f, z = GAS_CONSTANT_J_PER_MOL_K, FARADAY_C_PER_MOL, ELECTRONS_PER_H2
    t_k = ds.temperature_c + ZERO_CELSIUS_K
    e0, e1 = ds.v_0a_v, ds.v_1a_v
    i_nom, v_nom, i_max, v_max = ds.i_nom_a, ds.v_nom_v, ds.i_max_a, ds.v_at_i_max_v

    na = ((e1 - v_nom) * (i_max - 1) - (e1 - v_max) * (i_nom - 1)) / (
        math.log(i_nom) * (i_max - 1) - math.log(i_max) * (i_nom - 1)
    )
    if not na > 0:
        raise ParameterError(
            "v_at_i_max_v",
            f"the points at 1 A, nominal and maximum current give a non-positive Tafel slope N*A = {na:.4g} V",
        )
    r_ohm = (e1 - v_nom - na * math.log(i_nom)) / (i_nom - 1)
    if not r_ohm > 0:
        raise ParameterError("v_nom_v", f"the nominal point gives a non-positive ohmic resistance {r_ohm:.4g} Ohm")
    i0 = math.exp((e1 - e0 + r_ohm) / na)
    a_cell = na / ds.n_cells
    alpha = r * t_k / (z * a_cell * f)

    u_h2_nom = ds.efficiency_nom * H2_LHV_J_PER_MOL * ds.n_cells / (z * f * v_nom)
    if not 0 < u_h2_nom < 1:
        raise ParameterError(
            "efficiency_nom", f"gives a nominal H2 utilisation of {u_h2_nom:.4f}; it must lie in (0, 1)"
        )
    # Stoichiometric reactant flow per ampere at the supply conditions, l/min.
    molar_volume_fuel = r * t_k / (ds.p_fuel_atm * ATM_PA)
    molar_volume_air = r * t_k / (ds.p_air_atm * ATM_PA)
    h2_lpm_per_a = LPM_PER_M3_PER_S * molar_volume_fuel * ds.n_cells / (z * f)
    o2_lpm_per_a = LPM_PER_M3_PER_S * molar_volume_air * ds.n_cells / (2 * z * f)
    u_o2_nom = o2_lpm_per_a * i_nom / (ds.air_flow_nom_lpm * ds.y_o2)
    if not 0 < u_o2_nom < 1:
        raise ParameterError(
            "air_flow_nom_lpm", f"gives a nominal O2 utilisation of {u_o2_nom:.4f}; it must lie in (0, 1)"
        )
    if ds.u_o2_peak <= u_o2_nom:
        raise ParameterError("u_o2_peak", f"must exceed the nominal O2 utilisation {u_o2_nom:.4f}")

    p_h2_nom = (1 - u_h2_nom) * ds.x_h2 * ds.p_fuel_atm
    p_o2_nom = (1 - u_o2_nom) * ds.y_o2 * ds.p_air_atm
    e_n_nom = _nernst_voltage(t_k, p_h2_nom, p_o2_nom)
    if not e_n_nom > 0:
        raise ParameterError("temperature_c", f"gives a non-positive Nernst voltage {e_n_nom:.4g} V")
    k_c = e0 / e_n_nom
    k_u = ds.v_undershoot_v / (k_c * (ds.u_o2_peak - u_o2_nom))
    delta_g = -r * t_k * math.log(i0 * r * PLANCK_J_S / (z * f * BOLTZMANN_J_PER_K * (p_h2_nom + p_o2_nom)))
    return FuelCellConstants(
        temperature_k=t_k,
        tafel_slope_stack_v=na,
        tafel_slope_cell_v=a_cell,
        r_ohm=r_ohm,
        i0_a=i0,
        alpha=alpha,
        u_h2_nom=u_h2_nom,
        u_o2_nom=u_o2_nom,
        p_h2_nom_atm=p_h2_nom,
        p_o2_nom_atm=p_o2_nom,
        e_nernst_nom_v=e_n_nom,
        k_c=k_c,
        k_u_v=k_u,
        delta_g_j_per_mol=delta_g,
        fuel_flow_per_a_lpm=h2_lpm_per_a / (ds.x_h2 * u_h2_nom),
        air_flow_per_a_lpm=o2_lpm_per_a / (ds.y_o2 * u_o2_nom),
    )


@dataclass(slots=True)
class FuelCellState:
    """Dynamic state: the lagged activation voltage, the regulated flows and the H2 used."""

    v_act_v: float = 0.0
    fuel_flow_lpm: float = 0.0
    air_flow_lpm: float = 0.0
    h2_used_g: float = 0.0
    h2_consumed_g: float = 0.0
    """H2 the reaction consumed (stoichiometric, N*i/(2F)); the rest of ``h2_used_g`` leaves unreacted."""


@dataclass(slots=True)
class FuelCellOutputs:
    v_fc_v: float
    p_fc_w: float
    h2_flow_lpm: float
    """Pure H2 supplied to the stack, l/min at the stack temperature and fuel pressure."""
    fuel_flow_lpm: float
    air_flow_lpm: float
    u_h2: float
    u_o2: float
    efficiency: float
    """Stack efficiency: electric power over the lower heating value of the H2 supplied."""
    e_oc_v: float
    v_act_v: float = 0.0
    """Activation drop N*A*ln(i/i0) (after its lag)."""
    v_ohm_v: float = 0.0
    """Ohmic drop R_ohm*i."""
    h2_stoich_lpm: float = 0.0
    """Stoichiometric H2 consumption N*i/(2F), normal l/min (0 degC, 101.325 kPa)."""
    h2_consumed_g: float = 0.0
    limit_active: bool = False
    """The current is above the stack's maximum operating point (``i_max_a``): the polarisation
    curve is extrapolated there and the stack would be damaged."""


class FuelCell:
    """The stack model: extracted constants plus pure state updates."""

    def __init__(self, datasheet: FuelCellDatasheet | None = None):
        self.datasheet = datasheet or FuelCellDatasheet.default()
        self.constants = extract_constants(self.datasheet)
        c = self.constants
        self._tau_act_s = self.datasheet.response_time_s / 3.0
        self._tau_flow_s = self.datasheet.flow_regulator_time_constant_s
        self._h2_stoich_mol_per_a_s = self.datasheet.n_cells / (ELECTRONS_PER_H2 * FARADAY_C_PER_MOL)
        self._h2_g_per_lpm_s = (
            self.datasheet.x_h2
            * self.datasheet.p_fuel_atm
            * ATM_PA
            / (LPM_PER_M3_PER_S * GAS_CONSTANT_J_PER_MOL_K * c.temperature_k)
            * H2_MOLAR_MASS_G_PER_MOL
        )

    def stoichiometric_lpm(self, i_fc_a: float) -> float:
        """Stoichiometric H2 consumption N*i/(2F) at ``i_fc_a``, normal l/min (0 degC, 101.325 kPa)."""
        return self._h2_stoich_mol_per_a_s * i_fc_a * NORMAL_MOLAR_VOLUME_L_PER_MOL * 60.0

    def supplied_lpm(self, i_fc_a: float) -> float:
        """Pure H2 the regulator supplies at ``i_fc_a`` at nominal utilisation, settled (l/min at the
        stack's temperature and fuel pressure)."""
        return self.datasheet.x_h2 * self.constants.fuel_flow_per_a_lpm * i_fc_a

    def activation_target_v(self, i_fc_a: float, i0_a: float | None = None) -> float:
        """Steady activation drop N*A*ln(i/i0), zero below i0."""
        i0 = self.constants.i0_a if i0_a is None else i0_a
        return self.constants.tafel_slope_stack_v * math.log(i_fc_a / i0) if i_fc_a > i0 else 0.0

    def steady_state_voltage(self, i_fc_a: float) -> float:
        """Polarisation curve with the utilisations held nominal (flows regulated, lags settled)."""
        i = max(i_fc_a, 0.0)
        return self.datasheet.v_0a_v - self.activation_target_v(i) - self.constants.r_ohm * i

    @property
    def h2_supplied_g_per_a_s(self) -> float:
        """Hydrogen the regulator supplies per ampere-second at nominal utilisation, settled (g/(A s)):
        what ``h2_used_g`` integrates."""
        return self._h2_g_per_lpm_s * self.constants.fuel_flow_per_a_lpm

    def steady_state_voltage_array(self, i_fc_a):
        """:meth:`steady_state_voltage` for an array of currents (numpy; the array's precision kept)."""
        import numpy as np

        i = np.maximum(np.asarray(i_fc_a), 0.0)
        i0, slope = self.constants.i0_a, self.constants.tafel_slope_stack_v
        activation = np.where(i > i0, slope * np.log(np.maximum(i, i0) / i0), 0.0)
        return np.maximum(self.datasheet.v_0a_v - activation - self.constants.r_ohm * i, 0.0)

    def settled_current_for_bus_power_a(self, p_bus_w: float, converter_efficiency: float) -> float:
        """The settled stack current whose power through a converter of ``converter_efficiency`` is
        ``p_bus_w`` (the power rises with the current up to the rating): 60 bisections, in plain
        Python (the EMS's tables); 0 for no power. :meth:`current_for_bus_power_a` is the same
        bisection over numpy arrays."""
        if not p_bus_w > 0:
            return 0.0
        lo, hi = 0.0, self.datasheet.i_max_a
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if converter_efficiency * max(self.steady_state_voltage(mid), 0.0) * mid < p_bus_w:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    def current_for_bus_power_a(self, p_bus_w, converter_efficiency: float):
        """The settled stack current whose power through a converter of ``converter_efficiency`` is
        ``p_bus_w`` (the power rises with the current up to the rating): bisection, vectorised; 0 for
        no power."""
        import numpy as np

        p = np.asarray(p_bus_w, dtype=float)
        lo, hi = np.zeros_like(p), np.full_like(p, self.datasheet.i_max_a)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = converter_efficiency * self.steady_state_voltage_array(mid) * mid < p
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        return np.where(p > 0, 0.5 * (lo + hi), 0.0)

    def initial_state(self, i_fc_a: float = 0.0) -> FuelCellState:
        """The state settled at a constant current."""
        i = max(i_fc_a, 0.0)
        c = self.constants
        return FuelCellState(
            v_act_v=self.activation_target_v(i),
            fuel_flow_lpm=c.fuel_flow_per_a_lpm * i,
            air_flow_lpm=c.air_flow_per_a_lpm * i,
        )

    def _utilisations(self, state: FuelCellState, i: float) -> tuple[float, float]:
        c = self.constants
        u_h2 = (
            c.u_h2_nom
            if state.fuel_flow_lpm <= 0
            else min(c.u_h2_nom * c.fuel_flow_per_a_lpm * i / state.fuel_flow_lpm, _MAX_UTILISATION)
        )
        u_o2 = (
            c.u_o2_nom
            if state.air_flow_lpm <= 0
            else min(c.u_o2_nom * c.air_flow_per_a_lpm * i / state.air_flow_lpm, _MAX_UTILISATION)
        )
        return u_h2, u_o2

    def _pressures(self, u_h2: float, u_o2: float) -> tuple[float, float]:
        ds = self.datasheet
        p_h2 = max((1 - u_h2) * ds.x_h2 * ds.p_fuel_atm, _MIN_PARTIAL_PRESSURE_ATM)
        p_o2 = max((1 - u_o2) * ds.y_o2 * ds.p_air_atm, _MIN_PARTIAL_PRESSURE_ATM)
        return p_h2, p_o2

    def _i0(self, p_h2: float, p_o2: float) -> float:
        c = self.constants
        return c.i0_a * (p_h2 + p_o2) / (c.p_h2_nom_atm + c.p_o2_nom_atm)

    def step(self, state: FuelCellState, i_fc_a: float, dt_s: float) -> None:
        """Advance the state over ``dt_s`` with the current held at ``i_fc_a`` (>= 0)."""
        c = self.constants
        i = i_fc_a if i_fc_a > 0 else 0.0
        flow_before = state.fuel_flow_lpm
        fuel_ref = c.fuel_flow_per_a_lpm * i
        air_ref = c.air_flow_per_a_lpm * i
        if self._tau_flow_s > 0:
            k = -math.expm1(-dt_s / self._tau_flow_s)
            state.fuel_flow_lpm += (fuel_ref - state.fuel_flow_lpm) * k
            state.air_flow_lpm += (air_ref - state.air_flow_lpm) * k
        else:
            state.fuel_flow_lpm = fuel_ref
            state.air_flow_lpm = air_ref
        u_h2, u_o2 = self._utilisations(state, i)
        target = self.activation_target_v(i, self._i0(*self._pressures(u_h2, u_o2)))
        state.v_act_v += (target - state.v_act_v) * -math.expm1(-dt_s / self._tau_act_s)
        mean_flow = 0.5 * (flow_before + state.fuel_flow_lpm) if self._tau_flow_s > 0 else fuel_ref
        state.h2_used_g += self._h2_g_per_lpm_s * mean_flow * dt_s
        state.h2_consumed_g += self._h2_stoich_mol_per_a_s * H2_MOLAR_MASS_G_PER_MOL * i * dt_s

    def outputs(self, state: FuelCellState, i_fc_a: float) -> FuelCellOutputs:
        """Terminal quantities at the state and present current."""
        c = self.constants
        i = i_fc_a if i_fc_a > 0 else 0.0
        u_h2, u_o2 = self._utilisations(state, i)
        p_h2, p_o2 = self._pressures(u_h2, u_o2)
        e_n = _nernst_voltage(c.temperature_k, p_h2, p_o2)
        if u_o2 > c.u_o2_nom:
            e_n -= c.k_u_v * (u_o2 - c.u_o2_nom)
        e_oc = c.k_c * e_n
        v = max(e_oc - state.v_act_v - c.r_ohm * i, 0.0)
        p = v * i
        h2_lpm = self.datasheet.x_h2 * state.fuel_flow_lpm
        h2_power_w = self._h2_g_per_lpm_s * state.fuel_flow_lpm / H2_MOLAR_MASS_G_PER_MOL * H2_LHV_J_PER_MOL
        efficiency = p / h2_power_w if h2_power_w > 0 else 0.0
        return FuelCellOutputs(
            v_fc_v=v,
            p_fc_w=p,
            h2_flow_lpm=h2_lpm,
            fuel_flow_lpm=state.fuel_flow_lpm,
            air_flow_lpm=state.air_flow_lpm,
            u_h2=u_h2,
            u_o2=u_o2,
            efficiency=efficiency,
            e_oc_v=e_oc,
            v_act_v=state.v_act_v,
            v_ohm_v=c.r_ohm * i,
            h2_stoich_lpm=self.stoichiometric_lpm(i),
            h2_consumed_g=state.h2_consumed_g,
            limit_active=i > self.datasheet.i_max_a,
        )
