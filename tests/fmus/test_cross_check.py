"""The cross-check artefacts of both FMI versions: the FMI cross-check repository's layout,
replayed with fmpy."""

import pandas as pd
import pytest

from orchestrator.exchange.build import available_fmus, fmu_folder
from orchestrator.exchange.cross_check import EXPERIMENTS, PLATFORMS, REL_TOL, Options, replay, write_cross_check


@pytest.fixture(scope="module", params=[2, 3], ids=["FMI 2.0", "FMI 3.0"])
def fmi_version(request):
    return request.param


@pytest.fixture(scope="module")
def cross_check(fmu_dir, tmp_path_factory, fmi_version):
    out = tmp_path_factory.mktemp("cross_check")
    return write_cross_check(fmu_folder(fmu_dir, fmi_version), out, "0.1.0", fmi_version)


def test_every_fmu_gets_the_cross_check_layout(cross_check, fmi_version):
    assert sorted(f.name for f in cross_check) == available_fmus()
    for folder in cross_check:
        assert folder.parts[-6:-1] == (f"{fmi_version}.0", "cs", PLATFORMS[fmi_version], "fchev-cosim", "0.1.0")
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


def test_both_versions_give_the_same_references(fmu_dir, tmp_path):
    """The 3.0 builds' reference results are the 2.0 builds', number for number."""
    folders = {v: write_cross_check(fmu_folder(fmu_dir, v), tmp_path / str(v), "0.1.0", v) for v in (2, 3)}
    for two, three in zip(folders[2], folders[3], strict=True):
        name = two.name
        assert pd.read_csv(two / f"{name}_ref.csv").equals(pd.read_csv(three / f"{name}_ref.csv")), name
