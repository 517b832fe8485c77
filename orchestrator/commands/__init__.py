"""The commands of ``python -m orchestrator``, one module each: ``register(commands)`` adds its
parser (its options from :mod:`orchestrator.commands.options`) and ``main(args)`` runs it over a
library function and returns the exit status. :data:`COMMANDS` is their order in ``--help``."""

from orchestrator.commands import (
    batch,
    calibrate_flc,
    charge_sustaining,
    compare_masters,
    compare_topologies,
    controller_study,
    cross_check,
    cycles,
    deviations,
    export_ssp,
    external,
    fmu_docs,
    optimal_ems,
    parameters,
    run,
    standalone,
    step_study,
    train_ann,
    tune,
    tune_ecms,
)

COMMANDS = (
    standalone,
    cycles,
    run,
    batch,
    tune,
    controller_study,
    train_ann,
    calibrate_flc,
    compare_topologies,
    step_study,
    optimal_ems,
    charge_sustaining,
    tune_ecms,
    deviations,
    parameters,
    export_ssp,
    external,
    compare_masters,
    cross_check,
    fmu_docs,
)
