"""The master's stepping loop in C gives the same steps, to the bit, as its Python loop."""

import numpy as np
import pytest

from orchestrator.masters.master import MasterError, MasterOptions, run_system
from orchestrator.masters.native_loop import library
from orchestrator.results.claims import MONITORED
from orchestrator.system import vehicle_system


@pytest.fixture(scope="module", autouse=True)
def compiled():
    assert library() is not None, "a C compiler (gcc or cc) is needed for the master's C loop"


@pytest.mark.parametrize(
    "step, algorithm, iterations",
    [(0.2, "gauss_seidel", 1), (0.02, "gauss_seidel", 1), (0.02, "jacobi", 0), (0.1, "gauss_seidel", 2)],
)
def test_the_c_loop_equals_the_python_loop(fmu_dir, step, algorithm, iterations):
    results = []
    for native in (True, False):
        options = MasterOptions(
            step_s=step,
            stop_time_s=120.0,
            algorithm=algorithm,
            algebraic_iterations=iterations,
            monitor=MONITORED,
            native_loop=native,
        )
        results.append(run_system(vehicle_system("udds"), fmu_dir, options))
    c, py = results
    assert list(c.steps.columns) == list(py.steps.columns) and len(c.steps) == len(py.steps)
    assert np.array_equal(c.steps.to_numpy(), py.steps.to_numpy())
    assert np.array_equal(c.frame.to_numpy(), py.frame.to_numpy(), equal_nan=True)


def test_a_failing_fmu_is_named_alike_by_both_loops(fmu_dir, tmp_path):
    cycle = tmp_path / "short.csv"
    cycle.write_text("time_s,speed_mps\n0,0\n5,3\n10,0\n")
    messages, rows = [], []
    for native in (True, False):
        system = vehicle_system(str(cycle), overrides={"drive_cycle.after_end": "error"})
        with pytest.raises(MasterError) as err:
            run_system(system, fmu_dir, MasterOptions(stop_time_s=20.0, monitor=MONITORED, native_loop=native))
        messages.append(str(err.value))
        rows.append(err.value.result.steps)
    assert messages[0] == messages[1] and "drive_cycle" in messages[0] and "ended at 10 s" in messages[0]
    assert np.array_equal(rows[0].to_numpy(), rows[1].to_numpy())
