"""The command line's selector choices are the FMUs' own values."""

from components.converters import BATTERY_CONTROLS
from components.ems.strategies import STRATEGIES
from orchestrator import cli


def test_command_line_choices_equal_the_fmu_selectors():
    assert cli.EMS_STRATEGIES == STRATEGIES
    assert cli.BATTERY_CONTROLS == BATTERY_CONTROLS
