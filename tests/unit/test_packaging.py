"""The package list of pyproject.toml names every Python package of the source tree, so that an
installed (not editable) package has all of them."""

import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_every_package_folder_is_in_the_package_list():
    setuptools = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(setuptools["packages"])
    roots = {name: REPO / folder for name, folder in setuptools["package-dir"].items()}
    found = set()
    for name, folder in roots.items():
        for init in folder.rglob("__init__.py"):
            if "build" in init.relative_to(REPO).parts or "__pycache__" in init.parts:
                continue
            relative = init.parent.relative_to(folder)
            found.add(".".join((name, *relative.parts)))
    assert found - listed == set(), f"packages missing from pyproject.toml: {sorted(found - listed)}"
