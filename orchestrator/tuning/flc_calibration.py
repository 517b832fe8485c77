"""``python -m orchestrator calibrate-flc``: the fuzzy EMS's sets fitted to the thesis's published
operating points.

The thesis's membership functions (its Fig. IV-18) are illegible, so the shipped design
(``components/data/ems_fuzzy.toml``) derives them from the bands of Sec. 4.7.2. This command fits
them instead to what the thesis reports its vehicle did on UDDS (``orchestrator/data/flc_calibration.toml``:
SOC range, FC current and voltage extremes, hydrogen maximum and mean, bus and UC ranges, the power
split at 195 s), each number weighted by how far the thesis can be trusted on it. The rule base
(Table IV-13), the crisp SOC bands (60 / 85 %) and the supervision (Sec. 4.7.2) stay the thesis's.

What is fitted (:data:`FLC_SPACE`, 9 values): the output sets' floor (the least FC power the VL set
asks for) and the three crossings between neighbouring output sets with their transition half-width;
the load sets' three crossings with their half-width. The PSO runs on Dask like the tuner's; each
candidate is one co-simulation of the cycle with its sets written to a rules file.

Written into the output folder: ``pso/`` (checkpoint, history), ``ems_fuzzy_calibrated.toml`` (the
sets with their provenance; ``--install`` copies it into the package), and, unless ``--no-compare``,
the comparison with the thesis number by number on the calibration cycle and the held-out ones
(``comparison.csv``, ``calibration.md``, figures side by side for both presets).
"""

from __future__ import annotations

import hashlib
import json
import math
import tempfile
import time
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.exchange.build import DEFAULT_OUT
from orchestrator.masters.master import DEFAULT_STEP_S
from orchestrator.tuning.flc_calibration_report import calibration_markdown, error_bars_figure, side_by_side_figure
from orchestrator.tuning.spaces import Space

CALIBRATED_FILE = "ems_fuzzy_calibrated.toml"
CYCLES = ("udds", "ftp", "occ")
P_LOAD_RANGE_W = 12000.0
P_FC_RANGE_W = 9000.0
NEG_SET = (-P_LOAD_RANGE_W, -P_LOAD_RANGE_W, -50.0, 0.0)
"""Braking: kept as the design has it (the rules map it like VL)."""

FLC_SPACE = Space(
    "flc",
    (
        "out_floor_w",
        "out_gap_vl_l_w",
        "out_gap_l_m_w",
        "out_gap_m_h_w",
        "out_half_width_w",
        "load_vl_l_w",
        "load_gap_l_m_w",
        "load_gap_m_h_w",
        "load_half_width_w",
    ),
    (0.0, 200.0, 200.0, 200.0, 25.0, 100.0, 200.0, 200.0, 25.0),
    (3000.0, 4000.0, 4000.0, 4000.0, 750.0, 3000.0, 6000.0, 6000.0, 1000.0),
)
"""Output (FC power): VL is full from the floor to the first crossing, each crossing m_k is where
the lower set falls and the upper rises over m_k -+ half-width. Load: crossings l_k, the upper set
rising over [l_k - w, l_k] and the lower falling over [l_k, l_k + w], so every load has a set at
full membership (the design's construction, ems_fuzzy.toml). Gaps keep the crossings ordered."""


# -- the sets of a candidate --------------------------------------------------------------------
def membership_sets(values: dict[str, float]) -> dict[str, dict[str, list[float]]]:
    """The trapezoids of a candidate (W), every breakpoint ordered and inside its range."""
    w_out = values["out_half_width_w"]
    floor = values["out_floor_w"]
    gaps = [values["out_gap_vl_l_w"], values["out_gap_l_m_w"], values["out_gap_m_h_w"]]
    w_out = min(w_out, 0.5 * min(gaps) - 1.0)
    m = np.cumsum([floor + gaps[0], gaps[1], gaps[2]])
    m = np.minimum(m, P_FC_RANGE_W - w_out - np.array([3.0, 2.0, 1.0]) * (2 * w_out + 1.0))
    m1, m2, m3 = (float(x) for x in m)
    floor = min(floor, m1 - w_out)
    output = {
        "VL": [floor, floor, m1 - w_out, m1 + w_out],
        "L": [m1 - w_out, m1 + w_out, m2 - w_out, m2 + w_out],
        "M": [m2 - w_out, m2 + w_out, m3 - w_out, m3 + w_out],
        "H": [m3 - w_out, m3 + w_out, P_FC_RANGE_W, P_FC_RANGE_W],
    }
    w_load = values["load_half_width_w"]
    l_gaps = [values["load_gap_l_m_w"], values["load_gap_m_h_w"]]
    w_load = min(w_load, 0.5 * min(l_gaps), 0.5 * values["load_vl_l_w"])
    l1 = values["load_vl_l_w"]
    l2, l3 = l1 + l_gaps[0], min(l1 + l_gaps[0] + l_gaps[1], P_LOAD_RANGE_W - 2 * w_load)
    load = {
        "NEG": list(NEG_SET),
        "VL": [-100.0, -50.0, l1, l1 + w_load],
        "L": [l1 - w_load, l1, l2, l2 + w_load],
        "M": [l2 - w_load, l2, l3, l3 + w_load],
        "H": [l3 - w_load, l3, P_LOAD_RANGE_W, P_LOAD_RANGE_W],
    }
    return {
        "output": {k: [round(x, 3) for x in v] for k, v in output.items()},
        "load": {k: [round(x, 3) for x in v] for k, v in load.items()},
    }


def _list(points) -> str:
    return "[" + ", ".join(repr(float(x)) for x in points) + "]"


def rules_text(values: dict[str, float], title: str, source: str) -> str:
    """A fuzzy-system data file (the format of ``ems_fuzzy.toml``) with the candidate's sets and
    the shipped design's SOC sets and rule base."""
    shipped = tomllib.loads(resources.files("components.data").joinpath("ems_fuzzy.toml").read_text(encoding="utf-8"))
    sets = membership_sets(values)
    lines = [f"title = {json.dumps(title)}", f"source = {json.dumps(source)}", "", "[calibration]"]
    lines += [f"{name} = {float(values[name])!r}" for name in FLC_SPACE.names]
    lines += ["", "[inputs.soc]", f"range = {_list(shipped['inputs']['soc']['range'])}"]
    lines += [f"{k} = {_list(v)}" for k, v in shipped["inputs"]["soc"].items() if k != "range"]
    lines += ["", "[inputs.p_load_w]", f"range = {_list((-P_LOAD_RANGE_W, P_LOAD_RANGE_W))}"]
    lines += [f"{k} = {_list(v)}" for k, v in sets["load"].items()]
    lines += ["", "[output.p_fc_w]", f"range = {_list((0.0, P_FC_RANGE_W))}"]
    lines += [f"{k} = {_list(v)}" for k, v in sets["output"].items()]
    lines += [
        "",
        "# Table IV-13: IF soc IS <first> AND p_load IS <second> THEN p_fc IS <third>",
        "[rules]",
        "table = [" + ", ".join(json.dumps(rule) for rule in shipped["rules"]["table"]) + "]",
        "",
    ]
    return "\n".join(lines)


def calibration_values(path: str | Path) -> dict[str, float]:
    """The fitted values a calibrated rules file records (its ``[calibration]`` table)."""
    raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    return {k: float(v) for k, v in raw["calibration"].items()}


# -- targets and the objective ------------------------------------------------------------------
@dataclass(frozen=True)
class Target:
    key: str
    thesis: float
    scale: float
    weight: float
    unit: str
    source: str
    why: str


def load_targets(path: str | Path | None = None) -> tuple[list[Target], dict[str, str], str]:
    """The calibration's targets, the numbers left out (with reasons) and the cycle."""
    text = (
        resources.files("orchestrator.data").joinpath("flc_calibration.toml").read_text(encoding="utf-8")
        if path is None
        else Path(path).read_text(encoding="utf-8")
    )
    raw = tomllib.loads(text)
    targets = [
        Target(key, float(t["thesis"]), float(t["scale"]), float(t["weight"]), t["unit"], t["source"], t["why"])
        for key, t in raw["targets"].items()
    ]
    for t in targets:
        if not (t.scale > 0 and t.weight >= 0):
            raise ValueError(f"calibration target {t.key}: scale must be positive and weight non-negative")
    return targets, dict(raw.get("left_out", {})), raw.get("cycle", "udds")


def _at(steps: pd.DataFrame, column: str, time_s: float) -> float:
    return float(np.interp(time_s, steps["time"].to_numpy(), steps[column].to_numpy()))


def operating_points(steps: pd.DataFrame, roles, split_time_s: float = 195.0) -> dict[str, float]:
    """What the thesis reports, measured on a run's per-step records (the columns of ``roles``)."""
    soc, soc_uc = 100 * steps[roles["battery_soc"]], 100 * steps[roles["uc_soc"]]
    v_bus = steps[roles["bus_voltage"]]
    p_uc = steps[roles["uc_current"]] * v_bus
    has_split = steps["time"].iloc[-1] >= split_time_s
    return {
        "soc_bat_min_pct": float(soc.min()),
        "soc_bat_max_pct": float(soc.max()),
        "h2_stoich_mean_lpm": float(steps[roles["h2_stoich_flow"]].mean()),
        "h2_stoich_max_lpm": float(steps[roles["h2_stoich_flow"]].max()),
        "i_fc_max_a": float(steps[roles["fc_current"]].max()),
        "v_fc_min_v": float(steps[roles["fc_voltage"]].min()),
        "v_fc_max_v": float(steps[roles["fc_voltage"]].max()),
        "p_fc_195_w": _at(steps, roles["fc_power"], split_time_s) if has_split else math.nan,
        "p_bat_195_w": _at(steps, roles["battery_power"], split_time_s) if has_split else math.nan,
        "p_uc_195_w": float(np.interp(split_time_s, steps["time"], p_uc)) if has_split else math.nan,
        "v_bus_min_v": float(v_bus.min()),
        "v_bus_max_v": float(v_bus.max()),
        "soc_uc_min_pct": float(soc_uc.min()),
        "soc_uc_max_pct": float(soc_uc.max()),
        "v_bat_min_v": float(steps[roles["battery_voltage"]].min()),
        "v_bat_max_v": float(steps[roles["battery_voltage"]].max()),
        "h2_used_g": float(steps[roles["h2_used"]].iloc[-1]),
    }


def objective(points: dict[str, float], targets: list[Target]) -> float:
    """Sum of weight * ((run - thesis) / scale)^2; a target the run does not reach (a partial
    run before 195 s) is left out."""
    total = 0.0
    for t in targets:
        value = points.get(t.key, math.nan)
        if math.isfinite(value):
            total += t.weight * ((value - t.thesis) / t.scale) ** 2
    return total


# -- one candidate (a plain function: Dask workers run it) --------------------------------------
@dataclass(frozen=True)
class CalibrationSetup:
    cycle: str = "udds"
    stop_time_s: float | None = None
    step_s: float = DEFAULT_STEP_S
    fmu_dir: str | None = None
    targets_file: str | None = None


_CANDIDATES: Path | None = None


def _candidate_folder() -> Path:
    """This process's own folder for candidate rules files (``mkdtemp``: private, unpredictable),
    removed when the process ends."""
    global _CANDIDATES
    if _CANDIDATES is None or not _CANDIDATES.is_dir():
        import atexit
        import shutil

        _CANDIDATES = Path(tempfile.mkdtemp(prefix="fchev-flc-"))
        atexit.register(shutil.rmtree, _CANDIDATES, True)
    return _CANDIDATES


def candidate_rules_file(values: dict[str, float]) -> Path:
    """The candidate's sets in a rules file of this process's temporary folder (named by content)."""
    text = rules_text(values, "FLC calibration candidate", "calibrate-flc")
    folder = _candidate_folder()
    path = folder / f"{hashlib.sha256(text.encode()).hexdigest()[:16]}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def run_preset(setup: CalibrationSetup, cycle: str, rules: str, strategy: str = "flc", ann_weights: str | None = None):
    """One co-simulation of the vehicle with the fuzzy system ``rules`` (a name or a file)."""
    from orchestrator.case import Case, run_case
    from orchestrator.tuning.fitness import fmu_folder

    overrides = {"ems.fuzzy_rules_file": rules}
    if ann_weights is not None:
        overrides["ems.ann_weights_file"] = ann_weights
    case = Case(cycle, strategy, "wnn_pi", overrides, step_s=setup.step_s, stop_time_s=setup.stop_time_s)
    return run_case(case, fmu_folder(setup), monitor_roles=True)


def evaluate_flc_candidate(setup: CalibrationSetup, values: dict[str, float]) -> float:
    from orchestrator.masters.master import MasterError

    targets, _, _ = load_targets(setup.targets_file)
    path = candidate_rules_file(values)
    try:
        result = run_preset(setup, setup.cycle, str(path))
    except MasterError:
        return math.inf
    finally:
        path.unlink(missing_ok=True)
        path.with_name(path.stem + ".surface.npz").unlink(missing_ok=True)
    return objective(operating_points(result.steps, result.roles), targets)


# -- the command ----------------------------------------------------------------------------------
@dataclass
class CalibrationConfig:
    particles: int = 16
    iterations: int = 15
    seed: int = 0
    cycle: str = "udds"
    step_s: float = DEFAULT_STEP_S
    stop_time_s: float | None = None
    workers: int | None = None
    scheduler: str | None = None
    resume: bool = False
    compare: bool = True
    fmu_dir: Path = DEFAULT_OUT


def design_values() -> dict[str, float]:
    """The shipped design expressed in :data:`FLC_SPACE` as far as it can be (its sets are not all
    of this family): the swarm's first particle, so the calibration starts from the design."""
    return {
        "out_floor_w": 0.0,
        "out_gap_vl_l_w": 550.0,
        "out_gap_l_m_w": 1050.0,
        "out_gap_m_h_w": 2650.0,
        "out_half_width_w": 100.0,
        "load_vl_l_w": 550.0,
        "load_gap_l_m_w": 1050.0,
        "load_gap_m_h_w": 2650.0,
        "load_half_width_w": 100.0,
    }


def compare_installed(config: CalibrationConfig, out_dir: Path, log=print) -> pd.DataFrame:
    """The shipped presets compared (no calibration): the design and the installed calibrated sets,
    each with the ANN trained from it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = resources.files("components.data").joinpath(CALIBRATED_FILE)
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    values = {k: float(v) for k, v in raw["calibration"].items()}
    info = {"provenance": raw["source"], "values": values, "sets": membership_sets(values)}
    return compare_presets(
        config,
        {"default": "", "calibrated": "calibrated"},
        out_dir,
        log,
        info,
        networks={"default": "", "calibrated": "calibrated"},
    )


def run_calibration(config: CalibrationConfig, out_dir: Path, log=print, stop_requested=None) -> dict:
    from orchestrator.tuning.evaluators import release
    from orchestrator.tuning.pso import PsoOptions
    from orchestrator.tuning.swarm import evaluator, run_swarm

    out_dir.mkdir(parents=True, exist_ok=True)
    targets, left_out, _ = load_targets()
    setup = CalibrationSetup(config.cycle, config.stop_time_s, config.step_s, str(Path(config.fmu_dir).resolve()))
    inner, client, where = evaluator(
        setup, FLC_SPACE, evaluate_flc_candidate, workers=config.workers, scheduler=config.scheduler
    )
    log(
        f"calibrating the FLC sets (dimension {FLC_SPACE.dimension}) to {len(targets)} thesis numbers on "
        f"{config.cycle} with {config.particles} particles x {config.iterations} iterations {where}"
    )
    started = time.perf_counter()
    design = np.array([design_values()[n] for n in FLC_SPACE.names])
    try:
        result = run_swarm(
            inner,
            FLC_SPACE,
            PsoOptions(particles=config.particles, iterations=config.iterations, seed=config.seed),
            out_dir / "pso",
            {"cycle": config.cycle, "stop_time_s": config.stop_time_s, "step_s": config.step_s},
            resume=config.resume,
            initial=design[None, :],
            log=log,
            stop_requested=stop_requested,
            stopped_as="calibration",
            fitness_label="objective (weighted distance to the thesis's numbers)",
        )
    finally:
        release(inner, client)
    wall = time.perf_counter() - started
    best = FLC_SPACE.preset(result.best_position)
    source = (
        f"calibrate-flc: PSO {config.particles} x {config.iterations} (seed {config.seed}) of the sets of "
        f"ems_fuzzy.toml's family to the thesis's operating points on {config.cycle} "
        f"(orchestrator/data/flc_calibration.toml), objective {result.best_fitness:.4g} "
        f"({result.history[0]['best_fitness']:.4g} in the first swarm, which holds the design); "
        "SOC bands, rules (Table IV-13) and supervision as the thesis states them"
    )
    path = out_dir / CALIBRATED_FILE
    path.write_text(
        rules_text(
            best, "Fuzzy EMS calibrated to the thesis's operating points (Tables IV-14, IV-19, Sec. 4.8.1)", source
        ),
        encoding="utf-8",
    )
    info = {
        "objective": result.best_fitness,
        "evaluations": result.evaluations,
        "wall_time_s": wall,
        "particles": config.particles,
        "iterations": config.iterations,
        "seed": config.seed,
        "cycle": config.cycle,
        "values": best,
        "sets": membership_sets(best),
        "left_out": left_out,
    }
    (out_dir / "calibration.json").write_text(json.dumps(info, indent=2))
    log(f"  best objective {result.best_fitness:.4g} after {result.evaluations} co-simulations ({wall:.0f} s): {path}")
    if config.compare:
        compare_presets(config, {"default": "", "calibrated": str(path.resolve())}, out_dir, log, info)
    return info


# -- how close it gets -------------------------------------------------------------------------------
RANGES = {
    "soc_bat_pct": ("soc_bat_min_pct", "soc_bat_max_pct"),
    "v_fc_v": ("v_fc_min_v", "v_fc_max_v"),
    "v_bus_v": ("v_bus_min_v", "v_bus_max_v"),
    "soc_uc_pct": ("soc_uc_min_pct", "soc_uc_max_pct"),
    "v_bat_v": ("v_bat_min_v", "v_bat_max_v"),
}
SPLIT_195 = {"p_fc_195_w": 2725.0, "p_bat_195_w": 2529.0, "p_uc_195_w": 5730.0}


def thesis_points(cycle: str) -> dict[str, float]:
    """The thesis's numbers for a cycle in :func:`operating_points`' keys: the FLC / WNN-PI tables
    (IV-14, IV-15), the mean H2 flow from the RWNN-PI ones (IV-19, IV-20), the split at 195 s
    (UDDS, Sec. 4.8.1)."""
    raw = tomllib.loads(resources.files("orchestrator.data").joinpath("thesis_results.toml").read_text())
    case, other = raw["flc"]["wnn_pi"].get(cycle, {}), raw["flc"]["rwnn_pi"].get(cycle, {})
    points = {}
    for key, (low, high) in RANGES.items():
        if key in case:
            points[low], points[high] = case[key]
    if "i_fc_max_a" in case:
        points["i_fc_max_a"] = case["i_fc_max_a"]
    if "h2_flow_max_lpm" in case:
        points["h2_stoich_max_lpm"] = case["h2_flow_max_lpm"]
    if "h2_flow_mean_lpm" in other:
        points["h2_stoich_mean_lpm"] = other["h2_flow_mean_lpm"]
    if cycle == "udds":
        points.update(SPLIT_195)
    return points


def _judge(setup: CalibrationSetup, cycle: str, rules: str, network: str | None) -> dict:
    """flc with ``rules`` and, if ``network`` is given, ann with that network on one cycle: the
    operating points, the claims, and the per-step signals the figures draw."""
    from orchestrator.results.claims import evaluate_claims
    from orchestrator.results.economy import soc_corrected_hydrogen

    flc = run_preset(setup, cycle, rules)
    steps, roles = flc.steps, flc.roles
    claims = evaluate_claims(steps, roles)
    dt = np.diff(steps["time"].to_numpy(), prepend=steps["time"].iloc[0])
    row = {
        "points": operating_points(steps, roles),
        "claims": f"{sum(c.holds for c in claims)}/{len(claims)}",
        "e_fc_j": float(np.sum(steps[roles["fc_power"]].to_numpy() * dt)),
        "fc_off_s": float(dt[steps[roles["fc_current"]].to_numpy() <= 0.0].sum()),
        "fc_off_bus_high_s": float(
            dt[(steps[roles["fc_current"]].to_numpy() <= 0.0) & (steps[roles["bus_voltage"]].to_numpy() > 305.0)].sum()
        ),
        "failing": [c.name for c in claims if not c.holds],
        "h2_soc_corrected_g": soc_corrected_hydrogen(steps, roles=roles)["h2_soc_corrected_g"],
        "trace": steps[["time", *(roles[r] for r in TRACE_ROLES)]]
        .set_axis(["time", *TRACE_ROLES], axis=1)
        .iloc[::5]
        .reset_index(drop=True),
    }
    if network is not None:
        ann = run_preset(setup, cycle, rules, "ann", network).steps
        diff = ann[roles["fc_power_ref"]].to_numpy() - steps[roles["fc_power_ref"]].to_numpy()
        row["ann"] = {
            "p_fc_ref_rms_difference_w": float(np.sqrt(np.mean(diff**2))),
            "p_fc_ref_max_difference_w": float(np.max(np.abs(diff))),
            "h2_used_g": float(ann[roles["h2_used"]].iloc[-1]),
            "h2_flc_g": float(steps[roles["h2_used"]].iloc[-1]),
            "soc_final_pct": float(100 * ann[roles["battery_soc"]].iloc[-1]),
            "soc_final_flc_pct": float(100 * steps[roles["battery_soc"]].iloc[-1]),
        }
    return row


def compare_presets(
    config: CalibrationConfig,
    presets: dict[str, str],
    out_dir: Path,
    log=print,
    info: dict | None = None,
    networks: dict[str, str | None] | None = None,
) -> pd.DataFrame:
    """Each preset (label -> rules name or file) on every cycle beside the thesis's numbers; with
    ``networks`` (label -> ann weights name or file), the ann trained from that preset as well."""
    from orchestrator.tuning.controller_study import cycle_available

    targets, left_out, _ = load_targets()
    weights = {t.key: t.weight for t in targets}
    scales = {t.key: t.scale for t in targets}
    setup = CalibrationSetup(config.cycle, None, config.step_s, str(Path(config.fmu_dir).resolve()))
    judged: dict[str, dict[str, dict]] = {}
    objectives: dict[str, dict[str, float]] = {}
    for cycle in CYCLES:
        if not cycle_available(cycle, log):
            continue
        judged[cycle] = {
            label: _judge(setup, cycle, rules, (networks or {}).get(label)) for label, rules in presets.items()
        }
        cycle_targets = _targets_for(targets, cycle)
        objectives[cycle] = {label: objective(run["points"], cycle_targets) for label, run in judged[cycle].items()}
        log(f"  {cycle}: " + ", ".join(f"{label} objective {value:.3g}" for label, value in objectives[cycle].items()))
    rows = []
    for cycle, runs in judged.items():
        thesis = thesis_points(cycle)
        for key, value in thesis.items():
            row = {
                "cycle": cycle,
                "fitted": cycle == config.cycle and weights.get(key, 0) > 0,
                "quantity": key,
                "weight": weights.get(key, 0.0),
                "thesis": value,
            }
            scale = scales.get(key, math.nan)
            for label, run in runs.items():
                row[label] = run["points"][key]
                row[f"{label} - thesis"] = run["points"][key] - value
                row[f"{label} share"] = weights.get(key, 0.0) * ((run["points"][key] - value) / scale) ** 2
            rows.append(row)
    table = pd.DataFrame(rows)
    table.to_csv(out_dir / "comparison.csv", index=False)
    figures = [side_by_side_figure(cycle, runs, out_dir) for cycle, runs in judged.items()]
    error_bars_figure(table, list(presets), scales, out_dir)
    summary = {
        cycle: {
            label: {
                "objective": objectives[cycle][label],
                "claims": run["claims"],
                "failing": run["failing"],
                "h2_used_g": run["points"]["h2_used_g"],
                "h2_soc_corrected_g": run["h2_soc_corrected_g"],
                "e_fc_j": run["e_fc_j"],
                "fc_off_s": run["fc_off_s"],
                "fc_off_bus_high_s": run["fc_off_bus_high_s"],
                **({"ann": run["ann"]} if "ann" in run else {}),
            }
            for label, run in runs.items()
        }
        for cycle, runs in judged.items()
    }
    (out_dir / "comparison.json").write_text(json.dumps(summary, indent=2))
    (out_dir / "calibration.md").write_text(
        calibration_markdown(table, summary, list(presets), targets, left_out, info, figures, config.cycle)
    )
    return table


def _targets_for(targets: list[Target], cycle: str) -> list[Target]:
    """The targets with the thesis's numbers of ``cycle`` (the fitted weights kept)."""
    thesis = thesis_points(cycle)
    return [
        Target(t.key, thesis[t.key], t.scale, t.weight, t.unit, t.source, t.why) for t in targets if t.key in thesis
    ]


TRACE_ROLES = (
    "load_power",
    "fc_power",
    "battery_power",
    "uc_current",
    "bus_voltage",
    "battery_soc",
    "uc_soc",
    "h2_stoich_flow",
)
"""The signals of each run the side-by-side figure draws, by role (the columns of its trace)."""
