"""What the figures draw: one quantity per panel, the claims' lines only beside their quantity, and
no efficiency for a stack that is off."""

import numpy as np
import pandas as pd

from orchestrator.results.figures import FIGURE_SPECS, STACK_ON_A, _series
from orchestrator.system import vehicle_roles


def test_a_stack_that_is_off_has_no_efficiency_drawn():
    roles = vehicle_roles()
    frame = pd.DataFrame({roles["fc_efficiency"]: [0.0, 0.55, 0.61], roles["fc_current"]: [0.0, 120.0, STACK_ON_A / 2]})
    efficiency = np.asarray(_series(frame, roles)["stack efficiency"])
    assert np.isnan(efficiency[0]) and abs(efficiency[1] - 55.0) < 1e-9 and np.isnan(efficiency[2])


def test_each_panel_draws_one_quantity_and_its_own_limits():
    """The state of charge, the stack and the power split are panels of their own (the
    ultracapacitor's SOC no longer drawn against the battery's 60/90 % lines)."""
    panels = {name: panels for name, _, panels in FIGURE_SPECS}
    assert [p[1] for p in panels["soc.png"]] == [["battery"], ["ultracapacitor"]]
    assert [limit[1] for limit in panels["soc.png"][0][2]] == ["claim: battery 60 %", "claim: battery 90 %"]
    assert panels["soc.png"][1][2] == []
    assert [p[1] for p in panels["fc_voltage_efficiency.png"]] == [["stack voltage"], ["stack efficiency"]]
    assert panels["fc_voltage_efficiency.png"][1][2] == []
    assert len(panels["power_split.png"]) == 4
    for name, figure in panels.items():
        for label, curves, _ in figure:
            assert "(" in label and curves, (name, label)  # a unit on every axis
