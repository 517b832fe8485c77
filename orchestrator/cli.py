"""Command line of the project: ``python -m orchestrator COMMAND ...`` (or ``fchev COMMAND``)."""

from __future__ import annotations

import argparse
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from orchestrator.allocator import return_freed_memory
from orchestrator.exchange.build import DEFAULT_OUT, FmuBuildError, build_all
from orchestrator.results.output_folder import WorkFolder
from orchestrator.system import TOPOLOGIES


def _standalone(args: argparse.Namespace) -> int:
    from orchestrator.masters.standalone import run_all

    start = time.perf_counter()
    with WorkFolder(args.out, "standalone", resume=True):
        paths = build_all(args.fmu_dir)
        print(f"built {len(paths)} FMUs into {args.fmu_dir} in {time.perf_counter() - start:.2f} s")
        for line in run_all(args.fmu_dir, args.out):
            print(line)
    return 0


def _cycles(args: argparse.Namespace) -> int:
    import tomllib
    from importlib import resources

    from components.drive_cycle import CycleError, load_cycle
    from components.vehicle import LoadProfile, load_vehicle

    vehicle = load_vehicle(args.vehicle)
    table_iv_1 = tomllib.loads(resources.files("orchestrator.data").joinpath("table_iv_1.toml").read_text())
    header = (
        "duration s",
        "distance mi",
        "max mph",
        "mean mph",
        "max accel ft/s2",
        "max decel ft/s2",
        "idle s",
        "stops",
    )
    failed = 0
    for name in args.cycles:
        try:
            cycle = load_cycle(name)
        except CycleError as exc:
            print(f"error: {exc}", file=sys.stderr)
            failed += 1
            continue
        stats = list(cycle.statistics().as_dict().values())
        print(f"\n{cycle.name} ({cycle.source})")
        thesis = table_iv_1.get(cycle.name)
        for k, label in enumerate(header):
            ref = f"   Table IV-1: {list(thesis.values())[k]:g}" if thesis else ""
            print(f"  {label:16s} {stats[k]:10.4g}{ref}")
        load = LoadProfile(cycle, vehicle).summary()
        print(
            f"  load ({args.vehicle}): peak {load.peak_power_w / 1e3:.3f} kW at "
            f"{load.peak_time_s:.0f} s, mean {load.mean_power_w / 1e3:.3f} kW signed, "
            f"{load.mean_positive_power_w / 1e3:.3f} kW positive part, traction "
            f"{load.traction_energy_j / 3.6e6:.3f} kWh, braking {load.braking_energy_j / 3.6e6:.3f} kWh"
        )
    return 1 if failed else 0


class OverrideNumber(float):
    """A ``--set`` value that reads as a number, keeping the text it was given: a String
    parameter receives that text (``123``, not ``123.0``); the FMU's declared type decides."""

    text: str

    def __new__(cls, text: str):
        number = super().__new__(cls, text)
        number.text = text
        return number

    def __reduce__(self):  # pickled for the Dask workers with its text
        return (OverrideNumber, (self.text,))


def _parse_overrides(items: list[str]) -> dict:
    """``instance.parameter=value`` pairs; a value that reads as a number is a number (that keeps
    its text, see :class:`OverrideNumber`)."""
    overrides = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or "." not in key:
            raise SystemExit(f"error: --set {item!r}: expected instance.parameter=value")
        try:
            overrides[key] = OverrideNumber(value.strip())
        except ValueError:
            overrides[key] = value
    return overrides


@contextmanager
def _progress_bar(label: str):
    """A progress bar on stderr, drawn from the first report of progress (an error found before
    it prints alone) and closed however the block ends (an error prints on a clean line); yields
    ``update(fraction, phase=None)``, ``phase`` saying what the command is doing."""
    from tqdm import tqdm

    bar = None

    def update(fraction: float, phase: str | None = None) -> None:
        nonlocal bar
        described = label if phase is None else f"{label}: {phase}"
        if bar is None:
            bar = tqdm(
                total=100,
                desc=described,
                unit="%",
                leave=False,
                file=sys.stderr,
                bar_format="{desc} {bar} {percentage:3.0f}% [{elapsed}<{remaining}]",
            )
        elif phase is not None:
            bar.set_description_str(described, refresh=False)
        bar.update(round(100 * fraction) - bar.n)

    try:
        yield update
    finally:
        if bar is not None:
            bar.close()


def _config(
    args: argparse.Namespace, cycle: str, ems: str, control: str, ssp: Path | None = None, overrides: dict | None = None
):
    from orchestrator.masters.master import DEFAULT_STEP_S
    from orchestrator.run import RunConfig

    step = args.step if args.step is not None else (None if ssp else DEFAULT_STEP_S)
    return RunConfig(
        cycle=cycle,
        ems=ems,
        battery_control=control,
        step_s=step,
        stop_time_s=args.stop_time,
        algorithm=args.algorithm,
        algebraic_iterations=args.algebraic_iterations,
        output_interval_s=args.output_interval,
        overrides={**(overrides or {}), **_parse_overrides(args.set)},
        fmu_dir=args.fmu_dir,
        fmi_version=args.fmi_version,
        reference=getattr(args, "reference", False),
        ssp=ssp,
    )


EMS_STRATEGIES = ("flc", "ann", "rule", "ecms")
BATTERY_CONTROLS = ("pi", "wnn_pi", "rwnn_pi")
"""The values of the EMS and Converters FMUs' selectors (components.ems.strategies.STRATEGIES and
components.converters.BATTERY_CONTROLS; a test keeps them equal), here so that building the parser
does not import the physics."""

STUDY_STRATEGIES = ("rule", "flc", "flc_calibrated", "ann", "ecms")
"""The strategies optimal-ems and charge-sustaining compare (orchestrator.optimal.study.STRATEGIES;
a test keeps them equal)."""

SELECTORS = {"cycle": "drive_cycle.cycle", "ems": "ems.strategy", "battery_control": "converters.battery_control"}
"""Run options that set an FMU parameter, and that parameter."""


def _selectors(args: argparse.Namespace) -> dict:
    """The selector options, reconciled with ``--set`` on the parameters they set: naming one both
    ways with different values is an error, and a selector given only by ``--set`` is the run's."""
    overrides = _parse_overrides(args.set)
    chosen = {}
    for option, parameter in SELECTORS.items():
        given, via_set = getattr(args, option), overrides.get(parameter)
        if given is not None and via_set is not None and str(via_set) != given:
            raise SystemExit(
                f"error: --{option.replace('_', '-')} {given} and --set {parameter}={via_set} "
                "contradict each other; give one"
            )
        chosen[option] = given if given is not None else (str(via_set) if via_set is not None else None)
    return chosen


def _claims_line(summary: dict) -> str:
    """'thesis claims 13/13 hold (9 enforced by saturations); added: 2/4 hold' from the counts."""
    counts = summary.get("claim_counts", {})

    def held(prefix):
        groups = [v for k, v in counts.items() if k.startswith(prefix)]
        return sum(g["hold"] for g in groups), sum(g["of"] for g in groups)

    thesis, added = held("thesis_"), held("added_")
    enforced = counts.get("thesis_enforced", {}).get("of", 0)
    return (
        f"thesis claims {thesis[0]}/{thesis[1]} hold ({enforced} enforced by saturations); "
        f"added emergent claims and first-law audit {added[0]}/{added[1]} hold"
    )


def _run(args: argparse.Namespace) -> int:
    from orchestrator.interrupts import StopRequest
    from orchestrator.run import RunFailed, run_vehicle

    chosen = _selectors(args)
    if args.ssp is None:
        config = _config(args, chosen["cycle"] or "udds", chosen["ems"] or "flc", chosen["battery_control"] or "wnn_pi")
    else:  # the SSP's selectors, unless the command line names others
        config = _config(
            args,
            "",
            "",
            "",
            ssp=args.ssp,
            overrides={SELECTORS[k]: chosen[k] for k in SELECTORS if chosen[k] is not None},
        )
    label = args.ssp.name if args.ssp else f"{config.cycle} {config.ems} {config.battery_control}"
    return_freed_memory()  # this process writes the run's files and reads them back a chunk at a time
    with StopRequest() as stop:
        try:
            with _progress_bar(label) as update:
                summary = run_vehicle(
                    config,
                    args.out,
                    update,
                    replace=args.replace,
                    stop_requested=stop,
                    notice=lambda text: print(f"note: {text}", file=sys.stderr),
                )
        except RunFailed as exc:
            print(
                f"{'stopped by ' + stop.name + ': ' if exc.interrupted else 'error: '}{exc}\n"
                f"partial results in {args.out}",
                file=sys.stderr,
            )
            return stop.exit_code if exc.interrupted else 1
    if stop():  # the signal came after the last step: the results are whole
        print(f"stopped by {stop.name} after the run; results in {args.out}", file=sys.stderr)
        return stop.exit_code
    failed = [c for c in summary["claims"] if not c["holds"]]
    print(
        f"{summary['simulated_time_s']:.0f} s simulated in {summary['wall_time_s']:.1f} s "
        f"(real-time factor {summary['real_time_factor']:.0f}); {_claims_line(summary)}"
    )
    for c in failed:
        at = "" if c["time_s"] is None or c["time_s"] != c["time_s"] else f" at {c['time_s']:.1f} s"
        print(f"  claim fails ({c.get('kind', 'emergent')}): {c['name']} ({c['value']:.6g}{at})")
    print(f"report: {Path(args.out) / 'report.md'}")
    return 0


def _batch(args: argparse.Namespace) -> int:
    from components.drive_cycle import CycleError, load_cycle
    from orchestrator.batch import run_batch
    from orchestrator.interrupts import StopRequest
    from orchestrator.masters.master import DEFAULT_STEP_S, MasterOptions, step_problem

    # the options every run shares are checked once, before the first run starts
    if args.step is not None and (problem := step_problem(args.step, "--step")):
        raise ValueError(problem)
    MasterOptions(
        step_s=args.step if args.step is not None else DEFAULT_STEP_S,
        stop_time_s=args.stop_time,
        algorithm=args.algorithm,
        algebraic_iterations=args.algebraic_iterations,
        output_interval_s=args.output_interval,
    ).validate()
    for cycle in args.cycles:  # every cycle is found before the first run starts
        try:
            load_cycle(cycle)
        except CycleError as exc:
            print(f"error: --cycles: {exc}", file=sys.stderr)
            return 1
    matrix = [(c, e, b) for c in args.cycles for e in args.ems for b in args.battery_control]
    with (
        WorkFolder(args.out, "batch", resume=args.replace),
        StopRequest() as stop,
        _progress_bar(f"batch of {len(matrix)}") as update,
    ):
        return_freed_memory()  # each run's files are written and read back a chunk at a time
        table = run_batch(
            matrix,
            lambda c, e, b: _config(args, c, e, b),
            Path(args.out),
            lambda k: update(k / len(matrix)),
            replace=args.replace,
            stop_requested=stop,
        )
    print(table.to_string(index=False))
    print(f"comparison: {Path(args.out) / 'comparison.md'}")
    if stop():
        print(
            f"stopped by {stop.name} after {int(table['completed'].sum())} complete runs of {len(matrix)}",
            file=sys.stderr,
        )
        return stop.exit_code
    return 0 if table["completed"].all() else 1


def _add_fmi_version(parser: argparse.ArgumentParser, verb: str) -> None:
    parser.add_argument(
        "--fmi-version",
        type=int,
        choices=(2, 3),
        default=2,
        help=f"{verb} the FMI 2.0 FMUs (default) or the FMI 3.0 ones (the FMU folder's fmi3/)",
    )


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    from orchestrator.masters.master import ALGORITHMS, DEFAULT_STEP_S

    parser.add_argument(
        "--step",
        type=float,
        default=None,
        help=f"communication step in s (default {DEFAULT_STEP_S}, or an SSP's base step)",
    )
    parser.add_argument(
        "--stop-time", type=float, default=None, help="simulated time in s (default: the cycle's length)"
    )
    parser.add_argument("--algorithm", choices=ALGORITHMS, default="gauss_seidel")
    parser.add_argument(
        "--algebraic-iterations", type=int, default=1, help="exchanges of the bus's algebraic loop per step (default 1)"
    )
    parser.add_argument(
        "--output-interval",
        type=float,
        default=None,
        help="interval of timeseries.csv in s (default 0.1, or the step when longer)",
    )
    parser.add_argument(
        "--set", action="append", metavar="INSTANCE.PARAM=VALUE", help="override an FMU parameter (repeatable)"
    )
    parser.add_argument(
        "--fmu-dir", type=Path, default=DEFAULT_OUT, help="where the FMUs are (built there if missing or stale)"
    )
    _add_fmi_version(parser, "run")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--replace", action="store_true", help="replace an existing non-empty output folder (whole, once the run ends)"
    )


def _add_process_options(parser: argparse.ArgumentParser) -> None:
    """The options of the studies that run their cases in local worker processes."""
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2; 0: serial)")
    parser.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--out", type=Path, required=True)


def _workers_problem(args: argparse.Namespace) -> None:
    if args.workers < 0:
        raise ValueError(f"--workers {args.workers}: 0 (serial) or more")


def _add_dask_options(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=int, default=None, help="local Dask workers (default: one per core; 0: serial, no Dask)"
    )
    where.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")


def _batch_problems(args: argparse.Namespace, stop_times: dict[str, float | None]) -> list[tuple[bool, str]]:
    """The checks every command that runs many co-simulations shares: workers, step, stop times."""
    from orchestrator.masters.master import step_problem

    step = step_problem(args.step, "--step")
    return [
        (args.workers is not None and args.workers < 0, f"--workers {args.workers}: 0 (serially) or more"),
        (step is not None, step or ""),
    ] + [
        (t is not None and not 0 < t < float("inf"), f"{flag} {t}: a positive number of seconds")
        for flag, t in stop_times.items()
    ]


def _swarm_problems(args: argparse.Namespace, stop_times: dict[str, float | None]) -> list[tuple[bool, str]]:
    """The checks the PSO commands share: those of :func:`_batch_problems` and the swarm's size."""
    workers, *rest = _batch_problems(args, stop_times)
    return [
        workers,
        (args.particles < 1, f"--particles {args.particles}: at least 1"),
        (args.iterations < 1, f"--iterations {args.iterations}: at least 1"),
        *rest,
    ]


def _first_problem(problems: list[tuple[bool, str]]) -> int:
    """1 after printing the first problem that applies, else 0."""
    for wrong, message in problems:
        if wrong:
            print(f"error: {message}", file=sys.stderr)
            return 1
    return 0


def _stoppable_swarms(work):
    """Run ``work(stop_requested)`` under SIGINT/SIGTERM handling: (its result, None), or (None,
    the exit status) after naming a cluster, swarm or interrupt problem."""
    from orchestrator.interrupts import StopRequest
    from orchestrator.tuning.distributed import ClusterError
    from orchestrator.tuning.pso import PsoError, TuningInterrupted

    with StopRequest() as stop:
        try:
            return work(stop), None
        except (ClusterError, PsoError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return None, 1
        except TuningInterrupted as exc:
            print(f"stopped by {stop.name}: {exc}", file=sys.stderr)
            return None, stop.exit_code


def _tune(args: argparse.Namespace) -> int:
    from components.drive_cycle import load_cycle
    from orchestrator.tuning.tune import TuneConfig, run_tuning

    problems = _swarm_problems(args, {"--stop-time": args.stop_time}) + [
        (args.out.exists() and not args.out.is_dir(), f"--out {args.out} is a file, not a folder"),
        (
            args.resume and not (args.out / "checkpoint.json").is_file(),
            f"--resume: no checkpoint {args.out / 'checkpoint.json'} to resume from",
        ),
    ]
    if _first_problem(problems):
        return 1
    load_cycle(args.cycle)  # an unknown cycle is named before any worker starts
    with WorkFolder(args.out, "tune", resume=args.resume):
        config = TuneConfig(
            battery_control=args.battery_control,
            particles=args.particles,
            iterations=args.iterations,
            seed=args.seed,
            cycle=args.cycle,
            stop_time_s=args.stop_time,
            step_s=args.step,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            compare=not args.no_compare,
            fmu_dir=args.fmu_dir,
        )
        result, code = _stoppable_swarms(lambda stop: run_tuning(config, args.out, stop_requested=stop))
        if result is None:
            return code
        print(
            f"best fitness {result.best_fitness:.6g} after {result.evaluations} evaluations; "
            f"preset: {Path(args.out) / 'preset.toml'}"
        )
        return 0


def _controller_study(args: argparse.Namespace) -> int:
    from orchestrator.tuning.controller_study import StudyConfig, run_study

    problems = _swarm_problems(
        args, {"--tune-stop-time": args.tune_stop_time, "--judge-stop-time": args.judge_stop_time}
    )
    if _first_problem(problems + [(not args.seeds, "--seeds: at least one seed"), _install_problem(args)]):
        return 1
    with WorkFolder(args.out, "controller-study", resume=args.resume):
        config = StudyConfig(
            controllers=tuple(args.controllers),
            seeds=tuple(args.seeds),
            tune_cycle=args.tune_cycle,
            cycles=tuple(args.cycles),
            ems=tuple(args.ems),
            particles=args.particles,
            iterations=args.iterations,
            step_s=args.step,
            tune_stop_time_s=args.tune_stop_time,
            judge_stop_time_s=args.judge_stop_time,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            fmu_dir=args.fmu_dir,
        )
        study, code = _stoppable_swarms(lambda stop: run_study(config, args.out, stop_requested=stop))
        if study is None:
            return code
        for cycle, v in study["verdict"].items():
            print(
                f"{cycle}: RWNN-PI > WNN-PI > PI {'holds' if v['ordering_holds'] else 'does not hold'} "
                f"(mean bus ISE {', '.join(f'{c} {m:.5g}' for c, m in v['mean_ise_v2s'].items())} V² s)"
            )
        if args.install:
            from components.converters import TUNED_PRESET_FILE

            target = install_file(args.out / "presets.toml", args.install, TUNED_PRESET_FILE)
            print(f"installed the tuned presets as {target}")
        print(f"report: {args.out / 'study.md'}")
        return 0


def _install_problem(args: argparse.Namespace) -> tuple[bool, str]:
    """Checked before a study starts: ``--install`` names an existing folder."""
    folder = args.install
    return (folder is not None and not folder.is_dir(), f"--install {folder}: not an existing folder")


def install_file(source: Path, folder: Path, name: str) -> Path:
    """Copy a study's result into the data folder the user names (``--install DIR``, e.g. a
    checkout's ``src/components/data``); the installed package's own data is never written."""
    import shutil

    if not folder.is_dir():
        raise ValueError(f"--install {folder}: not an existing folder (name the data folder to install {name} into)")
    target = folder / name
    shutil.copyfile(source, target)
    return target


def _calibrate_flc(args: argparse.Namespace) -> int:
    from orchestrator.tuning.flc_calibration import (
        CALIBRATED_FILE,
        CalibrationConfig,
        compare_installed,
        run_calibration,
    )

    if args.compare_only:
        with WorkFolder(args.out, "calibrate-flc", resume=True):
            compare_installed(CalibrationConfig(step_s=args.step, fmu_dir=args.fmu_dir), args.out)
        print(f"report: {args.out / 'calibration.md'}")
        return 0
    problems = _swarm_problems(args, {"--stop-time": args.stop_time}) + [
        (
            args.resume and not (args.out / "pso" / "checkpoint.json").is_file(),
            f"--resume: no checkpoint {args.out / 'pso' / 'checkpoint.json'} to resume from",
        ),
        _install_problem(args),
    ]
    if _first_problem(problems):
        return 1
    config = CalibrationConfig(
        particles=args.particles,
        iterations=args.iterations,
        seed=args.seed,
        step_s=args.step,
        stop_time_s=args.stop_time,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        compare=not args.no_compare,
        fmu_dir=args.fmu_dir,
    )
    with WorkFolder(args.out, "calibrate-flc", resume=args.resume):
        info, code = _stoppable_swarms(lambda stop: run_calibration(config, args.out, stop_requested=stop))
    if info is None:
        return code
    if args.install:
        target = install_file(args.out / CALIBRATED_FILE, args.install, CALIBRATED_FILE)
        print(f"installed the calibrated sets as {target} (rebuild the FMUs to ship them)")
    print(
        f"objective {info['objective']:.4g}; sets: {args.out / CALIBRATED_FILE}"
        + ("" if args.no_compare else f"; report: {args.out / 'calibration.md'}")
    )
    return 0


def _compare_topologies(args: argparse.Namespace) -> int:
    from orchestrator.topologies.comparison import TopologyConfig, run_comparison

    if _first_problem(
        _batch_problems(args, {"--stop-time": args.stop_time})
        + [
            (
                args.converter_efficiency is not None and not 0.5 <= args.converter_efficiency <= 1.0,
                f"--converter-efficiency {args.converter_efficiency}: an efficiency in [0.5, 1]",
            )
        ]
    ):
        return 1
    with WorkFolder(args.out, "compare-topologies", resume=True):  # its files are rewritten whole
        config = TopologyConfig(
            topologies=tuple(args.topologies),
            cycles=tuple(args.cycles),
            step_s=args.step,
            stop_time_s=args.stop_time,
            workers=args.workers,
            scheduler=args.scheduler,
            fmu_dir=args.fmu_dir,
            overrides=_parse_overrides(args.set),
            converter_efficiency=args.converter_efficiency,
        )
        from orchestrator.tuning.distributed import ClusterError

        try:
            table = run_comparison(config, args.out)
        except ClusterError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        print(f"report: {args.out / 'topologies.md'}")
        failed = table[table["error"].notna()]
        for row in failed.itertuples():
            print(f"error: {row.topology} on {row.cycle}: {row.error}", file=sys.stderr)
        return 1 if len(failed) else 0


def _train_ann(args: argparse.Namespace) -> int:
    from orchestrator.masters.master import step_problem
    from orchestrator.tuning.ann_training import train_ann

    if any(n < 1 for n in args.hidden):
        raise ValueError(f"--hidden {' '.join(map(str, args.hidden))}: every layer needs at least one neuron")
    if problem := step_problem(args.step, "--step"):
        raise ValueError(problem)
    if args.max_iterations < 1:
        raise ValueError(f"--max-iterations {args.max_iterations}: at least 1")
    if args.initial is not None:  # named before the training runs, not after them
        from components.ems.ann import load_network

        sizes = load_network(args.initial).sizes
        if tuple(sizes) != (2, *args.hidden, 1):
            raise ValueError(
                f"--initial {args.initial}: a network of hidden sizes {list(sizes[1:-1])}, not the "
                f"--hidden {' '.join(map(str, args.hidden))} to be trained"
            )
    if args.soc_inits and not all(0.0 < s < 1.0 for s in args.soc_inits):
        raise ValueError(f"--soc-inits {' '.join(map(str, args.soc_inits))}: each a state of charge in (0, 1)")
    with WorkFolder(args.out, "train-ann", resume=True):  # its files are rewritten whole
        record = train_ann(
            args.out,
            args.fmu_dir,
            args.step,
            args.stop_time,
            tuple(args.hidden),
            args.seed,
            compare=not args.no_compare,
            soc_inits=tuple(args.soc_inits) if args.soc_inits else None,
            held_out=args.held_out,
            max_iterations=args.max_iterations,
            initial=args.initial,
            fuzzy_rules=args.fuzzy_rules,
        )
        print(f"weights: {Path(args.out) / 'ann_ems.json'}; MSE (W^2) {record['mse_w2']}")
        return 0


def _step_study(args: argparse.Namespace) -> int:
    import math

    from orchestrator.exchange.build import ensure_built
    from orchestrator.masters.master import MAX_STEP_S, step_problem
    from orchestrator.step_study import step_study

    steps = sorted(set(args.steps), reverse=True)
    if any(step_problem(s) for s in steps) or len(steps) < 2:
        raise ValueError(f"--steps {' '.join(map(str, args.steps))}: at least two steps, each in (0, {MAX_STEP_S:g}] s")
    if any(not math.isclose(fine, coarse / 2, rel_tol=1e-9) for coarse, fine in zip(steps, steps[1:], strict=False)):
        raise ValueError(
            f"--steps {' '.join(map(str, args.steps))}: each step must be half the one before "
            "(the study judges each figure's change on halving)"
        )
    _workers_problem(args)
    for cycle in args.cycles:
        from components.drive_cycle import load_cycle

        load_cycle(cycle)
    ensure_built(args.fmu_dir)
    with WorkFolder(args.out, "step-study", resume=True):
        result = step_study(
            args.out, args.fmu_dir, tuple(args.cycles), tuple(steps), stop_time_s=args.stop_time, workers=args.workers
        )
    for cycle, step in result["converged_step_s"].items():
        print(
            f"{cycle}: every figure holds on halving from "
            + ("none of the steps tried" if step is None else f"{step:g} s")
        )
    print(f"report: {args.out / 'step_study.md'}")
    return 0


def _dask_workers(args: argparse.Namespace) -> int:
    """``--workers`` of a command on Dask: two local workers unless given, 0 for serial."""
    workers = 2 if args.workers is None else args.workers
    if workers < 0:
        raise ValueError(f"--workers {workers}: 0 (serially) or more")
    return workers


def _optimal_ems(args: argparse.Namespace) -> int:
    from components.drive_cycle import load_cycle
    from orchestrator.optimal.study import optimal_ems

    workers = _dask_workers(args)
    for cycle in args.cycles:  # a cycle that cannot be found is named before any case runs
        load_cycle(cycle)
    with WorkFolder(args.out, "optimal-ems", resume=True):
        result = optimal_ems(
            args.out,
            args.fmu_dir,
            tuple(args.cycles),
            tuple(args.strategies),
            tuple(args.refine),
            workers=workers,
            scheduler=args.scheduler,
        )
    table = result["strategies"]
    for row in table.itertuples():
        print(
            f"{row.cycle} {row.strategy}: {row.h2_soc_corrected_g:.3f} g at equal SOC, "
            f"{row.above_optimum_pct:+.1f} % above the optimum"
        )
    print(f"report: {args.out / 'optimal_ems.md'}")
    return 0


def _charge_sustaining(args: argparse.Namespace) -> int:
    from orchestrator.optimal.day import charge_sustaining

    workers = _dask_workers(args)
    if not 0 < args.hours <= 48:
        raise ValueError(f"--hours {args.hours:g}: more than 0 and at most 48")
    with WorkFolder(args.out, "charge-sustaining", resume=True):
        table = charge_sustaining(
            args.out, args.fmu_dir, tuple(args.strategies), args.hours, workers=workers, scheduler=args.scheduler
        )
    held = (table["time_below_band_s"] == 0) & (table["time_above_band_s"] == 0)
    print(f"report: {args.out / 'charge_sustaining.md'}")
    return 0 if held.all() else 1


def _tune_ecms(args: argparse.Namespace) -> int:
    from orchestrator.exchange.build import ensure_built
    from orchestrator.tuning.ecms import tune_equivalence_factor

    a, b = args.bracket
    if not 0 < a < b:
        raise ValueError(f"--bracket {a:g} {b:g}: two positive factors, the smaller first")
    ensure_built(args.fmu_dir)
    result = tune_equivalence_factor(args.fmu_dir, args.cycle, (a, b))
    verdict = "" if result["converged"] else " (not within the tolerance after the runs allowed)"
    print(
        f"ecms_equivalence_factor = {result['equivalence_factor']:.5f}: {args.cycle} ends "
        f"{100 * result['soc_deviation']:+.4f} SOC points from its start{verdict}"
    )
    return 0 if result["converged"] else 1


def _deviations(args: argparse.Namespace) -> int:
    from orchestrator.deviation_study import deviation_study
    from orchestrator.exchange.build import ensure_built
    from orchestrator.masters.master import step_problem

    _workers_problem(args)
    if args.step is not None and (problem := step_problem(args.step, "--step")):
        raise ValueError(problem)
    from components.drive_cycle import load_cycle

    load_cycle("occ")  # named before any run starts when it cannot be found
    ensure_built(args.fmu_dir)
    with WorkFolder(args.out, "deviations", resume=True):
        deviation_study(args.out, args.fmu_dir, args.workers, args.step)
    print(f"report: {args.out / 'deviations.md'}")
    return 0


def _parameters(args: argparse.Namespace) -> int:
    """Per instance of the topology: every parameter ``--set`` accepts, with its type, unit,
    default and description (from the FMUs' model descriptions)."""
    from fmpy import read_model_description

    from orchestrator.exchange.build import ensure_built
    from orchestrator.system import load_system

    ensure_built(args.fmu_dir)
    system = load_system(topology=args.topology)
    for component in system.components:
        path = Path(component.fmu) if component.fmu.endswith(".fmu") else args.fmu_dir / f"{component.fmu}.fmu"
        md = read_model_description(str(path))
        print(f"\n{component.name} ({path.name}): {md.description}")
        for v in md.modelVariables:
            if v.causality != "parameter":
                continue
            value = component.parameters.get(v.name, v.start)
            unit = f" {v.unit}" if getattr(v, "unit", None) and v.unit != "1" else ""
            text = " ".join((v.description or "").split())
            print(f"  --set {component.name}.{v.name}=  {v.type}, default {value}{unit}: {text}")
    return 0


def _export_ssp(args: argparse.Namespace) -> int:
    from orchestrator.exchange.build import ensure_built, fmu_folder
    from orchestrator.exchange.ssp import write_ssp
    from orchestrator.masters.master import step_problem
    from orchestrator.run import cycle_parameter
    from orchestrator.system import vehicle_system

    if args.out.is_dir():
        raise ValueError(f"--out {args.out} is a folder; give the .ssp file to write")
    if problem := step_problem(args.step, "--step"):
        raise ValueError(problem)
    try:
        args.out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"--out {args.out}: cannot write there ({exc.strerror})") from None
    cycle, found = cycle_parameter(args.cycle)
    system = vehicle_system(cycle, args.ems, args.battery_control, _parse_overrides(args.set), topology=args.topology)
    ensure_built(args.fmu_dir, fmi_version=args.fmi_version)
    stop = args.stop_time if args.stop_time is not None else found.duration_s
    path = write_ssp(system, fmu_folder(args.fmu_dir, args.fmi_version), args.out, args.step, stop)
    print(
        f"wrote {path}: {len(system.components)} FMI {args.fmi_version}.0 FMUs, {len(system.connections)} connections, "
        f"step {args.step} s, stop time {stop:g} s"
    )
    return 0


def _external_master(args: argparse.Namespace) -> int:
    """``libcosim`` and ``ecos``: run an SSP in that master (in a child process) and write what
    ``run`` writes (see :func:`orchestrator.run.run_external`)."""
    from orchestrator.exchange.ssp import read_experiment
    from orchestrator.masters.master import MasterOptions
    from orchestrator.run import run_external

    master = args.command
    experiment = read_experiment(args.ssp)
    stop = args.stop_time if args.stop_time is not None else experiment.stop_time_s
    if stop is None:
        print(f"error: {args.ssp} states no stop time; give --stop-time", file=sys.stderr)
        return 1
    step = args.step if args.step is not None else experiment.step_s
    if step is not None:  # the same bounds on steps, stop time and records as our master's
        MasterOptions(step_s=step, stop_time_s=stop).validate()
    with WorkFolder(args.out, master, resume=True), _progress_bar(f"{master} {args.ssp.name}") as update:
        summary = run_external(master, args.ssp, args.out, stop, args.step, update)
    if summary["error"]:
        print(f"error: {summary['error']}\npartial results in {args.out}", file=sys.stderr)
        return 1
    claims = (
        _claims_line(summary)
        if "claims" in summary
        else "not the vehicle's instances: its claims and audit (the selected topology's) not evaluated"
    )
    print(
        f"{stop:g} s simulated by {master} in {summary['run_wall_time_s']:.1f} s (loading "
        f"{summary['load_time_s']:.1f} s); {claims}; report: {args.out / 'report.md'}"
    )
    return 0


def _cross_check(args: argparse.Namespace) -> int:
    from importlib.metadata import version

    from orchestrator.exchange.build import FMI_VERSIONS, ensure_built, fmu_folder
    from orchestrator.exchange.cross_check import write_cross_check

    with WorkFolder(args.out, "cross-check", resume=True):
        for fmi_version in FMI_VERSIONS:
            ensure_built(args.fmu_dir, fmi_version=fmi_version)
            fmus = fmu_folder(args.fmu_dir, fmi_version)
            for folder in write_cross_check(fmus, args.out, version("fchev-cosim"), fmi_version):
                print(f"wrote {folder}")
    return 0


def _compare_masters(args: argparse.Namespace) -> int:
    from orchestrator.masters.compare import CrosscheckError, compare_masters

    try:
        with WorkFolder(args.out, "compare-masters", resume=True):
            result = compare_masters(
                args.ssp,
                args.out,
                args.stop_time,
                args.algorithm,
                args.algebraic_iterations,
                args.step,
                tuple(m.strip() for m in args.masters.split(",") if m.strip()),
            )
    except CrosscheckError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print((args.out / "comparison.md").read_text())
    for master, error in result["did_not_run"].items():
        print(f"note: {master} did not run: {error.splitlines()[0]}", file=sys.stderr)
    return 0


def _fmu_docs(args: argparse.Namespace) -> int:
    from orchestrator.exchange.fmu_pages import write_docs

    build_all(args.fmu_dir)
    with WorkFolder(args.out, "fmu-docs", resume=True):
        for page in write_docs(args.fmu_dir, args.out):
            print(f"wrote {page}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from orchestrator.masters.master import ALGORITHMS, DEFAULT_STEP_S

    parser = argparse.ArgumentParser(
        prog="python -m orchestrator", description="Fuel-cell hybrid vehicle co-simulation"
    )
    commands = parser.add_subparsers(dest="command", required=True)
    standalone = commands.add_parser("standalone", help="build the FMUs and run each one alone")
    standalone.add_argument("--out", type=Path, required=True, help="folder for the CSV results")
    standalone.add_argument(
        "--fmu-dir", type=Path, default=DEFAULT_OUT, help="where to build the FMUs (default: build/fmus)"
    )
    standalone.set_defaults(func=_standalone)
    cycles = commands.add_parser(
        "cycles", help="statistics of drive cycles beside thesis Table IV-1, and the vehicle's load on them"
    )
    cycles.add_argument(
        "cycles",
        nargs="*",
        default=["udds", "ftp", "occ"],
        help="cycle names or files (default: udds ftp occ; occ is looked up on FCHEV_CYCLE_PATH)",
    )
    cycles.add_argument("--vehicle", default="thesis", help="vehicle preset (thesis, advisor_fc_car) or TOML file")
    cycles.set_defaults(func=_cycles)

    run = commands.add_parser("run", help="co-simulate the vehicle on a drive cycle and report")
    run.add_argument("--cycle", default=None, help="udds, ftp, occ or a cycle file (default udds)")
    run.add_argument("--ems", default=None, choices=EMS_STRATEGIES, help="default flc")
    run.add_argument("--battery-control", default=None, choices=BATTERY_CONTROLS, help="default wnn_pi")
    run.add_argument(
        "--ssp",
        type=Path,
        default=None,
        help="run the system of this .ssp file (its FMUs, connections and parameters); "
        "--cycle, --ems, --battery-control and --set then change its parameters",
    )
    run.add_argument(
        "--reference",
        action="store_true",
        help="also run the in-process reference (1 ms, exact bus) and report the error",
    )
    _add_run_options(run)
    run.set_defaults(func=_run)

    batch = commands.add_parser("batch", help="the matrix of cycles x EMS strategies x controllers")
    batch.add_argument("--cycles", nargs="+", default=["udds", "ftp", "occ"])
    batch.add_argument("--ems", nargs="+", default=["flc", "rule"], choices=EMS_STRATEGIES)
    batch.add_argument("--battery-control", nargs="+", default=BATTERY_CONTROLS, choices=BATTERY_CONTROLS)
    _add_run_options(batch)
    batch.set_defaults(func=_batch)

    tune = commands.add_parser("tune", help="PSO of a battery controller by co-simulation")
    tune.add_argument("--battery-control", required=True, choices=BATTERY_CONTROLS)
    tune.add_argument("--particles", type=int, default=10)
    tune.add_argument("--iterations", type=int, default=10)
    tune.add_argument(
        "--stop-time", type=float, default=None, help="simulated time of each evaluation (default: the full cycle)"
    )
    tune.add_argument("--cycle", default="udds")
    tune.add_argument("--step", type=float, default=DEFAULT_STEP_S)
    _add_dask_options(tune)
    tune.add_argument("--seed", type=int, default=0)
    tune.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.json")
    tune.add_argument("--no-compare", action="store_true", help="skip the comparison runs on the three cycles")
    tune.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    tune.add_argument("--out", type=Path, required=True)
    tune.set_defaults(func=_tune)

    study = commands.add_parser(
        "controller-study",
        help="tune pi, wnn_pi and rwnn_pi alike by PSO from several "
        "seeds, judge them and the EMS strategies on every cycle, on Dask",
    )
    study.add_argument("--controllers", nargs="+", default=list(BATTERY_CONTROLS), choices=BATTERY_CONTROLS)
    study.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    study.add_argument("--tune-cycle", default="udds", choices=("udds", "ftp", "occ"))
    study.add_argument(
        "--cycles",
        nargs="+",
        default=["udds", "ftp", "occ"],
        choices=("udds", "ftp", "occ"),
        help="cycles the tuned controllers are judged on",
    )
    study.add_argument("--ems", nargs="+", default=list(EMS_STRATEGIES), choices=EMS_STRATEGIES)
    study.add_argument("--particles", type=int, default=10)
    study.add_argument("--iterations", type=int, default=10)
    study.add_argument("--step", type=float, default=DEFAULT_STEP_S)
    study.add_argument(
        "--tune-stop-time",
        type=float,
        default=None,
        help="simulated time of each tuning run (default: the whole cycle)",
    )
    study.add_argument(
        "--judge-stop-time",
        type=float,
        default=None,
        help="simulated time of each judged run (default: each whole cycle)",
    )
    _add_dask_options(study)
    study.add_argument("--resume", action="store_true", help="continue the swarms from their checkpoints in OUT/pso")
    study.add_argument(
        "--install",
        type=Path,
        metavar="DIR",
        help="copy the presets into DIR as battery_control_tuned.toml (a checkout's src/components/data to ship them)",
    )
    study.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    study.add_argument("--out", type=Path, required=True)
    study.set_defaults(func=_controller_study)

    ann = commands.add_parser("train-ann", help="train the ANN EMS from flc runs on the three cycles")
    ann.add_argument("--hidden", type=int, nargs="+", default=[10, 10], help="hidden layer sizes")
    ann.add_argument("--seed", type=int, default=0)
    ann.add_argument(
        "--soc-inits",
        type=float,
        nargs="+",
        default=None,
        help="initial battery SOCs of the training runs (default: the vehicle's), e.g. 0.62 0.70 0.78 0.86",
    )
    ann.add_argument(
        "--max-iterations",
        type=int,
        default=60,
        help="Levenberg-Marquardt iterations for networks above 1,000 weights (default 60)",
    )
    ann.add_argument("--initial", type=Path, default=None, help="continue from this network's weights (same sizes)")
    ann.add_argument(
        "--held-out",
        choices=("udds", "ftp", "occ"),
        default=None,
        help="a cycle left out of the training data and reported apart",
    )
    ann.add_argument(
        "--fuzzy-rules",
        default="",
        help="the flc the network learns: '' (the shipped design), 'calibrated' or a rules file",
    )
    ann.add_argument("--step", type=float, default=DEFAULT_STEP_S)
    ann.add_argument("--stop-time", type=float, default=None)
    ann.add_argument("--no-compare", action="store_true", help="skip the ann-vs-flc runs")
    ann.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    ann.add_argument("--out", type=Path, required=True)
    ann.set_defaults(func=_train_ann)

    calibrate = commands.add_parser(
        "calibrate-flc",
        help="fit the fuzzy EMS's sets to the thesis's operating "
        "points by PSO on Dask, and compare them with the design on every cycle",
    )
    calibrate.add_argument("--particles", type=int, default=20)
    calibrate.add_argument("--iterations", type=int, default=20)
    calibrate.add_argument("--seed", type=int, default=0)
    calibrate.add_argument("--step", type=float, default=DEFAULT_STEP_S)
    calibrate.add_argument(
        "--stop-time",
        type=float,
        default=None,
        help="simulated time of each calibration run (default: the whole cycle)",
    )
    _add_dask_options(calibrate)
    calibrate.add_argument("--resume", action="store_true", help="continue from OUT/pso/checkpoint.json")
    calibrate.add_argument("--no-compare", action="store_true", help="skip the comparison runs on the cycles")
    calibrate.add_argument(
        "--compare-only",
        action="store_true",
        help="no calibration: compare the shipped design "
        "and calibrated sets, each with the ANN trained from it, on the cycles",
    )
    calibrate.add_argument(
        "--install",
        type=Path,
        metavar="DIR",
        help="copy the sets into DIR as ems_fuzzy_calibrated.toml (a checkout's src/components/data to ship them)",
    )
    calibrate.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    calibrate.add_argument("--out", type=Path, required=True)
    calibrate.set_defaults(func=_calibrate_flc)

    compare = commands.add_parser(
        "compare-topologies",
        help="the thesis's three topologies sized (Tables IV-5, IV-6) and driven on the cycles, on Dask",
    )
    compare.add_argument("--topologies", nargs="+", default=list(TOPOLOGIES), choices=TOPOLOGIES)
    compare.add_argument("--cycles", nargs="+", default=["udds", "ftp", "occ"], choices=("udds", "ftp", "occ"))
    compare.add_argument(
        "--step",
        type=float,
        default=0.1,
        help="communication step (default 0.1 s, from the comparison's step study, docs/topologies.md)",
    )
    compare.add_argument(
        "--stop-time", type=float, default=None, help="simulated time of each run (default: each whole cycle)"
    )
    compare.add_argument(
        "--set",
        action="append",
        metavar="INSTANCE.PARAM=VALUE",
        help="a parameter set in every topology, e.g. ems.fuzzy_rules_file=calibrated",
    )
    compare.add_argument(
        "--converter-efficiency",
        type=float,
        default=None,
        metavar="ETA",
        help="every converter's efficiency in every topology (default: the datasheets' 0.88)",
    )
    _add_dask_options(compare)
    compare.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    compare.add_argument("--out", type=Path, required=True)
    compare.set_defaults(func=_compare_topologies)

    study_steps = commands.add_parser(
        "step-study",
        help="each reported figure at halved communication steps, and the coarsest step at which halving changes none",
    )
    study_steps.add_argument("--cycles", nargs="+", default=["udds", "ftp", "occ"], choices=("udds", "ftp", "occ"))
    study_steps.add_argument(
        "--steps",
        nargs="+",
        type=float,
        default=[0.2, 0.1, 0.05, 0.025, 0.0125],
        help="the steps in s, each half the one before (default 0.2 0.1 0.05 0.025 0.0125)",
    )
    study_steps.add_argument(
        "--stop-time", type=float, default=None, help="simulated time of each run (default: each whole cycle)"
    )
    _add_process_options(study_steps)
    study_steps.set_defaults(func=_step_study)

    optimal = commands.add_parser(
        "optimal-ems",
        help="every EMS strategy against the dynamic-programming optimum at equal SOC (tables, traces, grid study)",
    )
    optimal.add_argument("--cycles", nargs="+", default=["udds", "ftp", "occ"], choices=("udds", "ftp", "occ"))
    optimal.add_argument("--strategies", nargs="+", default=list(STUDY_STRATEGIES), choices=STUDY_STRATEGIES)
    optimal.add_argument(
        "--refine",
        nargs="*",
        default=["soc", "uc", "fc", "time"],
        choices=("soc", "uc", "fc", "time"),
        help="grid dimensions refined once each to show the optimum converged (default all; none: --refine)",
    )
    optimal.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    optimal.add_argument("--out", type=Path, required=True)
    _add_dask_options(optimal)
    optimal.set_defaults(func=_optimal_ems)

    day = commands.add_parser(
        "charge-sustaining", help="every EMS strategy over hours of repeated UDDS: does the SOC stay within 60-90 %?"
    )
    day.add_argument("--hours", type=float, default=24.0)
    day.add_argument("--strategies", nargs="+", default=list(STUDY_STRATEGIES), choices=STUDY_STRATEGIES)
    day.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    day.add_argument("--out", type=Path, required=True)
    _add_dask_options(day)
    day.set_defaults(func=_charge_sustaining)

    ecms = commands.add_parser(
        "tune-ecms", help="the ECMS equivalence factor at which a cycle ends at its starting SOC"
    )
    ecms.add_argument("--cycle", default="udds")
    ecms.add_argument("--bracket", nargs=2, type=float, default=[1.5, 3.5], metavar=("LOW", "HIGH"))
    ecms.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    ecms.set_defaults(func=_tune_ecms)

    deviations = commands.add_parser(
        "deviations", help="each departure from the thesis measured: the FC loop, the load current, an auxiliary load"
    )
    deviations.add_argument("--step", type=float, default=None, help="communication step (default: the master's)")
    _add_process_options(deviations)
    deviations.set_defaults(func=_deviations)

    parameters = commands.add_parser(
        "parameters",
        help="the instances of a topology and every parameter --set accepts (type, unit, default, description)",
    )
    parameters.add_argument("--topology", choices=tuple(TOPOLOGIES), default="uc_on_bus")
    parameters.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    parameters.set_defaults(func=_parameters)

    export = commands.add_parser(
        "export-ssp", help="write the vehicle (FMUs, connections, parameter values, step) as an SSP 1.0 file"
    )
    export.add_argument("--cycle", default="udds", help="udds, ftp, occ or a cycle file (default udds)")
    export.add_argument(
        "--topology",
        default="uc_on_bus",
        choices=TOPOLOGIES,
        help="uc_on_bus (the vehicle, Fig. II-6), battery_on_bus (Fig. II-5) or fully_active (Fig. II-4)",
    )
    export.add_argument("--ems", default="flc", choices=EMS_STRATEGIES)
    export.add_argument("--battery-control", default="wnn_pi", choices=BATTERY_CONTROLS)
    export.add_argument(
        "--step",
        type=float,
        default=DEFAULT_STEP_S,
        help=f"base communication step recorded in the file (default {DEFAULT_STEP_S} s)",
    )
    export.add_argument("--stop-time", type=float, default=None, help="default: the cycle's length")
    export.add_argument(
        "--set", action="append", metavar="INSTANCE.PARAM=VALUE", help="set an FMU parameter in the file (repeatable)"
    )
    export.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    _add_fmi_version(export, "pack")
    export.add_argument("--out", type=Path, required=True, help="the .ssp file to write")
    export.set_defaults(func=_export_ssp)

    for master, text in (
        ("libcosim", "run an .ssp in libcosim (Open Simulation Platform)"),
        ("ecos", "run an .ssp in ecos (ecospy), applying its components' parameter set"),
    ):
        external = commands.add_parser(master, help=text)
        external.add_argument("--ssp", type=Path, required=True)
        external.add_argument("--stop-time", type=float, default=None, help="default: the SSP's stop time")
        external.add_argument("--step", type=float, default=None, help="default: the SSP's base step")
        external.add_argument(
            "--out", type=Path, required=True, help="folder for steps.parquet (every step) and summary.json"
        )
        external.set_defaults(func=_external_master)

    compare = commands.add_parser(
        "compare-masters", help="run an .ssp in this master, in libcosim and in ecos, and compare them step by step"
    )
    compare.add_argument("--ssp", type=Path, required=True)
    compare.add_argument("--stop-time", type=float, default=300.0, help="default 300 s")
    compare.add_argument("--step", type=float, default=None, help="default: the SSP's base step")
    compare.add_argument(
        "--algorithm",
        choices=ALGORITHMS,
        default="gauss_seidel",
        help="our master's scheme (jacobi with --algebraic-iterations 0 is libcosim's)",
    )
    compare.add_argument("--algebraic-iterations", type=int, default=1)
    compare.add_argument("--masters", default="libcosim,ecos", help="the others, comma-separated (default both)")
    compare.add_argument("--out", type=Path, required=True)
    compare.set_defaults(func=_compare_masters)

    check = commands.add_parser(
        "cross-check",
        help="the FMUs with inputs, reference results and options in the FMI cross-check repository's layout",
    )
    check.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    check.add_argument("--out", type=Path, required=True)
    check.set_defaults(func=_cross_check)

    docs = commands.add_parser("fmu-docs", help="a documentation page per FMU from its modelDescription")
    docs.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT)
    docs.add_argument("--out", type=Path, required=True)
    docs.set_defaults(func=_fmu_docs)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run a command; the process then exits normally (the FMUs' runtime does nothing at exit)."""
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["build-fmus"]:  # the build's own command line (build_fmus.py in a checkout)
        from orchestrator.exchange.build import main as build_main

        return build_main(args[1:])
    if args == ["--version"]:
        from importlib.metadata import version

        print(f"fchev-cosim {version('fchev-cosim')}")
        return 0
    return _main(argv)


def _main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from components.drive_cycle import CycleError
    from components.parameters import ParameterError
    from orchestrator.results.output_folder import OutputFolderError

    try:
        return args.func(args)
    except (FmuBuildError, CycleError, ParameterError, ValueError, OutputFolderError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # a path that cannot be read or written, named by the system's message
        print(f"error: {exc}", file=sys.stderr)
        return 1
