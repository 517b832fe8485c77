"""A drive cycle as the dynamic programs' problem, and an optimum's hydrogen at its SOC target."""

from __future__ import annotations

import numpy as np


def cycle_demand_w(cycle: str) -> np.ndarray:
    """The bus power on each 1-s interval of a cycle, as the DriveCycle FMU draws it."""
    from components.vehicle import interval_power_w, load_vehicle
    from orchestrator.cycles import cycle_parameter

    _, found = cycle_parameter(cycle)
    if np.ptp(np.diff(found.time_s)) > 1e-9:
        raise ValueError(f"cycle '{cycle}': the DP needs evenly spaced samples")
    return np.asarray(interval_power_w(found, load_vehicle()))


def dp_soc_corrected_g(optimum, model=None) -> float:
    """The optimum's hydrogen corrected to its SOC target the way the strategies' runs are
    (:func:`orchestrator.results.economy.soc_corrected_hydrogen`): the energy of the SOC left over,
    through the optimum's own mean stack efficiency and the converters'."""
    from components.constants import H2_LHV_J_PER_MOL, H2_MOLAR_MASS_G_PER_MOL
    from components.quasi_static import QuasiStaticVehicle
    from orchestrator.results.economy import charge_deficit_j, hydrogen_for_energy_g

    model = model or QuasiStaticVehicle()
    dt = np.diff(optimum.time_s)
    stack_j = float(np.sum(model.fc_voltage_v(optimum.i_fc_a) * optimum.i_fc_a * dt))
    h2_j = optimum.h2_g / H2_MOLAR_MASS_G_PER_MOL * H2_LHV_J_PER_MOL
    chain = stack_j / h2_j * model.eta * model.eta if h2_j > 0 else float("nan")
    v_oc = float(np.mean(model.battery_voltage_v(optimum.soc, 0.0)))
    return optimum.h2_g + hydrogen_for_energy_g(charge_deficit_j(optimum.soc_target, optimum.soc_final, v_oc), chain)
