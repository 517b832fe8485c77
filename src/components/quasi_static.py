"""The vehicle as a quasi-static (backward) model, from the components' own equations, vectorised.

The drive cycle gives the power the bus must deliver on each interval; the fuel cell's bus power is
the decision; the storages cover the rest. Every quantity is a numpy expression that broadcasts, so
a dynamic program evaluates all states and decisions of a time step at once.

* **Fuel cell** (:class:`components.fuel_cell.FuelCell`): its polarisation curve with the flows
  regulated and the activation lag settled, ``V(i) = V_0 - N*A*ln(i/i0) - R_ohm*i``; hydrogen
  ``x_H2 * (fuel flow per ampere) * i`` converted to grams (the stack's supplied, not only
  consumed, hydrogen: what its ``h2_used_g`` integrates). Its bus power is ``eta * V(i) * i``.
* **Battery** (:class:`components.battery.Battery`): the Tremblay-Dessaint voltage with the
  current filter settled (``i* = i``), so that ``V = V_oc(it) - R_eff(it, sign i) * i`` with
  ``R_eff = R + K*Q/(Q-it)`` discharging and ``R + K*Q/(it + 0.1*Q)`` charging; its bus power is
  ``eta * V * i`` discharging (boost) and ``V * i / eta`` charging (buck); the current comes from the
  terminal power in closed form (the smaller root of ``V_oc*i - R_eff*i^2 = P``).
* **Ultracapacitor** (:class:`components.ultracapacitor.Ultracapacitor`): a second state, its charge
  ``Q_T`` (Stern model, ESR losses included, no self-discharge over a cycle). It is on the bus, so its
  voltage is the bus voltage, and the battery converter holds that voltage: over a step the battery
  takes what the bus needs plus what brings the UC back to its reference charge, within the
  battery's current limits; the UC takes the rest. This is the vehicle's own bus control, resolved
  over the step (its voltage loop settles in a fraction of a second): the UC only leaves its
  reference while the battery is at a limit, as in the co-simulation. The bus band (290-325 V by
  default) bounds the UC's charge.

What the quasi-static model leaves out: the converters' and the stack's dynamics inside a step, the
battery's current filter (its polarisation drop follows the current at once) and the UC's leakage.
``orchestrator.optimal`` measures what that costs against a co-simulated run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .battery import Battery
from .converters import ConverterDatasheet
from .ems.strategies import EmsParameters
from .fuel_cell import FuelCell
from .ultracapacitor import Ultracapacitor, charge_at_voltage, open_circuit_voltage

_MAX_EXTRACTED_FRACTION = 0.9999


@dataclass(frozen=True)
class StepResult:
    """One step from broadcast states and decisions."""

    soc_next: np.ndarray
    q_uc_next_c: np.ndarray
    h2_g: np.ndarray
    """Hydrogen the stack is supplied over the step (g)."""
    feasible: np.ndarray
    """Battery within its current limits, its power deliverable, the bus within its band."""
    i_bat_a: np.ndarray
    p_bat_bus_w: np.ndarray
    p_uc_w: np.ndarray


class QuasiStaticVehicle:
    """Backward model of the vehicle from the components' datasheets (each the shipped default
    unless given)."""

    def __init__(
        self,
        fuel_cell: FuelCell | None = None,
        battery: Battery | None = None,
        ultracapacitor: Ultracapacitor | None = None,
        converters: ConverterDatasheet | None = None,
        ems: EmsParameters | None = None,
        v_bus_min_v: float = 290.0,
        v_bus_max_v: float = 325.0,
    ):
        self.fuel_cell = fuel_cell or FuelCell()
        self.battery = battery or Battery()
        self.ultracapacitor = ultracapacitor or Ultracapacitor()
        self.converters = converters or ConverterDatasheet.default()
        self.ems = ems or EmsParameters.default()
        self.eta = self.converters.efficiency
        self.h2_g_per_a_s = self.fuel_cell.h2_supplied_g_per_a_s
        """Hydrogen the regulator supplies per ampere-second, settled (g/(A s))."""
        bc = self.battery.constants
        self._q_ah = bc.q_max_ah
        self._e0, self._k, self._a, self._b = bc.e0_v, bc.k_ohm, bc.a_v, bc.b_per_ah
        self._r_bat = self.battery.datasheet.r_internal_ohm
        self.i_bat_max_a = self.ems.i_bat_discharge_max_a
        self.i_bat_chg_max_a = self.ems.i_bat_charge_max_a
        self.i_fc_max_a = min(self.ems.i_fc_limit_a, self.fuel_cell.datasheet.i_max_a)
        self.p_fc_bus_max_w = self.ems.p_fc_max_w
        uc = self.ultracapacitor
        self._uc = uc.constants
        self._esr = uc.datasheet.esr_ohm
        self.q_uc_ref_c = charge_at_voltage(self._uc, self.converters.v_bus_ref_v)
        self.q_uc_min_c = charge_at_voltage(self._uc, v_bus_min_v)
        self.q_uc_max_c = charge_at_voltage(self._uc, v_bus_max_v)

    # fuel cell
    def fc_voltage_v(self, i_fc_a):
        return self.fuel_cell.steady_state_voltage_array(i_fc_a)

    def fc_bus_power_w(self, i_fc_a):
        i = np.maximum(np.asarray(i_fc_a), 0.0)
        return self.eta * self.fc_voltage_v(i) * i

    def fc_current_for_bus_power_a(self, p_bus_w):
        """The stack current whose bus power is ``p_bus_w``."""
        return self.fuel_cell.current_for_bus_power_a(p_bus_w, self.eta)

    def fc_current_grid_a(self, n: int) -> np.ndarray:
        """``n`` stack currents from 0 to the largest the EMS allows (its bus-power cap and the
        current rating), evenly spaced in bus power."""
        top = min(self.i_fc_max_a, float(self.fc_current_for_bus_power_a(self.p_fc_bus_max_w)))
        p_top = float(self.fc_bus_power_w(top))
        return self.fc_current_for_bus_power_a(np.linspace(0.0, p_top, n))

    # battery
    def _battery_terms(self, soc):
        q = self._q_ah
        it = np.clip((1.0 - np.asarray(soc)) * q, 0.0, _MAX_EXTRACTED_FRACTION * q)
        pol = self._k * q / (q - it)
        v_oc = self._e0 - pol * it + self._a * np.exp(-self._b * it)
        r_dis = self._r_bat + pol
        r_chg = self._r_bat + self._k * q / (it + 0.1 * q)
        return v_oc, r_dis, r_chg

    def battery_voltage_v(self, soc, i_bat_a):
        v_oc, r_dis, r_chg = self._battery_terms(soc)
        i = np.asarray(i_bat_a, dtype=float)
        return v_oc - np.where(i >= 0, r_dis, r_chg) * i

    def battery_bus_limits_w(self, soc):
        """Bus-side battery power at the EMS's charge and discharge current limits."""
        return self._bus_limits(*self._battery_terms(soc))

    def _bus_limits(self, v_oc, r_dis, r_chg):
        i_hi, i_lo = self.i_bat_max_a, -self.i_bat_chg_max_a
        return (v_oc - r_chg * i_lo) * (i_lo / self.eta), (v_oc - r_dis * i_hi) * (self.eta * i_hi)

    def battery_current_a(self, soc, p_bat_bus_w):
        """Terminal current for a bus-side battery power, and whether that power is deliverable."""
        return self._battery_current(*self._battery_terms(soc), np.asarray(p_bat_bus_w))

    def _battery_current(self, v_oc, r_dis, r_chg, p_bus):
        discharging = p_bus >= 0
        p_term = np.where(discharging, p_bus * (1.0 / self.eta), p_bus * self.eta)
        disc = v_oc * v_oc - 4.0 * np.where(discharging, r_dis, r_chg) * p_term
        return 2.0 * p_term / (v_oc + np.sqrt(np.maximum(disc, 0.0))), disc >= 0

    # ultracapacitor
    def uc_voltage_v(self, q_c):
        c = self._uc
        q = np.asarray(q_c)
        return c.alpha_v_per_c * q + c.beta_v * np.arcsinh(c.lambda_per_c * q)

    def step(self, soc, q_uc_c, i_fc_a, p_demand_w, dt_s: float) -> StepResult:
        """Advance every broadcast (state, decision) pair over ``dt_s`` with the bus demand
        ``p_demand_w`` (W, positive when the vehicle draws power) held. The arrays' precision is
        kept (a dynamic program may work in float32)."""
        soc, q, i_fc = np.asarray(soc), np.asarray(q_uc_c), np.asarray(i_fc_a)
        v_uc = self.uc_voltage_v(q)
        # the UC current that brings it back to its reference within the step, and its power
        i_back = (q - self.q_uc_ref_c) * (1.0 / dt_s)
        p_uc_back = (v_uc - self._esr * i_back) * i_back
        p_net = p_demand_w - self.fc_bus_power_w(i_fc)
        v_oc, r_dis, r_chg = terms = self._battery_terms(soc)
        lo, hi = self._bus_limits(*terms)
        p_bat = np.clip(p_net - p_uc_back, lo, hi)
        i_bat, bat_ok = self._battery_current(v_oc, r_dis, r_chg, p_bat)
        p_uc = p_net - p_bat
        disc = v_uc * v_uc - 4.0 * self._esr * p_uc
        i_uc = 2.0 * p_uc / (v_uc + np.sqrt(np.maximum(disc, 0.0)))
        q_next = q - i_uc * dt_s
        soc_next = soc - i_bat * (dt_s / (3600.0 * self._q_ah))
        feasible = bat_ok & (disc >= 0) & (q_next >= self.q_uc_min_c) & (q_next <= self.q_uc_max_c)
        h2 = self.h2_g_per_a_s * dt_s * np.maximum(i_fc, 0.0)
        return StepResult(soc_next, q_next, np.broadcast_to(h2, soc_next.shape), feasible, i_bat, p_bat, p_uc)

    def check_against_components(self, soc: float, i_bat_a: float, i_fc_a: float, q_uc_c: float) -> dict:
        """The vectorised expressions beside the components' scalar ones (for tests)."""
        state = self.battery.initial_state(soc)
        return {
            "battery_v": (
                float(self.battery_voltage_v(soc, i_bat_a)),
                self.battery.steady_state_voltage(state.it_ah, i_bat_a),
            ),
            "fc_v": (float(self.fc_voltage_v(i_fc_a)), self.fuel_cell.steady_state_voltage(i_fc_a)),
            "uc_v": (float(self.uc_voltage_v(q_uc_c)), open_circuit_voltage(self._uc, q_uc_c)),
        }
