"""What the commands share: their options (declared once here), the checks made before a command
starts, the progress bar, the ``--set`` parser and the line that sums up a run's claims.

Building the parser imports none of the physics: the choices below are kept equal to the
components' own by a test (``tests/unit/test_selectors.py``)."""

from __future__ import annotations

import argparse
import sys
from contextlib import contextmanager
from pathlib import Path

from orchestrator.exchange.build import DEFAULT_OUT
from orchestrator.optimal.strategies import STRATEGIES

OPTION_HELP = {
    "algorithm": "the master's coupling: gauss_seidel (each instance reads those stepped before it) or jacobi "
    "(default %(default)s)",
    "algebraic_iterations": "exchanges of the bus loop per step (default %(default)s)",
    "cycles": "drive cycles: shipped names (udds, ftp, occ, wltc3b, us06, hwfet) or cycle files (default %(default)s)",
    "cycle": "drive cycle: a shipped name (udds, ftp, occ, wltc3b, us06, hwfet) or a cycle file (default %(default)s)",
    "tune_cycle": "the cycle the controllers are tuned on (default %(default)s)",
    "ems": "EMS strategies (default %(default)s)",
    "battery_control": "battery controllers: pi, wnn_pi, rwnn_pi (default %(default)s)",
    "controllers": "battery controllers tuned and judged (default %(default)s)",
    "topologies": "topologies (default %(default)s)",
    "topology": "the topology whose parameters are listed (default %(default)s)",
    "particles": "particles of the swarm, 1 to 10000 (default %(default)s)",
    "iterations": "iterations of the swarm, 1 to 10000 (default %(default)s)",
    "seed": "seed of the random generator (default %(default)s)",
    "seeds": "one swarm per seed (default %(default)s)",
    "stop_time": "seconds to simulate (default: the cycle's length)",
    "strategies": "the strategies compared (default: all of them)",
    "hours": "hours of repeated UDDS, more than 0 and at most 48 (default %(default)s)",
    "bracket": "two positive equivalence factors, the smaller first, that bracket the charge-sustaining one "
    "(default %(default)s)",
    "ssp": "the .ssp file to run",
}
"""Help for the options a command registers without its own text (:func:`fill_help`): every option
has one, with its default."""


def fill_help(parser: argparse.ArgumentParser) -> None:
    """Give every option of every command that has no help the text of :data:`OPTION_HELP`."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for command in action.choices.values():
                for option in command._actions:
                    if option.help is None and option.option_strings:
                        option.help = OPTION_HELP.get(option.dest)


SHIPPED_CYCLES_HELP = "a shipped cycle (udds, ftp, occ, wltc3b, us06, hwfet) or a cycle file (default udds)"

THESIS_CYCLES = ("udds", "ftp", "occ")
"""The thesis's three cycles (components.drive_cycle.THESIS_CYCLES), the studies' default."""


class _Strategies:
    """The EMS strategies the models register (:mod:`components.ems.registry`), looked up when an
    option is checked or listed, not when the parser is built: building it imports none of the
    physics (an option given ``choices=EMS_STRATEGIES`` needs a ``metavar``, which argparse would
    otherwise make by listing them)."""

    def _names(self) -> tuple[str, ...]:
        from components.ems.registry import strategy_names

        return strategy_names()

    def __iter__(self):
        return iter(self._names())

    def __contains__(self, name) -> bool:
        return name in self._names()

    def __repr__(self) -> str:
        return ", ".join(self._names())


EMS_STRATEGIES = _Strategies()
BATTERY_CONTROLS = ("pi", "wnn_pi", "rwnn_pi")
"""The values of the Converters FMU's selector (components.converters.BATTERY_CONTROLS)."""
CONTROLLER_STUDY_EMS = ("flc", "ann", "rule")
"""The strategies the controller study judges the controllers with by default
(orchestrator.tuning.controller_study.EMS_STRATEGIES)."""
STUDY_STRATEGIES = tuple(STRATEGIES)
"""The strategies optimal-ems and charge-sustaining compare (:mod:`orchestrator.optimal.strategies`)."""
SELECTORS = {"cycle": "drive_cycle.cycle", "ems": "ems.strategy", "battery_control": "converters.battery_control"}
"""Run options that set an FMU parameter, and that parameter."""


# --- options ------------------------------------------------------------------------------------


def add_out(parser: argparse.ArgumentParser, text: str = "output folder") -> None:
    parser.add_argument("--out", type=Path, required=True, help=text)


def add_fmu_dir(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--fmu-dir",
        type=Path,
        default=DEFAULT_OUT,
        help=f"where the FMUs are (built there if missing; default {DEFAULT_OUT})",
    )


def add_step(parser: argparse.ArgumentParser, default: float | None = None, text: str | None = None) -> None:
    """``--step``; ``default`` None: the master's default step (or an SSP's base step)."""
    from orchestrator.masters.master import DEFAULT_STEP_S

    parser.add_argument(
        "--step",
        type=float,
        default=default,
        help=text or f"communication step in s (default {default if default is not None else DEFAULT_STEP_S})",
    )


def add_stop_time(
    parser: argparse.ArgumentParser, text: str = "simulated time in s (default: each whole cycle)"
) -> None:
    parser.add_argument("--stop-time", type=float, default=None, help=text)


def add_cycles(parser: argparse.ArgumentParser, text: str = "the cycles (default: udds ftp occ)", open_=False) -> None:
    """``--cycles``: the thesis's three by default; ``open_``: any cycle name or file, not only those."""
    parser.add_argument(
        "--cycles", nargs="+", default=list(THESIS_CYCLES), choices=None if open_ else THESIS_CYCLES, help=text
    )


def add_set(parser: argparse.ArgumentParser, text: str = "override an FMU parameter (repeatable)") -> None:
    parser.add_argument("--set", action="append", metavar="INSTANCE.PARAM=VALUE", help=text)


def add_fmi_version(parser: argparse.ArgumentParser, verb: str) -> None:
    parser.add_argument(
        "--fmi-version",
        type=int,
        choices=(2, 3),
        default=2,
        help=f"{verb} the FMI 2.0 FMUs (default) or the FMI 3.0 ones (the FMU folder's fmi3/)",
    )


def add_replace(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--replace", action="store_true", help="replace an existing non-empty output folder (whole, once the run ends)"
    )


def add_run_options(parser: argparse.ArgumentParser) -> None:
    """The options of a co-simulation run: the master's and the files'."""
    from orchestrator.masters.master import ALGORITHMS, DEFAULT_STEP_S

    add_step(parser, text=f"communication step in s (default {DEFAULT_STEP_S}, or an SSP's base step)")
    add_stop_time(parser, "simulated time in s (default: the cycle's length)")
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
    add_set(parser)
    add_fmu_dir(parser)
    add_fmi_version(parser, "run")
    add_out(parser)
    add_replace(parser)


def add_dask_options(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=int, default=None, help="local Dask workers (default: one per core; 0: serial, no Dask)"
    )
    where.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")


def add_swarm_options(parser: argparse.ArgumentParser, particles: int = 10, iterations: int = 10) -> None:
    parser.add_argument("--particles", type=int, default=particles)
    parser.add_argument("--iterations", type=int, default=iterations)


def add_install(parser: argparse.ArgumentParser, what: str, file_name: str) -> None:
    parser.add_argument(
        "--install",
        type=Path,
        metavar="DIR",
        help=f"copy the {what} into DIR as {file_name} (a checkout's src/components/data to ship them)",
    )


# --- values -------------------------------------------------------------------------------------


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


def parse_overrides(items: list[str] | None) -> dict:
    """``instance.parameter=value`` pairs; a value that reads as a number is a number (that keeps
    its text, see :class:`OverrideNumber`)."""
    overrides = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or "." not in key:
            raise SystemExit(f"error: --set {item!r}: expected instance.parameter=value")
        try:
            parsed = OverrideNumber(value.strip())
        except ValueError:
            parsed = value
        if key in overrides and str(overrides[key]) != str(parsed):
            raise SystemExit(f"error: --set {key} given twice ({overrides[key]} and {parsed}): give one")
        overrides[key] = parsed
    return overrides


def selectors(args: argparse.Namespace) -> dict:
    """The selector options, reconciled with ``--set`` on the parameters they set: naming one both
    ways with different values is an error, and a selector given only by ``--set`` is the run's."""
    overrides = parse_overrides(args.set)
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


def case_from_options(
    args: argparse.Namespace,
    cycle: str,
    ems: str,
    control: str,
    ssp: Path | None = None,
    overrides: dict | None = None,
    topology: str = "uc_on_bus",
):
    """The :class:`~orchestrator.case.Case` of a run from the run options."""
    from orchestrator.case import Case
    from orchestrator.masters.master import DEFAULT_STEP_S

    step = args.step if args.step is not None else (None if ssp else DEFAULT_STEP_S)
    return Case(
        cycle=cycle,
        ems=ems,
        battery_control=control,
        step_s=step,
        stop_time_s=args.stop_time,
        algorithm=args.algorithm,
        algebraic_iterations=args.algebraic_iterations,
        output_interval_s=args.output_interval,
        overrides={**(overrides or {}), **parse_overrides(args.set)},
        topology=topology,
        ssp=ssp,
    )


def built_fmus(args: argparse.Namespace, progress=None) -> Path:
    """The folder of the FMUs the command runs (``--fmu-dir``, ``--fmi-version``), built first when
    they are missing or older than their sources: once per command. A build says where the FMUs
    went and how long it took (an installed package builds them into the user's cache)."""
    import sys
    import time

    from orchestrator.exchange.build import ensure_built, fmu_folder

    fmi_version = getattr(args, "fmi_version", 2)
    started: list[float] = []

    def on_build() -> None:
        started.append(time.perf_counter())
        if progress is not None:
            progress()

    paths = ensure_built(args.fmu_dir, on_build, fmi_version)
    folder = fmu_folder(args.fmu_dir, fmi_version).resolve()
    if started:
        took = time.perf_counter() - started[0]
        print(f"\nbuilt {len(paths)} FMUs (FMI {fmi_version}.0) into {folder} in {took:.0f} s", file=sys.stderr)
    return folder


# --- checks made before a command starts ---------------------------------------------------------


def batch_problems(args: argparse.Namespace, stop_times: dict[str, float | None]) -> list[tuple[bool, str]]:
    """The checks every command that runs many co-simulations shares: workers, step, stop times."""
    from orchestrator.masters.master import step_problem

    step = step_problem(args.step, "--step")
    workers = workers_problem(args)
    return [
        (workers is not None, workers or ""),
        (step is not None, step or ""),
    ] + [
        (t is not None and not 0 < t < float("inf"), f"{flag} {t}: a positive number of seconds")
        for flag, t in stop_times.items()
    ]


MAX_PARTICLES = 10_000
MAX_ITERATIONS = 10_000
"""The largest swarm a tuner takes: each particle is a co-simulation per iteration (the thesis's
swarm is 10 x 10); a hundred million particles exhaust the memory before the first run."""


def swarm_problems(args: argparse.Namespace, stop_times: dict[str, float | None]) -> list[tuple[bool, str]]:
    """The checks the PSO commands share: those of :func:`batch_problems` and the swarm's size."""
    workers, *rest = batch_problems(args, stop_times)
    return [
        workers,
        (not 1 <= args.particles <= MAX_PARTICLES, f"--particles {args.particles}: 1 to {MAX_PARTICLES}"),
        (not 1 <= args.iterations <= MAX_ITERATIONS, f"--iterations {args.iterations}: 1 to {MAX_ITERATIONS}"),
        *rest,
    ]


def install_problem(args: argparse.Namespace) -> tuple[bool, str]:
    """``--install`` names an existing folder."""
    folder = args.install
    return (folder is not None and not folder.is_dir(), f"--install {folder}: not an existing folder")


def first_problem(problems: list[tuple[bool, str]]) -> int:
    """1 after printing the first problem that applies, else 0."""
    for wrong, message in problems:
        if wrong:
            print(f"error: {message}", file=sys.stderr)
            return 1
    return 0


def workers_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with ``--workers``: a negative count, or more local workers than the machine
    has cores (each case is one single-threaded process; more only queue, and hundreds exhaust
    the memory). A remote ``--scheduler`` has its own workers: the count is not checked then."""
    import os

    if args.workers is None:
        return None
    if args.workers < 0:
        return f"--workers {args.workers}: 0 (serially) or more"
    cores = os.cpu_count() or 1
    if args.workers > cores and not getattr(args, "scheduler", None):
        return f"--workers {args.workers}: this machine has {cores} cores, a local cluster at most {cores} workers"
    return None


def dask_workers(args: argparse.Namespace) -> int | None:
    """``--workers`` of a command on Dask: None (one local worker per core) unless given, 0 for
    serial; a ValueError names a count that cannot be (:func:`workers_problem`)."""
    if problem := workers_problem(args):
        raise ValueError(problem)
    return args.workers


def install_file(source: Path, folder: Path, name: str) -> Path:
    """Copy a study's result into the data folder the user names (``--install DIR``, e.g. a
    checkout's ``src/components/data``); the installed package's own data is never written."""
    import shutil

    if not folder.is_dir():
        raise ValueError(f"--install {folder}: not an existing folder (name the data folder to install {name} into)")
    target = folder / name
    shutil.copyfile(source, target)
    return target


# --- running ------------------------------------------------------------------------------------


def stoppable_swarms(work):
    """Run ``work(stop_requested)`` under SIGINT/SIGTERM handling: (its result, None), or (None,
    the exit status) after naming a cluster, swarm or interrupt problem."""
    from orchestrator.cluster import ClusterError
    from orchestrator.interrupts import StopRequest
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


@contextmanager
def progress_bar(label: str):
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


def claims_line(summary: dict) -> str:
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
