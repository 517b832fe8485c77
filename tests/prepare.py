"""Everything the tests need beyond the package's test extra, made once on a machine:

- the Debian packages two tests use: ``libtbb12`` (ecos's native library) and ``valgrind`` (the
  runtime's memory check), installed with apt-get when they are missing and this runs as root on
  Debian; otherwise one line says which package to install;
- the host venvs of the FMU host tests (``tests/fmus/host_venvs.py``).

    python3 tests/prepare.py

Exit status 1 when something the tests need could not be had; the tests then fail naming it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "fmus"))
import host_venvs  # noqa: E402

PACKAGES = {"libtbb12": lambda: _has_library("libtbb.so.12"), "valgrind": lambda: shutil.which("valgrind") is not None}


def _has_library(name: str) -> bool:
    """Whether the dynamic loader finds ``name`` (loading it: ldconfig is not on a plain PATH)."""
    import ctypes

    try:
        ctypes.CDLL(name)
    except OSError:
        return False
    return True


def system_packages() -> int:
    missing = [name for name, present in PACKAGES.items() if not present()]
    if not missing:
        return 0
    if os.geteuid() == 0 and shutil.which("apt-get"):
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        subprocess.run(["apt-get", "update", "-qq"], **quiet)
        subprocess.run(["apt-get", "install", "-y", "-qq", *missing], **quiet)
        missing = [name for name in missing if not PACKAGES[name]()]
    for name in missing:
        print(f"missing Debian package {name}: install it (apt-get install {name})", file=sys.stderr)
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(system_packages() | host_venvs.make())
