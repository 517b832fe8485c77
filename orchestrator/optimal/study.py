"""``python -m orchestrator optimal-ems``: every EMS strategy beside the dynamic-programming optimum.

For each cycle: the DP optimum of the quasi-static vehicle (:mod:`orchestrator.optimal.dynamic_programming`)
at equal final SOC, each dimension of its grid (SOC, UC charge, FC decisions, time) refined once to
show where it has converged, and the DP run again to a final SOC one point higher, which gives the
optimum's own price of charge to set beside the SOC correction the strategies are judged by. Then
every strategy co-simulated at the default step (rule, flc with the design and the calibrated sets,
ann, ecms): its hydrogen, its final SOC, the hydrogen corrected to the starting SOC
(:func:`orchestrator.results.economy.soc_corrected_hydrogen`), how far that is above the optimum, its
claims, the FC's operating points; and the quasi-static model replayed on the strategy's own FC
power trace, against the co-simulation's hydrogen and final SOC (the model's validation).

The cases run as Dask tasks: on a local cluster of ``--workers`` processes, or on ``--scheduler``.
Written into the output folder: ``optimal_ems.md`` (the tables), ``strategies.csv``,
``refinement.csv``, ``traces.csv`` (1-s FC power and SOC of every run and of the optimum) and
``traces.png``.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from components.ems.strategies import EmsParameters
from orchestrator.optimal.problem import cycle_demand_w, dp_soc_corrected_g
from orchestrator.optimal.strategies import STRATEGIES, strategy_settings
from orchestrator.results.economy import Prices
from orchestrator.system import vehicle_roles

CYCLES = ("udds", "ftp", "occ")
REFINEMENTS = ("soc", "uc", "fc", "time")
PRICE_STEP_SOC = 0.01
"""The DP's final SOC raised by this much gives the optimum's marginal price of charge."""
SOC_START = 0.70


def dp_case(cycle: str, refine: str | None, soc_target: float, grid=None) -> dict:
    """One DP solution (a plain function: a Dask task runs it)."""
    from orchestrator.optimal.dynamic_programming import Grid, solve

    demand, dt = cycle_demand_w(cycle), 1.0
    grid = grid or Grid()
    if refine == "time":
        demand, dt = np.repeat(demand, 2), 0.5
    elif refine:
        grid = grid.refined(refine)
    started = time.perf_counter()
    optimum = solve(demand, dt, SOC_START, grid=grid, soc_target=soc_target)
    return {
        "cycle": cycle,
        "refine": refine or "",
        "soc_target": soc_target,
        "grid": asdict(grid),
        "dt_s": dt,
        "optimum": optimum,
        "h2_soc_corrected_g": dp_soc_corrected_g(optimum),
        "solve_s": time.perf_counter() - started,
    }


def per_second(steps: pd.DataFrame, duration_s: int, roles=None) -> pd.DataFrame:
    """1-s means of the FC's bus power and the SOC at each second of a co-simulated run (the
    columns those of ``roles``, default the vehicle's)."""
    roles = roles or vehicle_roles()
    t = steps["time"].to_numpy()
    dt = np.diff(t)
    k = np.minimum(np.floor(t[:-1] + 1e-9).astype(int), duration_s - 1)
    p = (steps[roles["fc_bus_current"]] * steps[roles["bus_voltage"]]).to_numpy()[:-1]
    p_fc = np.bincount(k, weights=p * dt, minlength=duration_s) / np.bincount(k, weights=dt, minlength=duration_s)
    soc = np.interp(np.arange(duration_s + 1), t, steps[roles["battery_soc"]].to_numpy())
    return pd.DataFrame({"p_fc_bus_w": np.append(p_fc, np.nan), "soc": soc})


def strategy_case(fmu_dir: str, cycle: str, name: str) -> dict:
    """One co-simulated strategy, its figures, and the quasi-static model replayed on its FC trace."""
    from components.constants import H2_LHV_J_PER_MOL, H2_MOLAR_MASS_G_PER_MOL
    from orchestrator.api import simulate
    from orchestrator.optimal.dynamic_programming import replay
    from orchestrator.results.economy import soc_corrected_hydrogen

    ems, overrides = strategy_settings(name)
    started = time.perf_counter()
    run = simulate(cycle, ems=ems, overrides=overrides, fmu_dir=fmu_dir)
    if not run.summary["completed"]:
        raise RuntimeError(f"{cycle} {name} did not complete")
    steps = run.steps
    demand = cycle_demand_w(cycle)
    roles = run.roles
    trace = per_second(steps, len(demand), roles)
    corrected = soc_corrected_hydrogen(steps, run.first_law_audit, roles)
    model_run = replay(demand, trace["p_fc_bus_w"].to_numpy()[:-1], 1.0, float(steps[roles["battery_soc"]].iloc[0]))
    i_fc = steps[roles["fc_current"]].to_numpy()[:-1]
    dt = np.diff(steps["time"].to_numpy())
    on = i_fc > 1.0
    p_stack = steps[roles["fc_power"]].to_numpy()[:-1]
    h2_j = corrected["h2_used_g"] / H2_MOLAR_MASS_G_PER_MOL * H2_LHV_J_PER_MOL
    soc = steps[roles["battery_soc"]].to_numpy()
    cost, km = run.summary["running_cost"], run.summary["economy"]["distance_km"]
    return {
        "cycle": cycle,
        "strategy": name,
        "h2_used_g": corrected["h2_used_g"],
        "soc_final": float(soc[-1]),
        "soc_min": float(soc.min()),
        "correction_g": corrected["correction_g"],
        "chain_efficiency": corrected["chain_efficiency"],
        "h2_soc_corrected_g": corrected["h2_soc_corrected_g"],
        "claims_held": sum(bool(c["holds"]) for c in run.claims),
        "claims": len(run.claims),
        "fc_on_share": float(dt[on].sum() / dt.sum()),
        "fc_mean_power_on_w": float((p_stack[on] * dt[on]).sum() / dt[on].sum()) if on.any() else 0.0,
        "fc_stack_efficiency": float((p_stack * dt).sum() / h2_j) if h2_j > 0 else 0.0,
        "model_h2_g": model_run["h2_g"],
        "model_soc_final": model_run["soc_final"],
        "model_limit_steps": model_run["limit_steps"],
        "stack_wear_usd": cost["stack_wear_usd_per_100km"] * km / 100,
        "pack_wear_usd": cost["pack_wear_usd_per_100km"] * km / 100,
        "stack_starts": run.summary["wear"]["stack_starts"],
        "total_usd_per_100km": run.summary["running_cost"]["total_usd_per_100km"],
        "trace": trace,
        "loop_s": time.perf_counter() - started,
    }


def optimal_ems(
    out_dir: Path,
    fmu_dir: Path,
    cycles=CYCLES,
    strategies=tuple(STRATEGIES),
    refinements=REFINEMENTS,
    workers: int = 2,
    scheduler: str | None = None,
    grid=None,
    log=print,
    front_weights=None,
) -> dict:
    """Run every case (as Dask tasks unless ``workers`` is 0 with no scheduler: then here, one
    after another) and write the tables and the figures; returns the tables. With the hydrogen DP,
    the DP with wear at ``front_weights`` (default :data:`orchestrator.optimal.front.WEIGHTS_G_PER_USD`;
    empty: none) and its total-cost optimum with each of ``refinements`` (:mod:`orchestrator.optimal.front`)."""
    from orchestrator.cluster import run_tasks
    from orchestrator.optimal.front import WEIGHTS_G_PER_USD, front_case, write_front

    tasks = [(dp_case, (c, None, SOC_START, grid)) for c in cycles]
    tasks += [(dp_case, (c, r, SOC_START, grid)) for c in cycles for r in refinements]
    tasks += [(dp_case, (c, None, SOC_START + PRICE_STEP_SOC, grid)) for c in cycles]
    tasks += [(strategy_case, (str(fmu_dir), c, s)) for c in cycles for s in strategies]
    weights = WEIGHTS_G_PER_USD if front_weights is None else tuple(front_weights)
    tasks += [(front_case, (c, w)) for c in cycles for w in weights]
    if weights:
        tasks += [(front_case, (c, Prices.default().h2_g_per_usd, r)) for c in cycles for r in refinements]
    results = run_tasks(tasks, workers, scheduler, done=lambda _, result: _log(result, log))
    fronts = [r for r in results if "weight_g_per_usd" in r]
    results = [r for r in results if "weight_g_per_usd" not in r]
    runs = [r for r in results if "optimum" not in r]
    # then the optimum at each run's own final SOC: equal SOC without a correction
    # (within the band the optimum keeps; a run that ends outside it has no such optimum)
    band = (EmsParameters.default().soc_min, EmsParameters.default().soc_max)
    inside = [r for r in runs if band[0] <= r["soc_final"] <= band[1]]
    own = [(dp_case, (r["cycle"], None, r["soc_final"], grid)) for r in inside]
    for run, dp in zip(inside, run_tasks(own, workers, scheduler, done=lambda _, dp: _log(dp, log)), strict=True):
        run["dp_at_own_soc_g"] = dp["optimum"].h2_g
        run["dp_at_own_soc_final"] = dp["optimum"].soc_final
    study = write_study(out_dir, [r for r in results if "optimum" in r], runs)
    if fronts:
        study["front"] = write_front(out_dir, fronts, runs)
    return study


def _log(result: dict, log) -> None:
    if "weight_g_per_usd" in result:
        name = f"{result['cycle']} {result['refine'] or 'base'}"
        log(f"  DP with wear {name} at {result['weight_g_per_usd']:.4g} g/USD: {result['solve_s']:.0f} s")
    elif "optimum" in result:
        name = f"{result['cycle']} {result['refine'] or 'base'}"
        log(f"  DP {name} to SOC {result['soc_target']:.4f}: {result['solve_s']:.0f} s")
    else:
        log(f"  {result['cycle']} {result['strategy']}: {result['loop_s']:.0f} s")


def write_study(out_dir: Path, dps: list[dict], runs: list[dict]) -> dict:
    out_dir.mkdir(parents=True, exist_ok=True)
    base = {d["cycle"]: d for d in dps if not d["refine"] and d["soc_target"] == SOC_START}
    price = {d["cycle"]: d for d in dps if d["soc_target"] != SOC_START}
    refinement = pd.DataFrame(
        [
            {
                "cycle": d["cycle"],
                "refined": d["refine"] or "base",
                "grid": _grid_text(d),
                "h2_g": d["optimum"].h2_g,
                "soc_final": d["optimum"].soc_final,
                "h2_soc_corrected_g": d["h2_soc_corrected_g"],
                "change_pct": 100 * (d["h2_soc_corrected_g"] / base[d["cycle"]]["h2_soc_corrected_g"] - 1),
                "solve_s": d["solve_s"],
            }
            for d in dps
            if d["soc_target"] == SOC_START
        ]
    )
    rows = []
    for r in runs:
        optimum = base[r["cycle"]]["h2_soc_corrected_g"]
        rows.append(
            {
                k: v
                for k, v in {
                    **r,
                    "dp_h2_g": optimum,
                    "above_optimum_pct": 100 * (r["h2_soc_corrected_g"] / optimum - 1),
                    "above_optimum_at_own_soc_pct": 100 * (r["h2_used_g"] / r.get("dp_at_own_soc_g", np.nan) - 1),
                    "model_h2_error_pct": 100 * (r["model_h2_g"] / r["h2_used_g"] - 1),
                    "model_soc_error_pct": 100 * (r["model_soc_final"] / r["soc_final"] - 1),
                }.items()
                if k != "trace"
            }
        )
    table = pd.DataFrame(rows)
    prices = pd.DataFrame(
        [
            {
                "cycle": c,
                "dp_price_g_per_soc_point": (price[c]["h2_soc_corrected_g"] - base[c]["h2_soc_corrected_g"])
                / (100 * PRICE_STEP_SOC),
                "correction_price_g_per_soc_point": _correction_price(table[table["cycle"] == c]),
            }
            for c in base
            if c in price
        ]
    )
    traces = _traces(base, runs)
    table.to_csv(out_dir / "strategies.csv", index=False)
    refinement.to_csv(out_dir / "refinement.csv", index=False)
    traces.to_csv(out_dir / "traces.csv", index=False)
    _figure(traces, out_dir / "traces.png")
    (out_dir / "optimal_ems.md").write_text(report(table, refinement, prices, base))
    return {"strategies": table, "refinement": refinement, "prices": prices, "traces": traces}


def _grid_text(d: dict) -> str:
    g = d["grid"]
    return f"SOC {g['soc_step']:g}, UC {g['uc_nodes_below_ref']} below ref, FC {g['fc_points']}, dt {d['dt_s']:g} s"


def _correction_price(rows: pd.DataFrame) -> float:
    """The hydrogen per SOC point the strategies' correction charges (mean over the strategies)."""
    rows = rows[(rows["soc_final"] - SOC_START).abs() > 1e-4]
    if rows.empty:
        return float("nan")
    return float((rows["correction_g"] / (100 * (SOC_START - rows["soc_final"]))).mean())


def _traces(base: dict, runs: list[dict]) -> pd.DataFrame:
    frames = []
    for cycle, d in base.items():
        o = d["optimum"]
        frames.append(
            pd.DataFrame(
                {
                    "cycle": cycle,
                    "run": "DP optimum",
                    "time_s": o.time_s,
                    "p_fc_bus_w": np.append(o.p_fc_bus_w, np.nan),
                    "soc": o.soc,
                }
            )
        )
    for r in runs:
        t = r["trace"]
        frames.append(
            pd.DataFrame(
                {
                    "cycle": r["cycle"],
                    "run": r["strategy"],
                    "time_s": np.arange(len(t), dtype=float),
                    "p_fc_bus_w": t["p_fc_bus_w"],
                    "soc": t["soc"],
                }
            )
        )
    return pd.concat(frames, ignore_index=True)


def _figure(traces: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cycles = list(dict.fromkeys(traces["cycle"]))
    fig, axes = plt.subplots(len(cycles), 2, figsize=(13, 3.2 * len(cycles)), squeeze=False)
    for row, cycle in zip(axes, cycles, strict=True):
        for run, group in traces[traces["cycle"] == cycle].groupby("run", sort=False):
            style = {"color": "black", "linewidth": 1.6} if run == "DP optimum" else {"linewidth": 0.8}
            row[0].plot(group["time_s"], group["p_fc_bus_w"] / 1e3, label=run, **style)
            row[1].plot(group["time_s"], 100 * group["soc"], label=run, **style)
        row[0].set_ylabel(f"{cycle.upper()}\nFC bus power (kW)")
        row[1].set_ylabel("battery SOC (%)")
        for ax in row:
            ax.grid(alpha=0.3)
    axes[-1][0].set_xlabel("time (s)")
    axes[-1][1].set_xlabel("time (s)")
    axes[0][1].legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(table: pd.DataFrame, refinement: pd.DataFrame, prices: pd.DataFrame, base: dict) -> str:
    lines = [
        "# Every EMS against the dynamic-programming optimum",
        "",
        "Hydrogen at equal final SOC: each co-simulated run's hydrogen corrected to its starting SOC "
        f"({100 * SOC_START:.0f} %) through its own chain efficiency (stack x FC converter x BAT converter "
        "charging); the optimum ends at the starting SOC (its small remainder corrected the same way). "
        "Without a correction: each run's own hydrogen against the optimum that ends at that run's final "
        "SOC (`dp_at_own_soc_g`, `above_optimum_at_own_soc_pct`).",
        "",
    ]
    shown = table[
        [
            "cycle",
            "strategy",
            "h2_used_g",
            "soc_final",
            "correction_g",
            "h2_soc_corrected_g",
            "dp_h2_g",
            "above_optimum_pct",
            "dp_at_own_soc_g",
            "above_optimum_at_own_soc_pct",
            "claims_held",
            "claims",
            "fc_on_share",
            "fc_mean_power_on_w",
            "fc_stack_efficiency",
        ]
    ]
    lines += [shown.to_markdown(index=False, floatfmt=".4g"), ""]
    lines += ["## The optimum", ""]
    for cycle, d in base.items():
        o = d["optimum"]
        lines.append(
            f"- {cycle}: {o.h2_g:.3f} g, final SOC {o.soc_final:.4f} (target {o.soc_target:.2f}), "
            f"corrected {d['h2_soc_corrected_g']:.3f} g; bus {o.v_bus_v.min():.1f}-{o.v_bus_v.max():.1f} V; "
            f"battery {o.i_bat_a.min():.1f} to {o.i_bat_a.max():.1f} A; steps off the limits {o.infeasible_steps}"
        )
    lines += ["", "## Grid refinement (each dimension twice as fine, alone)", ""]
    lines += [refinement.to_markdown(index=False, floatfmt=".4g"), ""]
    if not prices.empty:
        lines += ["## The price of charge: the DP's own against the correction's", ""]
        lines += [prices.to_markdown(index=False, floatfmt=".4g"), ""]
    lines += ["## The quasi-static model replayed on each run's FC power", ""]
    lines += [
        table[
            [
                "cycle",
                "strategy",
                "h2_used_g",
                "model_h2_g",
                "model_h2_error_pct",
                "soc_final",
                "model_soc_final",
                "model_soc_error_pct",
                "model_limit_steps",
            ]
        ].to_markdown(index=False, floatfmt=".5g"),
        "",
    ]
    return "\n".join(lines)
