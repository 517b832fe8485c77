"""Shared fixtures: the FMUs (FMI 2.0, and 3.0 in the folder's ``fmi3/``) are built once per test
session into a temporary folder.

With ``FCHEV_NO_SKIP=1`` (set by ``.ci/run``) a test that skips fails instead: where CI promises an
interpreter, a system package or a compiler, its absence is an error, not a silent skip."""

import os
from pathlib import Path

import pytest

from orchestrator.exchange.build import FMI_VERSIONS, build_all, fmu_folder


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if os.environ.get("FCHEV_NO_SKIP") == "1" and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"skipped, and FCHEV_NO_SKIP=1 allows no skip: {reason}"


SHARED = Path(__file__).resolve().parents[2] / "shared"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fmus")
    build_all(out, fmi_versions=FMI_VERSIONS)
    return out


@pytest.fixture(scope="session")
def fmu3_dir(fmu_dir) -> Path:
    """The FMI 3.0 builds of the same FMUs."""
    return fmu_folder(fmu_dir, 3)


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The project's reference data folder (``../shared`` beside the repository)."""
    if not SHARED.is_dir():
        pytest.fail(f"reference data folder {SHARED} is missing; it must sit beside the clone")
    return SHARED
