"""The first law, component by component, from the FMUs' own outputs at every step.

Each balance is ``residual = source - (what it became)``, related to the component's throughput
(the integral of |power| at its terminals) and checked against :data:`TOLERANCE` (the battery
against :data:`BATTERY_TOLERANCE`, see below). Every power is held over the step that ends at its
time, as the master records it, except the ultracapacitor's (held over the step it starts: see
the code).

- **Fuel cell**: the LHV energy of the H2 supplied (``h2_used_g``, the regulator's flow integrated
  by the FMU) = electric energy (``v_fc_v * i``) + heat from the model's own voltage terms
  ``(N*E_LHV - e_oc_v + v_act_v + v_ohm_v) * i`` (E_LHV = LHV/(2F) = 1.253 V per cell) + the LHV
  of the H2 that leaves unreacted, ``N*i/(2F) * (1/u_h2 - 1)``. Scaling the stack voltage, dropping
  a loss term or misreporting the hydrogen breaks it.
- **Battery**: the energy of the model's equilibrium open-circuit voltage over the charge drawn
  (``v_oc_v * i``) = terminal energy (``v_bat_v * i``) + ohmic loss (``p_ohmic_w``) + polarisation
  loss (``p_polarisation_w``). The generic Li-ion model (Tremblay and Dessaint) drops the voltage
  ``K*Q/(Q-it)*i*`` (charging ``K*Q/(it+0.1Q)*i*``) with the filtered current; that drop times the
  current is dissipated, as large over a cycle as the ohmic loss (3.7 against 3.8 Wh on UDDS), and
  with it the balance closes at every instant: the residual left is the records' holding of the
  powers over a step.
- **Ultracapacitor**: stored energy released (``e_stored_j``, the closed-form integral of its
  open-circuit voltage over the charge) = terminal energy + ESR and self-discharge loss, as the
  FMU integrated them with the current it held (``e_terminal_j``, ``e_loss_j``).
- **Converters**: input (source side) = output (bus side) + loss (``p_fc_loss_w``,
  ``p_bat_loss_w``); the residual is the records' sampling of currents that move within a step
  (:data:`CONVERTER_TOLERANCE`), and the inductors' stored energy.
- **Bus**: the sources' bus-side energy = the load's + the ultracapacitor's intake (Kirchhoff's
  current law at one voltage: it holds exactly when the bus node is closed).
"""

from __future__ import annotations

import numpy as np

from components.constants import FARADAY_C_PER_MOL, H2_LHV_J_PER_MOL, H2_MOLAR_MASS_G_PER_MOL
from orchestrator.results.records import as_records

TOLERANCE = 0.005
ULTRACAPACITOR_TOLERANCE = 1e-4
"""The ultracapacitor's balance is integrated in the FMU with the current it held: its only residual
is the trapezoidal rule over a step (measured below 1e-7 of its throughput on UDDS), while its
ESR loss is about 0.3 % of its throughput, so the tolerance is tight enough to see that loss."""
CONVERTER_TOLERANCE = 0.02
"""The records sample a converter's current at the step's end, while within a step its inner
current loop may move it a long way (a battery current from -20 A to 80 A within one 0.2 s step
when the battery controller swings between its limits): the balance from the records carries that
discretisation residual. Measured on the first 120 s of UDDS, BAT converter: -1.08 % (RWNN-PI),
-0.12 % (WNN-PI), -0.07 % (PI) at 0.2 s; -0.02 % at 50 ms; -0.004 % at 10 ms (docs/claims.md)."""
BATTERY_TOLERANCE = 1e-6
"""With the polarisation loss booked the pack's balance holds at every instant (v_oc - v_bat = the
polarisation drop + R*i), and the records hold the three powers over the same steps, so what is
left is rounding: measured below 2e-16 of the throughput per direction on UDDS, FTP and OCC at
0.05 s (docs/claims.md). 1e-6 is ten orders above that and far below any term's share (the
polarisation loss alone is ~1 % of the throughput), so a term 1 % wrong fails."""
MIN_BASIS_J = 1e3
"""A balance's residual is related to its throughput, or to 1 kJ when the throughput is smaller, so
a residual cannot close because nothing flowed (a diverged run with no throughput fails)."""
E_LHV_PER_CELL_V = H2_LHV_J_PER_MOL / (2 * FARADAY_C_PER_MOL)

AUDIT_SIGNALS = (
    "fuel_cell.e_oc_v",
    "fuel_cell.v_act_v",
    "fuel_cell.v_ohm_v",
    "fuel_cell.u_h2",
    "fuel_cell.h2_consumed_g",
    "fuel_cell.h2_stoich_lpm",
    "battery.v_oc_v",
    "battery.p_ohmic_w",
    "battery.p_polarisation_w",
    "ultracapacitor.e_stored_j",
    "ultracapacitor.e_terminal_j",
    "ultracapacitor.e_loss_j",
    "converters.p_fc_loss_w",
    "converters.p_bat_loss_w",
)
"""Outputs the audit needs besides the claims' signals (recorded at every step)."""


def per_step_energy(t: np.ndarray, power_w: np.ndarray) -> np.ndarray:
    """Energy of each step (the power at a step's end held over it)."""
    return np.asarray(power_w, dtype=float)[1:] * np.diff(t)


class _Balance:
    """``source - sum(terms)`` summed over the chunks, over the whole run and, given the per-step
    ``direction`` (> 0 discharging), over the discharging and the charging steps apart: a balance of
    a storage element over a whole cycle nets out its two directions, where an error in one would
    hide."""

    def __init__(self, name: str, tolerance: float = TOLERANCE, directed: bool = False):
        self.name, self.tolerance = name, tolerance
        self.phases = ("all", "discharging", "charging") if directed else ("all",)
        self.sums: dict[str, dict[str, float]] = {}

    def add(
        self,
        source: np.ndarray,
        terms: dict[str, np.ndarray],
        throughput: np.ndarray,
        direction: np.ndarray | None = None,
    ) -> None:
        masks = {"all": np.ones(len(source), dtype=bool)}
        if direction is not None:
            masks.update(discharging=direction > 0, charging=direction < 0)
        for phase in self.phases:
            mask = masks[phase]
            sums = self.sums.setdefault(phase, {"source_j": 0.0, **dict.fromkeys(terms, 0.0), "throughput_j": 0.0})
            sums["source_j"] += float(np.sum(source[mask]))
            for k, v in terms.items():
                sums[k] += float(np.sum(v[mask]))
            sums["throughput_j"] += float(np.sum(throughput[mask]))

    def _summed(self, phase: str) -> dict:
        sums = dict(self.sums[phase])
        basis = sums.pop("throughput_j")
        src = sums.pop("source_j")
        residual = src - sum(sums.values())
        fraction = residual / max(basis, MIN_BASIS_J)
        return {
            "source_j": src,
            **sums,
            "residual_j": residual,
            "throughput_j": basis,
            "residual_fraction": fraction,
            "closes": bool(abs(fraction) <= self.tolerance),
        }

    def result(self) -> dict:
        out = {"component": self.name, **self._summed("all"), "tolerance": self.tolerance}
        if len(self.phases) > 1:
            phases = {p: self._summed(p) for p in self.phases[1:]}
            out["phases"] = phases
            out["worst_fraction"] = max((abs(p["residual_fraction"]) for p in phases.values()), default=0.0)
            out["closes"] = out["closes"] and all(p["closes"] for p in phases.values())
        return out


FUEL_CELL_COLUMNS = [
    "converters.i_fc_a",
    "fuel_cell.u_h2",
    "fuel_cell.h2_used_g",
    "fuel_cell.e_oc_v",
    "fuel_cell.v_act_v",
    "fuel_cell.v_ohm_v",
    "fuel_cell.v_fc_v",
]
AUDIT_COLUMNS = [
    *FUEL_CELL_COLUMNS,
    "ultracapacitor.v_bus_v",
    "converters.i_bat_a",
    "battery.v_bat_v",
    "battery.v_oc_v",
    "battery.p_ohmic_w",
    "battery.p_polarisation_w",
    "ultracapacitor.i_uc_a",
    "ultracapacitor.e_terminal_j",
    "ultracapacitor.e_stored_j",
    "ultracapacitor.e_loss_j",
    "converters.i_fc_bus_a",
    "converters.p_fc_loss_w",
    "converters.i_bat_bus_a",
    "converters.p_bat_loss_w",
    "drive_cycle.i_load_a",
]
"""The columns :func:`first_law_audit` reads."""


def _stack_cells(n_cells: int | None) -> int:
    if n_cells is None:
        from components.fuel_cell import FuelCellDatasheet

        n_cells = FuelCellDatasheet.default().n_cells
    return n_cells


def _add_fuel_cell(balance: _Balance, chunk, n_cells: int) -> None:
    t = chunk["time"]
    i_fc = chunk["converters.i_fc_a"]
    stack_lhv_v = n_cells * E_LHV_PER_CELL_V
    u_h2 = chunk["fuel_cell.u_h2"]
    u_h2 = np.where(u_h2 > 0, u_h2, 1.0)
    supplied = np.diff(chunk["fuel_cell.h2_used_g"]) / H2_MOLAR_MASS_G_PER_MOL * H2_LHV_J_PER_MOL
    heat_v = stack_lhv_v - chunk["fuel_cell.e_oc_v"] + chunk["fuel_cell.v_act_v"] + chunk["fuel_cell.v_ohm_v"]
    balance.add(
        supplied,
        {
            "electric_j": per_step_energy(t, chunk["fuel_cell.v_fc_v"] * i_fc),
            "heat_j": per_step_energy(t, heat_v * i_fc),
            "unreacted_j": per_step_energy(t, stack_lhv_v * i_fc * (1.0 / u_h2 - 1.0)),
        },
        supplied,
    )


def fuel_cell_balance(steps, n_cells: int | None = None) -> dict:
    """The stack's balance (see the module text); ``n_cells`` defaults to the stack's datasheet."""
    n_cells = _stack_cells(n_cells)
    balance = _Balance("fuel cell")
    for chunk in as_records(steps).chunks(FUEL_CELL_COLUMNS):
        _add_fuel_cell(balance, chunk, n_cells)
    return balance.result()


def first_law_audit(steps, n_cells: int | None = None) -> list[dict]:
    """One balance per component (see the module text), from every step a chunk at a time;
    ``n_cells`` defaults to the stack's datasheet."""
    n_cells = _stack_cells(n_cells)
    fc, battery = _Balance("fuel cell"), _Balance("battery", BATTERY_TOLERANCE, directed=True)
    uc = _Balance("ultracapacitor", ULTRACAPACITOR_TOLERANCE, directed=True)
    fc_conv, bat_conv = (
        _Balance("FC converter", CONVERTER_TOLERANCE),
        _Balance("BAT converter", CONVERTER_TOLERANCE, True),
    )
    bus = _Balance("bus")
    for chunk in as_records(steps).chunks(AUDIT_COLUMNS):
        t = chunk["time"]

        def e(power, t=t):
            return per_step_energy(t, power)

        v_bus = chunk["ultracapacitor.v_bus_v"]
        _add_fuel_cell(fc, chunk, n_cells)
        electric = e(chunk["fuel_cell.v_fc_v"] * chunk["converters.i_fc_a"])

        i_bat, v_bat = chunk["converters.i_bat_a"], chunk["battery.v_bat_v"]
        terminal_bat = e(v_bat * i_bat)
        battery.add(
            e(chunk["battery.v_oc_v"] * i_bat),
            {
                "terminal_j": terminal_bat,
                "ohmic_j": e(chunk["battery.p_ohmic_w"]),
                "polarisation_j": e(chunk["battery.p_polarisation_w"]),
            },
            np.abs(terminal_bat),
            direction=i_bat[1:],
        )

        terminal_uc = e(v_bus * chunk["ultracapacitor.i_uc_a"])
        # the ultracapacitor closes the bus's algebraic loop: the current it integrates over a step
        # is the one its inputs held then, which the per-step records (taken after the loop's
        # exchange) do not show; the FMU's own integrals of its terminal energy and loss are used
        held_uc = np.diff(chunk["ultracapacitor.e_terminal_j"])
        uc.add(
            -np.diff(chunk["ultracapacitor.e_stored_j"]),
            {"terminal_j": held_uc, "loss_j": np.diff(chunk["ultracapacitor.e_loss_j"])},
            np.abs(held_uc),
            direction=held_uc,
        )

        fc_conv.add(
            electric,
            {"output_j": e(v_bus * chunk["converters.i_fc_bus_a"]), "loss_j": e(chunk["converters.p_fc_loss_w"])},
            np.abs(electric),
        )
        bat_conv.add(
            terminal_bat,
            {"output_j": e(v_bus * chunk["converters.i_bat_bus_a"]), "loss_j": e(chunk["converters.p_bat_loss_w"])},
            np.abs(terminal_bat),
            direction=i_bat[1:],
        )

        load = e(v_bus * chunk["drive_cycle.i_load_a"])
        bus.add(
            e(v_bus * (chunk["converters.i_fc_bus_a"] + chunk["converters.i_bat_bus_a"])),
            {"load_j": load, "ultracapacitor_in_j": -terminal_uc},
            np.abs(load),
        )
    return [b.result() for b in (fc, battery, uc, fc_conv, bat_conv, bus)]
