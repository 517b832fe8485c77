"""getFMUstate / setFMUstate and serialisation roll an FMU back exactly."""

import pytest

from orchestrator.masters.fmu_instance import FmuInstance

CASES = {
    "FuelCell": (
        {"flow_regulator_time_constant_s": 0.5},
        {"i_fc_a": 180.0},
        ["v_fc_v", "h2_used_g", "h2_flow_lpm", "u_o2"],
    ),
    "Battery": ({}, {"i_bat_a": 35.0}, ["v_bat_v", "soc", "i_filtered_a"]),
    "Ultracapacitor": ({}, {"i_load_a": 60.0, "i_fc_bus_a": 10.0, "i_bat_bus_a": 5.0}, ["v_bus_v", "soc", "i_uc_a"]),
    "DriveCycle": ({}, {"v_bus_v": 290.0}, ["p_load_w", "i_load_a", "speed_mps"]),
    "Converters": (
        {"battery_control": "rwnn_pi"},
        {"v_bus_v": 298.5, "i_fc_max_a": 40.0},
        ["i_fc_a", "i_bat_a", "i_bat_bus_a", "d_fc", "i_bat_ref_a"],
    ),
    "EMS": ({}, {"p_load_w": 2500.0, "soc_bat": 0.62}, ["p_fc_ref_w", "p_load_filtered_w"]),
    "StorageConverter": ({}, {"v_bus_v": 305.0, "v_store_v": 46.0}, ["i_store_a", "i_bus_a", "v_ref_v", "i_ref_a"]),
}


def _run(fmu: FmuInstance, t0: float, steps: int, dt: float, outputs: list[str]):
    rows = []
    for k in range(steps):
        fmu.do_step(t0 + k * dt, dt)
        rows.append(fmu.get_real(outputs))
    return rows


@pytest.mark.parametrize("name", list(CASES))
def test_state_restored_gives_identical_steps(fmu_dir, name):
    params, inputs, outputs = CASES[name]
    with FmuInstance(fmu_dir / f"{name}.fmu", name.lower()) as fmu:
        fmu.initialize(params, inputs)
        _run(fmu, 0.0, 200, 0.5, outputs)
        state = fmu.slave.getFMUstate()
        first = _run(fmu, 100.0, 30, 0.05, outputs)
        fmu.slave.setFMUstate(state)  # the FMU's time goes back to 100 s with its state
        second = _run(fmu, 100.0, 30, 0.05, outputs)
        assert second == first
        fmu.slave.freeFMUstate(state)


def _serialised_at_1_s(fmu_dir, name):
    """(an FMU's serialised state after 1 s, the outputs of its next 10 steps)."""
    params, inputs, outputs = CASES[name]
    with FmuInstance(fmu_dir / f"{name}.fmu", "original") as fmu:
        fmu.initialize(params, inputs)
        _run(fmu, 0.0, 20, 0.05, outputs)
        blob = fmu.slave.serializeFMUstate(fmu.slave.getFMUstate())
        return blob, _run(fmu, 1.0, 10, 0.05, outputs)


@pytest.mark.parametrize("name", list(CASES))
def test_serialised_state_restores_in_a_fresh_instance(fmu_dir, name):
    params, inputs, outputs = CASES[name]
    blob, expected = _serialised_at_1_s(fmu_dir, name)
    with FmuInstance(fmu_dir / f"{name}.fmu", "copy") as copy:
        copy.initialize(params, inputs)
        copy.slave.setFMUstate(copy.slave.deSerializeFMUstate(blob))
        assert _run(copy, 1.0, 10, 0.05, outputs) == expected


@pytest.mark.parametrize(
    "change, text",
    [
        (lambda raw: raw.replace(b'"time_s": 1.0', b'"time_s": NaN'), "not a finite, non-negative time"),
        (lambda raw: raw.replace(b'"time_s": 1.0', b'"time_s": -5.0'), "not a finite, non-negative time"),
        (lambda raw: raw.replace(b'"state.it_ah": ', b'"state.it_ah": Infinity, "was": ', 1), "is not finite"),
        (
            lambda raw: raw.replace(b'"state.it_ah": ', b'"log_queue": 1, "state.it_ah": ', 1),
            "'log_queue', which is not",
        ),
        (lambda raw: raw.replace(b'"state.it_ah": ', b'"_real_names": 1, "state.it_ah": ', 1), "not a variable"),
        (lambda raw: raw.replace(b'"state.it_ah": ', b'"state.it_ah_gone": ', 1), "not a variable"),
    ],
)
def test_a_serialised_state_is_checked_for_meaning_not_only_syntax(fmu_dir, change, text):
    """A state with a NaN or negative time, or a non-finite physical state, is refused with
    fmi2Error and a message; the instance it was to be applied to is not touched."""
    from fmpy.fmi1 import FMICallException

    params, inputs, outputs = CASES["Battery"]
    with FmuInstance(fmu_dir / "Battery.fmu", "original") as fmu:
        fmu.initialize(params, inputs)
        _run(fmu, 0.0, 20, 0.05, outputs)
        blob = bytes(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate()))
    forged = change(blob)
    assert forged != blob
    with FmuInstance(fmu_dir / "Battery.fmu", "copy") as copy:
        copy.initialize(params, inputs)
        with pytest.raises(FMICallException):
            copy.slave.deSerializeFMUstate(forged)
        assert any(text in entry.message for entry in copy.log), copy.log


@pytest.mark.parametrize("name", list(CASES))
def test_a_serialised_state_set_right_after_instantiation_warm_starts_the_fmu(fmu_dir, name):
    """FMI allows the state calls from instantiation on (fmusim's --initial-fmu-state-file sets a
    state and steps without initialising): the fresh instance takes the state, is in step mode at
    its time, and steps exactly as the FMU it was taken from, its parameters included."""
    outputs = CASES[name][2]
    blob, expected = _serialised_at_1_s(fmu_dir, name)
    with FmuInstance(fmu_dir / f"{name}.fmu", "warm") as warm:
        warm.slave.setFMUstate(warm.slave.deSerializeFMUstate(blob))
        assert _run(warm, 1.0, 10, 0.05, outputs) == expected
