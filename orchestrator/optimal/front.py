"""Hydrogen against wear: the Pareto front of the DP with wear (:mod:`orchestrator.optimal.health`)
at a range of weights, its total-cost optimum, and every co-simulated strategy placed against it.

A point of the front is the DP's optimum of ``hydrogen + w * wear`` at one weight ``w`` (g per
USD): its SOC-corrected hydrogen and the dollars of stack and pack wear it costs. At ``w = 0`` it
is the hydrogen optimum; at ``w = 1000 / (H2 price per kg)`` the optimum of the total running cost.
A strategy's gap to the front is its hydrogen over the front's at the strategy's own wear
(interpolated along the front), and its running cost over the total-cost optimum's.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.results.economy import Prices

TOTAL_COST = "total cost"
WEIGHTS_G_PER_USD = (0.0, 0.1, 0.3, 1.0, 3.0, 10.0, Prices.default().h2_g_per_usd, 100.0, 1000.0)
"""The front's weights: hydrogen alone, the total running cost at the shipped hydrogen price (27.8
g/USD at 36 USD/kg), and seven more; most of the trade happens below 3 g/USD, where the stack's
starts go from dozens to its one key-on start."""
REFINEMENTS = ("soc", "uc", "fc", "time")


def cycle_distance_km(cycle: str) -> float:
    from orchestrator.cycles import cycle_parameter

    _, found = cycle_parameter(cycle)
    v, t = np.asarray(found.speed_mps), np.asarray(found.time_s)
    return float(np.sum((v[1:] + v[:-1]) / 2 * np.diff(t))) / 1e3


def front_case(cycle: str, weight_g_per_usd: float, refine: str | None = None, soc_start: float = 0.70) -> dict:
    """One point of the front (a plain function: a Dask task runs it)."""
    from orchestrator.optimal.dynamic_programming import Grid
    from orchestrator.optimal.health import solve_with_wear, wear_of
    from orchestrator.optimal.problem import cycle_demand_w, dp_soc_corrected_g

    demand, dt = cycle_demand_w(cycle), 1.0
    grid = Grid()
    if refine == "time":
        demand, dt = np.repeat(demand, 2), 0.5
    elif refine:
        grid = grid.refined(refine)
    started = time.perf_counter()
    optimum = solve_with_wear(demand, dt, soc_start, weight_g_per_usd, grid=grid)
    h2 = dp_soc_corrected_g(optimum)
    wear_usd = optimum.stack_wear_usd + optimum.pack_wear_usd
    price = Prices.default().h2_usd_per_kg
    distance = cycle_distance_km(cycle)
    return {
        "cycle": cycle,
        "weight_g_per_usd": weight_g_per_usd,
        "refine": refine or "",
        "grid": asdict(grid),
        "dt_s": dt,
        "h2_g": optimum.h2_g,
        "soc_final": optimum.soc_final,
        "h2_soc_corrected_g": h2,
        "stack_wear_usd": optimum.stack_wear_usd,
        "pack_wear_usd": optimum.pack_wear_usd,
        "wear_usd": wear_usd,
        "total_usd_per_100km": (h2 / 1e3 * price + wear_usd) / distance * 100,
        **wear_of(optimum, dt),
        "infeasible_steps": optimum.infeasible_steps,
        "solve_s": time.perf_counter() - started,
    }


def strategy_point(run: dict) -> dict:
    """A co-simulated strategy's place in the plane of the front."""
    return {
        "cycle": run["cycle"],
        "strategy": run["strategy"],
        "h2_soc_corrected_g": run["h2_soc_corrected_g"],
        "wear_usd": run["stack_wear_usd"] + run["pack_wear_usd"],
        "stack_starts": run["stack_starts"],
        "total_usd_per_100km": run["total_usd_per_100km"],
    }


def dominated(front: pd.DataFrame) -> np.ndarray:
    """Per point of one cycle's front: another point has no more hydrogen and no more wear, and
    less of one (the DP's grid leaves its optimum up to about 1 % above the true one, so a heavier
    weight can land a point that a lighter one's beats)."""
    h, w = front["h2_soc_corrected_g"].to_numpy(), front["wear_usd"].to_numpy()
    return np.array([bool(np.any((h <= h[k]) & (w <= w[k]) & ((h < h[k]) | (w < w[k])))) for k in range(len(front))])


def front_h2_at(front: pd.DataFrame, wear_usd: float) -> float:
    """The front's hydrogen at a given wear: linear between its non-dominated points; at more wear
    than its hydrogen-only end, that end's hydrogen; at less wear than its other end, NaN (the
    front does not reach there)."""
    points = front[~dominated(front)].sort_values("wear_usd")
    w, h = points["wear_usd"].to_numpy(), points["h2_soc_corrected_g"].to_numpy()
    if wear_usd < w[0]:
        return float("nan")
    if wear_usd >= w[-1]:
        return float(h.min())
    return float(np.interp(wear_usd, w, h))


def write_front(out_dir: Path, cases: list[dict], runs: list[dict]) -> dict:
    """``front.csv`` (every weight), ``front_refinement.csv`` (the total-cost optimum with each grid
    dimension refined), ``front_strategies.csv`` (every strategy's gap), ``front.png`` and
    ``front.md``; returns the tables."""
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = [{k: v for k, v in c.items() if k != "grid"} for c in cases]
    table = pd.DataFrame(rows)
    front = table[table["refine"] == ""].sort_values(["cycle", "weight_g_per_usd"]).reset_index(drop=True)
    front["dominated"] = False
    for cycle in front["cycle"].unique():
        rows = front["cycle"] == cycle
        front.loc[rows, "dominated"] = dominated(front[rows])
    total_w = Prices.default().h2_g_per_usd
    best = front[np.isclose(front["weight_g_per_usd"], total_w)].set_index("cycle")
    refinement = table[np.isclose(table["weight_g_per_usd"], total_w)].copy()
    if len(refinement):
        base = refinement[refinement["refine"] == ""].set_index("cycle")["total_usd_per_100km"]
        refinement["change_pct"] = 100 * (refinement["total_usd_per_100km"] / refinement["cycle"].map(base) - 1)
    points = pd.DataFrame([strategy_point(r) for r in runs if "stack_wear_usd" in r])
    if len(points):
        points["front_h2_at_its_wear_g"] = [
            front_h2_at(front[front["cycle"] == p.cycle], p.wear_usd) for p in points.itertuples()
        ]
        points["above_front_pct"] = 100 * (points["h2_soc_corrected_g"] / points["front_h2_at_its_wear_g"] - 1)
        points["above_total_cost_optimum_pct"] = [
            100 * (p.total_usd_per_100km / best.loc[p.cycle, "total_usd_per_100km"] - 1)
            if p.cycle in best.index
            else float("nan")
            for p in points.itertuples()
        ]
    front.to_csv(out_dir / "front.csv", index=False)
    refinement.to_csv(out_dir / "front_refinement.csv", index=False)
    points.to_csv(out_dir / "front_strategies.csv", index=False)
    _figure(front, points, out_dir / "front.png")
    (out_dir / "front.md").write_text(report(front, refinement, points))
    return {"front": front, "refinement": refinement, "strategies": points}


def _figure(front: pd.DataFrame, points: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cycles = list(dict.fromkeys(front["cycle"]))
    fig, axes = plt.subplots(1, len(cycles), figsize=(5 * len(cycles), 4.2), squeeze=False)
    for ax, cycle in zip(axes[0], cycles, strict=True):
        f = front[front["cycle"] == cycle].sort_values("wear_usd")
        kept = f[~f["dominated"]]
        ax.plot(kept["wear_usd"], kept["h2_soc_corrected_g"], "k.-", label="DP front")
        ax.plot(f[f["dominated"]]["wear_usd"], f[f["dominated"]]["h2_soc_corrected_g"], "kx", label="dominated")
        for row in f.itertuples():
            ax.annotate(f"{row.weight_g_per_usd:g}", (row.wear_usd, row.h2_soc_corrected_g), fontsize=7)
        t = f[np.isclose(f["weight_g_per_usd"], Prices.default().h2_g_per_usd)]
        ax.plot(t["wear_usd"], t["h2_soc_corrected_g"], "k*", markersize=12, label="total-cost optimum")
        if len(points):
            for row in points[points["cycle"] == cycle].itertuples():
                ax.plot(row.wear_usd, row.h2_soc_corrected_g, "o", label=row.strategy)
        ax.set_xscale("log")
        ax.set_xlabel("stack and pack wear (USD)")
        ax.set_ylabel("hydrogen at the starting SOC (g)")
        ax.set_title(f"{cycle}: weights in g/USD")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(front: pd.DataFrame, refinement: pd.DataFrame, points: pd.DataFrame) -> str:
    def md(frame: pd.DataFrame, columns) -> str:
        return frame[[c for c in columns if c in frame]].to_markdown(index=False, floatfmt=".4g") if len(frame) else ""

    lines = [
        "# Hydrogen against wear: the DP's Pareto front and every strategy on it",
        "",
        "Each point: the DP optimum of hydrogen + weight x (stack + pack wear in USD), weight in g/USD "
        f"({Prices.default().h2_g_per_usd:.2f} g/USD is the total running cost at "
        f"{Prices.default().h2_usd_per_kg:g} USD/kg). Hydrogen at the starting SOC.",
        "",
        md(
            front,
            [
                "cycle",
                "weight_g_per_usd",
                "h2_soc_corrected_g",
                "stack_starts",
                "stack_voltage_decay_pct",
                "stack_wear_usd",
                "pack_wear_usd",
                "total_usd_per_100km",
                "dominated",
                "solve_s",
            ],
        ),
        "",
        "## The total-cost optimum with each grid dimension refined",
        "",
        md(refinement, ["cycle", "refine", "h2_soc_corrected_g", "wear_usd", "total_usd_per_100km", "change_pct"]),
        "",
        "## Every strategy against the front",
        "",
        md(
            points,
            [
                "cycle",
                "strategy",
                "h2_soc_corrected_g",
                "wear_usd",
                "stack_starts",
                "front_h2_at_its_wear_g",
                "above_front_pct",
                "total_usd_per_100km",
                "above_total_cost_optimum_pct",
            ],
        ),
        "",
        "![front](front.png)",
        "",
    ]
    return "\n".join(lines)
