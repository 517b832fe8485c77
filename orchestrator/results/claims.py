"""The thesis' claims (Sec. 4.8.3; SYSTEM.md 4), the emergent claims they imply, and the energy
audits, evaluated on every step.

The thesis' claims: the bus within 290-325 V; the battery SOC within 60-90 %; the FC current never
negative and within its 250 A rating; the battery current within -20...80 A; every duty cycle at
most 0.9; the FC working in its ohmic region (stack voltage not below the maximum operating point's
39.2 V). Most of them are *enforced*: a saturation of the design keeps them whatever the control
does, so each is reported with how long that saturation was active (the design's margin, not a
finding). The *emergent* ones the control has to earn: the bus band and the SOC floor, and the
ones added here: the bus held within +/- 2 % of 300 V for 99 % of the time, the stack's power slew
within what the EMS's 25 s filter allows, and the ultracapacitor carrying the fast part of the
load. The comparison of flc's hydrogen with rule's at equal final SOC needs two runs:
:func:`orchestrator.results.economy.soc_corrected_hydrogen`.

Energy audit: energy delivered at the terminals of the FC stack, the battery and the
ultracapacitor equals the load's energy plus the converters' losses,

    E_fc + E_bat + E_uc = E_load + (E_fc - E_fc,bus) + (E_bat - E_bat,bus)

which holds exactly when the bus node is closed (i_uc = i_load - i_fc_bus - i_bat_bus at one bus
voltage). Its residual is what the coupling of the co-simulation loses, reported against the
cycle's traction energy (the audit closes when it is below 0.5 %). The internal losses (the
stack's, the battery's resistance, the UC's ESR) are reported beside it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from orchestrator.results.energy_audit import AUDIT_ROLES, load_step_energy, per_step_energy
from orchestrator.results.records import Chunk, as_records
from orchestrator.roles import Roles
from orchestrator.system import vehicle_roles

MONITORED_ROLES = AUDIT_ROLES + (
    "fc_current_ref",
    "battery_current_ref",
    "fc_current_max",
    "battery_discharge_max",
    "battery_charge_max",
    "bus_voltage",
    "uc_voltage",
    "uc_current",
    "uc_soc",
    "battery_soc",
    "battery_voltage",
    "battery_power",
    "fc_voltage",
    "fc_power",
    "h2_used",
    "h2_flow",
    "fc_efficiency",
    "fc_current",
    "battery_current",
    "fc_bus_current",
    "battery_bus_current",
    "fc_duty",
    "battery_boost_duty",
    "battery_buck_duty",
    "load_power",
    "load_current",
    "fc_power_ref",
)
"""The roles the master records at every step for the claims, the audits and the report."""


def monitored(roles: Roles) -> tuple[str, ...]:
    """The columns of :data:`MONITORED_ROLES` (and every converter's loss) in a topology."""
    return tuple(dict.fromkeys([*roles.present(MONITORED_ROLES), *roles.many("converter_losses")]))


MONITORED = monitored(vehicle_roles())
"""The vehicle's (Fig. II-6) monitored columns."""

AUDIT_TOLERANCE = 0.005
MIN_AUDIT_BASIS_J = 1e3
"""The residual is related to the traction energy, or to 1 kJ for a run with less (a standing start)."""
CLAIM_TOLERANCE = 1e-3
"""A limit counts as kept within 0.1 % of its magnitude (the inner current loops settle onto a
limit with sub-milliampere overshoot), and as active within the same margin."""
THESIS = "thesis Sec. 4.8.3"
V_BUS_REF_V = 300.0
FC_CURRENT_CAP_A = 250.0
REGULATION_BAND = 0.02
REGULATION_TIME_SHARE = 0.99
REGULATION_SOURCE = (
    "project's regulation figure: the thesis asks the bus 'stable at 300 V' (Sec. 3.1) without a "
    "band; +/- 2 % for 99 % of the time is this project's reading of 'stable'"
)
REGULATION_CLAIM = (
    f"bus within 300 V +/- {100 * REGULATION_BAND:g} % at least {100 * REGULATION_TIME_SHARE:g} % of the time"
)


def regulated(roles: Roles) -> bool:
    """Whether a converter holds the bus at 300 V in the topology (the battery's, whose current
    reference the bus-voltage loop sets): where the pack sits on the bus, its voltage is the bus's."""
    return roles.has("battery_current_ref")


def not_applicable(roles: Roles) -> list[dict]:
    """The claims a topology is not held to, each with why: shown as such, never counted as failed."""
    left_out = []
    if roles.has("bus_voltage") and not regulated(roles):
        left_out.append(
            {"name": REGULATION_CLAIM, "why": "no converter regulates the bus: it is the pack's own voltage"}
        )
    for name, role, bound, side, unit, *_ in BOUNDS:
        if not roles.has(role):
            shown = f"{name} {side} {bound:g}" + (f" {unit}" if unit else "")
            left_out.append({"name": shown, "why": f"the topology has no {role.replace('_', ' ')}"})
    return left_out


FC_SLEW_LIMIT_W_PER_S = 9000.0 / 25.0
SLEW_WINDOW_S = 1.0
FC_SLEW_SOURCE = (
    "the design's own protection of the stack: the EMS's 25 s load filter (Sec. 4.7) lets a "
    "full-scale (9 kW) step of the FC reference rise at most 9 kW / 25 s = 360 W/s; the thesis "
    "gives no slew figure"
)
FAST_LOAD_TAU_S = 1.0
FAST_LOAD_SHARE = 0.5
FAST_LOAD_SOURCE = (
    "the design's division of labour (Sec. 2.4, 4.5): the ultracapacitor, directly on the bus, "
    "takes the fast transients; here: the least-squares share of the load's power fluctuation "
    "faster than 1 s that the ultracapacitor's power follows"
)


ENFORCED, EMERGENT = "enforced", "emergent"


@dataclass(frozen=True)
class Claim:
    name: str
    holds: bool
    value: float
    """The extreme value (or the measured figure) that decides the claim."""
    time_s: float
    """When the extreme occurred (NaN for a figure over the whole run)."""
    limit: str
    kind: str = EMERGENT
    """*enforced*: a saturation or clamp of the design keeps it, so it cannot fail while that
    saturation is there; *emergent*: the control has to earn it."""
    enforced_by: str = ""
    limit_active_s: float = float("nan")
    """For an enforced claim: how long the saturation that keeps it was active (its margin)."""
    source: str = ""
    unit: str = ""
    """The unit of ``value`` (``1`` for a share or a ratio)."""

    def as_dict(self) -> dict:
        return asdict(self)


class _Bound:
    """A claim that a column stays on one side of a bound, read a chunk at a time: its extreme and
    when (the first time on ties), and for an enforced claim the time its saturation was active
    (``active(chunk)`` per row, at the row's time; default: the column at the bound)."""

    def __init__(
        self,
        name: str,
        column: str,
        bound: float,
        side: str,
        unit: str,
        scale: float = 1.0,
        enforced_by: str = "",
        active=None,
        source: str = THESIS,
    ):
        self.name, self.column, self.bound, self.side, self.unit = name, column, bound, side, unit
        self.scale, self.enforced_by, self.active, self.source = scale, enforced_by, active, source
        self.slack = CLAIM_TOLERANCE * max(abs(bound), 1.0)
        self.value, self.time, self.held_s = math.nan, math.nan, 0.0

    def add(self, chunk: Chunk, dt: np.ndarray) -> None:
        values = chunk[self.column]
        if not np.all(np.isnan(values)):
            k = int(np.nanargmin(values) if self.side == ">=" else np.nanargmax(values))
            v = float(values[k]) * self.scale
            if math.isnan(self.value) or (v < self.value if self.side == ">=" else v > self.value):
                self.value, self.time = v, float(chunk["time"][k])
        if self.enforced_by:
            if self.active is not None:
                active = self.active(chunk)
            else:
                scaled = values * self.scale
                active = scaled <= self.bound + self.slack if self.side == ">=" else scaled >= self.bound - self.slack
            self.held_s += float(np.sum(dt[np.asarray(active)[1:]]))

    def claim(self) -> Claim:
        v = self.value
        holds = v >= self.bound - self.slack if self.side == ">=" else v <= self.bound + self.slack
        unit = f" {self.unit}" if self.unit else ""
        return Claim(
            f"{self.name} {self.side} {self.bound:g}{unit}",
            bool(holds),
            v,
            self.time,
            f"{self.side} {self.bound:g}{unit}",
            ENFORCED if self.enforced_by else EMERGENT,
            self.enforced_by,
            self.held_s if self.enforced_by else float("nan"),
            self.source,
            self.unit or "1",
        )


def low_pass(t: np.ndarray, x: np.ndarray, tau_s: float, start: float | None = None) -> np.ndarray:
    """First-order low-pass of ``x`` (time constant ``tau_s``), started at ``x[0]`` (or at ``start``
    where a chunk goes on from the one before), each step's coefficient from its own length. A
    plain loop: importing scipy.signal for it would cost a second of every run."""
    k = (-np.expm1(-np.diff(t) / tau_s)).tolist()
    values = np.asarray(x, dtype=float).tolist()
    low = ([values[0]] if start is None else [start]) if values else []
    for value, gain in zip(values[1:], k, strict=True):
        low.append(low[-1] + (value - low[-1]) * gain)
    return np.asarray(low)


def high_pass(t: np.ndarray, x: np.ndarray, tau_s: float) -> np.ndarray:
    """``x`` less its first-order low-pass (:func:`low_pass`): the part faster than 1/tau."""
    return np.asarray(x, dtype=float) - low_pass(t, x, tau_s)


class _FastLoadShare:
    """The least-squares coefficient of the ultracapacitor's high-passed power on the load's, the
    filters carried from chunk to chunk."""

    ROLES = ("load_power", "uc_voltage", "uc_current")

    def __init__(self, tau_s: float, roles: Roles):
        self.tau_s, self.low, self.cross, self.energy = tau_s, None, 0.0, 0.0
        self.load, self.v_uc, self.i_uc = (roles[r] for r in self.ROLES)

    def add(self, chunk: Chunk) -> None:
        if not len(chunk.frame):
            return
        t = chunk["time"]
        p_load = chunk[self.load]
        p_uc = (chunk.frame[self.v_uc] * chunk.frame[self.i_uc]).to_numpy()
        start = self.low or (None, None)
        low_load, low_uc = low_pass(t, p_load, self.tau_s, start[0]), low_pass(t, p_uc, self.tau_s, start[1])
        self.low = (low_load[-1], low_uc[-1])
        fast_load, fast_uc = p_load - low_load, p_uc - low_uc
        new = chunk.new
        self.cross += float(np.dot(fast_uc[new], fast_load[new]))
        self.energy += float(np.dot(fast_load[new], fast_load[new]))

    def share(self) -> float:
        return self.cross / self.energy if self.energy > 0 else 1.0


def fast_load_share(steps, tau_s: float = FAST_LOAD_TAU_S, roles: Roles | None = None) -> float:
    """The share of the load's fast part (faster than ``tau_s``) the ultracapacitor carries: the
    least-squares coefficient of its power on the load's, both high-passed (1: all of it)."""
    roles = roles or vehicle_roles()
    share = _FastLoadShare(tau_s, roles)
    for chunk in as_records(steps).chunks(roles.present(_FastLoadShare.ROLES)):
        share.add(chunk)
    return share.share()


class _Slew:
    """The largest change of the stack's power over a window, per second, and when it ended; the
    rows whose window reaches past a chunk are carried into the next."""

    def __init__(self, window_s: float, power_column: str):
        self.window_s, self.column = window_s, power_column
        self.t, self.p = np.empty(0), np.empty(0)
        self.rate, self.when = None, float("nan")

    def add(self, chunk: Chunk) -> None:
        t = np.concatenate([self.t, chunk["time"][chunk.new]])
        p = np.concatenate([self.p, chunk[self.column][chunk.new]])
        later = np.searchsorted(t, t + self.window_s - 1e-9)
        valid = later < len(t)
        if valid.any():
            start = np.nonzero(valid)[0]
            rate = np.abs(p[later[valid]] - p[valid]) / (t[later[valid]] - t[valid])
            k = int(np.argmax(rate))
            if self.rate is None or rate[k] > self.rate:
                self.rate, self.when = float(rate[k]), float(t[later[start[k]]])
        open_from = int(np.argmin(valid)) if not valid.all() else len(t)
        self.t, self.p = t[open_from:], p[open_from:]

    def result(self) -> tuple[float, float]:
        return (0.0, float("nan")) if self.rate is None else (self.rate, self.when)


def fc_power_slew(steps, window_s: float = SLEW_WINDOW_S, roles: Roles | None = None) -> tuple[float, float]:
    """The largest change of the stack's power over ``window_s``, per second, and when it ended."""
    column = (roles or vehicle_roles())["fc_power"]
    slew = _Slew(window_s, column)
    for chunk in as_records(steps).chunks([column]):
        slew.add(chunk)
    return slew.result()


def bound_claim(steps, *args, **kwargs) -> Claim:
    """One claim of a column on one side of a bound (the arguments of :class:`_Bound`) over every
    step."""
    bound = _Bound(*args, **kwargs)
    for chunk in as_records(steps).chunks():
        bound.add(chunk, np.diff(chunk["time"]))
    return bound.claim()


BOUNDS = (
    # name, role, bound, side, unit, scale, what enforces it (or ""), the roles its activity reads
    ("bus voltage", "bus_voltage", 290.0, ">=", "V", 1.0, "", ()),
    ("bus voltage", "bus_voltage", 325.0, "<=", "V", 1.0, "", ()),
    ("battery SOC", "battery_soc", 60.0, ">=", "%", 100.0, "", ()),
    (
        "battery SOC",
        "battery_soc",
        90.0,
        "<=",
        "%",
        100.0,
        "the SOC supervisor's charging stop: no charge current at 90 %",
        ("battery_charge_max",),
    ),
    (
        "FC current",
        "fc_current",
        0.0,
        ">=",
        "A",
        1.0,
        "the FC voltage loop's lower saturation (0 A) and the boost's diode",
        ("fc_current",),
    ),
    (
        "FC current",
        "fc_current",
        FC_CURRENT_CAP_A,
        "<=",
        "A",
        1.0,
        "the EMS's current cap i_fc_limit_a (250 A) on the FC voltage loop",
        ("fc_current",),
    ),
    (
        "battery current",
        "battery_current",
        -20.0,
        ">=",
        "A",
        1.0,
        "the battery controller's saturation bat_ref_min_a and the EMS's charge limit",
        ("battery_current_ref",),
    ),
    (
        "battery current",
        "battery_current",
        80.0,
        "<=",
        "A",
        1.0,
        "the battery controller's saturation bat_ref_max_a and the EMS's discharge limit",
        ("battery_current_ref",),
    ),
    ("d_fc", "fc_duty", 0.9, "<=", "", 1.0, "the converters' duty clamp duty_max (0.9)", ()),
    ("d_bat_boost", "battery_boost_duty", 0.9, "<=", "", 1.0, "the converters' duty clamp duty_max (0.9)", ()),
    ("d_bat_buck", "battery_buck_duty", 0.9, "<=", "", 1.0, "the converters' duty clamp duty_max (0.9)", ()),
    (
        "FC voltage (ohmic region)",
        "fc_voltage",
        39.2,
        ">=",
        "V",
        1.0,
        "the 250 A cap: the polarisation curve reaches 39.2 V only at the 320 A maximum operating point",
        ("fc_current",),
    ),
)
"""The thesis's ranges (Sec. 4.8.3), each on a role: those whose role a topology lacks do not apply
to it, and one whose enforcing saturation is not in the topology (its roles missing) is emergent
there."""


def _bounds(roles: Roles) -> list[_Bound]:
    def active_for(role: str, bound: float):
        """When the saturation that keeps a bound acts: the charge limit at zero, the FC current at
        zero or at its cap; else (None) the bounded column at its bound."""
        if role not in ("battery_charge_max", "fc_current"):
            return None
        column = roles[role]
        if role == "battery_charge_max" or bound == 0.0:
            return lambda chunk: chunk[column] <= 0.0
        return lambda chunk: chunk[column] >= FC_CURRENT_CAP_A * (1 - CLAIM_TOLERANCE)

    bounds = []
    for name, role, bound, side, unit, scale, enforced_by, activity in BOUNDS:
        if not roles.has(role):
            continue
        enforced = enforced_by if roles.has(*activity) else ""
        active = active_for(activity[0], bound) if enforced and activity else None
        bounds.append(_Bound(name, roles[role], bound, side, unit, scale, enforced_by=enforced, active=active))
    return bounds


def claim_columns(roles: Roles) -> list[str]:
    """The columns :func:`evaluate_claims` reads in a topology."""
    bound_roles = [r for b in BOUNDS for r in (b[1], *b[7])]
    return roles.present([*bound_roles, "bus_voltage", "fc_power", *_FastLoadShare.ROLES])


def evaluate_claims(steps, roles: Roles | None = None) -> list[Claim]:
    """The thesis' claims, labelled enforced or emergent, and the emergent ones it implies, from
    every step (a DataFrame or :class:`~orchestrator.results.records.Records`, read a chunk at a
    time), in the topology of ``roles`` (default: the vehicle's): a claim on a quantity the
    topology lacks does not apply and is left out."""
    roles = roles or vehicle_roles()
    bounds = _bounds(roles)
    slew = _Slew(SLEW_WINDOW_S, roles["fc_power"]) if roles.has("fc_power") else None
    share = _FastLoadShare(FAST_LOAD_TAU_S, roles) if roles.has(*_FastLoadShare.ROLES) else None
    bus = roles.get("bus_voltage")
    inside_s, t_first, t_last = 0.0, None, None
    for chunk in as_records(steps).chunks(claim_columns(roles)):
        t = chunk["time"]
        if not len(t):
            continue
        dt = np.diff(t)
        t_first = t[0] if t_first is None else t_first
        t_last = t[-1]
        for bound in bounds:
            bound.add(chunk, dt)
        if bus is not None:
            inside = np.abs(chunk[bus] - V_BUS_REF_V) <= REGULATION_BAND * V_BUS_REF_V
            inside_s += float(np.sum(dt[inside[1:]]))
        for measure in (slew, share):
            if measure is not None:
                measure.add(chunk)
    claims = [b.claim() for b in bounds]
    on_bus = sum(b.column == bus for b in bounds)  # the bus band's claims come first
    added = []
    regulation = REGULATION_CLAIM
    if bus is not None and regulated(roles):
        total = float(t_last - t_first) if t_first is not None else 0.0
        fraction = inside_s / total if total > 0 else 1.0
        added.append(
            Claim(
                regulation,
                fraction >= REGULATION_TIME_SHARE,
                fraction,
                float("nan"),
                f">= {REGULATION_TIME_SHARE:g}",
                source=REGULATION_SOURCE,
                unit="1 (share of the time)",
            )
        )
    tail = []
    if slew is not None:
        rate, when = slew.result()
        tail.append(
            Claim(
                f"FC power slew <= {FC_SLEW_LIMIT_W_PER_S:g} W/s over {SLEW_WINDOW_S:g} s",
                rate <= FC_SLEW_LIMIT_W_PER_S,
                rate,
                when,
                f"<= {FC_SLEW_LIMIT_W_PER_S:g} W/s",
                source=FC_SLEW_SOURCE,
                unit="W/s",
            )
        )
    if share is not None:
        fast = share.share()
        tail.append(
            Claim(
                f"ultracapacitor carries >= {100 * FAST_LOAD_SHARE:g} % of the load faster than {FAST_LOAD_TAU_S:g} s",
                fast >= FAST_LOAD_SHARE,
                fast,
                float("nan"),
                f">= {FAST_LOAD_SHARE:g}",
                source=FAST_LOAD_SOURCE,
                unit="1 (share of the fast load)",
            )
        )
    return [*claims[:on_bus], *added, *claims[on_bus:], *tail]


def _integral(time_s: np.ndarray, power_w: np.ndarray) -> float:
    """Energy of a per-step power with each value held over the step that ends at its time."""
    return float(np.sum(per_step_energy(time_s, power_w)))


def _integral_ahead(time_s: np.ndarray, power_w: np.ndarray) -> float:
    """Energy of a power recorded for the step it starts (the load's ``p_load_w``, the mean over
    the coming step, and its current), each value held over the step after its time."""
    return float(np.sum(load_step_energy(time_s, power_w)))


BUS_AUDIT_ROLES = (
    "bus_voltage",
    "uc_current",
    "fc_voltage",
    "fc_current",
    "battery_voltage",
    "battery_current",
    "fc_bus_current",
    "battery_bus_current",
    "load_current",
    "load_power",
    "h2_used",
)
"""The roles of the bus balance in the vehicle's form (the ultracapacitor on the bus, both other
sources behind the converter pair)."""
TERMINAL_AUDIT_ROLES = ("fc_power", "battery_power", "uc_voltage", "uc_current", "load_power", "h2_used")
"""The roles of its form for any topology: the sources' terminal energies, the load's and every
converter's loss (``converter_losses``)."""


def energy_audit(steps, roles: Roles | None = None) -> dict:
    """The bus's energy balance (the module text) from every step, a chunk at a time. In a topology
    without the vehicle's bus node (:meth:`~orchestrator.roles.Roles.uc_on_the_bus`) the
    sources' terminal energies are balanced against the load's and the converters' losses as the
    topology reports them (``converter_losses``)."""
    roles = roles or vehicle_roles()
    vehicle_form = roles.uc_on_the_bus() and roles.has(*BUS_AUDIT_ROLES)
    keys = ("fc_stack_j", "battery_j", "ultracapacitor_j", "fc_bus_j", "battery_bus_j", "load_j")
    e = dict.fromkeys(keys, 0.0)
    losses_j = 0.0
    traction, h2_g = 0.0, math.nan
    columns = [*roles.present(BUS_AUDIT_ROLES if vehicle_form else TERMINAL_AUDIT_ROLES)]
    columns += [] if vehicle_form else list(roles.many("converter_losses"))
    for chunk in as_records(steps).chunks(columns):
        t = chunk["time"]

        def col(role, chunk=chunk):
            return chunk[roles[role]]

        if vehicle_form:
            v_bus = col("bus_voltage")
            e["fc_stack_j"] += _integral(t, col("fc_voltage") * col("fc_current"))
            e["battery_j"] += _integral(t, col("battery_voltage") * col("battery_current"))
            e["ultracapacitor_j"] += _integral(t, v_bus * col("uc_current"))
            e["fc_bus_j"] += _integral(t, v_bus * col("fc_bus_current"))
            e["battery_bus_j"] += _integral(t, v_bus * col("battery_bus_current"))
            e["load_j"] += _integral_ahead(t, v_bus * col("load_current"))
        else:
            e["fc_stack_j"] += _integral(t, col("fc_power"))
            e["battery_j"] += _integral(t, col("battery_power"))
            e["ultracapacitor_j"] += _integral(t, col("uc_voltage") * col("uc_current"))
            e["load_j"] += _integral_ahead(t, col("load_power"))
            losses_j += sum(_integral(t, chunk[c]) for c in roles.many("converter_losses"))
        traction += _integral_ahead(t, np.clip(col("load_power"), 0.0, None))
        if len(t):
            h2_g = float(col("h2_used")[-1])
    sources = e["fc_stack_j"] + e["battery_j"] + e["ultracapacitor_j"]
    if vehicle_form:
        converter_losses = (e["fc_stack_j"] - e["fc_bus_j"]) + (e["battery_j"] - e["battery_bus_j"])
    else:
        converter_losses = losses_j
        e = {k: v for k, v in e.items() if k not in ("fc_bus_j", "battery_bus_j")}
    residual = sources - e["load_j"] - converter_losses
    relative = residual / max(traction, MIN_AUDIT_BASIS_J)
    return {
        **e,
        "form": "bus node" if vehicle_form else "terminals and reported losses",
        "converter_losses_j": converter_losses,
        "traction_energy_j": traction,
        "sources_j": sources,
        "residual_j": residual,
        "residual_fraction_of_traction": relative,
        "closes": bool(abs(relative) <= AUDIT_TOLERANCE),
        "tolerance": AUDIT_TOLERANCE,
        "h2_used_g": h2_g,
        "h2_lhv_energy_j": h2_g / 2.01588 * 241.83e3,
    }


def hydrogen_claim(flc: dict, rule: dict, cycle: str) -> Claim:
    """flc uses less SOC-corrected hydrogen than rule on ``cycle`` (both from
    :func:`orchestrator.results.economy.soc_corrected_hydrogen`)."""
    a, b = flc["h2_soc_corrected_g"], rule["h2_soc_corrected_g"]
    return Claim(
        f"flc uses less SOC-corrected hydrogen than rule on {cycle}",
        bool(a < b),
        a / b if b else math.nan,
        float("nan"),
        "flc / rule < 1",
        EMERGENT,
        source="thesis Sec. 4.7 (the FLC shares the load so the fuel cell uses less hydrogen); the rule "
        "baseline is this project's thermostat strategy",
        unit="1 (ratio)",
    )


AUDIT = "audit"
THESIS_CLAIMS = 13
"""The thesis' own claims come first in :func:`evaluate_claims`' list (with the bus audit): 12
ranges and the energy balance."""


def audit_claim(audit: dict) -> Claim:
    return Claim(
        "energy audit closes within 0.5 % of traction energy",
        audit["closes"],
        audit["residual_fraction_of_traction"],
        float("nan"),
        "|residual| <= 0.5 %",
        AUDIT,
        source="the bus's energy balance (Kirchhoff's current law at one voltage)",
        unit="1 (share of the traction energy)",
    )


def first_law_claim(balances: list[dict]) -> Claim:
    failing = [b["component"] for b in balances if not b["closes"]]
    worst = max(balances, key=lambda b: abs(b.get("worst_fraction", b["residual_fraction"])) / b["tolerance"])
    return Claim(
        "first-law balance closes for every component",
        not failing,
        worst.get("worst_fraction", worst["residual_fraction"]),
        float("nan"),
        "each |residual| within its tolerance" + (f" (fails: {', '.join(failing)})" if failing else ""),
        AUDIT,
        source=f"orchestrator/results/energy_audit.py; largest relative residual: {worst['component']}",
        unit="1 (share of the component's throughput)",
    )


def claims_summary(steps, roles: Roles | None = None, n_cells: int | None = None) -> dict:
    """``claims`` (as dicts: the thesis' first, then the added emergent ones, then the first-law
    audit), ``energy_audit`` (the bus's), ``first_law_audit`` (per component), the counts by kind,
    and ``all_claims_hold``, as summary.json holds them; in the topology of ``roles`` (default the
    vehicle's), whose claims and balances that do not apply to it are left out; ``n_cells``: the
    run's stack (None: the shipped one's)."""
    from orchestrator.results.energy_audit import first_law_audit

    claims = evaluate_claims(steps, roles)
    audit = energy_audit(steps, roles)
    balances = first_law_audit(steps, n_cells, roles=roles)
    thesis = [c for c in claims if not c.source or c.source == THESIS] + [audit_claim(audit)]
    added = [c for c in claims if c.source and c.source != THESIS] + [first_law_claim(balances)]
    ordered = thesis + added
    counts = {}
    for group, members in (("thesis", thesis), ("added", added)):
        for kind in (ENFORCED, EMERGENT, AUDIT):
            chosen = [c for c in members if c.kind == kind]
            if chosen:
                counts[f"{group}_{kind}"] = {"hold": sum(c.holds for c in chosen), "of": len(chosen)}
    return {
        "claims": [c.as_dict() for c in ordered],
        "energy_audit": audit,
        "first_law_audit": balances,
        "claim_counts": counts,
        "thesis_claims_hold": all(c.holds for c in thesis),
        "all_claims_hold": all(c.holds for c in ordered),
        "claims_not_applicable": not_applicable(roles or vehicle_roles()),
    }
