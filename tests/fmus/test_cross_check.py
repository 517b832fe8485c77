"""The cross-check artefacts: the FMI cross-check repository's layout, replayed with fmpy."""

import pytest

from orchestrator.exchange.cross_check import EXPERIMENTS, REL_TOL, Options, replay, write_cross_check


@pytest.fixture(scope="module")
def cross_check(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("cross_check")
    return write_cross_check(fmu_dir, out, "0.1.0")


def test_every_fmu_gets_the_cross_check_layout(cross_check):
    assert [f.name for f in cross_check] == [e.fmu for e in EXPERIMENTS]
    for folder in cross_check:
        assert folder.parts[-6:-1] == ("2.0", "cs", "linux64", "fchev-cosim", "0.1.0")
        name = folder.name
        assert {p.name for p in folder.iterdir()} == {
            f"{name}.fmu",
            f"{name}_in.csv",
            f"{name}_ref.csv",
            f"{name}_ref.opt",
            "README.md",
        }
        assert (folder / f"{name}_in.csv").read_text().startswith('"time",')
        assert Options.read(folder / f"{name}_ref.opt").rel_tol == REL_TOL


@pytest.mark.parametrize("index", range(len(EXPERIMENTS)), ids=[e.fmu for e in EXPERIMENTS])
def test_the_reference_results_replay_within_their_tolerance(cross_check, index):
    errors = replay(cross_check[index])
    assert errors and max(errors.values()) <= REL_TOL, errors


def test_a_step_in_an_input_is_a_repeated_time(cross_check):
    battery = next(f for f in cross_check if f.name == "Battery")
    rows = (battery / "Battery_in.csv").read_text().splitlines()
    assert rows[2:4] == ["600.0,40.0", "600.0,-20.0"]
