"""The command line's selector choices are the FMUs' own values."""

from components.converters import BATTERY_CONTROLS
from components.ems.strategies import STRATEGIES
from orchestrator import cli


def test_command_line_choices_equal_the_fmu_selectors():
    assert cli.EMS_STRATEGIES == STRATEGIES
    assert cli.BATTERY_CONTROLS == BATTERY_CONTROLS


def test_the_studies_strategies_are_the_command_lines():
    from orchestrator.optimal.study import STRATEGIES as STUDY

    assert cli.STUDY_STRATEGIES == tuple(STUDY)
