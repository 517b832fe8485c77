"""Tables IV-5 and IV-6 computed from the components' datasheets (``orchestrator/data/topology_sizing.toml``).

Storage: a string of n battery modules has n times a module's voltage, mass and volume and its
capacity; a string of n UC cells has n times a cell's voltage, mass and volume, 1/n of its
capacitance and the charge C V of one cell. Converters: the selected topology's total mass (Table
IV-6) less its FC and storage is the mass of its two converters; divided by their rated power
(8 + 4.937 kW, eq. 4.4) it gives a specific mass that sizes every topology's converters by their
rated power. Efficiency (eq. 4.3): every rated power through its converter's efficiency, over the
rated powers, a storage element on the bus counting at 1.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources

RATED = {"fc": "p_fc_kw", "bat": "p_bat_kw", "uc": "p_uc_kw"}


def sizing_data() -> dict:
    return tomllib.loads(
        resources.files("orchestrator.data").joinpath("topology_sizing.toml").read_text(encoding="utf-8")
    )


@dataclass(frozen=True)
class TopologySize:
    name: str
    figure: str
    battery_v: float
    battery_ah: float
    battery_kg: float
    battery_m3: float
    uc_v: float
    uc_f: float
    uc_ah: float
    uc_kg: float
    uc_m3: float
    converter_kw: float
    converter_kg: float
    total_kg: float
    volume_m3: float
    """FC and storage (the thesis gives no converter volumes)."""
    efficiency_pct: float
    thesis: dict


def converter_specific_mass_kg_per_kw(data: dict | None = None) -> float:
    """The selected topology's converter mass over its converters' rated power."""
    data = data or sizing_data()
    selected = data["topologies"]["uc_on_bus"]
    fixed = (
        data["fuel_cell"]["mass_kg"]
        + selected["battery_modules"] * data["battery_module"]["mass_kg"]
        + selected["uc_cells"] * data["uc_cell"]["mass_kg"]
    )
    rated = sum(data["ratings"][RATED[c]] for c in selected["behind_converter"])
    return (data["converters"]["selected_total_kg"] - fixed) / rated


def rating_efficiency_pct(behind_converter: list[str], ratings: dict) -> float:
    """Eq. 4.3: sum of rated powers, those behind a converter times its efficiency, over their sum."""
    eta = ratings["converter_efficiency"]
    total = sum(ratings[key] for key in RATED.values())
    delivered = sum(ratings[RATED[c]] * (eta if c in behind_converter else 1.0) for c in RATED)
    return 100.0 * delivered / total


def size_topologies(data: dict | None = None) -> list[TopologySize]:
    data = data or sizing_data()
    fc, module, cell, ratings = data["fuel_cell"], data["battery_module"], data["uc_cell"], data["ratings"]
    k_conv = converter_specific_mass_kg_per_kw(data)
    sizes = []
    for name, t in data["topologies"].items():
        n_b, n_u = t["battery_modules"], t["uc_cells"]
        conv_kw = sum(ratings[RATED[c]] for c in t["behind_converter"])
        battery_kg, uc_kg = n_b * module["mass_kg"], n_u * cell["mass_kg"]
        battery_m3, uc_m3 = n_b * module["volume_m3"], n_u * cell["volume_m3"]
        sizes.append(
            TopologySize(
                name=name,
                figure=t["figure"],
                battery_v=n_b * module["v_nominal_v"],
                battery_ah=module["capacity_ah"],
                battery_kg=battery_kg,
                battery_m3=battery_m3,
                uc_v=n_u * cell["v_rated_v"],
                uc_f=cell["capacitance_f"] / n_u,
                uc_ah=cell["capacitance_f"] * cell["v_rated_v"] / 3600.0,
                uc_kg=uc_kg,
                uc_m3=uc_m3,
                converter_kw=conv_kw,
                converter_kg=k_conv * conv_kw,
                total_kg=fc["mass_kg"] + battery_kg + uc_kg + k_conv * conv_kw,
                volume_m3=fc["volume_m3"] + battery_m3 + uc_m3,
                efficiency_pct=rating_efficiency_pct(t["behind_converter"], ratings),
                thesis=dict(t["thesis"]),
            )
        )
    return sizes


def sizing_markdown(sizes: list[TopologySize], k_conv: float) -> list[str]:
    """Tables IV-5 and IV-6, each number beside the thesis's."""
    rows = [
        ("Battery voltage (V)", "battery_v", "battery_v", 0),
        ("Battery modules in series", None, "battery_cells", 0),
        ("Battery capacity (Ah)", "battery_ah", "battery_ah", 2),
        ("Battery mass (kg)", "battery_kg", "battery_kg", 1),
        ("Battery volume (m3)", "battery_m3", "battery_m3", 4),
        ("UC voltage (V)", "uc_v", "uc_v", 1),
        ("UC cells in series", None, "uc_cells", 0),
        ("UC capacitance (F)", "uc_f", "uc_f", 2),
        ("UC charge C V (Ah)", "uc_ah", "uc_ah", 3),
        ("UC mass (kg)", "uc_kg", "uc_kg", 2),
        ("UC volume (m3)", "uc_m3", "uc_m3", 5),
    ]
    cells = {"battery_cells": lambda s: s.thesis["battery_cells"], "uc_cells": lambda s: s.thesis["uc_cells"]}
    head = "| | " + " | ".join(f"Fig. {s.figure}: here | thesis" for s in sizes) + " |"
    lines = ["Table IV-5 (storage):", "", head, "|---|" + "---|---|" * len(sizes)]
    for label, attr, key, digits in rows:
        values = []
        for s in sizes:
            mine = cells[key](s) if attr is None else getattr(s, attr)
            values += [f"{mine:.{digits}f}", f"{s.thesis[key]:g}"]
        lines.append(f"| {label} | " + " | ".join(values) + " |")
    lines += ["", "Table IV-6 (whole system):", "", head, "|---|" + "---|---|" * len(sizes)]
    lines.append("| Converters' rated power (kW) | " + " | ".join(f"{s.converter_kw:.3f} | -" for s in sizes) + " |")
    lines.append(
        f"| Converters' mass at {k_conv:.3f} kg/kW (kg) | "
        + " | ".join(
            f"{s.converter_kg:.1f} | {s.thesis['total_kg'] - (s.total_kg - s.converter_kg):.1f}" for s in sizes
        )
        + " |"
    )
    lines.append(
        "| Total mass (kg) | " + " | ".join(f"{s.total_kg:.1f} | {s.thesis['total_kg']:g}" for s in sizes) + " |"
    )
    lines.append("| FC and storage volume (m3) | " + " | ".join(f"{s.volume_m3:.4f} | -" for s in sizes) + " |")
    lines.append(
        "| Rating efficiency, eq. 4.3 (%) | "
        + " | ".join(f"{s.efficiency_pct:.2f} | {s.thesis['efficiency_pct']:g}" for s in sizes)
        + " |"
    )
    return lines
