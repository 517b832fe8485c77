"""``python -m orchestrator train-ann``: the ANN EMS trained from the fuzzy EMS (thesis Sec. 4.7.4).

Training data: co-simulations of the vehicle with the ``flc`` strategy on the cycles, started from
each of ``soc_inits`` (by default the default SOC alone; ``--soc-inits 0.62 0.70 0.78 0.86`` spans
the SOC band 60-90 %); each second gives one sample of the EMS's inputs (battery SOC, filtered load
power) and the fuzzy controller's FC power at them. ``held_out`` leaves one cycle out of the
training data; the comparison then reports it apart. The network (:mod:`components.ems.ann`) is fitted by
Levenberg-Marquardt with a 70/15/15 split; its weights go to ``OUT/ann_ems.json`` and the mean
squared errors per split to ``OUT/training.json``. Then ``ann`` and ``flc`` run on the same cycles
and ``OUT/ann_report.md`` compares them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from components.drive_cycle import CycleError
from components.ems.fuzzy import default_surface
from orchestrator.case import Case, run_case
from orchestrator.exchange.build import DEFAULT_OUT
from orchestrator.masters.master import DEFAULT_STEP_S
from orchestrator.results.claims import evaluate_claims
from orchestrator.tuning.network_fit import train

CYCLES = ("udds", "ftp", "occ")


def _cycles(log) -> list[tuple[str, str]]:
    from orchestrator.cycles import cycle_parameter

    found = []
    for name in CYCLES:
        try:
            found.append((name, cycle_parameter(name)[0]))
        except CycleError as exc:
            log(f"  {name} left out: {exc}")
    return found


def _run(source: str, strategy: str, fmu_dir: Path, step_s: float, stop_time_s, overrides=None):
    case = Case(
        source,
        strategy,
        "wnn_pi",
        overrides or {},
        step_s=step_s,
        stop_time_s=stop_time_s,
        output_interval_s=1.0,
    )
    return run_case(case, fmu_dir, monitor_roles=True)


def check_training_options(
    step_s: float, hidden, max_iterations: int, initial: Path | None, soc_inits, flag=lambda name: f"--{name}"
) -> None:
    """A ValueError naming the first option of a training that cannot run, before any run starts
    (``flag(name)`` names an option as the caller knows it)."""
    from orchestrator.masters.master import step_problem

    if any(n < 1 for n in hidden):
        raise ValueError(f"{flag('hidden')} {' '.join(map(str, hidden))}: every layer needs at least one neuron")
    if problem := step_problem(step_s, flag("step")):
        raise ValueError(problem)
    if max_iterations < 1:
        raise ValueError(f"{flag('max-iterations')} {max_iterations}: at least 1")
    if initial is not None:
        from components.ems.ann import load_network

        sizes = load_network(initial).sizes
        if tuple(sizes) != (2, *hidden, 1):
            raise ValueError(
                f"{flag('initial')} {initial}: a network of hidden sizes {list(sizes[1:-1])}, not the "
                f"{flag('hidden')} {' '.join(map(str, hidden))} to be trained"
            )
    if soc_inits and not all(0.0 < s < 1.0 for s in soc_inits):
        raise ValueError(f"{flag('soc-inits')} {' '.join(map(str, soc_inits))}: each a state of charge in (0, 1)")


def train_ann(
    out_dir: Path,
    fmu_dir: Path = DEFAULT_OUT,
    step_s: float = DEFAULT_STEP_S,
    stop_time_s=None,
    hidden=(10, 10),
    seed: int = 0,
    compare: bool = True,
    log=print,
    soc_inits: tuple[float, ...] | None = None,
    held_out: str | None = None,
    max_iterations: int = 60,
    initial: Path | None = None,
    fuzzy_rules: str = "",
) -> dict:
    """``fuzzy_rules``: the flc the network learns ('' the shipped design, ``calibrated``, or a
    rules file); its runs give the data and its surface the targets."""
    from components.ems.strategies import NAMED_RULES, shipped_file

    out_dir.mkdir(parents=True, exist_ok=True)
    rules_file = shipped_file(fuzzy_rules, NAMED_RULES)
    surface = default_surface(rules_file)  # a missing or malformed file is named before any run
    rules_value = fuzzy_rules if fuzzy_rules in NAMED_RULES else str(Path(fuzzy_rules).resolve())
    flc_overrides = {"ems.fuzzy_rules_file": rules_value}
    cycles = _cycles(log)
    if held_out is not None and held_out not in [name for name, _ in cycles]:
        raise ValueError(f"--held-out {held_out}: not one of the cycles found ({', '.join(n for n, _ in cycles)})")
    socs, loads = [], []
    for name, source in cycles:
        if name == held_out:
            continue
        for soc_init in soc_inits or (None,):
            overrides = dict(flc_overrides)
            if soc_init is not None:
                overrides["battery.soc_init"] = float(soc_init)
            result = _run(source, "flc", fmu_dir, step_s, stop_time_s, overrides)
            frame = result.frame
            socs.append(frame[result.roles["battery_soc"]].to_numpy())
            loads.append(frame[result.roles["filtered_load_power"]].to_numpy())
            log(f"  {name}{'' if soc_init is None else f' from SOC {soc_init:g}'}: {len(frame)} samples")
    soc, load = np.concatenate(socs), np.concatenate(loads)
    target = np.array([surface(s, p) for s, p in zip(soc, load, strict=True)])
    from components.ems.ann import load_network

    start = load_network(initial) if initial is not None else None
    network = train(soc, load, target, hidden=hidden, seed=seed, max_iterations=max_iterations, initial=start)
    if start is not None:
        network.record["continued_from"] = {"file": str(initial), "record": start.record}
    network.record["cycles"] = [name for name, _ in cycles if name != held_out]
    network.record["held_out"] = held_out
    network.record["soc_inits"] = list(soc_inits) if soc_inits else None
    network.record["fuzzy_rules"] = fuzzy_rules or "ems_fuzzy.toml"
    weights = out_dir / "ann_ems.json"
    network.save(weights)
    (out_dir / "training.json").write_text(json.dumps(network.record, indent=2))
    log("  MSE (W^2): " + ", ".join(f"{k} {v:.4g}" for k, v in network.record["mse_w2"].items()))
    if compare:
        shipped = {"ann (shipped)": None} if not fuzzy_rules else {}  # the shipped network learnt the design
        compare_strategies(
            cycles,
            {f"ann {tuple(hidden)}": weights, **shipped},
            fmu_dir,
            step_s,
            stop_time_s,
            out_dir,
            network.record,
            flc_overrides,
        )
    return network.record


def compare_strategies(
    cycles,
    networks: dict[str, Path | None],
    fmu_dir: Path,
    step_s: float,
    stop_time_s,
    out_dir: Path,
    record: dict,
    flc_overrides: dict | None = None,
) -> pd.DataFrame:
    """flc (with ``flc_overrides``: its rules) and each network (None: the shipped one) on every
    cycle, the held-out one marked."""
    from orchestrator.results.economy import soc_corrected_hydrogen

    rows = []
    for name, source in cycles:
        runs = {"flc": _run(source, "flc", fmu_dir, step_s, stop_time_s, flc_overrides)}
        for label, weights in networks.items():
            overrides = {} if weights is None else {"ems.ann_weights_file": str(Path(weights).resolve())}
            runs[label] = _run(source, "ann", fmu_dir, step_s, stop_time_s, overrides)
        roles = runs["flc"].roles
        reference = runs["flc"].steps[roles["fc_power_ref"]].to_numpy()
        for strategy, result in runs.items():
            steps = result.steps
            claims = evaluate_claims(steps, roles)
            v_bus, soc = steps[roles["bus_voltage"]], 100 * steps[roles["battery_soc"]]
            diff = steps[roles["fc_power_ref"]].to_numpy() - reference
            rows.append(
                {
                    "cycle": name,
                    "held_out": name == record.get("held_out"),
                    "strategy": strategy,
                    "v_bus_v": f"{v_bus.min():.2f} - {v_bus.max():.2f}",
                    "soc_bat_pct": f"{soc.min():.2f} - {soc.max():.2f}",
                    "h2_used_g": float(steps[roles["h2_used"]].iloc[-1]),
                    "h2_soc_corrected_g": soc_corrected_hydrogen(steps, roles=roles)["h2_soc_corrected_g"],
                    "p_fc_ref_max_w": float(steps[roles["fc_power_ref"]].max()),
                    "p_fc_ref_rms_difference_w": float(np.sqrt(np.mean(diff**2))),
                    "claims_hold": f"{sum(c.holds for c in claims)}/{len(claims)}",
                }
            )
    table = pd.DataFrame(rows)
    (out_dir / "ann_report.md").write_text(
        "# ANN EMS against the fuzzy EMS it was trained from\n\n"
        f"Network {record['hidden']} hidden tanh neurons ({record.get('weights')} weights), {record['method']}; "
        f"samples {record['samples']} from {', '.join(record.get('cycles', []))}"
        f"{' (held out: ' + record['held_out'] + ')' if record.get('held_out') else ''}, SOC "
        f"{100 * record['domain']['soc'][0]:.1f}-{100 * record['domain']['soc'][1]:.1f} %; MSE (W^2) "
        f"{record['mse_w2']}. `p_fc_ref_rms_difference_w`: the FC power reference's RMS difference from flc's "
        "on the same cycle.\n\n" + table.to_markdown(index=False) + "\n"
    )
    return table
