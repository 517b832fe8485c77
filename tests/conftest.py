"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

from pathlib import Path

import pytest

from orchestrator.exchange.build import build_all

SHARED = Path(__file__).resolve().parents[2] / "shared"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    return out


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The project's reference data folder (``../shared`` beside the repository)."""
    if not SHARED.is_dir():
        pytest.fail(f"reference data folder {SHARED} is missing; it must sit beside the clone")
    return SHARED
