"""The command line's selector choices are the FMUs' own values."""

from components.converters import BATTERY_CONTROLS
from components.ems.strategies import STRATEGIES
from orchestrator.commands import options


def test_command_line_choices_equal_the_fmu_selectors():
    assert options.EMS_STRATEGIES == STRATEGIES
    assert options.BATTERY_CONTROLS == BATTERY_CONTROLS


def test_the_studies_strategies_are_the_command_lines():
    from orchestrator.optimal.study import STRATEGIES as STUDY

    assert options.STUDY_STRATEGIES == tuple(STUDY)


def test_the_command_lines_thesis_cycles_are_the_cycle_modules():
    from components.drive_cycle import THESIS_CYCLES

    assert options.THESIS_CYCLES == THESIS_CYCLES
