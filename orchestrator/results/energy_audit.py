"""The first law, component by component, from the FMUs' own outputs at every step.

Each balance is ``residual = source - (what it became)``, related to the component's throughput
(the integral of |power| at its terminals) and checked against :data:`TOLERANCE` (the battery
against :data:`BATTERY_TOLERANCE`, see below). Every power is held over the step that ends at its
time, as the master records it, except the ultracapacitor's and the load's (held over the step it
starts: the load's ``p_load_w`` is by definition its mean over the coming step, and its current
that power over the bus voltage; see the code).

- **Fuel cell**: the LHV energy of the H2 supplied (``h2_used_g``, the regulator's flow integrated
  by the FMU) = electric energy (``v_fc_v * i``) + heat from the model's own voltage terms
  ``(N*E_LHV - e_oc_v + v_act_v + v_ohm_v) * i`` (E_LHV = LHV/(2F) = 1.253 V per cell) + the LHV
  of the H2 that leaves unreacted, ``N*i/(2F) * (1/u_h2 - 1)``. Scaling the stack voltage, dropping
  a loss term or misreporting the hydrogen breaks it.
- **Battery**: the energy of the model's equilibrium open-circuit voltage over the charge drawn
  (``v_oc_v * i``) = terminal energy (``v_bat_v * i``) + ohmic loss (``p_ohmic_w``) + the
  polarisation term's energy (``p_polarisation_w``). The generic Li-ion model (Tremblay and
  Dessaint) drops the voltage ``K*Q/(Q-it)*i*`` (charging ``K*Q/(it+0.1Q)*i*``) with the filtered
  current; that drop times the current is the polarisation branch's net energy, not a loss: the
  filtered current lags the current, so on about 15 % of UDDS's steps it is negative (the branch
  gives energy back), and over the cycle it nets 3.7 Wh against the ohmic 3.8 Wh. With it the
  balance closes at every instant: the residual left is the records' holding of the powers over a
  step. A battery on the bus (Fig. II-5) has no converter current: its current is
  its terminal power over its voltage.
- **Ultracapacitor**: stored energy released (``e_stored_j``, the closed-form integral of its
  open-circuit voltage over the charge) = terminal energy + ESR and self-discharge loss, as the
  FMU integrated them with the current it held (``e_terminal_j``, ``e_loss_j``).
- **Converters**: input (source side) = output (bus side) + loss (``p_fc_loss_w``,
  ``p_bat_loss_w``, and the storage converter's ``p_loss_w`` in Figs. II-4 and II-5); the residual
  is the records' sampling of currents that move within a step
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
"""With the polarisation term booked the pack's balance holds at every instant (v_oc - v_bat = the
polarisation drop + R*i), and the records hold the three powers over the same steps, so what is
left is rounding: measured below 2e-16 of the throughput per direction on UDDS, FTP and OCC at
0.05 s (docs/claims.md). 1e-6 is ten orders above that and far below any term's share (the
polarisation term alone is ~1 % of the throughput), so a term 1 % wrong fails."""
MIN_BASIS_J = 1e3
"""A balance's residual is related to its throughput, or to 1 kJ when the throughput is smaller, so
a residual cannot close because nothing flowed (a diverged run with no throughput fails)."""
E_LHV_PER_CELL_V = H2_LHV_J_PER_MOL / (2 * FARADAY_C_PER_MOL)

AUDIT_ROLES = (
    "fc_open_circuit_voltage",
    "fc_activation_loss_voltage",
    "fc_ohmic_loss_voltage",
    "h2_utilisation",
    "h2_consumed",
    "h2_stoich_flow",
    "battery_open_circuit_voltage",
    "battery_ohmic_loss",
    "battery_polarisation_loss",
    "uc_stored_energy",
    "uc_terminal_energy",
    "uc_loss_energy",
    "fc_converter_loss",
    "battery_converter_loss",
    "storage_converter_current",
    "storage_converter_bus_current",
    "storage_converter_loss",
    "storage_converter_store_voltage",
)
"""The roles only the audits read, recorded at every step besides the claims' (:mod:`orchestrator.roles`)."""


def per_step_energy(t: np.ndarray, power_w: np.ndarray) -> np.ndarray:
    """Energy of each step (the power at a step's end held over it)."""
    return np.asarray(power_w, dtype=float)[1:] * np.diff(t)


def load_step_energy(t: np.ndarray, power_w: np.ndarray) -> np.ndarray:
    """Energy of each step of the load, whose ``p_load_w`` (and current) at a step's start is its
    mean over that step (the DriveCycle FMU's definition)."""
    return np.asarray(power_w, dtype=float)[:-1] * np.diff(t)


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


FUEL_CELL_ROLES = (
    "fc_current",
    "h2_utilisation",
    "h2_used",
    "fc_open_circuit_voltage",
    "fc_activation_loss_voltage",
    "fc_ohmic_loss_voltage",
    "fc_voltage",
)
BATTERY_ROLES = (
    "battery_voltage",
    "battery_open_circuit_voltage",
    "battery_ohmic_loss",
    "battery_polarisation_loss",
)
BATTERY_CURRENT_ROLES = ("battery_current", "battery_power")
"""The battery's current: its converter's, or (on the bus) its terminal power over its voltage."""
ULTRACAPACITOR_ROLES = ("uc_terminal_energy", "uc_stored_energy", "uc_loss_energy")
FC_CONVERTER_ROLES = ("fc_voltage", "fc_current", "bus_voltage", "fc_bus_current", "fc_converter_loss")
BAT_CONVERTER_ROLES = (
    "battery_current",
    "battery_voltage",
    "bus_voltage",
    "battery_bus_current",
    "battery_converter_loss",
)
STORAGE_CONVERTER_ROLES = (
    "storage_converter_store_voltage",
    "storage_converter_current",
    "bus_voltage",
    "storage_converter_bus_current",
    "storage_converter_loss",
)
BUS_ROLES = ("bus_voltage", "fc_bus_current", "battery_bus_current", "load_current", "uc_current")
AUDIT_COLUMN_ROLES = tuple(
    dict.fromkeys(
        (
            *FUEL_CELL_ROLES,
            *BATTERY_ROLES,
            *BATTERY_CURRENT_ROLES,
            *ULTRACAPACITOR_ROLES,
            *FC_CONVERTER_ROLES,
            *BAT_CONVERTER_ROLES,
            *STORAGE_CONVERTER_ROLES,
            *BUS_ROLES,
        )
    )
)
"""The roles :func:`first_law_audit` reads (those the topology has)."""


def _roles(roles):
    if roles is None:
        from orchestrator.system import vehicle_roles

        return vehicle_roles()
    return roles


def _stack_cells(n_cells: int | None) -> int:
    if n_cells is None:
        from components.fuel_cell import FuelCellDatasheet

        n_cells = FuelCellDatasheet.default().n_cells
    return n_cells


def _add_fuel_cell(balance: _Balance, chunk, n_cells: int, roles) -> None:
    def col(role):
        return chunk[roles[role]]

    t = chunk["time"]
    i_fc = col("fc_current")
    stack_lhv_v = n_cells * E_LHV_PER_CELL_V
    u_h2 = col("h2_utilisation")
    u_h2 = np.where(u_h2 > 0, u_h2, 1.0)
    supplied = np.diff(col("h2_used")) / H2_MOLAR_MASS_G_PER_MOL * H2_LHV_J_PER_MOL
    heat_v = (
        stack_lhv_v - col("fc_open_circuit_voltage") + col("fc_activation_loss_voltage") + col("fc_ohmic_loss_voltage")
    )
    balance.add(
        supplied,
        {
            "electric_j": per_step_energy(t, col("fc_voltage") * i_fc),
            "heat_j": per_step_energy(t, heat_v * i_fc),
            "unreacted_j": per_step_energy(t, stack_lhv_v * i_fc * (1.0 / u_h2 - 1.0)),
        },
        supplied,
    )


def fuel_cell_balance(steps, n_cells: int | None = None, roles=None) -> dict:
    """The stack's balance (see the module text); ``n_cells`` defaults to the stack's datasheet,
    ``roles`` to the vehicle's."""
    n_cells, roles = _stack_cells(n_cells), _roles(roles)
    balance = _Balance("fuel cell")
    for chunk in as_records(steps).chunks(roles.present(FUEL_CELL_ROLES)):
        _add_fuel_cell(balance, chunk, n_cells, roles)
    return balance.result()


def first_law_audit(steps, n_cells: int | None = None, roles=None) -> list[dict]:
    """One balance per component the topology's roles describe (see the module text), from every
    step a chunk at a time; ``n_cells`` defaults to the stack's datasheet, ``roles`` to the
    vehicle's. A component whose signals the topology lacks (the BAT converter when the battery is
    on the bus) has no balance; the bus node's is the vehicle's form, with the ultracapacitor on it."""
    n_cells, roles = _stack_cells(n_cells), _roles(roles)
    balances = {
        "fuel cell": (_Balance("fuel cell"), FUEL_CELL_ROLES),
        "battery": (_Balance("battery", BATTERY_TOLERANCE, directed=True), BATTERY_ROLES),
        "ultracapacitor": (_Balance("ultracapacitor", ULTRACAPACITOR_TOLERANCE, directed=True), ULTRACAPACITOR_ROLES),
        "FC converter": (_Balance("FC converter", CONVERTER_TOLERANCE), FC_CONVERTER_ROLES),
        "BAT converter": (_Balance("BAT converter", CONVERTER_TOLERANCE, True), BAT_CONVERTER_ROLES),
        "storage converter": (_Balance("storage converter", CONVERTER_TOLERANCE, True), STORAGE_CONVERTER_ROLES),
        "bus": (_Balance("bus"), BUS_ROLES),
    }
    kept = {k: b for k, (b, needs) in balances.items() if roles.has(*needs) and (k != "bus" or roles.uc_on_the_bus())}
    if "battery" in kept and not any(roles.has(r) for r in BATTERY_CURRENT_ROLES):
        del kept["battery"]
    for chunk in as_records(steps).chunks(roles.present(AUDIT_COLUMN_ROLES)):
        t = chunk["time"]

        def e(power, t=t):
            return per_step_energy(t, power)

        def col(role, chunk=chunk):
            return chunk[roles[role]]

        if "fuel cell" in kept:
            _add_fuel_cell(kept["fuel cell"], chunk, n_cells, roles)
        if "battery" in kept or "BAT converter" in kept:
            v_bat = col("battery_voltage")
            i_bat = col("battery_current") if roles.has("battery_current") else col("battery_power") / v_bat
            terminal_bat = e(v_bat * i_bat)
        if "battery" in kept:
            kept["battery"].add(
                e(col("battery_open_circuit_voltage") * i_bat),
                {
                    "terminal_j": terminal_bat,
                    "ohmic_j": e(col("battery_ohmic_loss")),
                    "polarisation_j": e(col("battery_polarisation_loss")),
                },
                np.abs(terminal_bat),
                direction=i_bat[1:],
            )
        if "ultracapacitor" in kept:
            # on the bus the ultracapacitor closes the algebraic loop: the current it integrates over
            # a step is the one its inputs held then, which the per-step records (taken after the
            # loop's exchange) do not show; the FMU's own integrals of its terminal energy and loss are used
            held_uc = np.diff(col("uc_terminal_energy"))
            kept["ultracapacitor"].add(
                -np.diff(col("uc_stored_energy")),
                {"terminal_j": held_uc, "loss_j": np.diff(col("uc_loss_energy"))},
                np.abs(held_uc),
                direction=held_uc,
            )

        def converter(name, source_j, bus_current, loss, direction=None):
            output_j = e(col("bus_voltage") * col(bus_current))
            kept[name].add(source_j, {"output_j": output_j, "loss_j": e(col(loss))}, np.abs(source_j), direction)

        if "FC converter" in kept:
            converter("FC converter", e(col("fc_voltage") * col("fc_current")), "fc_bus_current", "fc_converter_loss")
        if "BAT converter" in kept:
            converter("BAT converter", terminal_bat, "battery_bus_current", "battery_converter_loss", i_bat[1:])
        if "storage converter" in kept:
            i_store = col("storage_converter_current")
            stored = e(col("storage_converter_store_voltage") * i_store)
            bus_current, loss = "storage_converter_bus_current", "storage_converter_loss"
            converter("storage converter", stored, bus_current, loss, i_store[1:])
        if "bus" in kept:
            v_bus = col("bus_voltage")
            load = load_step_energy(t, v_bus * col("load_current"))
            kept["bus"].add(
                e(v_bus * (col("fc_bus_current") + col("battery_bus_current"))),
                {"load_j": load, "ultracapacitor_in_j": -e(v_bus * col("uc_current"))},
                np.abs(load),
            )
    return [b.result() for b in kept.values()]
