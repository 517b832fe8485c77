"""What a run writes besides its records and figures (:mod:`orchestrator.results.figures`):
``summary.json`` and ``report.md``, with the rows of the thesis' result tables beside this run's
values."""

from __future__ import annotations

import json
import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from orchestrator.results.energy_use import energy_use_markdown
from orchestrator.results.thesis_table import ROWS


def definitions_markdown(summary: dict, thesis: dict | None) -> list[str]:
    """What each compared quantity means here and in the thesis (docs/claims.md: definitions)."""
    v = summary["table"]
    lines = ["## What the compared quantities mean", ""]
    cycle_s = summary.get("cycle_duration_s")
    if cycle_s and summary["simulated_time_s"] < cycle_s - 1e-6:
        lines.append(
            f"- **A partial run**: {summary['simulated_time_s']:.0f} s of the cycle's {cycle_s:.0f} s; the "
            "thesis' table is for the whole cycle, so its ranges and maxima are not comparable with "
            "this run's."
        )
    eff = thesis.get("fc_efficiency_mean_pct") if thesis else None
    lines.append(
        f"- **FC efficiency**: here the stack's electric power over the LHV of the hydrogen supplied: "
        f"{v['fc_efficiency_mean_pct']:.1f} % on average while conducting, {v['fc_lhv_efficiency_pct']:.1f} % "
        "as electric energy over the hydrogen's LHV energy for the run (about 50 % at the nominal point, "
        "Table IV-2). "
        + (
            f"The thesis' {eff:g} % is not an LHV stack efficiency (no PEM stack reaches it; its own "
            "datasheet gives 50 % at the nominal point) and the thesis does not define it."
            if eff
            else ""
        )
    )
    if thesis and thesis.get("h2_flow_max_lpm") and thesis.get("i_fc_max_a"):
        from components.fuel_cell import FuelCell

        stack = FuelCell()
        i_th, q_th = float(thesis["i_fc_max_a"]), float(thesis["h2_flow_max_lpm"])
        stoich, supplied = stack.stoichiometric_lpm(i_th), stack.supplied_lpm(i_th)
        lines.append(
            f"- **H2 flow**: `h2_flow_lpm` is the hydrogen the regulator supplies at nominal utilisation, "
            "in litres at the stack's temperature and fuel pressure; `h2_stoich_lpm` the stoichiometric "
            "consumption N·i/(2F) in normal litres (0 °C, 101.325 kPa). At the thesis' own peak current "
            f"({i_th:g} A) the stoichiometric flow is {stoich:.2f} l/min and the supplied flow "
            f"{supplied:.2f} l/min, against its {q_th:g} l/min ({100 * (q_th / stoich - 1):+.2f} % "
            f"and {100 * (q_th / supplied - 1):+.2f} %). This run: supplied max "
            f"{v['h2_flow_max_lpm']:.2f}, stoichiometric max {v['h2_stoich_max_lpm']:.2f} l/min."
        )
    lines.append(
        f"- **Load power**: mean over the run {v['p_load_mean_w'] / 1e3:.2f} kW (braking counted negative), "
        f"of the traction power alone {v['p_traction_mean_w'] / 1e3:.2f} kW, over the steps that draw power "
        f'{v["p_load_driving_mean_w"] / 1e3:.2f} kW, against the thesis\' stated "7 kW average" (it says '
        "neither over what nor whether braking counts; README.md, 'Drive cycles and the vehicle load')."
    )
    return lines + [""]


def _fmt(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, list):
        return "—" if any(math.isnan(v) for v in value) else f"{value[0]:.4g} – {value[1]:.4g}"
    return "—" if math.isnan(value) else f"{value:.4g}"


def table_markdown(values: dict, thesis: dict | None) -> str:
    lines = ["| quantity | unit | this run | thesis |", "|---|---|---|---|"]
    for key, label, unit, _ in ROWS:
        lines.append(f"| {label} | {unit} | {_fmt(values.get(key))} | {_fmt(thesis.get(key)) if thesis else '—'} |")
    return "\n".join(lines)


def write_summary(out_dir: Path, summary: dict) -> Path:
    path = out_dir / "summary.json"

    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        if isinstance(x, np.generic):
            return clean(x.item())
        return x

    path.write_text(json.dumps(clean(summary), indent=2))
    return path


def _number(x) -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.6g}"


def claims_markdown(summary: dict) -> list[str]:
    """The claims by group: the thesis' (each enforced one with how long its saturation was
    active: the design's margin, not a finding) and the emergent ones added here."""
    counts = summary.get("claim_counts", {})

    def count(key):
        c = counts.get(key)
        return f"{c['hold']}/{c['of']}" if c else "0/0"

    lines = [
        "## Claims",
        "",
        f"The thesis' own: {count('thesis_enforced')} enforced by a saturation (they cannot fail while it is "
        f"there), {count('thesis_emergent')} emergent, {count('thesis_audit')} audit. Added emergent claims: "
        f"{count('added_emergent')}; first-law audit: {count('added_audit')}.",
        "",
        "| claim | kind | holds | value | unit | at (s) | saturation active (s) | kept by / source |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in summary["claims"]:
        kind = c.get("kind", "emergent")
        why = c.get("enforced_by") or c.get("source") or ""
        lines.append(
            f"| {c['name']} | {kind} | {'yes' if c['holds'] else '**no**'} | {_number(c['value'])} | "
            f"{c.get('unit', '')} | {_number(c['time_s'])} | "
            f"{_number(c.get('limit_active_s')) if kind == 'enforced' else ''} | {why} |"
        )
    for c in summary.get("claims_not_applicable", []):  # shown, not counted
        lines.append(f"| {c['name']} | not applicable | n/a | | | | | {c['why']} |")
    return lines + [""]


def first_law_markdown(balances: list[dict]) -> list[str]:
    if not balances:
        return []
    lines = [
        "## First-law audit, component by component",
        "",
        "Each from the FMUs' own outputs (orchestrator/results/energy_audit.py); residual relative to the "
        "component's throughput; the storage elements also per direction.",
        "",
        "| component | source (Wh) | terms (Wh) | residual (Wh) | residual | by direction | closes |",
        "|---|---|---|---|---|---|---|",
    ]
    skip = {"source_j", "residual_j", "throughput_j"}
    for b in balances:
        terms = ", ".join(
            f"{k[:-2].replace('_', ' ')} {v / 3600:.3f}" for k, v in b.items() if k.endswith("_j") and k not in skip
        )
        phases = "; ".join(f"{name} {100 * p['residual_fraction']:+.3f} %" for name, p in b.get("phases", {}).items())
        lines.append(
            f"| {b['component']} | {b['source_j'] / 3600:.3f} | {terms} | {b['residual_j'] / 3600:.4f} | "
            f"{100 * b['residual_fraction']:+.4f} % (tolerance {100 * b['tolerance']:g} %) | {phases} | "
            f"{'yes' if b['closes'] else '**no**'} |"
        )
    return lines + [""]


def deviations() -> list[dict]:
    """Where the project departs from the thesis (``orchestrator/data/deviations.toml``)."""

    return tomllib.loads(resources.files("orchestrator.data").joinpath("deviations.toml").read_text())["deviation"]


def deviations_markdown(overrides: dict) -> list[str]:
    lines = [
        "## Deviations from the thesis",
        "",
        "Where this run's model departs from the thesis, and why (`docs/deviations.md` measures each):",
        "",
    ]
    for d in deviations():
        set_here = [p for p in d.get("parameters", []) if p in overrides]
        note = "".join(f" This run sets `{p}` = {overrides[p]!r}." for p in set_here)
        lines.append(
            f"- **Deviation: {d['name']}.** Thesis: {d['thesis']}. Here: {d['here']}. "
            f"{' '.join(d['reason'].split())}{note}"
        )
    return lines + [""]


def demand_markdown(summary: dict) -> list[str]:
    """What the load demanded against what the sources gave: the check before the run and the
    time the demand was not met (see :mod:`orchestrator.results.demand`)."""
    check, unmet = summary.get("demand_check"), summary.get("unmet_demand")
    if check is None or unmet is None:
        return []
    lines = [
        "## Demand",
        "",
        f"Before the run: peak demand {check['peak_demand_w'] / 1e3:.2f} kW at {check['peak_time_s']:g} s against "
        f"the sources' sustained {check['sustained_rating_w'] / 1e3:.2f} kW (stack at its rated point, pack at "
        f"its continuous limit); above it for {check['time_above_rating_s']:g} s, the hardest stretch taking "
        f"{check['largest_excess_energy_j'] / 1e3:.2f} kJ of the {check['uc_buffer_j'] / 1e3:.2f} kJ the "
        "ultracapacitor holds above the bus's lower limit.",
        "",
    ]
    if unmet["duration_s"] > 0:
        causes = ", ".join(f"{name} {s:.1f} s" for name, s in unmet["by_cause_s"].items() if s > 0)
        lines.append(
            f"**The sources did not meet the demand for {unmet['duration_s']:.1f} s** (first at "
            f"{unmet['first_time_s']:.1f} s; {causes}); the load drew "
            f"{unmet['energy_not_drawn_j'] / 1e3:.3g} kJ less than it demanded. The speed figure marks "
            "these times."
        )
    else:
        lines.append(
            "The sources met the demand throughout: the load drew what it demanded, the bus stayed at or "
            "above its lower limit under load, and no storage on the bus was at its limit while discharging."
        )
    return [*lines, ""]


def report_markdown(summary: dict, thesis: dict | None, figure_names: list[str]) -> str:
    cfg = summary["config"]
    topology = cfg.get("topology")
    where = f", topology {topology}" if topology and topology != "uc_on_bus" else ""
    lines = [
        f"# Co-simulation report: {cfg['cycle']}, EMS {cfg['ems']}, battery control {cfg['battery_control']}{where}",
        "",
    ]
    status = "completed" if summary["completed"] else f"**stopped**: {summary['error']}"
    lines += [
        f"- run {status}; {summary['simulated_time_s']:.1f} s simulated at a {cfg['step_s'] * 1e3:g} ms "
        f"communication step ({cfg.get('master') or cfg['algorithm']})"
        + (f" of the FMI {cfg['fmi_version']} FMUs" if cfg.get("fmi_version") else "")
        + f" in {summary['wall_time_s']:.1f} s "
        f"(real-time factor {summary['real_time_factor']:.0f})"
    ]
    e = summary.get("economy")
    if e:
        lines.append(
            f"- {e['distance_km']:.2f} km; H2 {e['h2_used_g']:.2f} g ({e['km_per_kg_h2']:.0f} km/kg), at the "
            f"starting SOC {e['h2_soc_corrected_g']:.2f} g ({e['km_per_kg_h2_soc_corrected']:.0f} km/kg, "
            f"{e['mpgge_soc_corrected']:.0f} mpgge); battery SOC {e['delta_soc_pp']:+.2f} points"
            + _load_basis_text(e.get("load"))
        )
    lines += running_cost_lines(summary.get("wear"), summary.get("running_cost"))
    lines.append("")
    lines += claims_markdown(summary)
    a = summary["energy_audit"]
    lines += [
        "",
        "## Energy audit",
        "",
        f"Sources at their terminals: FC {a['fc_stack_j'] / 3.6e3:.2f} Wh, battery "
        f"{a['battery_j'] / 3.6e3:.2f} Wh, UC {a['ultracapacitor_j'] / 3.6e3:.2f} Wh; load "
        f"{a['load_j'] / 3.6e3:.2f} Wh; converter losses {a['converter_losses_j'] / 3.6e3:.2f} Wh. "
        f"Residual {a['residual_j']:.3g} J = {100 * a['residual_fraction_of_traction']:.2g} % of the "
        f"traction energy ({a['traction_energy_j'] / 3.6e3:.2f} Wh): "
        f"{'closes' if a['closes'] else '**does not close**'} (tolerance 0.5 %). H2 used "
        f"{a['h2_used_g']:.2f} g ({a['h2_lhv_energy_j'] / 3.6e3:.1f} Wh LHV).",
        "",
    ]
    lines += energy_use_markdown(summary.get("energy_use"))
    lines += first_law_markdown(summary.get("first_law_audit", []))
    limits = summary.get("limits", [])
    lines += ["## Physical limits", ""]
    if limits:
        lines += ["| limit | first active at | active in all |", "|---|---|---|"]
        lines += [f"| {h['limit']} | {h['first_time_s']:.1f} s | {h['duration_s']:.1f} s |" for h in limits]
    else:
        lines.append(
            "No source reached a physical limit (battery full or empty, ultracapacitor empty or at "
            "its surge voltage, stack above its maximum current)."
        )
    lines.append("")
    lines += demand_markdown(summary)
    heading = (
        f"## Results beside the thesis (Table {thesis['table']})"
        if thesis
        else "## Results (the thesis has no table for this cycle, EMS and controller)"
    )
    lines += [heading, "", table_markdown(summary["table"], thesis), ""]
    lines += definitions_markdown(summary, thesis)
    lines += deviations_markdown(cfg.get("overrides") or {})
    if "reference_error" in summary:
        r = summary["reference_error"]
        lines += [
            "## Error against the in-process reference",
            "",
            f"Bus voltage: max {r['v_bus_max_v']:.3g} V, RMS {r['v_bus_rms_v']:.3g} V; battery SOC: max "
            f"{r['soc_bat_max_pp']:.3g} percentage points; H2: {100 * r['h2_relative']:.3g} %; "
            f"reference step {r['reference_step_s'] * 1e3:g} ms. Energy differences: FC "
            f"{r['fc_stack_energy_error_wh']:.3g} Wh, battery {r['battery_energy_error_wh']:.3g} Wh, "
            f"UC {r['ultracapacitor_energy_error_wh']:.3g} Wh, load {r['load_energy_error_wh']:.3g} Wh.",
            "",
        ]
    lines += ["## Figures", ""] + [f"![{n}]({n})" for n in figure_names] + [""]
    return "\n".join(lines)


def running_cost_lines(wear: dict | None, cost: dict | None) -> list[str]:
    """The report's lines on the sources' wear and what the run cost per 100 km."""
    if not wear or not cost:
        return []
    lines = []
    parts = [f"hydrogen {cost['h2_usd_per_100km']:.2f}"]
    if "stack_wear_usd_per_100km" in cost:
        parts.append(f"stack wear {cost['stack_wear_usd_per_100km']:.2f}")
    if "pack_wear_usd_per_100km" in cost:
        parts.append(f"pack wear {cost['pack_wear_usd_per_100km']:.2f}")
    p = cost["prices"]
    lines.append(
        f"- running cost {cost['total_usd_per_100km']:.2f} USD per 100 km: {', '.join(parts)} (H2 at "
        f"{p['h2_usd_per_kg']:g} USD/kg, stack {p['stack_usd_per_kw']:g} USD/kW, pack {p['pack_usd_per_kwh']:g} "
        "USD/kWh: orchestrator/data/prices.toml)"
    )
    if "stack_life_used" in wear:
        lines.append(
            f"- stack wear (Pei et al. 2008): voltage decay {wear['stack_voltage_decay_pct']:.4f} % "
            f"({1e6 * wear['stack_cell_voltage_loss_v']:.1f} uV per cell) from {wear['stack_starts']:.0f} starts, "
            f"{wear['stack_load_change_cycles']:.2f} load-change cycles, {wear['stack_low_power_time_s']:.0f} s at "
            f"low power and {wear['stack_high_power_time_s']:.0f} s at high power; at this usage the stack lasts "
            f"{cost['stack_life_h']:.0f} h ({cost['stack_life_km']:.0f} km)"
        )
    if "pack_life_used" in wear:
        lines.append(
            f"- pack wear (Wang et al. 2011): capacity fade {wear['pack_capacity_fade_pct']:.4f} % over "
            f"{wear['pack_throughput_ah']:.2f} Ah of throughput; at this usage the pack lasts "
            f"{cost['pack_life_h']:.0f} h ({cost['pack_life_km']:.0f} km)"
        )
    return lines


def _load_basis_text(load: dict | None) -> str:
    """What car and load the economy line is of."""
    if not load:
        return ""
    scaled = load["power_scale"] != 1.0
    return f". The economy of a {load['mass_kg']:.0f} kg car (Cd A {load['drag_area_m2']:.2f} m2)" + (
        f" whose electrical load is scaled by {load['power_scale']:g} (peak {load['peak_w'] / 1e3:.1f} kW; "
        f"unscaled {load['unscaled_peak_w'] / 1e3:.1f} kW), not of the car itself: its economy is "
        + load["unscaled_car"]
        if scaled
        else ", unscaled"
    )
