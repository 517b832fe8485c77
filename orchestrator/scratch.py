"""Scratch folders of this tool (an unpacked SSP, an FMU extracted for loading, an external
master's exchange files) that a killed process cannot leave behind for long.

Each lives in ``$TMPDIR/fchev-cosim-<uid>/`` (mode 0700, this user's) and is named after the
process that made it (``<pid>-<purpose>-<random>``). The process removes its own at exit; one that
was killed (SIGKILL, a crash) cannot, so every new scratch folder first removes those whose process
is no longer running. Nothing else in the temporary folder is touched: only folders of that name
pattern inside this tool's own folder.
"""

from __future__ import annotations

import atexit
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_NAME = re.compile(r"^(\d+)-")
_MADE: list[Path] = []


def _base_path() -> Path:
    return Path(tempfile.gettempdir()) / f"fchev-cosim-{os.getuid()}"


def _base() -> Path:
    base = _base_path()
    base.mkdir(mode=0o700, exist_ok=True)
    if base.is_symlink() or base.stat().st_uid != os.getuid():
        raise OSError(f"{base} is not this user's own folder; remove it or set TMPDIR elsewhere")
    return base


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process of that number: not ours to judge
        return True
    return True


def sweep(base: Path | None = None) -> list[Path]:
    """Remove the scratch folders of processes that have ended; the folders removed."""
    base = base or _base()
    removed = []
    for folder in base.iterdir():
        found = _NAME.match(folder.name)
        if found and folder.is_dir() and not folder.is_symlink() and not _running(int(found.group(1))):
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


def scratch_folder(purpose: str) -> Path:
    """A fresh scratch folder of this process (removed when it exits), after the sweep of those of
    ended processes."""
    for _ in range(10):
        try:
            base = _base()
            sweep(base)
            folder = Path(tempfile.mkdtemp(prefix=f"{os.getpid()}-{purpose}-", dir=base))
        except FileNotFoundError:  # another process of this tool removed the empty folder just now
            continue
        _MADE.append(folder)
        return folder
    raise OSError(f"cannot make a scratch folder in {_base_path()}")


@contextmanager
def scratch(purpose: str) -> Iterator[Path]:
    """A scratch folder for the ``with`` block, removed at its end."""
    folder = scratch_folder(purpose)
    try:
        yield folder
    finally:
        remove(folder)


def remove(folder: Path) -> None:
    """Remove one scratch folder of this process now."""
    shutil.rmtree(folder, ignore_errors=True)
    if folder in _MADE:
        _MADE.remove(folder)
    _remove_base_if_empty()


def _remove_base_if_empty() -> None:
    try:
        _base_path().rmdir()  # only when no other process has a folder there
    except OSError:
        pass


@atexit.register
def _remove_made() -> None:
    for folder in list(_MADE):
        shutil.rmtree(folder, ignore_errors=True)
    _MADE.clear()
    _remove_base_if_empty()
