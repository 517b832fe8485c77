"""The MPC strategy's tables: every predictor against flc, ecms and the DP optimum on the shipped
cycles, and the horizon's effect on UDDS, as markdown:
``python3 tools/mpc_tables.py > docs/predictive-and-learning/mpc.md`` (about 3 minutes on 2 cores)."""

from __future__ import annotations

import sys

from orchestrator.api import simulate
from orchestrator.cluster import run_tasks

CYCLES = ("udds", "ftp", "occ", "wltc3b")
PREDICTORS = ("constant", "exponential", "trend", "preview")
HORIZONS_S = (2.0, 5.0, 10.0, 20.0, 40.0, 80.0)
INTEGRAL_GAINS_PER_S = (0.0, 0.01, 0.03, 0.1)
INTEGRAL = "ems.mpc_soc_integral_gain_per_s"
WEAR = "ems.mpc_wear_weight_g_per_usd"
RUNNING_COST = 1000.0 / 36.0
"""The wear weight at which the plan's cost is the running cost (g of H2 a dollar buys at 36 USD/kg)."""


def one(cycle: str, ems: str, overrides: dict) -> dict:
    summary = simulate(cycle, ems=ems, overrides=overrides).summary
    decision = summary.get("decision_time") or {}
    return {
        "h2_g": summary["economy"]["h2_used_g"],
        "h2_corrected_g": summary["economy"]["h2_soc_corrected_g"],
        "delta_soc_pp": summary["economy"]["delta_soc_pp"],
        "total_usd_per_100km": summary["running_cost"]["total_usd_per_100km"],
        "starts": summary["wear"]["stack_starts"],
        "median_ms": 1e3 * decision["median_s"] if decision else None,
        "p99_ms": 1e3 * decision["p99_s"] if decision else None,
    }


def optimum(cycle: str) -> float:
    from orchestrator.optimal.study import SOC_START, dp_case

    return dp_case(cycle, None, SOC_START)["h2_soc_corrected_g"]


def main() -> None:
    cases = [(c, "flc", {}) for c in CYCLES] + [(c, "ecms", {}) for c in CYCLES]
    cases += [(c, "mpc", {"ems.mpc_predictor": p}) for c in CYCLES for p in PREDICTORS]
    cases += [(c, "mpc", {"ems.mpc_predictor": p, "ems.mpc_slew_w_per_s": 0.0}) for c in CYCLES for p in PREDICTORS]
    cases += [
        (c, "mpc", {"ems.mpc_predictor": p, WEAR: RUNNING_COST}) for c in CYCLES for p in ("exponential", "preview")
    ]
    horizons = [
        ("udds", "mpc", {"ems.mpc_predictor": p, "ems.mpc_horizon_s": h, **wear})
        for p in ("exponential", "preview")
        for wear in ({}, {WEAR: RUNNING_COST})
        for h in HORIZONS_S
    ]
    gains = [(c, "mpc", {INTEGRAL: k}) for c in CYCLES for k in INTEGRAL_GAINS_PER_S]
    measured = cases + horizons + gains
    results = run_tasks([(one, case) for case in measured] + [(optimum, (c,)) for c in CYCLES], None)
    runs = dict(zip([repr(c) for c in measured], results, strict=False))
    best = dict(zip(CYCLES, results[len(measured) :], strict=True))

    def label(ems, overrides):
        if ems != "mpc":
            return ems
        slew = "no slew limit" if overrides.get("ems.mpc_slew_w_per_s") == 0.0 else "slew 360 W/s"
        wear = ", wear-priced" if WEAR in overrides else ""
        return f"mpc {overrides['ems.mpc_predictor']}, {slew}{wear}"

    print("| cycle | strategy | H2 g | H2 SOC-corr. g | above DP % | delta SOC pp | starts | USD/100 km | plan ms |")
    print("|---|---|---|---|---|---|---|---|---|")
    for case in cases:
        r, cycle = runs[repr(case)], case[0]
        above = 100 * (r["h2_corrected_g"] / best[cycle] - 1)
        timing = f"{r['median_ms']:.2f} / {r['p99_ms']:.2f}" if r["median_ms"] is not None else "-"
        print(
            f"| {cycle} | {label(case[1], case[2])} | {r['h2_g']:.3f} | {r['h2_corrected_g']:.3f} | {above:+.2f} | "
            f"{r['delta_soc_pp']:+.3f} | {r['starts']:.0f} | {r['total_usd_per_100km']:.2f} | {timing} |"
        )
    for cycle in CYCLES:
        print(f"| {cycle} | DP optimum (70 % to 70 %) | | {best[cycle]:.3f} | 0 | 0 | | | |")
    print()
    print("| UDDS horizon s | predictor | H2 SOC-corr. g | above DP % | delta SOC pp | starts | USD/100 km | plan ms |")
    print("|---|---|---|---|---|---|---|---|")
    for case in horizons:
        r = runs[repr(case)]
        above = 100 * (r["h2_corrected_g"] / best["udds"] - 1)
        priced = ", wear-priced" if WEAR in case[2] else ""
        print(
            f"| {case[2]['ems.mpc_horizon_s']:g} | {case[2]['ems.mpc_predictor']}{priced}"
            f" | {r['h2_corrected_g']:.3f} | {above:+.2f} | {r['delta_soc_pp']:+.3f} | {r['starts']:.0f} | "
            f"{r['total_usd_per_100km']:.2f} | {r['median_ms']:.2f} / {r['p99_ms']:.2f} |"
        )
    print()
    flc = {case[0]: runs[repr(case)]["h2_corrected_g"] for case in cases if case[1] == "flc"}
    print("| cycle | k_i 1/s | H2 SOC-corr. g | against flc % | above DP % | delta SOC pp |")
    print("|---|---|---|---|---|---|")
    for case in gains:
        r, cycle = runs[repr(case)], case[0]
        against, above = 100 * (r["h2_corrected_g"] / flc[cycle] - 1), 100 * (r["h2_corrected_g"] / best[cycle] - 1)
        print(
            f"| {cycle} | {case[2][INTEGRAL]:g} | {r['h2_corrected_g']:.3f} | {against:+.2f} | {above:+.2f} | "
            f"{r['delta_soc_pp']:+.3f} |"
        )
    print(file=sys.stderr)


if __name__ == "__main__":
    main()
